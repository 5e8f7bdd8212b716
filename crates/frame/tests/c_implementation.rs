//! The C twin (`c/bbr_frame.c`) against this crate: the test builds it with
//! the system C compiler (`$CC`, else `cc`; no compiler is a failure, not a
//! skip), runs its own test-vector program, and then checks, for the
//! documented vectors and thousands of seeded random frames, that C and
//! Rust encode byte for byte alike and decode each other's frames, and that
//! they refuse damaged frames alike.
//!
//! The C driver (`c/test_vectors.c`) speaks lines: `encode` reads messages
//! and prints wire bytes in hex; `decode` reads hex and prints a message or
//! `error <status>` per frame, and `end` after each input line. A message
//! line has every number in hex, floats as their bits (so NaNs compare too).

use bbr_frame::{
    CommandMode, Decoder, Frame, FrameError, Heartbeat, ImuSample, MAX_BODY_LEN, MAX_WIRE_LEN,
    MotorCommand, MotorFeedback, Payload,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

mod common;
use common::{documented_vectors, hex, vectors};

/// Random frames round-tripped each way.
const RANDOM_FRAMES: usize = 4000;
/// Damaged frames fed to both decoders.
const DAMAGED_FRAMES: usize = 2000;

fn c_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("c")
}

fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bbr-frame-c");
    std::fs::create_dir_all(&dir).expect("the test's temporary directory can be made");
    dir
}

fn compiler() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".to_string())
}

