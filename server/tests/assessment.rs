//! The assessment's repetitions on simulated sessions whose repetitions
//! are known: each one the subject made after the angle became trusted is
//! found once, with its peak.

use gonio::analysis::assessment::{flexion, Hysteresis};
use gonio::sim::arm::{wide_rate, wide_scenario, Scenario};
use gonio::sim::record::{record, HostSetup, Recording};
use gonio_firmware::fusion::Algorithm;

/// `peak_tol_deg`: the angle's own error at a peak (soft tissue, the
/// filters) — the repetition finder adds none.
fn check(rec: &Recording, label: &str, peak_tol_deg: f64) {
    let run = gonio::analysis::joint_accuracy::recording_run(rec, Algorithm::Gonio, "flexion").unwrap();
    let samples: Vec<(f64, f64, bool)> = run.samples.iter().map(|j| (j.t, j.angle_deg, j.trusted())).collect();
    let a = flexion(&samples, Hysteresis::default()).unwrap();
    // The truth: each repetition's peak, relative to the start pose.
    let truth: Vec<(f64, f64, f64)> = rec
        .meta
        .repetitions
        .iter()
        .map(|r| {
            let peak = rec
                .truth
                .iter()
                .filter(|x| x.t >= r.start_s && x.t <= r.end_s)
                .map(|x| x.flexion_rel_deg)
                .fold(f64::MIN, f64::max);
            (r.start_s, r.end_s, peak)
        })
        .collect();
    // Only trusted values count: a repetition is to be found if its angles
    // were trusted (nine in ten of its samples; the first repetition, from
    // which the method learns, seldom is).
    let trusted_share = |s: f64, e: f64| {
        let inside: Vec<_> = samples.iter().filter(|x| x.0 >= s && x.0 <= e).collect();
        inside.iter().filter(|x| x.2).count() as f64 / inside.len().max(1) as f64
    };
    let expected: Vec<_> = truth.iter().filter(|r| trusted_share(r.0, r.1) >= 0.9).collect();
    assert!(expected.len() >= 3, "{label}: {} trusted repetitions", expected.len());
    // Each repetition found is one the subject made, none found twice ...
    let mut matched = vec![0; truth.len()];
    for found in &a.repetitions {
        let i = truth.iter().position(|r| found.peak_t >= r.0 && found.peak_t <= r.1);
        let Some(i) = i else { panic!("{label}: {found:?} is no repetition the subject made") };
        matched[i] += 1;
        assert!(
            (found.peak_deg - truth[i].2).abs() < peak_tol_deg,
            "{label}: peak {:.1}° vs {:.1}°",
            found.peak_deg,
            truth[i].2
        );
        // The peak is the highest trusted value of its repetition.
        let top = samples.iter().filter(|x| x.2 && x.0 >= found.start_t && x.0 <= found.end_t).map(|x| x.1);
        assert_eq!(top.fold(f64::MIN, f64::max), found.peak_deg);
    }
    assert!(matched.iter().all(|&m| m <= 1), "{label}: counted twice: {matched:?}");
    // ... and every one whose angles were trusted is found.
    for r in expected {
        let i = truth.iter().position(|x| x.0 == r.0).unwrap_or_default();
        assert_eq!(matched[i], 1, "{label}: the repetition {r:?} was not found");
    }
}

#[test]
fn the_protocols_repetitions_are_found_once_each() {
    let rec = record(3, Scenario { reps: 5, ..Scenario::default() }, HostSetup::default()).unwrap();
    check(&rec, "protocol", 3.0);
}

#[test]
fn free_movement_at_another_rate_and_elevation() {
    // Seeds of the widened cohort with free movement (each repetition its
    // own range, speed and pause).
    for seed in [1u64, 3, 7] {
        let sc = wide_scenario(seed);
        assert!(sc.free_movement, "seed {seed}");
        let rate = wide_rate(seed);
        let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
        check(&record(seed, sc, host).unwrap(), &format!("wide {seed}"), 5.0);
    }
}

