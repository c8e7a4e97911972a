//! Consistent Overhead Byte Stuffing: the encoded frame has no zero byte, so
//! 0x00 delimits frames and a receiver resynchronises at the next zero after
//! any corruption. Overhead: one byte per 254.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CobsError {
    /// The output buffer is too small.
    Overflow,
    /// A zero byte inside the frame, or a code pointing past its end.
    Malformed,
}

/// Worst-case encoded length of `n` bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

pub fn encode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    if dst.len() < max_encoded_len(src.len()) {
        return Err(CobsError::Overflow);
    }
    let mut code_pos = 0;
    let mut out = 1;
    let mut code: u8 = 1;
    for &b in src {
        if b == 0 {
            dst[code_pos] = code;
            code_pos = out;
            out += 1;
            code = 1;
        } else {
            dst[out] = b;
            out += 1;
            code += 1;
            if code == 0xFF {
                dst[code_pos] = code;
                code_pos = out;
                out += 1;
                code = 1;
            }
        }
    }
    dst[code_pos] = code;
    Ok(out)
}

pub fn decode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    let mut i = 0;
    let mut out = 0;
    while i < src.len() {
        let code = src[i];
        if code == 0 {
            return Err(CobsError::Malformed);
        }
        i += 1;
        let run = usize::from(code) - 1;
        if i + run > src.len() {
            return Err(CobsError::Malformed);
        }
        if out + run > dst.len() {
            return Err(CobsError::Overflow);
        }
        for &b in &src[i..i + run] {
            if b == 0 {
                return Err(CobsError::Malformed);
            }
        }
        dst[out..out + run].copy_from_slice(&src[i..i + run]);
        out += run;
        i += run;
        if code != 0xFF && i < src.len() {
            if out >= dst.len() {
                return Err(CobsError::Overflow);
            }
            dst[out] = 0;
            out += 1;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_vectors() {
        let cases: [(&[u8], &[u8]); 4] = [
            (&[0x00], &[0x01, 0x01]),
            (&[0x00, 0x00], &[0x01, 0x01, 0x01]),
            (&[0x11, 0x22, 0x00, 0x33], &[0x03, 0x11, 0x22, 0x02, 0x33]),
            (&[0x11, 0x00, 0x00, 0x00], &[0x02, 0x11, 0x01, 0x01, 0x01]),
        ];
        for (raw, enc) in cases {
            let mut buf = [0u8; 16];
            let n = encode(raw, &mut buf).unwrap();
            assert_eq!(&buf[..n], enc);
            let mut back = [0u8; 16];
            let m = decode(enc, &mut back).unwrap();
            assert_eq!(&back[..m], raw);
        }
    }

    #[test]
    fn long_runs_round_trip() {
        let raw: [u8; 600] = core::array::from_fn(|i| (i % 255 + 1) as u8);
        let mut enc = [0u8; 700];
        let n = encode(&raw, &mut enc).unwrap();
        assert!(!enc[..n].contains(&0));
        let mut back = [0u8; 700];
        let m = decode(&enc[..n], &mut back).unwrap();
        assert_eq!(&back[..m], &raw[..]);
    }
}