/// Runs the C compiler; panics with its diagnostics if it fails, or with a
/// clear message if there is none.
fn compile(args: &[&str]) {
    let cc = compiler();
    let output = Command::new(&cc).args(args).output().unwrap_or_else(|e| {
        panic!(
            "no C compiler: `{cc}` cannot be run ({e}). These tests build the C twin of the \
             frames; install a C compiler (e.g. `apt-get install gcc`) or set CC."
        )
    });
    assert!(
        output.status.success(),
        "`{cc} {}` failed:\n{}",
        args.join(" "),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The C test driver, built once per test run with warnings as errors.
fn driver() -> &'static Path {
    static DRIVER: OnceLock<PathBuf> = OnceLock::new();
    DRIVER.get_or_init(|| {
        let exe = out_dir().join("test_vectors");
        let c = c_dir();
        let lib = c.join("bbr_frame.c");
        let main = c.join("test_vectors.c");
        let exe_arg = exe.to_str().expect("a UTF-8 path");
        compile(&[
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Wconversion",
            "-Wshadow",
            "-Werror",
            "-O2",
            "-o",
            exe_arg,
            lib.to_str().expect("a UTF-8 path"),
            main.to_str().expect("a UTF-8 path"),
        ]);
        exe
    })
}

/// Runs the driver in `mode` with `input` on stdin (through a file, so that
/// neither side can block on a full pipe); returns its stdout lines.
fn run_driver(mode: &str, input: &str) -> Vec<String> {
    let path = out_dir().join(format!("{mode}-{:?}.in", std::thread::current().id()));
    std::fs::write(&path, input).expect("the driver's input can be written");
    let stdin = std::fs::File::open(&path).expect("the driver's input can be read");
    let output = Command::new(driver())
        .arg(mode)
        .stdin(Stdio::from(stdin))
        .output()
        .expect("the C driver runs");
    assert!(
        output.status.success(),
        "C driver `{mode}` failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout)
        .expect("the driver prints ASCII")
        .lines()
        .map(str::to_string)
        .collect()
}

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

fn hex_line(bytes: &[u8]) -> String {
    let parts: Vec<String> = bytes.iter().map(|b| format!("{b:02x}")).collect();
    parts.join(" ")
}

fn f32_hex(v: &[f32]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{:08x}", x.to_bits())).collect();
    parts.join(" ")
}

/// A frame as a message line, formatted exactly as the C driver prints it.
fn message_line(f: &Frame) -> String {
    let head = |kind: &str| format!("{kind} {:x} {:x}", f.seq, f.device_time_us);
    match &f.payload {
        Payload::ImuSample(s) => format!(
            "{} {} {} {} {:x}",
            head("imu"),
            f32_hex(&s.gyro_rad_s),
            f32_hex(&s.accel_m_s2),
            f32_hex(&[s.temperature_c]),
            s.averaged
        ),
        Payload::MotorCommand(c) => format!(
            "{} {:x} {:x} {}",
            head("cmd"),
            c.mode as u8,
            c.enable,
            f32_hex(&c.setpoint)
        ),
        Payload::MotorFeedback(m) => {
            let counts: Vec<String> = m
                .encoder_counts
                .iter()
                .map(|c| format!("{:x}", *c as u32))
                .collect();
            format!(
                "{} {} {} {} {:x}",
                head("fb"),
                counts.join(" "),
                f32_hex(&m.velocity_rad_s),
                f32_hex(&m.current_a),
                m.faults
            )
        }
        Payload::Heartbeat(h) => format!("{} {:x} {:x}", head("hb"), h.status, h.rx_dropped),
    }
}

/// A message line (as the C driver prints it) back into a frame.
fn parse_message_line(line: &str) -> Frame {
    let mut words = line.split_whitespace();
    let kind = words.next().expect("a kind");
    let v: Vec<u32> = words
        .map(|w| u32::from_str_radix(w, 16).unwrap_or_else(|_| panic!("hex in `{line}`")))
        .collect();
    let f = |i: usize| f32::from_bits(v[i]);
    let narrow = |i: usize| u16::try_from(v[i]).unwrap_or_else(|_| panic!("u16 in `{line}`"));
    let payload = match (kind, v.len()) {
        ("imu", 10) => Payload::ImuSample(ImuSample {
            gyro_rad_s: [f(2), f(3), f(4)],
            accel_m_s2: [f(5), f(6), f(7)],
            temperature_c: f(8),
            averaged: narrow(9),
        }),
        ("cmd", 7) => Payload::MotorCommand(MotorCommand {
            mode: match v[2] {
                0 => CommandMode::Current,
                1 => CommandMode::Torque,
                m => panic!("C decoded mode {m}: `{line}`"),
            },
            enable: u8::try_from(v[3]).unwrap_or_else(|_| panic!("u8 in `{line}`")),
            setpoint: [f(4), f(5), f(6)],
        }),
        ("fb", 12) => Payload::MotorFeedback(MotorFeedback {
            encoder_counts: [v[2], v[3], v[4]].map(|c| c as i32),
            velocity_rad_s: [f(5), f(6), f(7)],
            current_a: [f(8), f(9), f(10)],
            faults: v[11],
        }),
        _ => {
            assert!(kind == "hb" && v.len() == 4, "not a message line: `{line}`");
            Payload::Heartbeat(Heartbeat {
                status: narrow(2),
                rx_dropped: narrow(3),
            })
        }
    };
    Frame {
        seq: narrow(0),
        device_time_us: v[1],
        payload,
    }
}

/// What the Rust decoder makes of a chunk of bytes, in the C driver's words.
fn rust_decode_lines(decoder: &mut Decoder, bytes: &[u8]) -> Vec<String> {
    let mut out = Vec::new();
    for &b in bytes {
        match decoder.push(b) {
            Some(Ok(frame)) => out.push(message_line(&frame)),
            Some(Err(e)) => out.push(format!("error {}", status_name(&e))),
            None => {}
        }
    }
    out
}

/// The C twin's name (`bbr_status_name`) of a Rust refusal.
fn status_name(e: &FrameError) -> &'static str {
    match e {
        FrameError::Cobs(_) => "cobs",
        FrameError::TooLong { .. } => "too_long",
        FrameError::TooShort { .. } => "too_short",
        FrameError::Crc { .. } => "crc",
        FrameError::Version { .. } => "version",
        FrameError::UnknownKind { .. } => "unknown_kind",
        FrameError::Length { .. } => "length",
        FrameError::Field { .. } => "field",
    }
}

/// Splits the decode driver's output at its `end` lines.
fn groups(lines: &[String]) -> Vec<Vec<String>> {
    let mut out = vec![Vec::new()];
    for line in lines {
        if line == "end" {
            out.push(Vec::new());
        } else if let Some(last) = out.last_mut() {
            last.push(line.clone());
        }
    }
    let rest = out.pop().unwrap_or_default();
    assert!(rest.is_empty(), "output after the last `end`: {rest:?}");
    out
}

/// SplitMix64: a seeded, deterministic source of test data.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    fn u32(&mut self) -> u32 {
        (self.next() >> 32) as u32
    }

    /// A 32-bit field: zero, small, a plain float, or any bits (NaNs,
    /// infinities, subnormals), so that zero bytes (COBS) are common.
    fn field(&mut self) -> u32 {
        match self.below(4) {
            0 => 0,
            1 => self.u32() & 0xFF,
            2 => (self.below(2001) as f32 / 8.0 - 125.0).to_bits(),
            _ => self.u32(),
        }
    }

    fn f32(&mut self) -> f32 {
        f32::from_bits(self.field())
    }

    fn f32x3(&mut self) -> [f32; 3] {
        [self.f32(), self.f32(), self.f32()]
    }

    fn u16(&mut self) -> u16 {
        (self.field() & 0xFFFF) as u16
    }

    fn frame(&mut self) -> Frame {
        let payload = match self.below(4) {
            0 => Payload::ImuSample(ImuSample {
                gyro_rad_s: self.f32x3(),
                accel_m_s2: self.f32x3(),
                temperature_c: self.f32(),
                averaged: self.u16(),
            }),
            1 => Payload::MotorCommand(MotorCommand {
                mode: if self.below(2) == 0 {
                    CommandMode::Current
                } else {
                    CommandMode::Torque
                },
                // Any byte: both encoders clear bits 3..7.
                enable: (self.u32() & 0xFF) as u8,
                setpoint: self.f32x3(),
            }),
            2 => Payload::MotorFeedback(MotorFeedback {
                encoder_counts: [self.field(), self.field(), self.field()].map(|c| c as i32),
                velocity_rad_s: self.f32x3(),
                current_a: self.f32x3(),
                faults: self.field(),
            }),
            _ => Payload::Heartbeat(Heartbeat {
                status: self.u16(),
                rx_dropped: self.u16(),
            }),
        };
        Frame {
            seq: self.u16(),
            device_time_us: self.field(),
            payload,
        }
    }
}

