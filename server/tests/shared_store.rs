//! One database shared by several servers (issue 21): two servers on the
//! same store editing one patient at once, and the database restarting
//! under a recording. On the suite's PostgreSQL pass
//! (`GONIO_TEST_DATABASE_URL`) the store is a PostgreSQL database; on the
//! SQLite pass, two servers on one SQLite file (two processes of a station
//! could be that).

use std::time::Duration;

use axum::http::StatusCode;
use futures_util::StreamExt;
use gonio::records::store::{Record, Store, Stream};
use gonio::sim::arm::Scenario;
use gonio::sim::pty::VirtualRig;
use serde_json::json;

mod common;

use common::{call, call_router, connect_rig, server_joining, server_on, start_recording, wait_streaming};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_servers_on_one_store_keep_each_others_edits() {
    let tmp = tempfile::tempdir().unwrap();
    let target = common::fresh_target(&tmp.path().join("shared.db"));
    let a = server_on(Store::connect(&target).await.unwrap()).await;
    // The second server opens the same database (and runs its migrations:
    // nothing to do, nothing broken) and logs in the account made on A.
    let b = server_joining(Store::connect(&target).await.unwrap()).await;

    let (st, p) = call(&a, "POST", "/api/patients", Some(json!({ "name": "Shared patient" }))).await;
    assert_eq!(st, StatusCode::CREATED, "{p}");
    let uri = format!("/api/patients/{}", p["id"]);
    let (st, seen_by_b) = call(&b, "GET", &uri, None).await;
    assert_eq!((st, seen_by_b["name"].as_str()), (StatusCode::OK, Some("Shared patient")), "B sees A's patient");

    // Both load version 1; A saves first, B's save on version 1 is refused
    // and B then reads A's.
    let (st, v) = call(&a, "PUT", &uri, Some(json!({ "notes": "from A", "version": 1 }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let (st, v) = call(&b, "PUT", &uri, Some(json!({ "notes": "from B", "version": 1 }))).await;
    assert_eq!(st, StatusCode::CONFLICT, "{v}");
    let (_, now) = call(&b, "GET", &uri, None).await;
    assert_eq!((now["notes"].as_str(), now["version"].as_i64()), (Some("from A"), Some(2)));

    // Twenty edits at once, ten through each server, each appending its own
    // mark to the notes the way a client does: read, edit, save on the
    // version read, and on a refusal read again. Every mark must survive.
    let edit = |s: &common::Server, mark: String| {
        let (router, cookie, uri) = (s.router.clone(), s.cookie.clone(), uri.clone());
        async move {
            for attempt in 0..200 {
                let (_, cur) = call_router(&router, &cookie, "GET", &uri, None).await;
                let notes = format!("{} {mark}", cur["notes"].as_str().unwrap());
                let body = json!({ "notes": notes, "version": cur["version"] });
                let (st, v) = call_router(&router, &cookie, "PUT", &uri, Some(body)).await;
                match st {
                    StatusCode::OK => return attempt,
                    StatusCode::CONFLICT | StatusCode::SERVICE_UNAVAILABLE => continue,
                    _ => panic!("{mark}: {st} {v}"),
                }
            }
            panic!("{mark}: never saved in 200 attempts")
        }
    };
    let mut tasks = Vec::new();
    for i in 0..10 {
        tasks.push(tokio::spawn(edit(&a, format!("a{i}"))));
        tasks.push(tokio::spawn(edit(&b, format!("b{i}"))));
    }
    let mut retries = 0;
    for t in tasks {
        retries += t.await.unwrap();
    }
    let (_, end) = call(&a, "GET", &uri, None).await;
    let notes = end["notes"].as_str().unwrap();
    for i in 0..10 {
        for side in ["a", "b"] {
            assert!(notes.split(' ').any(|w| w == format!("{side}{i}")), "{side}{i} lost: {notes}");
        }
    }
    assert_eq!(end["version"].as_i64(), Some(2 + 20), "one version per saved edit: {end}");
    eprintln!("20 concurrent edits through two servers: all kept, {retries} refused and redone");
}

/// The command that stops the test PostgreSQL server and starts it again
/// after some seconds (`.ci/run`: `scripts/pg-test.sh restart target/pg`);
/// the test adds the seconds.
const RESTART_VAR: &str = "GONIO_TEST_PG_RESTART";

/// Down for longer than the store waits for a connection (5 s): writes
/// fail, and the rows must wait in memory.
const DOWN_S: u64 = 8;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_database_restarting_under_a_recording_loses_no_sample() {
    if !common::on_postgres() {
        eprintln!("SKIPPED: a database server's restart is PostgreSQL's (the SQLite pass has storage_faults.rs)");
        return;
    }
    let Ok(restart) = std::env::var(RESTART_VAR) else {
        assert!(std::env::var("CI").is_err(), "{RESTART_VAR} must be set under CI on the PostgreSQL pass");
        eprintln!("SKIPPED: {RESTART_VAR} not set (the command that restarts the test PostgreSQL server)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let rig = VirtualRig::start(&tmp.path().join("dev"), 21, Scenario::default()).unwrap();
    let s = common::server(&tmp.path().join("unused.db")).await;
    connect_rig(&s, &rig).await;
    wait_streaming(&s, 3).await;
    let session = start_recording(&s, json!({ "notes": "through a database restart" })).await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    // The outage, watched on the live feed (the REST API answers 503 while
    // the database is away: every request's login is looked up in it).
    let mut ws = common::live(&s).await;
    let command = format!("{restart} {DOWN_S}");
    let restarting =
        tokio::task::spawn_blocking(move || std::process::Command::new("sh").arg("-c").arg(&command).output());
    let (mut most_pending, mut said) = (0u64, String::new());
    let (st, v) = {
        tokio::time::sleep(Duration::from_secs(2)).await;
        call(&s, "GET", "/api/patients", None).await
    };
    let watch_until = tokio::time::Instant::now() + Duration::from_secs(DOWN_S + 2);
    while let Ok(Some(Ok(m))) = tokio::time::timeout_at(watch_until, ws.next()).await {
        let Ok(text) = m.into_text() else { continue };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["type"] != "status" {
            continue;
        }
        let rec = &v["status"]["recording"];
        most_pending = most_pending.max(rec["rows_pending"].as_u64().unwrap_or(0));
        if let Some(e) = rec["error"].as_str() {
            said = e.to_string();
        }
    }
    assert_eq!(st, StatusCode::SERVICE_UNAVAILABLE, "a request while the database is away: {v}");
    let out = restarting.await.unwrap().unwrap();
    assert!(out.status.success(), "restart: {}", String::from_utf8_lossy(&out.stderr));
    eprintln!("PostgreSQL down {DOWN_S} s: at most {most_pending} rows waiting; the recording said {said:?}");
    assert!(most_pending > 0 && said.contains("unavailable"), "the rows waited, and the status said why");
    // Back: the rows went in, the error cleared.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let rec = call(&s, "GET", "/api/stations/1/acquisition", None).await.1["recording"].clone();
    assert!(rec["error"].is_null() && rec["rows_pending"] == 0, "caught up: {rec}");
    let (st, v) = call(&s, "POST", "/api/stations/1/acquisition/stop", None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["status"], "completed", "{v}");
    for stream in Stream::BOARDS {
        let recs = s.store.read_stream(session, stream).await.unwrap();
        let seqs: Vec<u32> =
            recs.iter().filter_map(|r| if let Record::Imu(i) = r { Some(i.seq) } else { None }).collect();
        assert!(seqs.len() > 1200, "{stream}: {} samples over ~14 s", seqs.len());
        assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{stream}: a sample is missing across the restart");
    }
    drop(rig);
}
