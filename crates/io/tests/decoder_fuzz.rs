//! The property of the cargo-fuzz target `crates/io/fuzz/fuzz_targets/decode.rs`,
//! on stable as a proptest: any byte stream through the streaming decoder
//! does not panic, every delimited segment is accounted for once (a frame
//! or a counted drop), and every frame it accepts re-encodes to a body that
//! decodes to the same bytes.
//!
//! The inputs are mostly frames (good frames of every kind, with arbitrary
//! field values) cut, bit-flipped, with bytes inserted or deleted, among
//! random bytes, so that both the acceptance and the every drop path run.
//! `a_short_run_…` (10⁴ inputs) runs always; `a_million_…` (10⁶ inputs) is
//! ignored by default: `cargo test -p bbr-io --test decoder_fuzz -- --ignored`.

use bbr_io::Decoder;
use bbr_io::protocol::{Frame, MAX_BODY_LEN, MAX_WIRE_LEN};
#[path = "../../frame/tests/common/strategies.rs"]
mod strategies;

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::time::Instant;
use strategies::frame;

/// What is done to the stream at a place (a fraction of its length).
#[derive(Debug, Clone, Copy)]
enum Damage {
    FlipBit(u8),
    Insert(u8),
    Delete,
    Cut,
}

fn damage() -> impl Strategy<Value = (f64, Damage)> {
    (
        0.0..1.0f64,
        prop_oneof![
            any::<u8>().prop_map(Damage::FlipBit),
            any::<u8>().prop_map(Damage::Insert),
            Just(Damage::Delete),
            Just(Damage::Cut),
        ],
    )
}

/// 0 to 4 frames on the wire, noise before them, then 0 to 3 damages.
fn stream() -> impl Strategy<Value = (Vec<u8>, usize)> {
    (
        vec(any::<u8>(), 0..24),
        vec(frame(), 0..5),
        vec(damage(), 0..4),
    )
        .prop_map(|(noise, frames, damages)| {
            let mut bytes = noise;
            for f in &frames {
                let mut w = [0u8; MAX_WIRE_LEN];
                let n = f.encode(&mut w);
                bytes.extend_from_slice(&w[..n]);
            }
            for (at, d) in damages {
                if bytes.is_empty() {
                    break;
                }
                let i = ((bytes.len() as f64 * at) as usize).min(bytes.len() - 1);
                match d {
                    Damage::FlipBit(b) => bytes[i] ^= 1 << (b % 8),
                    Damage::Insert(b) => bytes.insert(i, b),
                    Damage::Delete => {
                        bytes.remove(i);
                    }
                    Damage::Cut => bytes.truncate(i),
                }
            }
            (bytes, frames.len())
        })
}

/// The fuzz target's property on one input; returns the frames accepted.
fn decode_checked(data: &[u8]) -> Result<u64, TestCaseError> {
    let mut decoder = Decoder::new();
    let mut frames = 0u64;
    let mut errors = 0u64;
    let mut bad = None;
    decoder.feed(
        data,
        |frame| {
            frames += 1;
            let mut body = [0u8; MAX_BODY_LEN];
            let n = frame.encode_body(&mut body);
            match Frame::decode_body(&body[..n]) {
                Ok(again) => {
                    let mut body2 = [0u8; MAX_BODY_LEN];
                    let m = again.encode_body(&mut body2);
                    if body[..n] != body2[..m] {
                        bad = Some(format!("{frame:?} re-encodes differently"));
                    }
                }
                Err(e) => bad = Some(format!("{frame:?} re-encoded does not decode: {e}")),
            }
        },
        |_| errors += 1,
    );
    if let Some(b) = bad {
        return Err(TestCaseError::fail(b));
    }
    prop_assert_eq!(decoder.stats().frames_ok, frames);
    prop_assert_eq!(decoder.stats().dropped(), errors);
    Ok(frames)
}

/// Runs `cases` inputs; returns (frames generated, frames accepted).
fn run(cases: u32) -> (u64, u64) {
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let generated = std::cell::Cell::new(0u64);
    let accepted = std::cell::Cell::new(0u64);
    let t0 = Instant::now();
    let result = runner.run(&stream(), |(bytes, n)| {
        generated.set(generated.get() + n as u64);
        accepted.set(accepted.get() + decode_checked(&bytes)?);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    eprintln!(
        "{cases} inputs ({} frames generated, {} accepted) in {:.1} s",
        generated.get(),
        accepted.get(),
        t0.elapsed().as_secs_f64()
    );
    (generated.get(), accepted.get())
}

#[test]
fn a_short_run_of_the_fuzz_property() {
    let (generated, accepted) = run(10_000);
    // Both paths ran: many frames came through, the damaged ones did not.
    assert!(accepted > generated / 4, "{accepted} of {generated}");
    assert!(accepted < generated, "{accepted} of {generated}");
}

#[test]
fn plain_random_bytes_never_panic_the_decoder() {
    proptest!(Config { cases: 2_000, failure_persistence: None, ..Config::default() },
    |(data in vec(any::<u8>(), 0..600))| {
        decode_checked(&data)?;
    });
}

#[test]
#[ignore = "10^6 inputs: a long run, cargo test -p bbr-io --test decoder_fuzz -- --ignored"]
fn a_million_inputs_of_the_fuzz_property() {
    let (generated, accepted) = run(1_000_000);
    assert!(accepted > generated / 4, "{accepted} of {generated}");
}