fn random_frames(seed: u64, n: usize) -> Vec<Frame> {
    let mut rng = Rng(seed);
    (0..n).map(|_| rng.frame()).collect()
}

/// Checks `frames` both ways: Rust → C decode, C encode = Rust encode, C
/// encode → Rust decode. Returns how many frames it checked.
fn round_trip_both_ways(frames: &[Frame]) -> usize {
    let messages: String = frames.iter().map(|f| message_line(f) + "\n").collect();
    let c_wires = run_driver("encode", &messages);
    assert_eq!(c_wires.len(), frames.len(), "one C encoding per message");
    let rust_wires: String = frames
        .iter()
        .map(|f| hex_line(&wire_of(f)) + "\n")
        .collect();
    let c_decoded = groups(&run_driver("decode", &rust_wires));
    assert_eq!(c_decoded.len(), frames.len(), "one C decoding per frame");

    let mut rust_decoder = Decoder::new();
    for ((frame, c_wire), c_lines) in frames.iter().zip(&c_wires).zip(&c_decoded) {
        let wire = wire_of(frame);
        // C encodes byte for byte as Rust does.
        assert_eq!(*c_wire, hex_line(&wire), "C encoding of {frame:?}");
        // C decodes Rust's frame to the original, field by field, bit for bit.
        assert_eq!(c_lines.len(), 1, "C decoded {frame:?} as {c_lines:?}");
        let from_c = parse_message_line(&c_lines[0]);
        assert_eq!(body_of(&from_c), body_of(frame), "C decoding of {frame:?}");
        // Rust decodes C's frame to the original (and agrees with C on
        // every field).
        let rust_lines = rust_decode_lines(&mut rust_decoder, &hex(c_wire));
        assert_eq!(rust_lines, *c_lines, "Rust decoding of C's {frame:?}");
    }
    assert_eq!(rust_decoder.stats().frames_ok as usize, frames.len());
    assert_eq!(rust_decoder.stats().dropped(), 0);
    frames.len()
}

#[test]
fn c_test_vector_program_passes() {
    let output = Command::new(driver()).output().expect("the C driver runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "C self-test failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("vectors: 4 checked"), "{stdout}");
    assert!(stdout.contains(", 0 failed"), "{stdout}");
}

#[test]
fn documented_vectors_agree_both_ways() {
    let documented = documented_vectors();
    let frames: Vec<Frame> = vectors().into_iter().map(|(f, _, _)| f).collect();
    assert_eq!(documented.len(), frames.len());
    for (frame, (body, wire)) in frames.iter().zip(&documented) {
        assert_eq!(body_of(frame), *body);
        assert_eq!(wire_of(frame), *wire);
    }
    // C encodes each documented frame to the documented wire bytes.
    let messages: String = frames.iter().map(|f| message_line(f) + "\n").collect();
    let c_wires = run_driver("encode", &messages);
    let doc_wires: Vec<String> = documented.iter().map(|(_, w)| hex_line(w)).collect();
    assert_eq!(c_wires, doc_wires);
    // C decodes the documented wire bytes, and all four back to back.
    let mut input: String = documented.iter().map(|(_, w)| hex_line(w) + "\n").collect();
    let stream: Vec<u8> = documented.iter().flat_map(|(_, w)| w.clone()).collect();
    input.push_str(&(hex_line(&stream) + "\n"));
    let decoded = groups(&run_driver("decode", &input));
    let want: Vec<String> = frames.iter().map(message_line).collect();
    for (i, line) in want.iter().enumerate() {
        assert_eq!(decoded[i], std::slice::from_ref(line));
    }
    assert_eq!(decoded[4], want);
    assert_eq!(round_trip_both_ways(&frames), 4);
}

