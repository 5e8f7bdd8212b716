//! The four test vectors of docs/protocol.md, shared by the tests.

use bbr_frame::{CommandMode, Frame, Heartbeat, ImuSample, MotorCommand, MotorFeedback, Payload};

/// Bytes from hexadecimal separated by white space.
pub fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

/// The four vectors of docs/protocol.md: frame, body (hex), wire (hex).
pub fn vectors() -> Vec<(Frame, Vec<u8>, Vec<u8>)> {
    vec![
        (
            Frame {
                seq: 7,
                device_time_us: 1_000_000,
                payload: Payload::ImuSample(ImuSample {
                    gyro_rad_s: [0.5, -0.25, 0.0],
                    accel_m_s2: [0.0, 0.0, 9.8125],
                    temperature_c: 25.5,
                    averaged: 4,
                }),
            },
            hex(
                "01 01 07 00 40 42 0f 00 00 00 00 3f 00 00 80 be 00 00 00 00 \
                 00 00 00 00 00 00 00 00 00 00 1d 41 00 00 cc 41 04 00 36 69",
            ),
            hex(
                "00 04 01 01 07 04 40 42 0f 01 01 01 02 3f 01 03 80 be 01 01 \
                 01 01 01 01 01 01 01 01 01 01 01 03 1d 41 01 04 cc 41 04 03 36 69 00",
            ),
        ),
        (
            Frame {
                seq: 42,
                device_time_us: 2_000_000,
                payload: Payload::MotorCommand(MotorCommand {
                    mode: CommandMode::Torque,
                    enable: 0b111,
                    setpoint: [0.5, -1.0, 0.125],
                }),
            },
            hex("01 02 2a 00 80 84 1e 00 01 07 00 00 00 3f 00 00 80 bf 00 00 00 3e 36 7a"),
            hex("00 04 01 02 2a 04 80 84 1e 03 01 07 01 01 02 3f 01 03 80 bf 01 01 04 3e 36 7a 00"),
        ),
        (
            Frame {
                seq: 43,
                device_time_us: 2_000_500,
                payload: Payload::MotorFeedback(MotorFeedback {
                    encoder_counts: [1000, -1, 0],
                    velocity_rad_s: [1.5, -2.0, 0.0],
                    current_a: [0.75, 0.0, -0.5],
                    faults: 0x0000_0100,
                }),
            },
            hex(
                "01 03 2b 00 74 86 1e 00 e8 03 00 00 ff ff ff ff 00 00 00 00 \
                 00 00 c0 3f 00 00 00 c0 00 00 00 00 00 00 40 3f 00 00 00 00 \
                 00 00 00 bf 00 01 00 00 a1 a9",
            ),
            hex(
                "00 04 01 03 2b 04 74 86 1e 03 e8 03 01 05 ff ff ff ff 01 01 \
                 01 01 01 03 c0 3f 01 01 02 c0 01 01 01 01 01 03 40 3f 01 01 \
                 01 01 01 01 02 bf 02 01 01 03 a1 a9 00",
            ),
        ),
        (
            Frame {
                seq: 65535,
                device_time_us: u32::MAX,
                payload: Payload::Heartbeat(Heartbeat {
                    status: 0,
                    rx_dropped: 3,
                }),
            },
            hex("01 04 ff ff ff ff ff ff 00 00 03 00 8f 5d"),
            hex("00 09 01 04 ff ff ff ff ff ff 01 02 03 03 8f 5d 00"),
        ),
    ]
}

/// The (body, wire) byte blocks of the "Test vectors" section of
/// docs/protocol.md, in the order written, checked against their stated
/// lengths.
pub fn documented_vectors() -> Vec<(Vec<u8>, Vec<u8>)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/protocol.md");
    let doc = std::fs::read_to_string(path).expect("docs/protocol.md is readable");
    let section = doc
        .split("## Test vectors")
        .nth(1)
        .expect("docs/protocol.md has a Test vectors section");
    let section = section.split("\n## ").next().unwrap_or(section);
    let mut blocks: Vec<(String, Vec<u8>)> = Vec::new();
    for line in section.lines() {
        let trimmed = line.trim();
        let is_hex_line = !trimmed.is_empty()
            && trimmed
                .split_whitespace()
                .all(|w| w.len() == 2 && w.chars().all(|c| c.is_ascii_hexdigit()));
        if let Some(rest) = trimmed
            .strip_prefix("body (")
            .or_else(|| trimmed.strip_prefix("wire ("))
        {
            let (len, bytes) = rest.split_once("):").expect("`(N):` after body or wire");
            let len: usize = len.parse().expect("a length");
            let name = format!("{}{len}", &trimmed[..4]);
            blocks.push((name, hex(bytes)));
        } else if line.starts_with("    ") && is_hex_line {
            let (_, bytes) = blocks.last_mut().expect("a continuation after a block");
            bytes.extend(hex(trimmed));
        }
    }
    for (name, bytes) in &blocks {
        let len: usize = name[4..].parse().expect("a length");
        assert_eq!(bytes.len(), len, "{name}: the block's stated length");
    }
    let mut out = Vec::new();
    for pair in blocks.chunks(2) {
        assert!(pair[0].0.starts_with("body") && pair[1].0.starts_with("wire"));
        out.push((pair[0].1.clone(), pair[1].1.clone()));
    }
    out
}
