//! The wire protocol: the test vectors of docs/protocol.md for every frame,
//! round trips, every kind of refusal, and proptests that no byte stream
//! makes the decoder panic and that frames embedded in garbage are all
//! recovered, in order.

use bbr_frame::cobs;
use bbr_frame::{
    DecodeStats, Decoder, Frame, FrameError, FrameKind, MAX_BODY_LEN, MAX_WIRE_LEN, crc16,
};
use proptest::prelude::*;

mod common;
#[path = "common/strategies.rs"]
mod strategies;
use common::{documented_vectors, vectors};
use strategies::frame;

fn body_of(frame: &Frame) -> Vec<u8> {
    let mut body = [0u8; MAX_BODY_LEN];
    let n = frame.encode_body(&mut body);
    body[..n].to_vec()
}

fn wire_of(frame: &Frame) -> Vec<u8> {
    let mut wire = [0u8; MAX_WIRE_LEN];
    let n = frame.encode(&mut wire);
    wire[..n].to_vec()
}

fn decode_all(bytes: &[u8]) -> (Vec<Frame>, Vec<FrameError>, DecodeStats) {
    let mut d = Decoder::new();
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    d.feed(bytes, |f| frames.push(f), |e| errors.push(e));
    (frames, errors, *d.stats())
}

#[test]
fn every_frame_matches_its_documented_vector() {
    let kinds: Vec<FrameKind> = vectors().iter().map(|(f, _, _)| f.kind()).collect();
    assert_eq!(
        kinds,
        [
            FrameKind::ImuSample,
            FrameKind::MotorCommand,
            FrameKind::MotorFeedback,
            FrameKind::Heartbeat
        ]
    );
    // The vectors here are those written in docs/protocol.md.
    let documented = documented_vectors();
    assert_eq!(documented.len(), 4);
    for ((_, body, wire), (doc_body, doc_wire)) in vectors().iter().zip(&documented) {
        assert_eq!(body, doc_body);
        assert_eq!(wire, doc_wire);
    }
    for (frame, body, wire) in vectors() {
        assert_eq!(body_of(&frame), body, "{:?} body", frame.kind());
        assert_eq!(body.len(), frame.kind().body_len());
        assert_eq!(wire_of(&frame), wire, "{:?} wire", frame.kind());
        assert_eq!(Frame::decode_body(&body), Ok(frame));
        let (frames, errors, _) = decode_all(&wire);
        assert_eq!(frames, [frame]);
        assert!(errors.is_empty());
        // The CRC is the CRC-16/CCITT-FALSE of the rest, little-endian.
        let n = body.len();
        assert_eq!(
            u16::from_le_bytes([body[n - 2], body[n - 1]]),
            crc16(&body[..n - 2])
        );
    }
}

#[test]
fn vectors_back_to_back_and_byte_by_byte() {
    let mut stream = Vec::new();
    let mut expected = Vec::new();
    for (frame, _, wire) in vectors() {
        stream.extend_from_slice(&wire);
        expected.push(frame);
    }
    let mut d = Decoder::new();
    let mut got = Vec::new();
    for &b in &stream {
        if let Some(r) = d.push(b) {
            got.push(r.unwrap());
        }
    }
    assert_eq!(got, expected);
    assert_eq!(d.stats().frames_ok, 4);
    assert_eq!(d.stats().dropped(), 0);
}

/// A body with one byte changed and the CRC recomputed, on the wire.
fn tampered(body: &[u8], at: usize, value: u8) -> Vec<u8> {
    let mut b = body.to_vec();
    b[at] = value;
    let n = b.len();
    let crc = crc16(&b[..n - 2]).to_le_bytes();
    b[n - 2..].copy_from_slice(&crc);
    on_wire(&b)
}

fn on_wire(body: &[u8]) -> Vec<u8> {
    let mut enc = vec![0u8; cobs::max_encoded_len(body.len())];
    let n = cobs::encode(body, &mut enc).unwrap();
    let mut w = vec![0];
    w.extend_from_slice(&enc[..n]);
    w.push(0);
    w
}