#[test]
fn random_frames_round_trip_between_rust_and_c() {
    let frames = random_frames(0x6262_7266_7261_6d65, RANDOM_FRAMES);
    // Every kind, and plenty of zero bytes for COBS to stuff.
    for kind in 1..=4u8 {
        let n = frames.iter().filter(|f| f.kind() as u8 == kind).count();
        assert!(n > RANDOM_FRAMES / 5, "kind {kind}: {n} frames");
    }
    let with_zeros = frames.iter().filter(|f| body_of(f).contains(&0)).count();
    assert!(
        with_zeros > RANDOM_FRAMES / 2,
        "{with_zeros} bodies with 0x00"
    );
    assert_eq!(round_trip_both_ways(&frames), RANDOM_FRAMES);
}

/// Damaged frames (a flipped bit, a lost byte, an extra byte, a cut
/// frame, garbage before it) are dropped or kept alike by both decoders,
/// with the same cause, and the good frame after each survives in both.
#[test]
fn damaged_frames_are_refused_alike() {
    let mut rng = Rng(0x6461_6d61_6765_6421);
    let frames = random_frames(0x0bad_f00d, DAMAGED_FRAMES);
    let mut input = String::new();
    let mut streams = Vec::new();
    for frame in &frames {
        let mut wire = wire_of(frame);
        let inner = 1 + rng.below(wire.len() as u64 - 2) as usize;
        match rng.below(5) {
            0 => wire[inner] ^= 1 << rng.below(8),
            1 => {
                wire.remove(inner);
            }
            2 => wire.insert(inner, (rng.u32() & 0xFF) as u8),
            3 => wire.truncate(inner),
            _ => {
                let garbage: Vec<u8> = (0..rng.below(80)).map(|_| rng.u32() as u8).collect();
                wire.splice(0..0, garbage);
            }
        }
        // A good frame after the damage (its leading 0x00 ends the damaged one).
        wire.extend(wire_of(&rng.frame()));
        input.push_str(&(hex_line(&wire) + "\n"));
        streams.push(wire);
    }
    let c_groups = groups(&run_driver("decode", &input));
    assert_eq!(c_groups.len(), DAMAGED_FRAMES);
    let mut rust_decoder = Decoder::new();
    let mut refused = 0;
    for (stream, c_lines) in streams.iter().zip(&c_groups) {
        let rust_lines = rust_decode_lines(&mut rust_decoder, stream);
        assert_eq!(rust_lines, *c_lines, "stream {}", hex_line(stream));
        refused += c_lines.iter().filter(|l| l.starts_with("error")).count();
    }
    // The damage was noticed most of the time (a flipped bit in a float
    // is caught by the CRC; a cut frame always).
    assert!(refused > DAMAGED_FRAMES * 3 / 4, "{refused} refusals");
}

/// The C library itself needs nothing of libc but memcpy and memset, and
/// includes only <stddef.h>, <stdint.h> and <string.h>.
#[test]
fn c_library_needs_only_memcpy_and_memset() {
    let c = c_dir();
    let object = out_dir().join("bbr_frame_freestanding.o");
    compile(&[
        "-std=c99",
        "-ffreestanding",
        "-Wall",
        "-Wextra",
        "-Wpedantic",
        "-Werror",
        "-O2",
        "-c",
        "-o",
        object.to_str().expect("a UTF-8 path"),
        c.join("bbr_frame.c").to_str().expect("a UTF-8 path"),
    ]);
    let nm = std::env::var("NM").unwrap_or_else(|_| "nm".to_string());
    let output = Command::new(&nm)
        .arg("-u")
        .arg(&object)
        .output()
        .unwrap_or_else(|e| panic!("`{nm}` cannot be run ({e}); install binutils or set NM"));
    assert!(output.status.success(), "{nm} -u failed");
    let undefined = String::from_utf8_lossy(&output.stdout);
    for symbol in undefined.split_whitespace().filter(|w| *w != "U") {
        assert!(
            ["memcpy", "memset"].contains(&symbol),
            "bbr_frame.c needs `{symbol}`"
        );
    }
    for file in ["bbr_frame.c", "bbr_frame.h"] {
        let text = std::fs::read_to_string(c.join(file)).expect("the C source is readable");
        for line in text
            .lines()
            .filter(|l| l.trim_start().starts_with("#include"))
        {
            assert!(
                ["<stddef.h>", "<stdint.h>", "<string.h>", "\"bbr_frame.h\""]
                    .iter()
                    .any(|h| line.contains(h)),
                "{file}: {line}"
            );
        }
        assert!(!text.contains("malloc"), "{file} mentions malloc");
    }
}
