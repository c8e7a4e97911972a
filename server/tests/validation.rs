//! `gonio validate`'s analysis on a simulated recording: repetitions and
//! blocks found, figures within what the thesis' method gets.
#![allow(clippy::needless_range_loop)]

use gonio::analysis::validation::validate_folder;
use gonio::sim::arm::Scenario;
use gonio::sim::record::{record, HostSetup};
use gonio_firmware::fusion::Algorithm;

#[test]
fn a_simulated_session_validates_like_the_thesis_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = record(4, Scenario { reps: 3, ..Scenario::default() }, HostSetup::default()).unwrap();
    rec.write(tmp.path()).unwrap();
    for a in [Algorithm::Madgwick, Algorithm::Gonio] {
        let f = validate_folder(tmp.path(), a, "total", 8.0, Default::default()).unwrap();
        assert_eq!(f.repetitions.len(), 9, "{a:?}: {:?}", f.repetitions.iter().map(|r| r.0).collect::<Vec<_>>());
        assert_eq!(f.blocks.len(), 3);
        for (r, _) in &f.repetitions {
            // The simulated subject's ROM is 110–135°.
            assert!((90.0..150.0).contains(&r.rom_deg), "{r:?}");
        }
        // The encoder's clock offset is found (the simulated bridge starts
        // its clock at its first reading, within a few ms of Start).
        assert!(f.encoder_lag_s.abs() < 0.05, "{}", f.encoder_lag_s);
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
        let f = validate_folder(tmp.path(), Algorithm::Madgwick, "total", 8.0, Default::default()).unwrap();
        assert_eq!(f.blocks.len(), 3, "seed {seed}");
        for b in 0..3 {
            sums[b] += f.blocks[b].expect("trusted samples in every block").rmse_deg / 3.0;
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

/// The `flexion` method where the thesis' angle fails (arm raised, boards
/// strapped on anyhow): two short sessions through the whole chain. The
/// session RMSEs were measured when this was written and must stay within
/// 0.75° of it; the method must converge and stay trusted.
#[test]
fn flexion_keeps_its_figures_with_the_arm_raised_and_free_placement() {
    use gonio::sim::arm::{Mounting, Placement, Plane};
    let cases = [
        (31, Placement::P1, Plane::Frontal, 45.0, Algorithm::Madgwick, MEASURED_FLEXION[0]),
        (32, Placement::P2, Plane::Sagittal, 90.0, Algorithm::Gonio, MEASURED_FLEXION[1]),
    ];
    for (seed, placement, plane, incl, algorithm, measured) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let scenario = Scenario {
            reps: 3,
            placement,
            plane,
            inclination_deg: incl,
            mounting: Mounting::Free,
            ..Scenario::default()
        };
        record(seed, scenario, HostSetup::default()).unwrap().write(tmp.path()).unwrap();
        let total = validate_folder(tmp.path(), algorithm, "total", 8.0, Default::default()).unwrap();
        let f = validate_folder(tmp.path(), algorithm, "flexion", 8.0, Default::default()).unwrap();
        println!(
            "seed {seed}: flexion {:.2}° ({:.0} % untrusted, converged after {} s), total {:.2}°",
            f.session.rmse_deg,
            f.untrusted_fraction * 100.0,
            f.method_status["converged_after_s"],
            total.session.rmse_deg
        );
        assert_eq!(f.repetitions.len(), 9);
        assert!(f.method_status["trusted"].as_bool().unwrap(), "{}", f.method_status);
        assert!(f.untrusted_fraction < 0.35, "{}", f.untrusted_fraction);
        assert!(
            (f.session.rmse_deg - measured).abs() < 0.75,
            "{:.2}° now, {measured:.2}° measured",
            f.session.rmse_deg
        );
        // Where the thesis' angle is off by tens of degrees.
        assert!(total.session.rmse_deg > 3.0 * f.session.rmse_deg, "total {:?}", total.session);
        // `--hindsight`: more of the session is scored, no less well, and
        // the status is still the live run's (when its axes converged).
        let how = gonio::analysis::validation::How { hindsight: true, ..Default::default() };
        let h = validate_folder(tmp.path(), algorithm, "flexion", 8.0, how).unwrap();
        println!("  in hindsight: {:.2}° ({:.0} % untrusted)", h.session.rmse_deg, h.untrusted_fraction * 100.0);
        assert!(h.untrusted_fraction < f.untrusted_fraction, "{} vs {}", h.untrusted_fraction, f.untrusted_fraction);
        assert!(h.session.rmse_deg < f.session.rmse_deg + 0.25, "{:?} vs {:?}", h.session, f.session);
        assert_eq!(h.method_status["converged_after_s"], f.method_status["converged_after_s"]);
    }
}

const MEASURED_FLEXION: [f64; 2] = [0.85, 1.38];

/// The cohort's `p1-free-frontal-90-s{seed}`, validated with `flexion` on
/// our filter.
fn arm_abducted_90(seed: u64) -> gonio::analysis::validation::SessionFigures {
    use gonio::sim::arm::{Mounting, Placement, Plane};
    let tmp = tempfile::tempdir().unwrap();
    let scenario = Scenario {
        placement: Placement::P1,
        mounting: Mounting::Free,
        plane: Plane::Frontal,
        inclination_deg: 90.0,
        ..Scenario::default()
    };
    record(seed, scenario, HostSetup::default()).unwrap().write(tmp.path()).unwrap();
    validate_folder(tmp.path(), Algorithm::Gonio, "flexion", 8.0, Default::default()).unwrap()
}

/// With the arm abducted 90° the flexion axis is vertical: gravity sees no
/// flexion, the orientations cannot pull the carried angle, and what its
/// start gets wrong stays. It starts from what the gyroscopes turned since
/// the still reference, not as uncertain as the off-axis rotation the angle
/// shown so far has at the fit's convergence: this session (the cohort's
/// `p1-free-frontal-90-s5`) was untrusted for 70 % of its movement (its
/// trusted RMSE 1.1° over the session, 0.3° in its slowest block), under an
/// uncertainty of 3–4° nothing could shrink.
#[test]
fn with_the_flexion_axis_vertical_a_right_angle_is_trusted() {
    let f = arm_abducted_90(5);
    println!("flexion {:.2}° ({:.1} % untrusted)", f.session.rmse_deg, f.untrusted_fraction * 100.0);
    assert!(f.untrusted_fraction < 0.10, "{:.1} % untrusted", f.untrusted_fraction * 100.0);
    assert!(f.session.rmse_deg < 2.0, "{:.2}°", f.session.rmse_deg);
}

/// The same arm raised, another subject (the cohort's
/// `p1-free-frontal-90-s6`): the carried angle drifts away from the
/// encoder by 0.02 °/s, to 3.5° in the fast block, while the
/// orientations, integrated from the same gyroscopes, drift with it and
/// agree. The biases' walk since each rest (`carry::BiasWalk`) is what
/// says so; without it every block was trusted (2.1°, 3.6°, 3.6°; checked),
/// with it the fast one is not. (The middle one still is, at 3.6° under
/// an uncertainty of 3–3.8°: trust is lost above 4°.)
#[test]
fn with_the_flexion_axis_vertical_an_angle_drifting_with_the_gyroscopes_is_not_trusted() {
    let f = arm_abducted_90(6);
    let blocks: Vec<String> =
        f.blocks.iter().map(|b| b.as_ref().map_or("untrusted".into(), |b| format!("{:.2}°", b.rmse_deg))).collect();
    println!("blocks {blocks:?}, {:.1} % untrusted", f.untrusted_fraction * 100.0);
    assert_eq!(f.blocks.len(), 3, "{blocks:?}");
    assert!(
        f.blocks[2].as_ref().is_none_or(|b| b.rmse_deg < 3.0),
        "the fast block trusted while over 3° off: {blocks:?}"
    );
    assert!(f.blocks[0].is_some(), "the first block, before the drift has grown, is trusted: {blocks:?}");
}
