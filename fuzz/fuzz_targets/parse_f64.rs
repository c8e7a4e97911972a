//! The CSV reader's fast decimal parser gives exactly what `str::parse`
//! gives, for any bytes (its documented contract).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let fast = gonio::records::csv::parse_f64(data).map(f64::to_bits);
    let std = std::str::from_utf8(data).ok().and_then(|s| s.parse::<f64>().ok()).map(f64::to_bits);
    assert_eq!(fast, std, "{:?}", String::from_utf8_lossy(data));
});
