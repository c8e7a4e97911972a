//! CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out):
//! Hamming distance 4 up to 32 kbit, far above our 128-byte frames. The
//! nibble table costs 32 bytes of flash instead of 512.

const TABLE: [u16; 16] = {
    let mut t = [0u16; 16];
    let mut i = 0;
    while i < 16 {
        let mut crc = (i as u16) << 12;
        let mut b = 0;
        while b < 4 {
            crc = if crc & 0x8000 != 0 { (crc << 1) ^ 0x1021 } else { crc << 1 };
            b += 1;
        }
        t[i] = crc;
        i += 1;
    }
    t
};

pub fn crc16(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &byte in data {
        crc = (crc << 4) ^ TABLE[usize::from((crc >> 12) as u8 ^ (byte >> 4))];
        crc = (crc << 4) ^ TABLE[usize::from((crc >> 12) as u8 ^ (byte & 0x0F))];
    }
    crc
}

#[cfg(test)]
mod tests {
    #[test]
    fn check_value() {
        // The catalogue's check value for "123456789".
        assert_eq!(super::crc16(b"123456789"), 0x29B1);
    }
}
