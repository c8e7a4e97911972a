//! `gonio joint`'s offline path on a recording that starts in motion: the
//! reference pose is the first still moment later on, not a refusal.

use gonio::analysis::validation::joint_angles;
use gonio::pipeline::reference::ReferencePose;
use gonio::sim::arm::Scenario;
use gonio::sim::record::{record, HostSetup};
use gonio_firmware::fusion::Algorithm;

#[test]
fn a_recording_that_starts_in_motion_takes_its_reference_at_the_first_pause() {
    let rec = record(5, Scenario { reps: 4, ..Scenario::default() }, HostSetup::default()).unwrap();
    let first_block = rec.meta.blocks[0].start_s;
    // Cut the still start away: the rows begin mid-repetition.
    let from = first_block + 1.0;
    let rows = |r: &[gonio::sim::record::ImuRow]| -> Vec<[f64; 7]> {
        r.iter()
            .filter(|s| s.t >= from)
            .map(|s| {
                let (g, a) = (s.gyro.map(f64::from), s.accel.map(f64::from));
                [s.t, g[0], g[1], g[2], a[0], a[1], a[2]]
            })
            .collect()
    };
    let run = joint_angles(&rows(&rec.upper), &rows(&rec.forearm), Algorithm::Gonio, "flexion", 8.0).unwrap();
    // The first pause is the rest after the first block.
    let pause = rec.meta.blocks[0].end_s - from;
    assert!(matches!(run.reference, ReferencePose::LaterStill { .. }), "{:?}", run.reference);
    assert!(
        run.reference.at_s() >= pause - 0.5 && run.reference.at_s() < pause + 5.0,
        "reference at {:.2} s, the first pause at {pause:.2} s",
        run.reference.at_s()
    );
    // Scored from the second block on, against the truth relative to the
    // pose at that pause (the arm rests extended, as at Start).
    let zero = gonio::analysis::joint_accuracy::recording_truth(&rec, from + run.reference.at_s()).unwrap_or(0.0);
    let errs: Vec<f64> = run
        .samples
        .iter()
        .filter(|j| j.t >= rec.meta.blocks[1].start_s && j.trusted())
        .filter_map(|j| gonio::analysis::joint_accuracy::recording_truth(&rec, j.t).map(|tr| j.angle_deg - (tr - zero)))
        .collect();
    assert!(errs.len() > 1000, "{} trusted samples", errs.len());
    let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(rmse < 3.0, "RMSE {rmse:.2}° from a reference taken at the first pause");
}

#[test]
fn no_still_moment_at_all_is_refused_by_a_method_that_needs_one() {
    // Both boards turning all the time: `flexion` measures from the
    // quietest moment (`tests/hinge.rs`); `total` and `pronation` learn
    // from the stillness itself and say so.
    let rows: Vec<[f64; 7]> =
        (0..2000).map(|k| [k as f64 / 100.0, 0.5, 0.3 * (k as f64 / 50.0).sin(), 0.2, 0.0, 0.0, 9.81]).collect();
    for method in ["total", "pronation"] {
        let e = joint_angles(&rows, &rows, Algorithm::Gonio, method, 2.0).err().expect("refused");
        assert!(e.contains("moved") && e.contains("no still") && e.contains("needs a still reference"), "{e}");
    }
    let run = joint_angles(&rows, &rows, Algorithm::Gonio, "flexion", 2.0).unwrap();
    assert!(matches!(run.reference, ReferencePose::Functional { .. }), "{:?}", run.reference);
}

/// Two sessions of the widened cohort (tune split) whose trusted angle was
/// 29° and 12° off: the arm held up at 118° while the shoulder eased back
/// at 1–2 °/s with each repetition, which the orientation filter's rest
/// detector took for gyroscope bias (the upper board's heading turned 80°
/// in 90 s); and an elbow settling slowly at rest about a near-vertical
/// axis, which the heading-drift estimate took for drift (0.29 °/s).
#[test]
fn slow_real_turns_are_not_taken_for_bias_or_drift() {
    use gonio::sim::arm::{wide_rate, wide_scenario};
    for (seed, soft_tissue) in [(60, None), (76, Some(0.0))] {
        let rate = wide_rate(seed);
        let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
        let mut sc = wide_scenario(seed);
        if let Some(s) = soft_tissue {
            sc.soft_tissue_scale = s;
        }
        let rec = record(seed, sc, host).unwrap();
        let s = gonio::analysis::joint_accuracy::score_recording(
            "s",
            &rec,
            Algorithm::Gonio,
            "flexion",
            Default::default(),
        )
        .unwrap();
        let trusted = s.rmse_trusted_deg.expect("some trusted values");
        assert!(
            trusted < 3.5 && s.rmse_all_deg < 3.5,
            "seed {seed}: RMSE trusted {trusted:.2}°, all {:.2}°",
            s.rmse_all_deg
        );
    }
}

