//! The telemetry sample the loop publishes every tick.

use iceoryx2::prelude::ZeroCopySend;

use crate::codes::{ControllerCode, FaultCode, Mode, SlipCode, UnknownCode};
use crate::text::{read_padded, write_padded};

/// Length of [`TelemetrySample::fault_detail`] \[bytes\].
pub const FAULT_DETAIL_LEN: usize = 64;

/// Number of state components in [`TelemetrySample::estimate`] and
/// [`TelemetrySample::reference`].
pub const STATE_LEN: usize = 10;

/// Names of the state components, in the order of
/// [`TelemetrySample::estimate`]: ball position \[m\], body angles \[rad\],
/// then their rates \[m/s, rad/s\].
pub const STATE_NAMES: [&str; STATE_LEN] = [
    "x_s", "y_s", "psi_x", "psi_y", "psi_z", "dx_s", "dy_s", "dpsi_x", "dpsi_y", "dpsi_z",
];

/// One tick of the loop, as published on `bbr/<instance>/telemetry`.
///
/// Plain data in shared memory (`#[repr(C)]`, no pointers): the daemon and
/// the tools share this definition. Codes are bytes so that a reader of a
/// newer writer sees an [`UnknownCode`] instead of undefined behaviour.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("bbr::TelemetrySample")]
#[repr(C)]
pub struct TelemetrySample {
    /// Loop time of the tick since the loop started \[ns\].
    pub t_ns: u64,
    /// Tick number, counting from 0 at the loop's start: consecutive
    /// samples differ by exactly 1.
    pub tick: u64,
    /// The safety mode, a [`Mode`] code.
    pub mode: u8,
    /// The fault, a [`FaultCode`] code (0 = none).
    pub fault: u8,
    /// The controller in use, a [`ControllerCode`] code (0 = none).
    pub controller: u8,
    /// The slip detector's finding this tick, a [`SlipCode`] code (0 =
    /// none): a fault with `[safety] slip = "fault"` while balancing, a
    /// warning otherwise.
    pub slip: u8,
    /// Explicit padding (zero), so that the layout has no hidden bytes.
    pub _pad: [u8; 4],
    /// The fault's reason, NUL-padded UTF-8 (empty without a fault).
    pub fault_detail: [u8; FAULT_DETAIL_LEN],
    /// The estimated state: x_s, y_s \[m\], psi_x, psi_y, psi_z \[rad\],
    /// dx_s, dy_s \[m/s\], dpsi_x, dpsi_y, dpsi_z \[rad/s\] (see [`STATE_NAMES`]).
    pub estimate: [f64; STATE_LEN],
    /// The reference state, same order and units as `estimate`.
    pub reference: [f64; STATE_LEN],
    /// The controller's virtual torques about the body x, y, z axes \[N·m\].
    pub tau_virtual_nm: [f64; 3],
    /// The torques commanded to wheels 1-3 after ramp and limits \[N·m\].
    pub wheel_command_nm: [f64; 3],
    /// The torque ramp factor, 0 (off) to 1 (full torque).
    pub ramp: f64,
    /// How late the loop woke for this tick, past its deadline \[ns\].
    pub wake_latency_ns: u64,
    /// Time the tick's computation took \[ns\].
    pub compute_ns: u64,
    /// Ticks that overran their deadline since the start (count).
    pub overruns: u64,
    /// Log records dropped since the start because the log queue was full (count).
    pub log_dropped: u64,
}

impl TelemetrySample {
    /// All fields zero: tick 0, mode idle, no fault, no controller.
    pub const ZERO: TelemetrySample = TelemetrySample {
        t_ns: 0,
        tick: 0,
        mode: 0,
        fault: 0,
        controller: 0,
        slip: 0,
        _pad: [0; 4],
        fault_detail: [0; FAULT_DETAIL_LEN],
        estimate: [0.0; STATE_LEN],
        reference: [0.0; STATE_LEN],
        tau_virtual_nm: [0.0; 3],
        wheel_command_nm: [0.0; 3],
        ramp: 0.0,
        wake_latency_ns: 0,
        compute_ns: 0,
        overruns: 0,
        log_dropped: 0,
    };

