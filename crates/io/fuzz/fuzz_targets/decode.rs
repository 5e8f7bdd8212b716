//! Any byte stream through the streaming decoder: it must not panic, every
//! delimited segment must be accounted for once, and every frame it accepts
//! must re-encode to a body that decodes to the same bytes.
#![no_main]

use bbr_io::Decoder;
use bbr_io::protocol::{Frame, MAX_BODY_LEN};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut decoder = Decoder::new();
    let mut frames = 0u64;
    let mut errors = 0u64;
    decoder.feed(
        data,
        |frame| {
            frames += 1;
            let mut body = [0u8; MAX_BODY_LEN];
            let n = frame.encode_body(&mut body);
            let again = Frame::decode_body(&body[..n]).expect("a re-encoded frame decodes");
            let mut body2 = [0u8; MAX_BODY_LEN];
            let m = again.encode_body(&mut body2);
            assert_eq!(body[..n], body2[..m]);
        },
        |_| errors += 1,
    );
    assert_eq!(decoder.stats().frames_ok, frames);
    assert_eq!(decoder.stats().dropped(), errors);
});