/// A short session of the widened cohort (3.6 s of movement at 52 Hz): the
/// axis fit converges in about 3 s of it, so before the projection could be
/// trusted 82 % of the session was flagged untrusted although its angle was
/// within 3°.
#[test]
fn a_short_session_is_trusted_from_the_projection_before_the_fit() {
    use gonio::sim::arm::{wide_rate, wide_scenario};
    let seed = 65;
    let rate = wide_rate(seed);
    let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
    let rec = record(seed, wide_scenario(seed), host).unwrap();
    let s =
        gonio::analysis::joint_accuracy::score_recording("s", &rec, Algorithm::Gonio, "flexion", Default::default())
            .unwrap();
    assert!(s.untrusted_share < 0.3, "{:.0} % untrusted", 100.0 * s.untrusted_share);
    let trusted = s.rmse_trusted_deg.expect("some trusted values");
    assert!(trusted < 4.0, "RMSE trusted {trusted:.2}°");
}

/// One subject of the project's own cohort (seed 5, P2, the thesis'
/// protocol, arm at the side) was 7° off in every block while trusted: with
/// the upper arm still the upper axis's sense and the heading trade half a
/// turn, and refits whose axes disagreed in sense with the converged ones
/// were refused, keeping an early, worse fit.
#[test]
fn later_refits_replace_an_early_fit_whatever_their_sense() {
    use gonio::sim::arm::Placement;
    let rec = record(5, Scenario { placement: Placement::P2, ..Scenario::default() }, HostSetup::default()).unwrap();
    let s = gonio::analysis::joint_accuracy::score_recording(
        "p2-s5",
        &rec,
        Algorithm::Gonio,
        "flexion",
        Default::default(),
    )
    .unwrap();
    let trusted = s.rmse_trusted_deg.expect("some trusted values");
    assert!(trusted < 3.0, "RMSE trusted {trusted:.2}°");
}

/// Soft tissue moves the boards on the skin about the flexion axis, where
/// nothing can see it, as much as across it, where the hinge's two axes
/// wobble apart. Two sessions of the widened cohort (tune split) with the
/// skin's motion at ×2.7 and ×1.1 of the model's (P2, on the muscle
/// bellies) were 3–5° off while their uncertainty said 1–2° (75 % and 72 %
/// of their errors within two uncertainties); the same sessions with the
/// skin still are right, and must stay trusted.
#[test]
fn the_skin_s_wobble_widens_the_uncertainty_and_only_the_skin_s() {
    use gonio::sim::arm::{wide_rate, wide_scenario};
    for seed in [47, 80] {
        let rate = wide_rate(seed);
        let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
        let score = |soft_tissue: Option<f64>| {
            let mut sc = wide_scenario(seed);
            if let Some(s) = soft_tissue {
                sc.soft_tissue_scale = s;
            }
            let rec = record(seed, sc, host.clone()).unwrap();
            gonio::analysis::joint_accuracy::score_recording("s", &rec, Algorithm::Gonio, "flexion", Default::default())
                .unwrap()
        };
        let skin = score(None);
        let within = skin.within_2u.expect("scored samples");
        assert!(
            within >= 0.9,
            "seed {seed}: {:.0} % of the errors within 2u (RMSE all {:.2}°)",
            100.0 * within,
            skin.rmse_all_deg
        );
        let still_skin = score(Some(0.0));
        assert!(
            still_skin.untrusted_share < 0.2 && still_skin.rmse_trusted_deg.is_some_and(|r| r < 2.0),
            "seed {seed} without soft tissue: {:.0} % untrusted, RMSE trusted {:?}",
            100.0 * still_skin.untrusted_share,
            still_skin.rmse_trusted_deg
        );
    }
}

