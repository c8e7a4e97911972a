//! Live latency: from the moment a sample is taken on a virtual board to
//! the moment its joint angle arrives at a WebSocket client, through the
//! real pty ports, the server's device links, hub and pipeline, for several
//! FIFO watermarks. `cargo run --release -p gonio-bench --bin latency`
//!
//! The sample's instant is its time on the server's base (clock-synced, so
//! it already includes the quickest transport); the client runs in the
//! server's process and reads the same clock. This is sample-to-screen
//! latency, an upper bound of frame-to-screen: a sample waits in the FIFO
//! until the watermark is reached, which is the point of measuring it.

use std::time::Duration;

use futures_util::StreamExt;
use gonio::sim::arm::Scenario;
use gonio::sim::pty::VirtualRig;
use gonio::station::{BoardSetup, HubCmd};

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

async fn run(watermark: u16, seconds: f64) -> Vec<f64> {
    let tmp = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start(&tmp.path().join("dev"), 3, Scenario::default()).unwrap();
    let store = gonio::records::store::Store::open(&tmp.path().join("db.sqlite")).await.unwrap();
    let clock = gonio::clock::Clock::default();
    let hub = gonio::station::start(store.clone(), BoardSetup { watermark, ..Default::default() }, clock);
    for (d, role) in [(&rig.upper, "upper_arm"), (&rig.forearm, "forearm")] {
        let port = d.link.to_string_lossy().to_string();
        let p2 = port.clone();
        hub.call(|reply| HubCmd::Connect { port, reply }).await.unwrap();
        hub.call(|reply| HubCmd::SetRole { port: p2, role: gonio::station::devices::parse_role(role).unwrap(), reply })
            .await
            .unwrap();
    }
    let (_tx, shutdown) = tokio::sync::watch::channel(false);
    let state = gonio::api::AppState::new(hub.clone(), store.clone(), vec![], shutdown);
    let user = gonio::auth::create_user(&store, "bench", "bench-password", "therapist").await.unwrap();
    let (secret, _) = state.auth.open_session(&store, user.id).await.unwrap();
    let app = gonio::api::app(state, None);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { axum::serve(listener, app).await.unwrap() });
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://{addr}/api/stations/1/live").into_client_request().unwrap();
    req.headers_mut().insert("cookie", format!("{}={secret}", gonio::auth::COOKIE).parse().unwrap());
    let (mut ws, _) = tokio_tungstenite::connect_async(req).await.unwrap();
    // Read all along (a client that does not read falls behind), but count
    // only after the boards have started and the clock sync has settled.
    let settle = tokio::time::Instant::now() + Duration::from_secs(3);
    let mut lat = Vec::new();
    let deadline = settle + Duration::from_secs_f64(seconds);
    while let Ok(Some(Ok(m))) = tokio::time::timeout_at(deadline, ws.next()).await {
        let arrived = clock.now();
        let Ok(text) = m.into_text() else { continue };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["type"] == "joint" && tokio::time::Instant::now() > settle {
            lat.push((arrived - v["t"].as_f64().unwrap()) * 1e3);
        }
    }
    hub.shutdown().await;
    drop(rig);
    lat
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    println!("| watermark (samples) | FIFO wait at 104 Hz | joint messages | p50 ms | p95 ms | max ms |");
    println!("|---|---|---|---|---|---|");
    for wm in [1u16, 2, 8, 39] {
        let mut l = run(wm, 10.0).await;
        let n = l.len();
        let (p50, p95, max) = (percentile(&mut l, 0.5), percentile(&mut l, 0.95), percentile(&mut l, 1.0));
        println!("| {wm} | {:.0} ms | {n} | {p50:.1} | {p95:.1} | {max:.1} |", f64::from(wm - 1) / 104.0 * 1e3);
    }
}
