//! Soak of the time base: two stations' virtual devices whose clocks are
//! off by −2 %, −0.5 %, +0.5 % and +2 % (what the Apollo3's uncalibrated
//! oscillators can be), recorded four times over ≈ 5 minutes, with a replug
//! and a reboot in between. Every stored stream is held against the
//! simulated truth: its lag (stored host time − true time) must stay the
//! same from the first recording to the last, and the streams of one
//! session must agree to within half a sample period at 104 Hz.
//! With the old lower-envelope offset a 2 % clock fell 1.2 s behind per
//! minute. The hours-long version is `cargo run --release -p gonio-bench
//! --bin soak -- HOURS`.

use std::time::Duration;

use gonio::records::store::Stream;
use gonio::sim::arm::Scenario;
use gonio::sim::pty::{RigClocks, VirtualRig};
use gonio::sim::timing::{lag, stream_values, TruthStream};
use serde_json::json;

mod common;

use common::{call, connect_rig, server, start_recording, wait_streaming, Server};

/// Half a sample period at 104 Hz.
const MAX_PAIR_LAG_S: f64 = 0.005;

/// Each stored stream's lag behind the truth. The search evaluates the
/// arm's kinematics some 50 000 times per stream, 20–45 s of CPU in a debug
/// build: it runs on a blocking thread, because the servers under test
/// share this runtime's two workers. Run on them, it held the other
/// station's requests past the API's 30 s limit (CI's 408s on start and
/// stop, and its PostgreSQL pool timing out).
async fn session_lags(s: &Server, rig: &VirtualRig, id: i64) -> Vec<f64> {
    let rig_start = s.clock.at(rig.truth().started);
    let mut lags = Vec::new();
    for stream in TruthStream::ALL {
        let records = s.store.read_stream(id, stream.stored()).await.unwrap();
        let values = stream_values(&records);
        assert!(values.len() > 1000, "session {id}: {} samples of {}", values.len(), stream.name());
        let truth = rig.truth();
        let l = tokio::task::spawn_blocking(move || lag(&truth, stream, &values, rig_start, 0.3))
            .await
            .unwrap()
            .unwrap_or_else(|| panic!("session {id}: {} does not follow the truth at any lag", stream.name()));
        lags.push(l.lag_s);
    }
    lags
}

async fn station(tag: &str, seed: u64, clocks: RigClocks) -> Vec<Vec<f64>> {
    let tmp = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start_with_clocks(&tmp.path().join("dev"), seed, Scenario::default(), clocks).unwrap();
    let s = server(&tmp.path().join("gonio.db")).await;
    connect_rig(&s, &rig).await;
    // A relative calibration while the arm moves is refused, and leaves the
    // encoder as it was (it used to be zeroed all the same, at whatever
    // angle the arm had then).
    let truth = rig.truth();
    let into_loop = truth.now().rem_euclid(truth.loop_s());
    tokio::time::sleep(Duration::from_secs_f64((16.0 - into_loop).rem_euclid(truth.loop_s()))).await;
    let (st, v) =
        call(&s, "POST", "/api/stations/1/acquisition/relative-calibration", Some(json!({ "seconds": 2 }))).await;
    assert!(st.is_client_error(), "{st} {v}");
    assert!(v.to_string().contains("moved"), "{v}");
    let mut all = Vec::new();
    for k in 0..4 {
        match k {
            // A replug: the forearm board powers up afresh, its clock at 0.
            2 => {
                rig.forearm.unplug();
                tokio::time::sleep(Duration::from_millis(1500)).await;
                rig.forearm.replug();
                wait_streaming(&s, 3).await;
            }
            // A reboot of the upper-arm board: its clock restarts too.
            3 => {
                rig.upper.reboot();
                tokio::time::sleep(Duration::from_millis(500)).await;
                wait_streaming(&s, 3).await;
            }
            _ => {}
        }
        // Time for the clocks to drift apart between recordings.
        tokio::time::sleep(Duration::from_secs(if k == 0 { 5 } else { 15 })).await;
        let id = start_recording(&s, json!({ "notes": format!("soak {tag} {k}") })).await;
        tokio::time::sleep(Duration::from_secs(25)).await;
        let (st, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
        assert!(st.is_success(), "{v}");
        let lags = session_lags(&s, &rig, id).await;
        if k == 0 {
            // Never zeroed: the encoder reads the shaft's own angle.
            let rig_start = s.clock.at(truth.started);
            let enc = stream_values(&s.store.read_stream(id, Stream::Encoder).await.unwrap());
            let mut off: Vec<f64> =
                enc.iter().map(|&(t, a)| (a - truth.encoder_deg(t - rig_start - lags[2])).abs()).collect();
            off.sort_by(f64::total_cmp);
            assert!(off[off.len() / 2] < 0.5, "{tag}: the encoder reads {:.1}° off the shaft", off[off.len() / 2]);
        }
        eprintln!(
            "{tag} recording {k} (uptime {:.0} s): lag upper {:+.2} ms, forearm {:+.2} ms, encoder {:+.2} ms",
            s.clock.now(),
            lags[0] * 1e3,
            lags[1] * 1e3,
            lags[2] * 1e3
        );
        all.push(lags);
    }
    all
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streams_stay_aligned_with_clocks_two_percent_off() {
    let ppm = |u: f64, f: f64, e: f64| RigClocks { upper_ppm: Some(u), forearm_ppm: Some(f), encoder_ppm: Some(e) };
    let (a, b) = tokio::join!(
        station("A", 41, ppm(-20_000.0, 20_000.0, -5_000.0)),
        station("B", 42, ppm(5_000.0, -5_000.0, 20_000.0)),
    );
    for (tag, runs) in [("A", a), ("B", b)] {
        for (k, lags) in runs.iter().enumerate() {
            for i in 0..3 {
                for j in i + 1..3 {
                    let d = (lags[i] - lags[j]).abs();
                    assert!(d <= MAX_PAIR_LAG_S, "{tag} recording {k}: streams {i} and {j} {:.2} ms apart", d * 1e3);
                }
                // The same lag at every uptime, across the replug and the
                // reboot: the time base does not wander.
                let d = (lags[i] - runs[0][i]).abs();
                assert!(d <= MAX_PAIR_LAG_S, "{tag} recording {k}: stream {i} moved {:.2} ms since the first", d * 1e3);
                // And it is the link's latency, not more.
                assert!(lags[i].abs() < 0.010, "{tag} recording {k}: stream {i} {:.2} ms off", lags[i] * 1e3);
            }
        }
    }
}
