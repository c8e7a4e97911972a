#![allow(dead_code)]
use gonio_firmware::protocol::{frame_command, Command, FrameDecoder, Report, MAX_ENCODED};

/// Decodes every report in a byte stream; panics on any invalid frame,
/// since a board must never send one.
pub fn reports(bytes: &[u8]) -> Vec<Report> {
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    for &b in bytes {
        if let Some(frame) = dec.push(b) {
            let body = frame.expect("board sent a bad frame");
            out.push(Report::decode(body.as_bytes()).expect("board sent an undecodable report"));
        }
    }
    out
}

pub fn cmd(c: Command) -> Vec<u8> {
    let mut buf = [0u8; MAX_ENCODED + 1];
    let n = frame_command(&c, &mut buf);
    buf[..n].to_vec()
}

pub fn samples(reports: &[Report]) -> Vec<gonio_firmware::protocol::Sample> {
    reports.iter().filter_map(|r| if let Report::Sample(s) = r { Some(*s) } else { None }).collect()
}