    /// The mode.
    ///
    /// # Errors
    /// The byte is not a [`Mode`] code.
    pub fn mode(&self) -> Result<Mode, UnknownCode> {
        Mode::try_from(self.mode)
    }

    /// The fault.
    ///
    /// # Errors
    /// The byte is not a [`FaultCode`] code.
    pub fn fault(&self) -> Result<FaultCode, UnknownCode> {
        FaultCode::try_from(self.fault)
    }

    /// The controller.
    ///
    /// # Errors
    /// The byte is not a [`ControllerCode`] code.
    pub fn controller(&self) -> Result<ControllerCode, UnknownCode> {
        ControllerCode::try_from(self.controller)
    }

    /// The slip detector's finding.
    ///
    /// # Errors
    /// The byte is not a [`SlipCode`] code.
    pub fn slip(&self) -> Result<SlipCode, UnknownCode> {
        SlipCode::try_from(self.slip)
    }

    /// Sets the fault code and its reason (truncated on a character boundary
    /// to [`FAULT_DETAIL_LEN`] bytes). Allocation-free.
    pub fn set_fault(&mut self, fault: FaultCode, detail: &str) {
        self.fault = fault.code();
        write_padded(&mut self.fault_detail, detail);
    }

    /// The fault's reason ("" without a fault).
    pub fn fault_detail_str(&self) -> &str {
        read_padded(&self.fault_detail)
    }

    /// A borrowed view of the sample for JSON: codes as names, the fault
    /// detail as text (unknown codes as `"unknown(N)"`).
    #[cfg(feature = "serde")]
    pub fn json_view(&self) -> TelemetryJson<'_> {
        TelemetryJson {
            tick: self.tick,
            t_ns: self.t_ns,
            mode: CodeName(self.mode()),
            fault: CodeName(self.fault()),
            fault_detail: self.fault_detail_str(),
            controller: CodeName(self.controller()),
            slip: CodeName(self.slip()),
            estimate: NamedState(&self.estimate),
            reference: NamedState(&self.reference),
            tau_virtual_nm: &self.tau_virtual_nm,
            wheel_command_nm: &self.wheel_command_nm,
            ramp: self.ramp,
            wake_latency_ns: self.wake_latency_ns,
            compute_ns: self.compute_ns,
            overruns: self.overruns,
            log_dropped: self.log_dropped,
        }
    }
}

impl Default for TelemetrySample {
    fn default() -> Self {
        Self::ZERO
    }
}

/// A decoded code, serialized as its name (or `"unknown(N)"`).
#[cfg(feature = "serde")]
#[derive(Debug, Clone, Copy)]
pub struct CodeName<T>(pub Result<T, UnknownCode>);

#[cfg(feature = "serde")]
macro_rules! serialize_code_name {
    ($($t:ty),+) => {$(
        impl serde::Serialize for CodeName<$t> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self.0 {
                    Ok(code) => s.serialize_str(code.name()),
                    Err(e) => s.collect_str(&format_args!("unknown({})", e.value)),
                }
            }
        }
    )+};
}

#[cfg(feature = "serde")]
serialize_code_name!(Mode, FaultCode, ControllerCode, SlipCode);

/// A state serialized as an object keyed by [`STATE_NAMES`]
/// (`{"x_s": .., "y_s": .., ..}`), in their order.
#[cfg(feature = "serde")]
#[derive(Debug, Clone, Copy)]
pub struct NamedState<'a>(pub &'a [f64; STATE_LEN]);

