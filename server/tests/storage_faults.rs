//! The database failing under a recording: locked by another process for
//! longer than the busy timeout, and full. Either way the API says so with
//! a clear status, the live view keeps running, the recording keeps every
//! sample in memory, and once the database works again it is all stored.

use std::time::Duration;

use futures_util::StreamExt;
use gonio::records::store::{NewSession, Record, Store, Stream};
use gonio::sim::arm::Scenario;
use gonio::sim::pty::VirtualRig;
use serde_json::{json, Value};
use sqlx::Connection;

mod common;
use common::{call, connect_rig, live, server_on, start_recording, Server};

/// Joint messages on the live feed within `secs`.
async fn joints_within(
    ws: &mut (impl StreamExt<Item = Result<tokio_tungstenite::tungstenite::Message, tokio_tungstenite::tungstenite::Error>>
              + Unpin),
    secs: f64,
) -> usize {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut n = 0;
    while let Ok(Some(Ok(m))) = tokio::time::timeout_at(deadline, ws.next()).await {
        if m.to_text().is_ok_and(|t| t.contains(r#""type":"joint""#)) {
            n += 1;
        }
    }
    n
}

async fn recorder(s: &Server) -> Value {
    call(s, "GET", "/api/stations/1/acquisition", None).await.1["recording"].clone()
}

/// Every sample of both boards, without a gap in their sequence numbers.
async fn assert_complete(s: &Server, session: i64) {
    for stream in Stream::BOARDS {
        let seqs: Vec<u32> = s
            .store
            .read_stream(session, stream)
            .await
            .unwrap()
            .iter()
            .filter_map(|r| if let Record::Imu(i) = r { Some(i.seq) } else { None })
            .collect();
        assert!(seqs.len() > 600, "{stream}: {} samples", seqs.len());
        let gaps = seqs.windows(2).filter(|w| w[1] != w[0] + 1).count();
        assert_eq!(gaps, 0, "{stream}: the sequence has {gaps} gaps");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_locked_database_delays_the_recording_and_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("gonio.db");
    let rig = VirtualRig::start(&tmp.path().join("dev"), 31, Scenario::default()).unwrap();
    // A SQLite file on either pass of the suite: the lock is SQLite's (on
    // PostgreSQL, the server restarting is shared_store.rs's test).
    let s = std::sync::Arc::new(server_on(Store::open(&db).await.unwrap()).await);
    connect_rig(&s, &rig).await;
    let mut ws = live(&s).await;
    let session = start_recording(&s, json!({})).await;
    tokio::time::sleep(Duration::from_secs(1)).await;

    // Another process takes the database for 8 s (longer than the busy
    // timeout of 5 s).
    let mut other = sqlx::SqliteConnection::connect(&format!("sqlite://{}", db.display())).await.unwrap();
    sqlx::query("BEGIN EXCLUSIVE").execute(&mut other).await.unwrap();
    let api_write = tokio::spawn({
        let s = s.clone();
        async move { call(&s, "POST", "/api/patients", Some(json!({ "name": "while locked" }))).await }
    });
    let during = joints_within(&mut ws, 7.0).await;
    let rec = recorder(&s).await;
    let (st, v) = api_write.await.unwrap();
    sqlx::query("ROLLBACK").execute(&mut other).await.unwrap();
    drop(other);
    println!("locked 8 s: {during} joint angles on the live feed meanwhile; recorder {rec}; an API write got {st} {v}");
    assert!(during > 300, "the live view went on while the database was locked ({during} joint messages in 7 s)");
    assert!(rec["error"].as_str().is_some_and(|e| e.contains("locked")), "the recording says why it waits: {rec}");
    assert!(rec["rows_pending"].as_u64().unwrap() > 0, "{rec}");
    assert_eq!(st.as_u16(), 503, "{v}");
    assert!(v["error"].as_str().unwrap().contains("busy, retry"), "{v}");

    // Free again: the pending rows go in, the error clears.
    tokio::time::sleep(Duration::from_secs(3)).await;
    let rec = recorder(&s).await;
    assert!(rec["error"].is_null() && rec["rows_pending"] == 0, "caught up: {rec}");
    let (_, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(v["status"], "completed", "{v}");
    assert_complete(&s, session).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_keeps_the_recording_in_memory_until_space_is_freed() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("gonio.db");
    let rig = VirtualRig::start(&tmp.path().join("dev"), 32, Scenario::default()).unwrap();
    // A 3 MiB cap stands for the disk: SQLite's own "database or disk is full".
    let store = Store::open_with_quota(&db, Some(3 << 20)).await.unwrap();
    let s = server_on(store.clone()).await;
    // The clinic's admin, logged in before the disk fills (a login is a write).
    let admin = common::login_as(&s.router, &s.store, "admin", "admin").await;
    connect_rig(&s, &rig).await;
    let mut ws = live(&s).await;
    let session = start_recording(&s, json!({})).await;
    tokio::time::sleep(Duration::from_secs(1)).await;

    // Something else fills the disk.
    let mut ballast = Vec::new();
    let filler = NewSession { notes: "x".repeat(200_000), ..Default::default() };
    loop {
        match store.create_session(&filler).await {
            Ok(id) => ballast.push(id),
            Err(gonio::records::store::StoreError::DiskFull(_)) => break,
            Err(e) => panic!("{e}"),
        }
    }
    let during = joints_within(&mut ws, 4.0).await;
    let rec = recorder(&s).await;
    // An API write answers 507 once it needs room (a small one may still
    // fit in a page's free space).
    let mut answer = None;
    for _ in 0..40 {
        let (st, v) =
            call(&s, "POST", "/api/patients", Some(json!({ "name": "no room", "notes": "n".repeat(9000) }))).await;
        assert!(st.as_u16() == 201 || st.as_u16() == 507, "{st} {v}");
        if st.as_u16() == 507 {
            answer = Some((st, v));
            break;
        }
    }
    let (st, v) = answer.expect("the API said the disk is full");
    println!("disk full: {during} joint angles on the live feed in 4 s; recorder {rec}; an API write got {st} {v}");
    assert!(during > 200, "the live view went on with the disk full ({during} joint messages in 4 s)");
    assert!(rec["error"].as_str().is_some_and(|e| e.contains("disk full")), "the recording says why it waits: {rec}");
    assert!(rec["rows_pending"].as_u64().unwrap() > 400, "{rec}");
    assert_eq!(st.as_u16(), 507, "{v}");
    assert!(v["error"].as_str().unwrap().contains("disk full"), "{v}");

    // The admin frees space by deleting old sessions (a recorded session is
    // a clinical record: a therapist may not); the recording catches up.
    for id in &ballast {
        let (st, v) = common::call_as(&s, &admin, "DELETE", &format!("/api/sessions/{id}"), None).await;
        assert_eq!(st.as_u16(), 200, "deleting works on a full disk: {v}");
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    let rec = recorder(&s).await;
    assert!(rec["error"].is_null() && rec["rows_pending"] == 0, "caught up: {rec}");
    assert_eq!(rec["rows_dropped"], 0, "{rec}");
    let (_, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(v["status"], "completed", "{v}");
    assert_complete(&s, session).await;
}

/// Start creates its session in a task, not in the station's loop: with the
/// database locked for 4 s (under the busy timeout, so the session is made
/// in the end) the live feed goes on while Start waits, and the recording
/// then starts as usual. (When the station awaited the database itself, the
/// feed stopped for as long as the lock.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn start_waits_for_a_locked_database_without_stopping_the_live_feed() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("gonio.db");
    let rig = VirtualRig::start(&tmp.path().join("dev"), 33, Scenario::default()).unwrap();
    let s = std::sync::Arc::new(server_on(Store::open(&db).await.unwrap()).await);
    connect_rig(&s, &rig).await;
    let mut ws = live(&s).await;
    let mut other = sqlx::SqliteConnection::connect(&format!("sqlite://{}", db.display())).await.unwrap();
    sqlx::query("BEGIN EXCLUSIVE").execute(&mut other).await.unwrap();
    let start = tokio::spawn({
        let s = s.clone();
        async move { call(&s, "POST", "/api/stations/1/acquisition/start", Some(json!({}))).await }
    });
    let during = joints_within(&mut ws, 3.0).await;
    println!("locked 4 s: {during} joint angles on the live feed in the first 3 s");
    assert!(during > 150, "the live view went on while Start waited ({during} joint messages in 3 s)");
    // A second Start meanwhile is refused, not queued behind the first.
    let (st2, v2) = call(&s, "POST", "/api/stations/1/acquisition/start", Some(json!({}))).await;
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert!(!start.is_finished(), "Start waits for the database");
    sqlx::query("ROLLBACK").execute(&mut other).await.unwrap();
    drop(other);
    let (st, v) = start.await.unwrap();
    println!("a second Start got {st2} {v2}");
    assert_eq!(st2.as_u16(), 409, "{v2}");
    assert!(v2["error"].as_str().unwrap().contains("already starting"), "{v2}");
    assert_eq!(st.as_u16(), 201, "{v}");
    let session = v["session_id"].as_i64().unwrap();
    tokio::time::sleep(Duration::from_secs(8)).await;
    let (_, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(v["status"], "completed", "{v}");
    assert_complete(&s, session).await;
}
