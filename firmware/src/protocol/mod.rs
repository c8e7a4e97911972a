//! The device protocol over UART (460800 8N1), shared by the board, the
//! simulator and the server. A frame is
//!
//! ```text
//! COBS( type | payload | crc16_le(type | payload) ) 0x00
//! ```
//!
//! The full specification, with every message, is `firmware/PROTOCOL.md`.

pub mod cobs;
pub mod crc;
pub mod message;

pub use message::*;

/// Largest frame body (type + payload), CRC excluded.
pub const MAX_BODY: usize = 120;
/// Largest encoded frame without the delimiter.
pub const MAX_ENCODED: usize = cobs::max_encoded_len(MAX_BODY + 2);

/// Why bytes between two delimiters were not a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Invalid COBS (a byte was lost or changed).
    Cobs,
    /// Too short to hold a type byte and a CRC.
    TooShort,
    /// Longer than any frame: bytes lost a delimiter; skipped to the next.
    TooLong,
    Crc,
}

/// Link statistics of one receiver.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub bytes: u64,
    pub frames: u64,
    pub cobs_errors: u64,
    pub crc_errors: u64,
    pub short_frames: u64,
    pub oversize_frames: u64,
}

impl LinkStats {
    pub fn frame_errors(&self) -> u64 {
        self.cobs_errors + self.crc_errors + self.short_frames + self.oversize_frames
    }
}

/// A checked frame body: type byte and payload.
#[derive(Clone, Copy)]
pub struct Body {
    len: usize,
    data: [u8; MAX_BODY],
}

impl Body {
    pub fn as_bytes(&self) -> &[u8] {
        &self.data[..self.len]
    }
}

impl core::fmt::Debug for Body {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Body({:02x?})", self.as_bytes())
    }
}

/// Byte-at-a-time receiver: finds delimiters, undoes COBS, checks the CRC.
pub struct FrameDecoder {
    buf: [u8; MAX_ENCODED],
    len: usize,
    overflowed: bool,
    pub stats: LinkStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; MAX_ENCODED],
            len: 0,
            overflowed: false,
            stats: LinkStats {
                bytes: 0,
                frames: 0,
                cobs_errors: 0,
                crc_errors: 0,
                short_frames: 0,
                oversize_frames: 0,
            },
        }
    }

    pub fn push(&mut self, byte: u8) -> Option<Result<Body, FrameError>> {
        self.stats.bytes += 1;
        if byte != 0 {
            if self.len < self.buf.len() {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        if overflowed {
            self.stats.oversize_frames += 1;
            return Some(Err(FrameError::TooLong));
        }
        if len == 0 {
            // Back-to-back delimiters: a sender may flush with them.
            return None;
        }
        Some(self.check(len))
    }

    fn check(&mut self, len: usize) -> Result<Body, FrameError> {
        let mut raw = [0u8; MAX_BODY + 2];
        let n = match cobs::decode(&self.buf[..len], &mut raw) {
            Ok(n) => n,
            Err(_) => {
                self.stats.cobs_errors += 1;
                return Err(FrameError::Cobs);
            }
        };
        if n < 3 {
            self.stats.short_frames += 1;
            return Err(FrameError::TooShort);
        }
        let (body, crc) = raw[..n].split_at(n - 2);
        if crc::crc16(body) != u16::from_le_bytes([crc[0], crc[1]]) {
            self.stats.crc_errors += 1;
            return Err(FrameError::Crc);
        }
        self.stats.frames += 1;
        let mut out = Body { len: body.len(), data: [0; MAX_BODY] };
        out.data[..body.len()].copy_from_slice(body);
        Ok(out)
    }
}

/// Frames a body into `out` (COBS, CRC and the trailing delimiter);
/// returns the number of bytes to send.
pub fn frame(body: &[u8], out: &mut [u8; MAX_ENCODED + 1]) -> usize {
    debug_assert!(body.len() <= MAX_BODY);
    let mut raw = [0u8; MAX_BODY + 2];
    raw[..body.len()].copy_from_slice(body);
    raw[body.len()..body.len() + 2].copy_from_slice(&crc::crc16(body).to_le_bytes());
    let n = cobs::encode(&raw[..body.len() + 2], &mut out[..MAX_ENCODED]).expect("MAX_ENCODED fits any body");
    out[n] = 0;
    n + 1
}

/// Encodes and frames a report.
pub fn frame_report(report: &Report, out: &mut [u8; MAX_ENCODED + 1]) -> usize {
    let mut body = [0u8; MAX_BODY];
    let n = report.encode(&mut body);
    frame(&body[..n], out)
}

/// Encodes and frames a command.
pub fn frame_command(command: &Command, out: &mut [u8; MAX_ENCODED + 1]) -> usize {
    let mut body = [0u8; MAX_BODY];
    let n = command.encode(&mut body);
    frame(&body[..n], out)
}