#[cfg(feature = "serde")]
impl serde::Serialize for NamedState<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(STATE_LEN))?;
        for (name, value) in STATE_NAMES.iter().zip(self.0) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// The JSON form of a [`TelemetrySample`] (one object per sample in
/// `bbr telemetry --json`); same fields and units as the sample.
#[cfg(feature = "serde")]
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct TelemetryJson<'a> {
    /// Tick number.
    pub tick: u64,
    /// Loop time \[ns\].
    pub t_ns: u64,
    /// Mode name.
    pub mode: CodeName<Mode>,
    /// Fault name (`none` without a fault).
    pub fault: CodeName<FaultCode>,
    /// The fault's reason.
    pub fault_detail: &'a str,
    /// Controller name.
    pub controller: CodeName<ControllerCode>,
    /// The slip detector's finding (`none` without one).
    pub slip: CodeName<SlipCode>,
    /// Estimated state (SI units, rad), an object keyed by [`STATE_NAMES`].
    pub estimate: NamedState<'a>,
    /// Reference state, keyed as `estimate`.
    pub reference: NamedState<'a>,
    /// Virtual torques \[N·m\].
    pub tau_virtual_nm: &'a [f64; 3],
    /// Wheel torque commands \[N·m\].
    pub wheel_command_nm: &'a [f64; 3],
    /// Torque ramp factor, 0 to 1.
    pub ramp: f64,
    /// Wake latency \[ns\].
    pub wake_latency_ns: u64,
    /// Compute time \[ns\].
    pub compute_ns: u64,
    /// Overrun count.
    pub overruns: u64,
    /// Dropped log records.
    pub log_dropped: u64,
}

// The layout is part of the interface between processes: pin it.
const _: () = {
    assert!(std::mem::size_of::<TelemetrySample>() == 336);
    assert!(std::mem::align_of::<TelemetrySample>() == 8);
    assert!(std::mem::offset_of!(TelemetrySample, fault_detail) == 24);
    assert!(std::mem::offset_of!(TelemetrySample, estimate) == 88);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fault_detail_is_stored_truncated_and_read_back() {
        let mut s = TelemetrySample::ZERO;
        assert_eq!(s.fault(), Ok(FaultCode::None));
        assert_eq!(s.mode(), Ok(Mode::Idle));
        assert_eq!(s.controller(), Ok(ControllerCode::None));
        s.set_fault(
            FaultCode::TiltLimit,
            "tilt 21.0 deg beyond the limit of 20.0 deg",
        );
        assert_eq!(s.fault(), Ok(FaultCode::TiltLimit));
        assert_eq!(
            s.fault_detail_str(),
            "tilt 21.0 deg beyond the limit of 20.0 deg"
        );
        let long = "é".repeat(40);
        s.set_fault(FaultCode::NonFinite, &long);
        assert_eq!(s.fault_detail_str(), "é".repeat(32));
        s.mode = 9;
        assert!(s.mode().is_err());
    }

    #[cfg(feature = "serde")]
    #[test]
    fn the_json_view_names_the_codes() {
        let mut s = TelemetrySample::ZERO;
        s.tick = 7;
        s.mode = Mode::Balancing.code();
        s.controller = 42;
        s.estimate[3] = 0.25;
        s.reference[5] = -1.5;
        let v = serde_json::to_value(s.json_view()).unwrap();
        assert_eq!(v["estimate"]["psi_y"], 0.25);
        assert_eq!(v["reference"]["dx_s"], -1.5);
        assert_eq!(v["tick"], 7);
        assert_eq!(v["mode"], "balancing");
        assert_eq!(v["fault"], "none");
        assert_eq!(v["controller"], "unknown(42)");
        let estimate = v["estimate"].as_object().unwrap();
        let mut names: Vec<&str> = estimate.keys().map(String::as_str).collect();
        names.sort_unstable();
        let mut expected = STATE_NAMES.to_vec();
        expected.sort_unstable();
        assert_eq!(names, expected);
    }
}
