//! Any text through the offline CSV reader (`gonio fuse`/`joint` input):
//! no panic, it ends, every accepted row is finite, and an error names a
//! line after the header.
#![no_main]
use gonio::csv::NumericRows;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(mut rows) = NumericRows::new(data, ["t", "gx", "gy", "gz", "ax", "ay", "az"]) else { return };
    let mut n = 0usize;
    while let Some(r) = rows.next_row() {
        match r {
            Ok(row) => assert!(row.iter().all(|v| v.is_finite())),
            Err(e) => {
                assert!(e.line >= 2, "{e:?}");
                break;
            }
        }
        n += 1;
        assert!(n <= data.len(), "more rows than bytes");
    }
});
