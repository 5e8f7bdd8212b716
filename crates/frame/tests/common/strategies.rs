//! Proptest strategies for frames of every kind with arbitrary field
//! values (NaNs and infinities too), shared by the frame crate's tests and
//! bbr-io's decoder property (`crates/io/tests/decoder_fuzz.rs`).

use bbr_frame::{CommandMode, Frame, Heartbeat, ImuSample, MotorCommand, MotorFeedback, Payload};
use proptest::prelude::*;

fn f32_bits() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

fn f32x3() -> impl Strategy<Value = [f32; 3]> {
    [f32_bits(), f32_bits(), f32_bits()]
}

pub fn payload() -> impl Strategy<Value = Payload> {
    prop_oneof![
        (f32x3(), f32x3(), f32_bits(), any::<u16>()).prop_map(|(g, a, t, n)| {
            Payload::ImuSample(ImuSample {
                gyro_rad_s: g,
                accel_m_s2: a,
                temperature_c: t,
                averaged: n,
            })
        }),
        (any::<bool>(), 0u8..8, f32x3()).prop_map(|(torque, enable, setpoint)| {
            Payload::MotorCommand(MotorCommand {
                mode: if torque {
                    CommandMode::Torque
                } else {
                    CommandMode::Current
                },
                enable,
                setpoint,
            })
        }),
        (any::<[i32; 3]>(), f32x3(), f32x3(), any::<u32>()).prop_map(|(c, v, i, f)| {
            Payload::MotorFeedback(MotorFeedback {
                encoder_counts: c,
                velocity_rad_s: v,
                current_a: i,
                faults: f,
            })
        }),
        (any::<u16>(), any::<u16>())
            .prop_map(|(status, rx_dropped)| Payload::Heartbeat(Heartbeat { status, rx_dropped })),
    ]
}

pub fn frame() -> impl Strategy<Value = Frame> {
    (any::<u16>(), any::<u32>(), payload()).prop_map(|(seq, device_time_us, payload)| Frame {
        seq,
        device_time_us,
        payload,
    })
}
