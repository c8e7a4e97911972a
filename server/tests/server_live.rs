//! The server in-process against virtual devices on pseudo-terminals:
//! connect, calibrate, measure the rate, relative calibration, record while
//! a real WebSocket client watches, stop, and find every sample in SQLite;
//! then unplug/replug and line noise in the middle of a session.

use std::sync::atomic::Ordering;
use std::time::Duration;

use axum::http::StatusCode;
use futures_util::StreamExt;
use gonio::records::store::Record;
use gonio::records::store::Stream;
use gonio::sim::arm::Scenario;
use gonio::sim::pty::{LineFaults, VirtualRig};
use serde_json::{json, Value};

mod common;

use common::{call, connect_rig, port_of, server, start_recording, wait_streaming};

fn imu_seqs(records: &[Record]) -> Vec<u32> {
    records.iter().filter_map(|r| if let Record::Imu(i) = r { Some(i.seq) } else { None }).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_whole_session_over_real_ports_and_a_real_websocket() {
    let tmp = tempfile::tempdir().unwrap();
    // The subject rests for the first 40 s: calibrations happen then.
    let rig =
        VirtualRig::start(&tmp.path().join("dev"), 11, Scenario { rest_start_s: 40.0, ..Scenario::default() }).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    let (st, v) = call(&s, "GET", "/api/health", None).await;
    assert_eq!((st, v["status"].as_str()), (StatusCode::OK, Some("ok")));
    let devices = connect_rig(&s, &rig).await;
    let upper = port_of(&devices, "upper_arm");

    // Gyroscope calibration of one board, with its result.
    let (st, v) =
        call(&s, "POST", "/api/stations/1/devices/gyro-calibration", Some(json!({ "port": upper, "samples": 200 })))
            .await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["status"], "ok", "{v}");
    wait_streaming(&s, 3).await;

    // Sampling frequency: 2 s of timestamps → real rate per board.
    let (st, v) = call(&s, "POST", "/api/stations/1/acquisition/frequency", Some(json!({ "seconds": 2 }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    for b in v["boards"].as_array().unwrap() {
        let r = b["rate_hz"].as_f64().unwrap_or_else(|| panic!("{v}"));
        assert!((r / 104.0 - 1.0).abs() < 0.016, "{b}");
    }

    // Relative calibration over a still period; a recording asked for
    // meanwhile is refused, and says why.
    let ((st, v), (start_st, start_v)) = tokio::join!(
        call(&s, "POST", "/api/stations/1/acquisition/relative-calibration", Some(json!({ "seconds": 3 }))),
        async {
            tokio::time::sleep(Duration::from_millis(500)).await;
            call(&s, "POST", "/api/stations/1/acquisition/start", Some(json!({}))).await
        }
    );
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(start_st, StatusCode::CONFLICT, "{start_v}");
    assert!(start_v["error"].as_str().unwrap().contains("relative calibration is running"), "{start_v}");
    assert!(v["offset_deg"].as_f64().is_some());

    // A real WebSocket client watches while we record.
    let mut ws = common::live(&s).await;
    let session = start_recording(&s, json!({ "notes": "integration test" })).await;
    let mut joints_recorded = 0usize;
    let mut encoder_msgs = 0usize;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(4);
    while let Ok(Some(Ok(m))) = tokio::time::timeout_at(deadline, ws.next()).await {
        let Ok(text) = m.into_text() else { continue };
        let v: Value = serde_json::from_str(&text).unwrap();
        match v["type"].as_str() {
            Some("joint") => {
                assert!(v["angle_deg"].is_number() && v["euler_deg"].as_array().unwrap().len() == 3, "{v}");
                if v["recording"] == true {
                    joints_recorded += 1;
                }
            }
            Some("encoder") => encoder_msgs += 1,
            _ => {}
        }
    }
    let (st, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["status"], "completed");
    assert!(joints_recorded > 300, "{joints_recorded} joint messages while recording");
    assert!(encoder_msgs > 600);

    // Every sample is in the database, in order, none missing.
    for stream in Stream::BOARDS {
        let recs = s.store.read_stream(session, stream).await.unwrap();
        let seqs = imu_seqs(&recs);
        assert!(seqs.len() > 380, "{stream}: {} samples", seqs.len());
        assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{stream}: a sample is missing");
    }
    let joints = s.store.read_stream(session, Stream::Joint).await.unwrap();
    // The WebSocket saw (almost) what was recorded: the client connected
    // before Start and read until just before Stop.
    assert!(
        joints.len() >= joints_recorded && joints.len() <= joints_recorded + 60,
        "{} vs {joints_recorded}",
        joints.len()
    );
    assert!(s.store.read_stream(session, Stream::Encoder).await.unwrap().len() > 600);

    // Offline re-processing from the raw samples, with the boards' own code
    // and the stored method state, gives back exactly the live angles. The
    // board that restarted first sent samples before the other: its filter
    // ran on them, the joint pipeline did not, and the state says how many.
    let state: Value = serde_json::from_str(&s.store.method_state(session).await.unwrap()).unwrap();
    let skipped = state["skip_samples"]["upper"].as_u64().unwrap() + state["skip_samples"]["forearm"].as_u64().unwrap();
    assert!(skipped >= 1, "{state}");
    let offline = gonio::analysis::validation::reprocess_session(&s.store, session, None).await.unwrap();
    let live: Vec<_> = joints.iter().filter_map(|r| if let Record::Joint(j) = r { Some(*j) } else { None }).collect();
    assert_eq!(offline.len(), live.len(), "offline {} vs live {}", offline.len(), live.len());
    for (o, l) in offline.iter().zip(&live) {
        assert_eq!(o.t.to_bits(), l.t.to_bits());
        assert_eq!((o.angle_deg as f32).to_bits(), l.angle_deg.to_bits(), "t {}", l.t);
        assert_eq!(o.euler_deg.map(|v| (v as f32).to_bits()), l.euler_deg.map(f32::to_bits));
        assert_eq!(o.flags, l.flags);
    }
    // Another algorithm on the same raw data: other numbers, same length.
    let other = gonio::analysis::validation::reprocess_session(
        &s.store,
        session,
        Some(gonio_firmware::fusion::Algorithm::Madgwick),
    )
    .await
    .unwrap();
    assert_eq!(other.len(), live.len());
    drop(rig);
}

/// A board whose gyroscopes are calibrated while the rate is measured
/// restarts its clock within the window: its rate is measured from the
/// restart on, not lost (before, the span across the restart was negative
/// and the board's rate came back null).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_board_restarted_while_the_rate_is_measured_still_has_a_rate() {
    let tmp = tempfile::tempdir().unwrap();
    let rig =
        VirtualRig::start(&tmp.path().join("dev"), 12, Scenario { rest_start_s: 40.0, ..Scenario::default() }).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    let devices = connect_rig(&s, &rig).await;
    let upper = port_of(&devices, "upper_arm");
    wait_streaming(&s, 3).await;
    let ((st, v), (cal_st, cal_v)) =
        tokio::join!(call(&s, "POST", "/api/stations/1/acquisition/frequency", Some(json!({ "seconds": 5 }))), async {
            tokio::time::sleep(Duration::from_millis(500)).await;
            call(&s, "POST", "/api/stations/1/devices/gyro-calibration", Some(json!({ "port": upper, "samples": 100 })))
                .await
        });
    assert_eq!(cal_st, StatusCode::OK, "{cal_v}");
    assert_eq!(st, StatusCode::OK, "{v}");
    for b in v["boards"].as_array().unwrap() {
        let r = b["rate_hz"].as_f64().unwrap_or_else(|| panic!("no rate: {v}"));
        assert!((r / 104.0 - 1.0).abs() < 0.016, "{b}");
    }
    drop(rig);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unplug_replug_and_line_noise_mark_the_session_without_ending_it() {
    let tmp = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start(&tmp.path().join("dev"), 12, Scenario::default()).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    // The forearm board's gyroscopes calibrated (the subject rests for the
    // first 10 s): a replugged board powers up without it, and the server
    // gives it back — else the live angles after the replug would come from
    // uncalibrated gyroscopes and no longer equal their re-processing below
    // (which uses the calibration stored at Start).
    let (_, v) = call(&s, "GET", "/api/stations/1/devices", None).await;
    let port = v["devices"].as_array().unwrap().iter().find(|d| d["role"] == "forearm").unwrap()["port"].clone();
    let (code, cal) =
        call(&s, "POST", "/api/stations/1/devices/gyro-calibration", Some(json!({ "port": port, "samples": 100 })))
            .await;
    assert_eq!((code.as_u16(), cal["status"].as_str()), (200, Some("ok")), "{cal}");
    assert!(cal["bias_rad_s"].as_array().unwrap().iter().any(|b| b.as_f64().unwrap() != 0.0), "{cal}");
    wait_streaming(&s, 3).await;
    let session = start_recording(&s, json!({})).await;
    // Calibration cannot be reset under a recording.
    let (code, v) = call(&s, "POST", "/api/stations/1/acquisition/reset-calibration", None).await;
    assert_eq!(code.as_u16(), 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("stop it first"), "{v}");
    tokio::time::sleep(Duration::from_secs(1)).await;

    // Unplugged for a second, then back: the server reconnects by itself.
    rig.forearm.unplug();
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let (_, v) = call(&s, "GET", "/api/stations/1/devices", None).await;
    let fore = v["devices"].as_array().unwrap().iter().find(|d| d["role"] == "forearm").cloned().unwrap();
    assert_eq!(fore["state"], "unplugged", "{fore}");
    rig.forearm.replug();
    wait_streaming(&s, 3).await;

    let replugged_at = s.clock.now();
    // Bit flips on the upper arm's line for a second.
    let noise_from = s.clock.now();
    rig.upper.set_faults(LineFaults { flip_prob: 0.001, ..LineFaults::default() });
    tokio::time::sleep(Duration::from_secs(1)).await;
    rig.upper.set_faults(LineFaults::default());
    tokio::time::sleep(Duration::from_millis(500)).await;
    let flipped = rig.upper.counters().flipped.load(Ordering::Relaxed);
    let (_, v) = call(&s, "GET", "/api/stations/1/devices", None).await;
    let up = v["devices"].as_array().unwrap().iter().find(|d| d["role"] == "upper_arm").cloned().unwrap();
    assert!(flipped > 0 && up["frame_errors"].as_u64().unwrap() > 0, "{flipped} flips, status {up}");

    let (_, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(v["status"], "completed", "a fault marks the session, it does not end it: {v}");
    // After it, a reset forgets the gyroscope calibration (the reference
    // pose's reset is in the browser test, which sets one).
    let (code, v) = call(&s, "POST", "/api/stations/1/acquisition/reset-calibration", None).await;
    assert_eq!(code.as_u16(), 200, "{v}");
    // (The status the API reads is the hub's, refreshed twice a second.)
    let mut fore = Value::Null;
    for _ in 0..30 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let (_, v) = call(&s, "GET", "/api/stations/1/devices", None).await;
        fore = v["devices"].as_array().unwrap().iter().find(|d| d["role"] == "forearm").cloned().unwrap();
        if fore["gyro_calibration"].is_null() {
            break;
        }
    }
    assert!(fore["gyro_calibration"].is_null(), "{fore}");
    let faults =
        common::query_strings(&s.store, "SELECT faults FROM sessions WHERE id = $1", Some(session)).await.remove(0);
    assert!(faults.contains("unplugged"), "{faults}");
    // Samples from before the unplug and after the replug are stored.
    let fore = s.store.read_stream(session, Stream::Forearm).await.unwrap();
    let t: Vec<f64> = fore.iter().map(|r| r.t()).collect();
    let gap = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(gap > 0.8, "the unplugged second shows as a gap ({gap} s)");
    assert!(fore.len() > 200);
    // Every upper sample that survived the noise is intact and in order.
    let seqs = imu_seqs(&s.store.read_stream(session, Stream::Upper).await.unwrap());
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    // Re-processing goes through the same per-board stage as the live
    // pipeline: the forearm's filter restarted at the replug (the replay
    // restarts there too) and its heading was carried across the gap (so
    // is the replay's), and the angles come out the same, bit for bit, up
    // to the line noise (the board's filter ran on the frames the noise
    // then destroyed; a replay cannot).
    let live: Vec<_> = s
        .store
        .read_stream(session, Stream::Joint)
        .await
        .unwrap()
        .into_iter()
        .filter_map(|r| if let Record::Joint(j) = r { Some(j) } else { None })
        .collect();
    let offline = gonio::analysis::validation::reprocess_session(&s.store, session, None).await.unwrap();
    assert_eq!(offline.len(), live.len(), "offline {} vs live {}", offline.len(), live.len());
    let exact = live.iter().take_while(|j| j.t < noise_from).count();
    let after_replug = live[..exact].iter().filter(|j| j.t > replugged_at - 1.0).count();
    assert!(after_replug > 100, "{after_replug} joint angles between the replug and the noise");
    for (k, (o, l)) in offline.iter().zip(&live).take(exact).enumerate() {
        assert_eq!(o.t.to_bits(), l.t.to_bits(), "joint {k}");
        assert_eq!((o.angle_deg as f32).to_bits(), l.angle_deg.to_bits(), "joint {k} at {}", l.t);
        assert_eq!(o.flags, l.flags, "joint {k}");
    }
    drop(rig);
}

/// An exercise recorded live: the counter the WebSocket shows each angle
/// with is the one stored at Stop, and re-running it over the stored
/// angles gives the same counts.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_exercise_is_counted_live_and_stored_with_the_session() {
    let tmp = tempfile::tempdir().unwrap();
    let rig =
        VirtualRig::start(&tmp.path().join("dev"), 13, Scenario { rest_start_s: 5.0, ..Scenario::default() }).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    let (st, v) =
        call(&s, "POST", "/api/stations/1/acquisition/relative-calibration", Some(json!({ "seconds": 2 }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let target = json!({ "target_deg": 60.0, "band_deg": 5.0, "hold_s": 0.3, "goal_reps": 3 });
    let (st, e) = call(
        &s,
        "POST",
        "/api/stations/1/acquisition/start",
        Some(json!({ "exercise": { "target_deg": 60.0, "band_deg": 0.0 } })),
    )
    .await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "a band of 0° is refused: {e}");
    let mut ws = common::live(&s).await;
    let session = start_recording(&s, json!({ "exercise": target })).await;
    let (mut seen, mut events, mut live_reps) = (0u64, Vec::new(), Vec::new());
    let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
    while seen < 2 || live_reps.is_empty() {
        let Ok(Some(Ok(m))) = tokio::time::timeout_at(deadline, ws.next()).await else { break };
        let Ok(text) = m.into_text() else { continue };
        let v: Value = serde_json::from_str(&text).unwrap();
        if v["type"] == "repetition" {
            live_reps.push(v["repetition"].clone());
            assert_eq!(v["number"].as_u64(), Some(live_reps.len() as u64), "{v}");
            continue;
        }
        if v["type"] != "joint" || v["recording"] != true {
            continue;
        }
        let ex = &v["exercise"];
        let reps = ex["repetitions"].as_u64().unwrap_or_else(|| panic!("no exercise state: {v}"));
        assert!(reps >= seen, "the count never goes back: {reps} after {seen}");
        seen = reps;
        if let Some(e) = ex["event"].as_str() {
            events.push(e.to_string());
        }
    }
    let (_, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(v["status"], "completed", "{v}");
    assert!(seen >= 2, "two repetitions above 55° within a minute of a 37 °/s exercise: {seen}, events {events:?}");
    assert!(events.iter().filter(|e| *e == "repetition").count() as u64 == seen, "one cue per repetition: {events:?}");
    let (_, x) = call(&s, "GET", &format!("/api/sessions/{session}"), None).await;
    let stored = &x["exercise"];
    assert_eq!(stored["target"]["target_deg"], 60.0, "{x}");
    let stored_reps = stored["repetitions"].as_u64().unwrap();
    assert!(stored_reps >= seen, "{stored} after {seen} seen");
    // The repetitions the live view was told of are the stored session's
    // assessment's, as found (it may add the last, completed at the end).
    let (st, a) = call(&s, "GET", &format!("/api/sessions/{session}/assessment"), None).await;
    assert_eq!(st, StatusCode::OK, "{a}");
    let stored_found = a["repetitions"].as_array().unwrap();
    assert!(!live_reps.is_empty() && live_reps.len() <= stored_found.len(), "{live_reps:?} vs {a}");
    for (l, r) in live_reps.iter().zip(stored_found) {
        assert_eq!(l, r, "live and stored repetitions differ");
    }
    // The same counter over the stored angles: the same counts.
    let joint = gonio::records::summary::joint_angles(&s.store, session).await.unwrap();
    let t: gonio::records::store::clinical::Target = serde_json::from_value(target).unwrap();
    let again = gonio::analysis::assessment::exercise::Counter::over(t, &joint);
    assert_eq!(
        (u64::from(again.repetitions), u64::from(again.attempts_not_held)),
        (stored_reps, stored["attempts_not_held"].as_u64().unwrap())
    );
    drop(rig);
}