/// Simulated walk `seed` of `joints walking-tune`, scored as that does.
fn walk(seed: u64) -> gonio::analysis::joint_accuracy::Score {
    use gonio::sim::arm::{walking_scenario, wide_rate};
    let rate = wide_rate(seed);
    let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
    let rec = record(seed, walking_scenario(seed), host).unwrap();
    gonio::analysis::joint_accuracy::score_walking("walk", &rec, Algorithm::Gonio, Default::default()).unwrap()
}

/// Two simulated walks (`joints walking-tune`, seeds 4 and 23): the arm
/// hanging and swinging about the flexion axis itself, which stays
/// horizontal, so the axis fit reads the forearm half a turn about the
/// vertical as well as right — the upper arm's swing then counted twice,
/// and the angle was trusted 28° and 61° off. Where the fit cannot choose,
/// the boards' accelerations do (`flexion::axes`).
#[test]
fn an_arm_swinging_while_walking_is_not_read_half_a_turn_round() {
    for seed in [4, 23] {
        let s = walk(seed);
        let trusted = s.rmse_trusted_deg.expect("some trusted values");
        assert!(
            trusted < 2.0,
            "seed {seed}: RMSE trusted {trusted:.2}° ({:.0} % untrusted)",
            100.0 * s.untrusted_share
        );
        assert!(s.within_2u.is_some_and(|w| w > 0.75), "seed {seed}: {:?} within 2u", s.within_2u);
    }
}

/// Three simulated walks (`joints walking-tune`, seeds 2, 15 and 17) whose
/// elbow swing never turned `SIGN_DEG` from the reference: with the
/// boards' relative heading left out of the angle, the upper arm's own
/// swing at the shoulder leaked into the elbow's (RMSE over every sample
/// 10.9°, 8.2° and 8.3°). The fitted heading, once known, takes most of it
/// out (6.8°, 5.9° and 1.9°).
#[test]
fn an_arm_swinging_while_walking_is_not_read_with_the_shoulder_swing() {
    for seed in [2, 15, 17] {
        let s = walk(seed);
        assert!(s.samples > 100, "seed {seed}: {} samples scored", s.samples);
        assert!(
            s.rmse_all_deg < 7.5,
            "seed {seed}: RMSE over every sample {:.2}° ({:.0} % untrusted)",
            s.rmse_all_deg,
            100.0 * s.untrusted_share
        );
        assert_eq!(s.outside, 0, "seed {seed}");
    }
}

/// Three simulated walks (`joints walking-tune`, seeds 12, 19 and 46) in
/// which the hinge fit's heading stayed barely observable (the arm swings
/// about the flexion axis itself): measured at a heading of 0 the angle
/// counted the shoulder's swing, 23.4°, 11.4° and 17.5° RMSE over every
/// sample. The boards' accelerations, which agree at the right heading
/// from the first swing, give 2.7°, 1.8° and 3.0°.
#[test]
fn a_walk_is_read_at_the_heading_its_boards_accelerate_together_at() {
    for seed in [12, 19, 46] {
        let s = walk(seed);
        assert!(s.samples > 100, "seed {seed}: {} samples scored", s.samples);
        assert!(
            s.rmse_all_deg < 4.0,
            "seed {seed}: RMSE over every sample {:.2}° ({:.0} % untrusted)",
            s.rmse_all_deg,
            100.0 * s.untrusted_share
        );
    }
}

