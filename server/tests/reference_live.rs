//! The live relative calibration asked for while the arm moves (issue 17,
//! item 3): refused by default, as the thesis' protocol has it; told to
//! wait, it takes the first still second and zeroes the encoder there;
//! told to take a functional pose, it takes the moment the arm moved least
//! and leaves the encoder be, since the arm is no longer in that pose.

use std::time::Duration;

use axum::http::StatusCode;
use gonio::sim::arm::{Scenario, Segment};
use gonio::sim::pty::{RigTruth, VirtualRig};
use serde_json::json;

mod common;

use common::{call, connect_rig, server};

/// Whether the forearm turns faster than 6 °/s at rig time `t` (what the
/// hub's stillness check counts as moving is 5.7 °/s).
fn moving(truth: &RigTruth, t: f64) -> bool {
    truth.gyro_norm_dps(Segment::Forearm, t) > 6.0
}

/// Sleeps until the arm moves for most of the next `ahead_s` (each
/// repetition turns back through 0 °/s, so not all of it).
async fn until_moving_for(truth: &RigTruth, ahead_s: f64) {
    let now = truth.now() + 0.3;
    let steps = (ahead_s / 0.05) as usize;
    let from = (0..(truth.loop_s() / 0.05) as usize)
        .map(|k| now + k as f64 * 0.05)
        .find(|&t| (0..=steps).filter(|&i| moving(truth, t + i as f64 * 0.05)).count() * 10 >= steps * 8)
        .expect("the scenario has a movement that long");
    tokio::time::sleep(Duration::from_secs_f64(from - truth.now())).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_asked_while_the_arm_moves_waits_for_stillness_or_takes_a_functional_pose() {
    let tmp = tempfile::tempdir().unwrap();
    // Blocks of 3 repetitions at 60 °/s with 4 s rests between them.
    let scenario = Scenario {
        rest_start_s: 3.0,
        reps: 3,
        velocities_dps: vec![60.0, 60.0],
        rest_after_block_s: 4.0,
        ..Scenario::default()
    };
    let rig = VirtualRig::start(&tmp.path().join("dev"), 21, scenario).unwrap();
    let truth = rig.truth();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    let url = "/api/stations/1/acquisition/relative-calibration";

    // A wrong choice is refused before anything is collected.
    let (st, v) = call(&s, "POST", url, Some(json!({ "seconds": 1, "if_moving": "later" }))).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{v}");

    // By default, the arm moving is refused, and the reply says what else
    // can be asked.
    until_moving_for(&truth, 2.0).await;
    let (st, v) = call(&s, "POST", url, Some(json!({ "seconds": 1 }))).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert!(v["error"].as_str().unwrap().contains("moved"), "{v}");

    // Told to wait: the first still second, with the arm in that pose when
    // the reply comes (the encoder is zeroed in it).
    until_moving_for(&truth, 2.0).await;
    let asked = truth.now();
    let (st, v) = call(&s, "POST", url, Some(json!({ "seconds": 1, "if_moving": "wait" }))).await;
    let answered = truth.now();
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["pose"]["kind"], "later_still", "{v}");
    assert_eq!(v["encoder_zeroed"], true, "{v}");
    let at_s = v["pose"]["at_s"].as_f64().unwrap();
    assert!(at_s >= 1.0 && at_s < answered - asked, "taken after the period asked for: {v}");
    // The second before the reply was still, as the hub's stillness check
    // has it: its last half all of it, a tenth of it or so of the
    // movement's end before.
    let moving_share = |from: f64, to: f64| {
        let n = ((to - from) / 0.01) as usize;
        (0..n).filter(|&k| moving(&truth, from + k as f64 * 0.01)).count() as f64 / n as f64
    };
    let (last_half, last_second) = (moving_share(answered - 0.5, answered), moving_share(answered - 1.0, answered));
    assert!(
        last_half == 0.0 && last_second < 0.2,
        "taken {at_s:.1} s in, but the arm moved for {:.0} % of the last second before the reply: {v}",
        last_second * 100.0
    );

    // Told to take a functional pose: the moment the arm moved least in
    // the period, its zero; the encoder is left be.
    until_moving_for(&truth, 2.5).await;
    let (st, v) = call(&s, "POST", url, Some(json!({ "seconds": 2, "if_moving": "functional" }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["pose"]["kind"], "functional", "{v}");
    assert_eq!(v["encoder_zeroed"], false, "{v}");
    let at_s = v["pose"]["at_s"].as_f64().unwrap();
    assert!((0.0..2.0).contains(&at_s), "{v}");
    assert!(v["pose"]["turning_deg_s"].as_f64().unwrap() > 0.0, "{v}");

    drop(rig);
}

/// The dashboard's default, 30 s still, is answered (it was 408 at 30 s,
/// the API's bound for an answer, while the hub took the pose all the same).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_longer_than_the_api_s_answer_bound_is_answered() {
    let tmp = tempfile::tempdir().unwrap();
    let rig =
        VirtualRig::start(&tmp.path().join("dev"), 22, Scenario { rest_start_s: 60.0, ..Scenario::default() }).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    let url = "/api/stations/1/acquisition/relative-calibration";
    let (st, v) = call(&s, "POST", url, Some(json!({ "seconds": 31 }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["pose"]["kind"], "start", "{v}");
    drop(rig);
}
