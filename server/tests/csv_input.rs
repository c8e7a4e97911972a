//! The CSV readers on arbitrary input (property tests; the longer
//! libFuzzer runs of the same properties live in `fuzz/`).

use gonio::records::csv::{parse_f64, NumericRows};
use proptest::prelude::*;

const COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

/// Number-like text: what sensor CSVs hold, and its near misses.
fn numberish() -> impl Strategy<Value = String> {
    proptest::string::string_regex(
        "[+-]?[0-9]{0,22}(\\.[0-9]{0,22})?([eE][+-]?[0-9]{0,4})?|inf|NaN|-?infinity|\\.|e5|1e|--1",
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    /// The fast parser's contract: exactly what `str::parse` gives.
    #[test]
    fn parse_f64_is_str_parse(s in numberish()) {
        let fast = parse_f64(s.as_bytes()).map(f64::to_bits);
        let std = s.parse::<f64>().ok().map(f64::to_bits);
        prop_assert_eq!(fast, std, "{:?}", s);
    }

    #[test]
    fn parse_f64_on_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..40)) {
        let fast = parse_f64(&b).map(f64::to_bits);
        let std = std::str::from_utf8(&b).ok().and_then(|s| s.parse::<f64>().ok()).map(f64::to_bits);
        prop_assert_eq!(fast, std);
    }

    /// Arbitrary rows after a good header: no panic, the reader ends, every
    /// accepted row is finite, the first error names a line after the header.
    #[test]
    fn rows_never_panic_nor_invent(rows in proptest::collection::vec(
        proptest::collection::vec(numberish(), 0..9), 0..20)) {
        let mut text = COLUMNS.join(",") + "\n";
        for r in &rows {
            text.push_str(&r.join(","));
            text.push('\n');
        }
        let mut reader = NumericRows::new(text.as_bytes(), COLUMNS).unwrap();
        let mut n = 0;
        while let Some(r) = reader.next_row() {
            match r {
                Ok(row) => prop_assert!(row.iter().all(|v| v.is_finite())),
                Err(e) => {
                    prop_assert!(e.line >= 2 && e.line <= rows.len() + 1, "{:?}", e);
                    break;
                }
            }
            n += 1;
            prop_assert!(n <= rows.len());
        }
    }
}