/// Re-processed in hindsight (`gonio joint` unless `--live`), a recording's
/// values before the live angle had earned its trust are measured on the
/// axes the whole recording converged on: more of the movement is trusted
/// and the angle over all samples is closer; from the moment the live
/// angle was trusted on its converged axis on, the values are the live
/// ones, and the two are joined without a step.
#[test]
fn hindsight_measures_the_first_repetitions_on_the_axes_the_whole_recording_found() {
    use gonio::analysis::joint_accuracy::{recording_run_as, recording_truth};
    use gonio::analysis::validation::How;
    let rec = record(11, Scenario { reps: 4, ..Scenario::default() }, HostSetup::default()).unwrap();
    let live = recording_run_as(&rec, Algorithm::Gonio, "flexion", How::default()).unwrap();
    let again = recording_run_as(&rec, Algorithm::Gonio, "flexion", How { hindsight: true, ..How::default() }).unwrap();
    assert!(!live.hindsight && again.hindsight);
    assert_eq!(live.samples.len(), again.samples.len());
    let figures = |samples: &[gonio::pipeline::JointSample]| {
        let scored: Vec<_> = samples
            .iter()
            .filter_map(|j| recording_truth(&rec, j.t).map(|tr| (j.angle_deg - tr, j.trusted())))
            .collect();
        assert!(scored.len() > 1000, "{} samples scored", scored.len());
        let rmse = (scored.iter().map(|(e, _)| e * e).sum::<f64>() / scored.len() as f64).sqrt();
        let untrusted = scored.iter().filter(|(_, t)| !t).count() as f64 / scored.len() as f64;
        (rmse, untrusted)
    };
    let ((rmse_live, untrusted_live), (rmse, untrusted)) = (figures(&live.samples), figures(&again.samples));
    eprintln!(
        "live {rmse_live:.2}° {:.1} % untrusted; hindsight {rmse:.2}° {:.1} %",
        100.0 * untrusted_live,
        100.0 * untrusted
    );
    assert!(untrusted_live > 0.02, "the live angle is untrusted at first: {untrusted_live}");
    assert!(untrusted < 0.5 * untrusted_live, "{untrusted} vs {untrusted_live}");
    assert!(rmse <= rmse_live + 0.01, "{rmse} vs {rmse_live}");
    // The live values from where they were trusted on, unchanged.
    let first_differing = live.samples.iter().zip(&again.samples).rposition(|(a, b)| a != b).expect("something taken");
    let taken_until = again.samples[first_differing].t;
    let tail = live.samples.len() - first_differing;
    assert!(tail > live.samples.len() / 2, "only the first half is hindsight's: up to {taken_until:.2} s");
    // No step at the join the gyroscopes do not show: none larger than the
    // live angle's largest between consecutive samples.
    let steps = |s: &[gonio::pipeline::JointSample]| {
        s.windows(2).map(|w| (w[1].angle_deg - w[0].angle_deg).abs()).fold(0.0, f64::max)
    };
    assert!(
        steps(&again.samples) <= steps(&live.samples) + 0.5,
        "{} vs {}",
        steps(&again.samples),
        steps(&live.samples)
    );
}

/// `gonio joint` on a recording folder: in hindsight unless `--live`, and
/// says which; the two agree from where the live angle was trusted on.
#[test]
fn the_joint_command_is_in_hindsight_unless_told_live() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    let gonio = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_gonio")).args(args).output().unwrap();
        assert!(out.status.success(), "gonio {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        (String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
    };
    gonio(&["sim", "--record", dir.to_str().unwrap(), "--seed", "3"]);
    let (upper, forearm) = (dir.join("upper.csv"), dir.join("forearm.csv"));
    let args = ["joint", "--upper", upper.to_str().unwrap(), "--forearm", forearm.to_str().unwrap()];
    let (hindsight, said) = gonio(&args);
    let (live, said_live) = gonio(&[&args[..], &["--live"]].concat());
    assert!(said.contains("in hindsight") && said.contains("--live"), "{said}");
    assert!(!said_live.contains("hindsight"), "{said_live}");
    let rows = |csv: &str| -> Vec<Vec<f64>> {
        csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect()
    };
    let (h, l) = (rows(&hindsight), rows(&live));
    assert_eq!(h.len(), l.len());
    assert!(h.len() > 1000, "{} rows", h.len());
    assert!(h.iter().all(|r| r[1] > -180.0 && r[1] <= 180.0));
    let untrusted = |rows: &[Vec<f64>]| rows.iter().filter(|r| r[6] == 0.0).count();
    assert!(untrusted(&h) < untrusted(&l), "untrusted: {} in hindsight, {} live", untrusted(&h), untrusted(&l));
    assert_eq!(h[h.len() / 2..], l[l.len() / 2..], "the second half is the live angle's");
}
