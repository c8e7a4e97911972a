//! Any byte stream through the device frame decoder: no panic, every byte
//! counted, and whatever is accepted is a frame that re-encodes to itself
//! (the CRC lets nothing else through), so no sample is invented.
#![no_main]
use gonio_firmware::protocol::{Command, FrameDecoder, Report, MAX_ENCODED};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = FrameDecoder::new();
    let mut accepted = Vec::new();
    for &b in data {
        if let Some(Ok(body)) = d.push(b) {
            accepted.push(body.as_bytes().to_vec());
        }
    }
    assert_eq!(d.stats.bytes, data.len() as u64);
    for body in accepted {
        if let Ok(r) = Report::decode(&body) {
            let mut out = [0u8; MAX_ENCODED + 1];
            let n = gonio_firmware::protocol::frame_report(&r, &mut out);
            let mut again = FrameDecoder::new();
            let round: Vec<_> = out[..n].iter().filter_map(|&b| again.push(b)).collect();
            assert_eq!(round.len(), 1);
            assert_eq!(round[0].as_ref().unwrap().as_bytes(), &body[..], "a report re-encodes to itself");
        }
        let _ = Command::decode(&body);
    }
});
