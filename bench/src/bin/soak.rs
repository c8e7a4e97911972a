//! Soak of the time base: one server (hub, recorder, SQLite) with virtual
//! devices whose clocks are off, running for hours, recording one whole
//! protocol loop at intervals, with a replug of the forearm board a third
//! of the way in and a reboot of the upper-arm board at two thirds. Prints
//! a row per recording: uptime, each stream's lag against the simulated
//! truth (stored host time − true time), the largest lag between two
//! streams of the session, the encoder lag the validation found, and the
//! validation RMSE.
//!
//!   cargo run --release -p gonio-bench --bin soak -- HOURS [INTERVAL_MIN] [UPPER_PPM,FOREARM_PPM,ENCODER_PPM]
//!   (default 2 h, every 10 min, clocks −20000,5000,20000 ppm)

use std::time::{Duration, Instant};

use gonio::clock::Clock;
use gonio::records::store::Store;
use gonio::sim::arm::Scenario;
use gonio::sim::pty::{RigClocks, VirtualRig};
use gonio::sim::timing::{lag, stream_values, TruthStream};
use gonio::station::{BoardSetup, HubCmd, HubHandle};

async fn connect(hub: &HubHandle, rig: &VirtualRig) {
    for (d, role) in [(&rig.upper, "upper_arm"), (&rig.forearm, "forearm"), (&rig.encoder, "encoder")] {
        let port = d.link.to_string_lossy().into_owned();
        let p2 = port.clone();
        hub.call(|reply| HubCmd::Connect { port, reply }).await.expect("connect");
        hub.call(|reply| HubCmd::SetRole { port: p2, role: gonio::station::devices::parse_role(role).unwrap(), reply })
            .await
            .expect("role");
    }
}

async fn wait_streaming(hub: &HubHandle) {
    let t0 = Instant::now();
    loop {
        let n = hub
            .snapshot
            .borrow()
            .devices
            .iter()
            .filter(|d| d.state == gonio::device::DeviceState::Streaming && d.rate_hz > 50.0)
            .count();
        if n == 3 {
            return;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "only {n} of 3 devices streaming");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// Sleeps until the rig's timeline is at `phase` seconds into a loop.
async fn until_phase(rig: &VirtualRig, phase: f64) {
    let truth = rig.truth();
    let now = truth.now();
    let mut wait = phase - now.rem_euclid(truth.loop_s());
    if wait < 0.0 {
        wait += truth.loop_s();
    }
    tokio::time::sleep(Duration::from_secs_f64(wait)).await;
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(2.0);
    let interval_min: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10.0);
    let ppm: Vec<f64> =
        args.get(3).map_or("-20000,5000,20000", String::as_str).split(',').map(|v| v.parse().expect("ppm")).collect();
    let clocks = RigClocks { upper_ppm: Some(ppm[0]), forearm_ppm: Some(ppm[1]), encoder_ppm: Some(ppm[2]) };
    let tmp = tempfile::tempdir().unwrap();
    // As `gonio serve --simulate`: a 40 s rest opens each loop.
    let scenario = Scenario { rest_start_s: 40.0, ..Scenario::default() };
    let rig = VirtualRig::start_with_clocks(&tmp.path().join("dev"), 1, scenario, clocks).unwrap();
    let store = Store::open(&tmp.path().join("soak.sqlite")).await.unwrap();
    let clock = Clock::default();
    let hub = gonio::station::start(store.clone(), BoardSetup::default(), clock);
    connect(&hub, &rig).await;
    wait_streaming(&hub).await;
    let truth = rig.truth();
    let rig_start = clock.at(truth.started);
    println!(
        "soak: {hours} h, a recording every {interval_min} min, clocks upper {:+} / forearm {:+} / encoder {:+} ppm, loop {:.1} s",
        ppm[0],
        ppm[1],
        ppm[2],
        truth.loop_s()
    );
    // The reference pose in the first rest (the encoder is zeroed with it).
    until_phase(&rig, 5.0).await;
    let if_moving = gonio::pipeline::reference::IfMoving::Refuse;
    let r = hub.call(|reply| HubCmd::RelativeCalibration { seconds: 20.0, if_moving, reply }).await;
    println!("relative calibration: {r:?}");
    println!();
    println!("| # | uptime (min) | event | lag upper (ms) | lag forearm (ms) | lag encoder (ms) | max between streams (ms) | validation: encoder lag (ms) | validation RMSE (°) | trusted samples |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let end = Instant::now() + Duration::from_secs_f64(hours * 3600.0);
    let (mut replugged, mut rebooted) = (false, false);
    let mut k = 0;
    while Instant::now() < end {
        let uptime = clock.now();
        let mut event = "";
        if !replugged && uptime > hours * 3600.0 / 3.0 {
            rig.forearm.unplug();
            tokio::time::sleep(Duration::from_secs(2)).await;
            rig.forearm.replug();
            wait_streaming(&hub).await;
            (replugged, event) = (true, "after a forearm replug");
        } else if !rebooted && uptime > hours * 3600.0 * 2.0 / 3.0 {
            rig.upper.reboot();
            tokio::time::sleep(Duration::from_secs(1)).await;
            wait_streaming(&hub).await;
            (rebooted, event) = (true, "after an upper-arm reboot");
        }
        // One whole loop, from the end of its opening rest's first half.
        until_phase(&rig, 20.0).await;
        let started = clock.now();
        let v =
            hub.call(|reply| HubCmd::StartRecording { session: Box::default(), reply }).await.expect("start recording");
        let id = v["session_id"].as_i64().unwrap();
        tokio::time::sleep(Duration::from_secs_f64(truth.loop_s() - 2.0)).await;
        hub.call(|reply| HubCmd::StopRecording { reply }).await.expect("stop");
        let mut lags = Vec::new();
        for stream in TruthStream::ALL {
            let values = stream_values(&store.read_stream(id, stream.stored()).await.unwrap());
            lags.push(lag(&truth, stream, &values, rig_start, 0.5).map(|l| l.lag_s));
        }
        let ms = |l: Option<f64>| l.map_or("–".to_string(), |l| format!("{:+.2}", l * 1e3));
        let known: Vec<f64> = lags.iter().flatten().copied().collect();
        let spread = known.iter().copied().fold(f64::MIN, f64::max) - known.iter().copied().fold(f64::MAX, f64::min);
        let (vlag, rmse, n) = match gonio::analysis::validation::validate_session(&store, id).await {
            Ok(f) => (
                format!("{:+.1}", f.encoder_lag_s * 1e3),
                format!("{:.2}", f.session.rmse_deg),
                f.session.samples.to_string(),
            ),
            Err(e) => ("–".into(), format!("refused: {e}"), "0".into()),
        };
        k += 1;
        println!(
            "| {k} | {:.1} | {event} | {} | {} | {} | {:.2} | {vlag} | {rmse} | {n} |",
            started / 60.0,
            ms(lags[0]),
            ms(lags[1]),
            ms(lags[2]),
            spread * 1e3
        );
        // The next one an interval after this one started.
        let next = started + interval_min * 60.0;
        let wait = next - clock.now();
        if wait > 0.0 && Instant::now() + Duration::from_secs_f64(wait) < end {
            tokio::time::sleep(Duration::from_secs_f64(wait)).await;
        } else if wait > 0.0 {
            break;
        }
    }
    hub.shutdown().await;
}
