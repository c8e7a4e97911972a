//! A server of several stations (issue 21): each with its own hub under
//! `/api/stations/{station}/…`, listed by `GET /api/stations`, recording
//! into the shared store with its name on the session.

use axum::http::StatusCode;
use gonio::api::station::Station;
use gonio::api::{app, AppState};
use gonio::station::BoardSetup;
use serde_json::json;

mod common;

use common::call_router;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_station_is_addressed_by_its_id_and_records_under_its_name() {
    let tmp = tempfile::tempdir().unwrap();
    let store = common::fresh_store(&tmp.path().join("g.db")).await;
    let station = |id: u32, name: &str| Station {
        id,
        name: name.into(),
        hub: gonio::station::start(store.clone(), BoardSetup::default(), gonio::clock::Clock::default()),
    };
    let (tx, shutdown) = tokio::sync::watch::channel(false);
    std::mem::forget(tx);
    let state =
        AppState::with_stations(vec![station(1, "Room 1"), station(2, "Room 2")], store.clone(), vec![], shutdown);
    let router = app(state, None);
    let cookie = common::login_as(&router, &store, "ana", "therapist").await;
    let call = |method: &'static str, uri: String, body: Option<serde_json::Value>| {
        let (router, cookie) = (router.clone(), cookie.clone());
        async move { call_router(&router, &cookie, method, &uri, body).await }
    };

    let (st, v) = call("GET", "/api/stations".into(), None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let names: Vec<&str> = v["items"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["Room 1", "Room 2"], "{v}");
    assert!(v["items"].as_array().unwrap().iter().all(|s| s["recording"].is_null()), "{v}");

    // A station this server does not have, and one that is not a number.
    let (st, v) = call("GET", "/api/stations/3/devices".into(), None).await;
    assert_eq!(st, StatusCode::NOT_FOUND, "{v}");
    assert!(v["error"].as_str().unwrap().contains("no station 3"), "{v}");
    let (st, _) = call("GET", "/api/stations/two/acquisition".into(), None).await;
    assert_eq!(st, StatusCode::BAD_REQUEST);

    // Room 2 records (no boards: a session all the same); Room 1 does not.
    let (st, v) = call("POST", "/api/stations/2/acquisition/start".into(), Some(json!({ "notes": "room two" }))).await;
    assert_eq!(st, StatusCode::CREATED, "{v}");
    let id = v["session_id"].as_i64().unwrap();
    // The list reads each station's status, which the hub publishes a few
    // times a second.
    let mut list = json!(null);
    for _ in 0..50 {
        list = call("GET", "/api/stations".into(), None).await.1;
        if !list["items"][1]["recording"].is_null() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    assert_eq!(list["items"][1]["recording"]["session_id"].as_i64(), Some(id), "{list}");
    assert!(list["items"][0]["recording"].is_null(), "{list}");
    let (_, one) = call("GET", "/api/stations/1/acquisition".into(), None).await;
    assert!(one["recording"].is_null(), "Room 1 is not recording: {one}");
    // Room 1 may record at the same time, and Stop of one leaves the other.
    let (st, v1) = call("POST", "/api/stations/1/acquisition/start".into(), Some(json!({}))).await;
    assert_eq!(st, StatusCode::CREATED, "{v1}");
    let (st, v) = call("POST", "/api/stations/2/acquisition/stop".into(), None).await;
    assert_eq!((st, v["session_id"].as_i64()), (StatusCode::OK, Some(id)), "{v}");
    tokio::time::sleep(std::time::Duration::from_millis(1000)).await;
    let (_, still) = call("GET", "/api/stations/1/acquisition".into(), None).await;
    assert_eq!(still["recording"]["session_id"], v1["session_id"], "{still}");
    let (_, s) = call("GET", format!("/api/sessions/{id}"), None).await;
    assert_eq!(s["station"], "Room 2", "{s}");
    let (_, s1) = call("GET", format!("/api/sessions/{}", v1["session_id"]), None).await;
    assert_eq!(s1["station"], "Room 1", "{s1}");
}
