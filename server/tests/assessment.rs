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
