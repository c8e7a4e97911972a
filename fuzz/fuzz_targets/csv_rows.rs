//! Any text through the offline CSV reader (`gonio fuse`/`joint` input):
//! no panic, it ends, every accepted row is finite, an error names a line
//! after the header, and the one-pass fast path (a row wholly in the read
//! buffer) gives exactly what the strict parser gives (a one-byte buffer
//! never holds a whole row, so it reads everything the strict way).
#![no_main]
use gonio::records::csv::NumericRows;
use libfuzzer_sys::fuzz_target;

const COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

fuzz_target!(|rows_text: &[u8]| {
    // The header given, so that the fuzzer spends its time on the rows (it
    // would rarely guess a valid header; header errors are unit-tested).
    let data = [b"t,gx,gy,gz,ax,ay,az\n", rows_text].concat();
    let data = &data[..];
    let Ok(mut rows) = NumericRows::new(data, COLUMNS) else { return };
    let mut strict = NumericRows::new(std::io::BufReader::with_capacity(1, data), COLUMNS).unwrap();
    let mut n = 0usize;
    loop {
        let (a, b) = (rows.next_row(), strict.next_row());
        match (a, b) {
            (None, None) => break,
            (Some(Ok(x)), Some(Ok(y))) => {
                assert!(x.iter().all(|v| v.is_finite()));
                assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits));
                assert_eq!(rows.first_field(), strict.first_field());
            }
            (Some(Err(e)), Some(Err(f))) => {
                assert!(e.line >= 2, "{e:?}");
                assert_eq!(e, f);
                break;
            }
            (a, b) => panic!("fast {a:?}, strict {b:?}"),
        }
        assert_eq!(rows.line(), strict.line());
        n += 1;
        assert!(n <= data.len(), "more rows than bytes");
    }
});
