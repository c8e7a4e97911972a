//! A board unplugged and plugged back in mid-session, on simulated
//! sessions (the server's pipeline, offline): the angle it shows as trusted
//! after the replug is as right as it was before, or it is not trusted.
//! The sweep behind these figures is `cargo run --release -p gonio-bench
//! --bin joints -- replug 0 3 5 8 13` (docs/accuracy.md).

use gonio::analysis::joint_accuracy::{recording_run_as, worst_trusted_after};
use gonio::analysis::validation::{How, Replug};
use gonio::sim::arm::{wide_rate, wide_scenario, Scenario};
use gonio::sim::record::{record, HostSetup, Recording};
use gonio_firmware::fusion::Algorithm;

/// One replug's outcome: when, the worst trusted error after it, how soon
/// trusted again, and the method's status at the end.
struct Outcome {
    at: f64,
    worst: f64,
    again: Option<f64>,
    status: serde_json::Value,
}

/// Replugs the forearm board for 1.5 s at each of `at`: the worst trusted
/// error after each, when trusted again, and what the method said of
/// itself at the end; and the worst without a replug.
fn sweep(rec: &Recording, at: &[f64]) -> (Vec<Outcome>, f64) {
    let plain = recording_run_as(rec, Algorithm::Gonio, "flexion", Default::default()).unwrap();
    let plain_worst = worst_trusted_after(rec, &plain.samples, at[0]);
    let out = at
        .iter()
        .map(|&at| {
            let r = Replug { at_s: at, gap_s: 1.5 };
            let run = recording_run_as(rec, Algorithm::Gonio, "flexion", How::replugged(r)).unwrap();
            let back = at + r.gap_s;
            let again = run.samples.iter().find(|j| j.t >= back && j.trusted()).map(|j| j.t - back);
            Outcome { at, worst: worst_trusted_after(rec, &run.samples, back), again, status: run.status }
        })
        .collect();
    (out, plain_worst)
}

#[test]
fn after_a_replug_a_horizontal_axis_is_trusted_again_and_right() {
    // `gonio serve --simulate`'s subject (the thesis' protocol, the arm at
    // the side: the flexion axis horizontal), replugged in slow and fast
    // movement. The fast block's 1.5 s gap hides up to 75°: before the fit
    // had to serve its probation untrusted, one rejoin was trusted 35° off.
    let rec = record(1, Scenario::default(), HostSetup::default()).unwrap();
    let (runs, plain) = sweep(&rec, &[40.0, 70.0, 94.0, 100.0]);
    for Outcome { at, worst, again, status } in runs {
        assert!(worst <= plain.max(2.0) + 1.0, "replug at {at} s: trusted {worst:.1}° off (without: {plain:.1}°)");
        let again = again.unwrap_or_else(|| panic!("replug at {at} s: never trusted again"));
        assert!(again < 40.0, "replug at {at} s: trusted again only after {again:.1} s");
        assert!(status["after_restart"].is_null(), "replug at {at} s: the restart is behind it: {status}");
    }
}

#[test]
fn after_a_replug_that_hid_movement_a_vertical_axis_is_not_trusted() {
    // Seed 8 of the widened cohort: the flexion axis ~0.8 vertical, where a
    // restarted board's heading error moves the angle by a constant no
    // check can see. Before the rejoin's heading term, these replugs were
    // trusted 20–35° off for the rest of the session.
    let seed = 8;
    let rate = wide_rate(seed);
    let host = HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() };
    let rec = record(seed, wide_scenario(seed), host).unwrap();
    let (runs, plain) = sweep(&rec, &[26.0, 35.0, 50.0]);
    for Outcome { at, worst, status, .. } in runs {
        assert!(worst <= plain.max(2.0) + 1.0, "replug at {at} s: trusted {worst:.1}° off (without: {plain:.1}°)");
        // And it says so: the dashboard asks for a new reference pose.
        assert_eq!(status["after_restart"], "unrecoverable", "replug at {at} s: {status}");
    }
}
