//! `gonio validate`'s analysis on a simulated recording: repetitions and
//! blocks found, figures within what the thesis' method gets.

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
