//! `gonio validate`'s analysis on a simulated recording: repetitions and
//! blocks found, figures within what the thesis' method gets.
#![allow(clippy::needless_range_loop)]

use gonio::sim::arm::Scenario;
use gonio::sim::record::{record, HostSetup};
use gonio::validation::validate_folder;
use gonio_firmware::fusion::Algorithm;

#[test]
fn a_simulated_session_validates_like_the_thesis_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = record(4, Scenario { reps: 3, ..Scenario::default() }, HostSetup::default()).unwrap();
    rec.write(tmp.path()).unwrap();
    for a in [Algorithm::Madgwick, Algorithm::Gonio] {
        let f = validate_folder(tmp.path(), a, "total", 8.0).unwrap();
        assert_eq!(f.repetitions.len(), 9, "{a:?}: {:?}", f.repetitions.iter().map(|r| r.0).collect::<Vec<_>>());
        assert_eq!(f.blocks.len(), 3);
        for (r, _) in &f.repetitions {
            // The simulated subject's ROM is 110–135°.
            assert!((90.0..150.0).contains(&r.rom_deg), "{r:?}");
        }
        // The encoder's clock offset is found (the simulated bridge starts
        // its clock at its first reading, within a few ms of Start).
        assert!(f.encoder_offset_s.abs() < 0.05, "{}", f.encoder_offset_s);
        // The thesis' total angle mixes in pronation and the carrying
        // angle: 8–11° RMSE at P1 over its subjects; this subject (seed 4)
        // couples little pronation into flexion and gets ≈ 2.5°.
        assert!((1.0..15.0).contains(&f.session.rmse_deg), "{a:?}: {:?}", f.session);
        assert!(f.session.correlation > 0.97, "{:?}", f.session);
    }
}

/// A small cohort (3 subjects, 3 repetitions per block, P1 at 0°) through
/// the whole chain; the per-block means were measured when this was
/// written and must stay within 1.5° of it.
#[test]
fn a_small_cohort_keeps_its_figures() {
    let measured = [MEASURED_V1, MEASURED_V2, MEASURED_V3];
    let mut sums = [0.0f64; 3];
    for seed in [21, 22, 23] {
        let tmp = tempfile::tempdir().unwrap();
        record(seed, Scenario { reps: 3, ..Scenario::default() }, HostSetup::default())
            .unwrap()
            .write(tmp.path())
            .unwrap();
        let f = validate_folder(tmp.path(), Algorithm::Madgwick, "total", 8.0).unwrap();
        assert_eq!(f.blocks.len(), 3, "seed {seed}");
        for b in 0..3 {
            sums[b] += f.blocks[b].rmse_deg / 3.0;
        }
    }
    println!("per-block mean RMSE: {sums:?}");
    for b in 0..3 {
        assert!((sums[b] - measured[b]).abs() < 1.5, "V{}: {:.2}° now, {:.2}° measured", b + 1, sums[b], measured[b]);
    }
}

const MEASURED_V1: f64 = 6.95;
const MEASURED_V2: f64 = 6.98;
const MEASURED_V3: f64 = 6.84;