/// A simulated pronation–supination test (`pronation_scenario`): each
/// turn into pronation and into supination the subject made with trusted
/// angles is found once, its peak within the angle's own error of the truth
/// (relative to the thumb-up pose the method zeroed at) — 2° plus the share
/// of the turn the board on the hand misses (the simulator's strap lets it
/// lag the radius by up to 7 %) — and the session's maxima too.
fn check_pronation(seed: u64) {
    let tol = |truth: f64| 2.0 + 0.07 * truth.abs();
    use gonio::analysis::assessment::pronation;
    use gonio::analysis::joint_accuracy::pronation_truth;
    let sc = gonio::sim::arm::pronation_scenario(seed);
    let rate = wide_rate(seed);
    let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
    let rec = record(seed, sc, host).unwrap();
    let run = gonio::analysis::joint_accuracy::recording_run(&rec, Algorithm::Gonio, "pronation").unwrap();
    let truth = pronation_truth(&rec, run.status["zero_at_s"].as_f64());
    let samples: Vec<(f64, f64, bool)> = run.samples.iter().map(|j| (j.t, j.angle_deg, j.trusted())).collect();
    let a = pronation(&samples, Hysteresis::default()).unwrap();
    let trusted_share = |s: f64, e: f64| {
        let inside: Vec<_> = samples.iter().filter(|x| x.0 >= s && x.0 <= e).collect();
        inside.iter().filter(|x| x.2).count() as f64 / inside.len().max(1) as f64
    };
    // Each repetition: a turn into pronation (its first part), then one
    // into supination. Their true peaks:
    let peaks = |r: &gonio::sim::arm::Repetition, sup: bool| {
        let mid = r.start_s + r.flex_fraction * (r.end_s - r.start_s);
        let (s, e) = if sup { (mid, r.end_s) } else { (r.start_s, mid) };
        let v = samples.iter().filter(|x| x.0 >= s && x.0 <= e).filter_map(|x| truth(x.0));
        let peak = if sup { -v.fold(f64::MAX, f64::min) } else { v.fold(f64::MIN, f64::max) };
        (s, e, peak)
    };
    for (sup, found) in [(false, &a.pronations), (true, &a.supinations)] {
        let what = if sup { "supination" } else { "pronation" };
        let truth: Vec<_> = rec.meta.repetitions.iter().map(|r| peaks(r, sup)).collect();
        let mut matched = vec![0; truth.len()];
        for f in found.iter() {
            let i = truth.iter().position(|r| f.peak_t >= r.0 && f.peak_t <= r.1);
            let Some(i) = i else { panic!("seed {seed}: {what} {f:?} is no turn the subject made") };
            matched[i] += 1;
            eprintln!("seed {seed}: {what} found {:.1}°, truth {:.1}°", f.peak_deg, truth[i].2);
            assert!(
                (f.peak_deg - truth[i].2).abs() < tol(truth[i].2),
                "seed {seed}: {what} {:.1}° vs {:.1}°",
                f.peak_deg,
                truth[i].2
            );
        }
        assert!(matched.iter().all(|&m| m <= 1), "seed {seed}: {what} counted twice: {matched:?}");
        // Free movement makes turns of any size: those within the angle's
        // error of the smallest that counts (20°) may or may not.
        let expected: Vec<_> =
            (0..truth.len()).filter(|&i| trusted_share(truth[i].0, truth[i].1) >= 0.9 && truth[i].2 >= 30.0).collect();
        assert!(!expected.is_empty(), "seed {seed}: no {what} with trusted angles");
        for i in expected {
            assert_eq!(matched[i], 1, "seed {seed}: the {what} {:?} was not found", truth[i]);
        }
    }
    // The maxima are the highest turns found (each checked above).
    let top =
        |reps: &[gonio::analysis::assessment::Repetition]| reps.iter().map(|r| r.peak_deg).fold(f64::MIN, f64::max);
    assert_eq!(a.max_pronation_deg, top(&a.pronations), "seed {seed}");
    assert_eq!(a.max_supination_deg, top(&a.supinations), "seed {seed}");
    assert_eq!(a.arc_deg, a.max_pronation_deg + a.max_supination_deg);
}

#[test]
fn a_pronation_test_s_turns_are_found_once_each_with_their_peaks() {
    // Seeds 1, 2, 6 of the pronation tune split (protocol movement); 5
    // and 10 (free movement: each turn its own range and speed).
    for seed in [1u64, 2, 5, 6, 10] {
        check_pronation(seed);
    }
}
