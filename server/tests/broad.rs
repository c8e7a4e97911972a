//! Regression on real data: `gonio fuse` (CSV in, CSV out) on two BROAD
//! trials, scored with the BROAD metric. The limits sit ~15 % above what
//! was measured when the filters were tuned, so a real regression fails.

use std::io::BufReader;

use gonio::analysis::accuracy::{broad_dir, broad_errors, load_trial};
use gonio::analysis::fuse::fuse;
use gonio_firmware::fusion::Algorithm;

fn fused_errors(trial: &str, algorithm: Algorithm) -> (f64, f64) {
    // The trials ship gzipped (tests/data/broad): `gonio fuse` reads the
    // CSV as any reader gives it.
    let path = broad_dir().join(format!("{trial}.csv.gz"));
    let reference = load_trial(&path).unwrap_or_else(|e| panic!("{e}"));
    let file = flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap());
    let out = fuse(BufReader::new(file), algorithm, algorithm.default_params()).unwrap();
    let text = String::from_utf8(out).unwrap();
    let q: Vec<[f64; 4]> = text
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[1], v[2], v[3], v[4]]
        })
        .collect();
    assert_eq!(q.len(), reference.t.len(), "one output row per input row");
    broad_errors(&reference, &q)
}

#[test]
fn broad_fast_rotation_and_fast_translation() {
    // (trial, algorithm, measured inclination, measured total*)
    let cases = [
        ("07_undisturbed_fast_rotation_B", Algorithm::Madgwick, 2.04, 6.96),
        ("07_undisturbed_fast_rotation_B", Algorithm::Complementary, 2.24, 2.66),
        ("07_undisturbed_fast_rotation_B", Algorithm::Ekf, 1.76, 6.84),
        ("07_undisturbed_fast_rotation_B", Algorithm::Gonio, 1.02, 1.49),
        ("16_undisturbed_fast_translation_B", Algorithm::Madgwick, 3.57, 7.78),
        ("16_undisturbed_fast_translation_B", Algorithm::Complementary, 6.76, 6.77),
        ("16_undisturbed_fast_translation_B", Algorithm::Ekf, 9.42, 11.61),
        ("16_undisturbed_fast_translation_B", Algorithm::Gonio, 0.53, 0.68),
    ];
    for (trial, a, inc, tot) in cases {
        let (i, t) = fused_errors(trial, a);
        assert!(i <= inc * 1.15 + 0.05 && t <= tot * 1.15 + 0.05, "{trial} {a:?}: {i:.2} / {t:.2}, was {inc} / {tot}");
        // And not suspiciously better either: a broken metric would be.
        assert!(i >= inc * 0.5 && t >= tot * 0.5, "{trial} {a:?}: {i:.2} / {t:.2} is too good to be true");
    }
}