#[test]
fn refusals_name_the_byte() {
    let (_, imu_body, imu_wire) = vectors().remove(0);
    let (_, cmd_body, _) = vectors().remove(1);

    // A flipped bit in the payload: CRC.
    let mut bad = imu_body.clone();
    bad[12] ^= 0x10;
    let (f, e, s) = decode_all(&on_wire(&bad));
    assert!(f.is_empty());
    assert!(matches!(
        e[..],
        [FrameError::Crc {
            received: 0x6936,
            ..
        }]
    ));
    assert_eq!(s.crc_errors, 1);

    // Version 2 (byte 0), CRC right.
    let (_, e, s) = decode_all(&tampered(&imu_body, 0, 2));
    assert_eq!(e, [FrameError::Version { found: 2 }]);
    assert_eq!(s.version_errors, 1);
    assert!(e[0].to_string().contains("byte 0"));

    // Unknown kind 0x09 (byte 1).
    let (_, e, _) = decode_all(&tampered(&imu_body, 1, 0x09));
    assert_eq!(e, [FrameError::UnknownKind { found: 0x09 }]);

    // Kind says heartbeat, length is an IMU sample's.
    let (_, e, _) = decode_all(&tampered(&imu_body, 1, 0x04));
    assert_eq!(
        e,
        [FrameError::Length {
            kind: FrameKind::Heartbeat,
            expected: 14,
            found: 40
        }]
    );

    // Motor command mode 2 (byte 8), enable bit 3 (byte 9).
    let (_, e, _) = decode_all(&tampered(&cmd_body, 8, 2));
    assert_eq!(
        e,
        [FrameError::Field {
            kind: FrameKind::MotorCommand,
            field: "mode",
            offset: 8,
            value: 2
        }]
    );
    assert!(e[0].to_string().contains("`mode` (byte 8)"));
    let (_, e, _) = decode_all(&tampered(&cmd_body, 9, 0x0F));
    assert!(matches!(
        e[..],
        [FrameError::Field {
            field: "enable",
            offset: 9,
            value: 0x0F,
            ..
        }]
    ));

    // Too short, too long, broken COBS.
    let (_, e, _) = decode_all(&[0, 0x03, 1, 2, 0]);
    assert_eq!(e, [FrameError::TooShort { len: 2 }]);
    let mut long = vec![0u8];
    long.extend(std::iter::repeat_n(0x55, 100));
    long.push(0);
    let (_, e, s) = decode_all(&long);
    assert_eq!(e, [FrameError::TooLong { len: 100 }]);
    assert_eq!(s.framing_errors, 1);
    let (_, e, _) = decode_all(&[0, 0x09, 1, 2, 0]);
    assert!(matches!(e[..], [FrameError::Cobs(_)]));

    // After all of that, a good frame still decodes.
    let mut stream = long.clone();
    stream.extend_from_slice(&[0x12, 0x34]);
    stream.extend_from_slice(&imu_wire);
    let (f, e, _) = decode_all(&stream);
    assert_eq!(f.len(), 1);
    assert_eq!(e.len(), 2);
}

#[test]
fn garbage_without_leading_delimiter_costs_only_the_frame_it_hits() {
    // Noise right before a frame's leading 0x00 is a separate (dropped)
    // segment; the frame survives.
    let (frame, _, wire) = vectors().remove(0);
    let mut stream = vec![0x13, 0x37, 0xFF];
    stream.extend_from_slice(&wire);
    let (f, e, _) = decode_all(&stream);
    assert_eq!(f, [frame]);
    assert_eq!(e.len(), 1);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Any frame survives encode → wire → decode bit for bit (NaNs too:
    /// compared through their bodies).
    #[test]
    fn round_trip(f in frame()) {
        let wire = wire_of(&f);
        prop_assert!(!wire[1..wire.len() - 1].contains(&0));
        let (frames, errors, _) = decode_all(&wire);
        prop_assert!(errors.is_empty());
        prop_assert_eq!(frames.len(), 1);
        prop_assert_eq!(body_of(&frames[0]), body_of(&f));
    }

    /// No byte stream makes the decoder panic, and every delimited
    /// segment is accounted for exactly once.
    #[test]
    fn decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let (frames, errors, stats) = decode_all(&bytes);
        prop_assert_eq!(stats.frames_ok as usize, frames.len());
        prop_assert_eq!(stats.dropped() as usize, errors.len());
    }

    /// Streams biased towards delimiters and COBS-looking bytes, too.
    #[test]
    fn decoder_never_panics_on_framing_like_bytes(
        bytes in proptest::collection::vec(prop_oneof![Just(0u8), 1u8..8, any::<u8>()], 0..4096)
    ) {
        let _ = decode_all(&bytes);
    }

    /// Valid frames embedded in random garbage (each after a delimiter, as
    /// every frame on the wire starts with one) are all recovered, in
    /// order, and nothing else is.
    #[test]
    fn frames_in_garbage_are_all_recovered_in_order(
        parts in proptest::collection::vec(
            (proptest::collection::vec(any::<u8>(), 0..120), frame()), 0..24),
        tail in proptest::collection::vec(any::<u8>(), 0..120),
    ) {
        let mut stream = Vec::new();
        for (garbage, f) in &parts {
            stream.extend_from_slice(garbage);
            stream.extend_from_slice(&wire_of(f));
        }
        stream.extend_from_slice(&tail);
        let (frames, _, _) = decode_all(&stream);
        let got: Vec<Vec<u8>> = frames.iter().map(body_of).collect();
        let want: Vec<Vec<u8>> = parts.iter().map(|(_, f)| body_of(f)).collect();
        prop_assert_eq!(got, want);
    }

    /// Feeding in arbitrary chunks gives the same result as all at once.
    #[test]
    fn chunking_does_not_matter(
        fs in proptest::collection::vec(frame(), 1..8),
        cut in proptest::collection::vec(1usize..40, 1..20),
    ) {
        let stream: Vec<u8> = fs.iter().flat_map(wire_of).collect();
        let mut d = Decoder::new();
        let mut got = Vec::new();
        let mut rest = &stream[..];
        let mut i = 0;
        while !rest.is_empty() {
            let n = cut[i % cut.len()].min(rest.len());
            d.feed(&rest[..n], |f| got.push(body_of(&f)), |_| {});
            rest = &rest[n..];
            i += 1;
        }
        let want: Vec<Vec<u8>> = fs.iter().map(body_of).collect();
        prop_assert_eq!(got, want);
    }
}
