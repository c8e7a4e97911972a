//! Patients, sessions, results and exports through the router
//! (`tower::ServiceExt::oneshot`): every route's happy path and its errors.

use axum::body::Body as HttpBody;
use axum::http::{Request, StatusCode};
use gonio::api::{app, AppState};
use gonio::records::store::chunk::{EncoderRecord, ImuRecord, JointRecord};
use gonio::records::store::{Chunk, Record, Store, Stream};
use gonio::station::BoardSetup;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

mod common;

/// The router and a logged-in admin's cookie.
#[derive(Clone)]
struct Api {
    router: axum::Router,
    cookie: String,
}

async fn setup() -> (Api, Store, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let store = common::fresh_store(&tmp.path().join("g.db")).await;
    let hub = gonio::station::start(store.clone(), BoardSetup::default(), gonio::clock::Clock::default());
    let (_tx, shutdown) = tokio::sync::watch::channel(false);
    std::mem::forget(_tx);
    let router = app(AppState::new(hub, store.clone(), vec![], shutdown), None);
    let cookie = common::login_as(&router, &store, "admin", "admin").await;
    (Api { router, cookie }, store, tmp)
}

async fn raw(r: &Api, method: &str, uri: &str, ctype: &str, body: String) -> (StatusCode, String) {
    let req = Request::builder().method(method).uri(uri).header("content-type", ctype).header("cookie", &r.cookie);
    let resp = r.router.clone().oneshot(req.body(HttpBody::from(body)).unwrap()).await.unwrap();
    let st = resp.status();
    (st, String::from_utf8(resp.into_body().collect().await.unwrap().to_bytes().to_vec()).unwrap())
}

async fn call(r: &Api, method: &str, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    let (st, text) = raw(r, method, uri, "application/json", body.map(|b| b.to_string()).unwrap_or_default()).await;
    (st, serde_json::from_str(&text).unwrap_or(Value::String(text)))
}

fn is_error(v: &Value, status: StatusCode) -> bool {
    v["error"].as_str().is_some_and(|m| !m.is_empty()) && v["status"] == status.as_u16()
}

#[tokio::test]
async fn patients_crud_and_errors() {
    let (r, _, _t) = setup().await;
    let (st, p) = call(&r, "POST", "/api/patients", Some(json!({ "name": "Maria Rossi", "side": "left" }))).await;
    assert_eq!(st, StatusCode::CREATED);
    let id = p["id"].as_i64().unwrap();
    assert_eq!(
        (p["name"].as_str(), p["side"].as_str(), p["notes"].as_str()),
        (Some("Maria Rossi"), Some("left"), Some(""))
    );
    let (st, g) = call(&r, "GET", &format!("/api/patients/{id}"), None).await;
    assert_eq!((st, &g), (StatusCode::OK, &p));
    let (st, u) = call(&r, "PUT", &format!("/api/patients/{id}"), Some(json!({ "notes": "post-op week 3" }))).await;
    assert_eq!(
        (st, u["notes"].as_str(), u["name"].as_str()),
        (StatusCode::OK, Some("post-op week 3"), Some("Maria Rossi"))
    );
    for n in ["Bruno", "Carla"] {
        call(&r, "POST", "/api/patients", Some(json!({ "name": n }))).await;
    }
    let (st, l) = call(&r, "GET", "/api/patients?limit=2&offset=1", None).await;
    assert_eq!(st, StatusCode::OK);
    assert_eq!((l["total"].as_i64(), l["items"].as_array().unwrap().len()), (Some(3), 2));
    assert_eq!(l["items"][0]["name"], "Carla", "sorted by name");

    // Errors: each with its status and a JSON message.
    let cases: Vec<(&str, &str, Option<Value>, StatusCode)> = vec![
        ("POST", "/api/patients", Some(json!({})), StatusCode::UNPROCESSABLE_ENTITY),
        ("POST", "/api/patients", Some(json!({ "name": "  " })), StatusCode::UNPROCESSABLE_ENTITY),
        ("POST", "/api/patients", Some(json!({ "name": "x", "colour": "red" })), StatusCode::UNPROCESSABLE_ENTITY),
        (
            "POST",
            "/api/patients",
            Some(json!({ "name": "x", "date_of_birth": "12/03/1950" })),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        ("POST", "/api/patients", Some(json!({ "name": 7 })), StatusCode::UNPROCESSABLE_ENTITY),
        ("GET", "/api/patients/999", None, StatusCode::NOT_FOUND),
        ("PUT", "/api/patients/999", Some(json!({ "notes": "x" })), StatusCode::NOT_FOUND),
        ("DELETE", "/api/patients/999", None, StatusCode::NOT_FOUND),
        ("GET", "/api/patients?limit=0", None, StatusCode::UNPROCESSABLE_ENTITY),
        ("GET", "/api/patients?limit=501", None, StatusCode::UNPROCESSABLE_ENTITY),
        ("GET", "/api/nothing-here", None, StatusCode::NOT_FOUND),
        // Found by fuzzing the API from its document (scripts/api-fuzz.sh):
        // rejections by the path and query extractors were plain text, a
        // JSON array passed for an object, a bad `stream` was ignored by the
        // JSON export.
        ("GET", "/api/patients?limit=abc", None, StatusCode::BAD_REQUEST),
        ("GET", "/api/patients?colour=red", None, StatusCode::BAD_REQUEST),
        ("GET", "/api/patients/abc", None, StatusCode::BAD_REQUEST),
        ("GET", "/api/patients/9223372036854775808", None, StatusCode::BAD_REQUEST),
        ("PUT", "/api/patients/1", Some(json!([null, null])), StatusCode::UNPROCESSABLE_ENTITY),
        ("POST", "/api/patients", Some(json!("Rossi")), StatusCode::UNPROCESSABLE_ENTITY),
        ("GET", "/api/sessions/1/export?format=json&stream=nope", None, StatusCode::UNPROCESSABLE_ENTITY),
        ("POST", "/api/sessions", Some(json!({ "algorithm_params": "not json" })), StatusCode::UNPROCESSABLE_ENTITY),
        ("POST", "/api/sessions", Some(json!({ "method": "guess" })), StatusCode::UNPROCESSABLE_ENTITY),
    ];
    for (m, uri, body, want) in cases {
        let (st, v) = call(&r, m, uri, body.clone()).await;
        assert_eq!(st, want, "{m} {uri} {body:?}: {v}");
        assert!(is_error(&v, want), "{m} {uri}: not a JSON error: {v}");
    }
    let (st, v) = raw(&r, "POST", "/api/patients", "application/json", "{\"name\": ".into()).await;
    assert_eq!(st, StatusCode::BAD_REQUEST, "{v}");
    let (st, _) = raw(&r, "POST", "/api/patients", "text/plain", "{\"name\":\"x\"}".into()).await;
    assert_eq!(st, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let big = format!("{{\"name\":\"{}\"}}", "x".repeat(100_000));
    let (st, text) = raw(&r, "POST", "/api/patients", "application/json", big).await;
    assert_eq!(st, StatusCode::PAYLOAD_TOO_LARGE);
    // In words a person reads, not the framework's ("Failed to buffer…").
    assert!(text.contains("larger than 64 kB"), "{text}");
    // An integer may come as `3.0` (JSON Schema's integers), not as `3.5`.
    let (_, p) = call(&r, "POST", "/api/patients", Some(json!({ "name": "Int" }))).await;
    let uri = format!("/api/patients/{}", p["id"]);
    assert_eq!(call(&r, "PUT", &uri, Some(json!({ "notes": "a", "version": 1.0 }))).await.0, StatusCode::OK);
    assert_eq!(
        call(&r, "PUT", &uri, Some(json!({ "notes": "b", "version": 2.5 }))).await.0,
        StatusCode::UNPROCESSABLE_ENTITY
    );
}

/// Found by fuzzing with two workers: deleting a patient (a transaction that
/// reads, then writes) while others write answered 503 "database is locked"
/// at once instead of waiting its turn.
#[tokio::test]
async fn deletes_and_writes_at_once_all_wait_their_turn() {
    let (r, _store, _t) = setup().await;
    let mut ids = Vec::new();
    for i in 0..24 {
        let (_, p) = call(&r, "POST", "/api/patients", Some(json!({ "name": format!("P{i}") }))).await;
        ids.push(p["id"].as_i64().unwrap());
    }
    let mut tasks = Vec::new();
    for (i, id) in ids.into_iter().enumerate() {
        let r = r.clone();
        tasks.push(tokio::spawn(async move {
            let (a, _) = call(&r, "POST", "/api/sessions", Some(json!({ "notes": format!("s{i}") }))).await;
            let (b, v) = call(&r, "DELETE", &format!("/api/patients/{id}"), None).await;
            let (c, _) = call(&r, "POST", "/api/patients", Some(json!({ "name": "again" }))).await;
            (a, b, c, v)
        }));
    }
    for t in tasks {
        let (a, b, c, v) = t.await.unwrap();
        assert_eq!((a, b, c), (StatusCode::CREATED, StatusCode::OK, StatusCode::CREATED), "{v}");
    }
}

fn imu(t: f64, seq: u32) -> Record {
    Record::Imu(ImuRecord { t, seq, ticks: seq * 385, flags: 7, gyro: [seq as i16, -2, 3], accel: [0, 0, 8197] })
}

#[tokio::test]
async fn sessions_results_exports_and_deleting_a_patient() {
    let (r, store, _t) = setup().await;
    let (_, p) = call(&r, "POST", "/api/patients", Some(json!({ "name": "Ada" }))).await;
    let pid = p["id"].as_i64().unwrap();
    let (st, s) = call(&r, "POST", "/api/sessions", Some(json!({ "patient_id": pid }))).await;
    assert_eq!(st, StatusCode::CREATED, "{s}");
    let sid = s["id"].as_i64().unwrap();
    assert_eq!(
        (s["configuration"].as_str(), s["algorithm"].as_str(), s["status"].as_str()),
        (Some("P1"), Some("gonio"), Some("created"))
    );
    let (st, v) = call(&r, "POST", "/api/sessions", Some(json!({ "patient_id": 999 }))).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    let (st, _) = call(&r, "POST", "/api/sessions", Some(json!({ "configuration": "P3" }))).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY);
    let (_, other) = call(&r, "POST", "/api/sessions", Some(json!({ "notes": "no patient" }))).await;

    // Filters.
    let (_, l) = call(&r, "GET", &format!("/api/sessions?patient_id={pid}"), None).await;
    assert_eq!(l["total"], 1);
    let (_, l) = call(&r, "GET", "/api/sessions?from=2000-01-01&to=2999-01-01", None).await;
    assert_eq!(l["total"], 2);
    let (_, l) = call(&r, "GET", "/api/sessions?to=2000-01-01", None).await;
    assert_eq!(l["total"], 0);
    let (st, _) = call(&r, "GET", "/api/sessions?patient_id=abc", None).await;
    assert_eq!(st, StatusCode::BAD_REQUEST);

    // Recorded data, written as the recorder writes it.
    let chunks = vec![
        Chunk {
            session_id: sid,
            stream: Stream::Upper,
            seq: 1,
            records: (0..100).map(|i| imu(10.0 + f64::from(i) / 104.0, i)).collect(),
        },
        Chunk {
            session_id: sid,
            stream: Stream::Upper,
            seq: 2,
            records: (100..150).map(|i| imu(10.0 + f64::from(i) / 104.0, i)).collect(),
        },
        Chunk {
            session_id: sid,
            stream: Stream::Joint,
            seq: 1,
            records: vec![Record::Joint(JointRecord {
                t: 10.5,
                angle_deg: 42.5,
                euler_deg: [1.0, 2.0, 3.0],
                uncertainty_deg: Some(1.25),
                flags: 1,
            })],
        },
        Chunk {
            session_id: sid,
            stream: Stream::Encoder,
            seq: 1,
            records: vec![Record::Encoder(EncoderRecord { t: 10.5, time_us: 99, position: 4095 })],
        },
    ];
    store.write_chunks(&chunks).await.unwrap();
    let (st, g) = call(&r, "GET", &format!("/api/sessions/{sid}"), None).await;
    assert_eq!((st, g["streams"]["upper"].as_i64()), (StatusCode::OK, Some(150)));

    let (st, csv) =
        raw(&r, "GET", &format!("/api/sessions/{sid}/export?format=csv&stream=upper"), "", String::new()).await;
    assert_eq!(st, StatusCode::OK);
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("t_s,seq,ticks,flags,gx_counts"), "units in the header: {}", lines[0]);
    assert_eq!(lines.len(), 151);
    for (i, l) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f[1].parse::<u32>().unwrap(), i as u32, "row {i} in order");
        assert_eq!(f[4].parse::<i32>().unwrap(), i as i32);
        assert!((f[0].parse::<f64>().unwrap() - (10.0 + i as f64 / 104.0)).abs() < 1e-5);
    }
    let (_, csv) =
        raw(&r, "GET", &format!("/api/sessions/{sid}/export?format=csv&stream=encoder"), "", String::new()).await;
    assert_eq!(csv.lines().nth(1), Some("10.500000,99,4095,-0.0879"));
    let (st, j) = call(&r, "GET", &format!("/api/sessions/{sid}/export?format=json"), None).await;
    assert_eq!(st, StatusCode::OK, "{j}");
    assert_eq!(j["session"]["id"], sid);
    assert_eq!(j["streams"]["joint"].as_str().unwrap().lines().nth(1), Some("10.500000,42.5,1,2,3,1,1.25"));
    assert_eq!(j["streams"]["upper"].as_str().unwrap().lines().count(), 151);
    for (uri, want) in [
        (format!("/api/sessions/{sid}/export?format=csv"), StatusCode::UNPROCESSABLE_ENTITY),
        (format!("/api/sessions/{sid}/export?format=csv&stream=feet"), StatusCode::UNPROCESSABLE_ENTITY),
        (format!("/api/sessions/{sid}/export?format=xml"), StatusCode::UNPROCESSABLE_ENTITY),
        ("/api/sessions/999/export?format=json".to_string(), StatusCode::NOT_FOUND),
        ("/api/sessions/999".to_string(), StatusCode::NOT_FOUND),
        ("/api/sessions/999/results".to_string(), StatusCode::NOT_FOUND),
    ] {
        let (st, v) = call(&r, "GET", &uri, None).await;
        assert_eq!(st, want, "{uri}: {v}");
    }
    let (st, res) = call(&r, "GET", &format!("/api/sessions/{sid}/results"), None).await;
    assert_eq!((st, res["items"].as_array().map(Vec::len)), (StatusCode::OK, Some(0)));

    let (st, u) = call(&r, "PUT", &format!("/api/sessions/{sid}"), Some(json!({ "notes": "good session" }))).await;
    assert_eq!((st, u["notes"].as_str()), (StatusCode::OK, Some("good session")));

    // A patient with sessions: refused, unless asked to delete them too.
    let (st, v) = call(&r, "DELETE", &format!("/api/patients/{pid}"), None).await;
    assert_eq!(st, StatusCode::CONFLICT, "{v}");
    let (st, v) = call(&r, "DELETE", &format!("/api/patients/{pid}?with_sessions=true"), None).await;
    assert_eq!((st, v["sessions_deleted"].as_i64()), (StatusCode::OK, Some(1)));
    assert!(store.read_stream(sid, Stream::Upper).await.unwrap().is_empty(), "the data went with the session");
    let (st, _) = call(&r, "GET", &format!("/api/sessions/{sid}"), None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
    let oid = other["id"].as_i64().unwrap();
    let (st, _) = call(&r, "DELETE", &format!("/api/sessions/{oid}"), None).await;
    assert_eq!(st, StatusCode::OK);
    let (st, _) = call(&r, "DELETE", &format!("/api/sessions/{oid}"), None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn openapi_documents_exactly_the_routes_that_exist() {
    let (r, _, _t) = setup().await;
    let (st, doc) = call(&r, "GET", "/api/openapi.json", None).await;
    assert_eq!(st, StatusCode::OK);
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."), "{}", doc["openapi"]);
    let paths = doc["paths"].as_object().unwrap();
    let mut documented: Vec<String> = Vec::new();
    for (path, item) in paths {
        for method in ["get", "post", "put", "delete"] {
            if item.get(method).is_some() {
                documented.push(format!("{} {path}", method.to_uppercase()));
            }
        }
    }
    documented.sort();
    let expected = [
        "DELETE /api/patients/{id}",
        "DELETE /api/sessions/{id}",
        "DELETE /api/tokens/{id}",
        "GET /api/audit",
        "GET /api/definitions",
        "GET /api/health",
        "GET /api/me",
        "GET /api/openapi.json",
        "GET /api/patients",
        "GET /api/patients/{id}",
        "GET /api/patients/{id}/progress",
        "GET /api/patients/{id}/report",
        "GET /api/ports",
        "GET /api/sessions",
        "GET /api/sessions/{id}",
        "GET /api/sessions/{id}/assessment",
        "GET /api/sessions/{id}/export",
        "GET /api/sessions/{id}/report",
        "GET /api/sessions/{id}/results",
        "GET /api/sessions/{id}/summary",
        "GET /api/setup",
        "GET /api/stations",
        "GET /api/stations/{station}/acquisition",
        "GET /api/stations/{station}/devices",
        "GET /api/stations/{station}/live",
        "GET /api/tokens",
        "GET /api/users",
        "POST /api/login",
        "POST /api/logout",
        "POST /api/patients",
        "POST /api/sessions",
        "POST /api/sessions/{id}/validate",
        "POST /api/setup",
        "POST /api/stations/{station}/acquisition/algorithm",
        "POST /api/stations/{station}/acquisition/frequency",
        "POST /api/stations/{station}/acquisition/method",
        "POST /api/stations/{station}/acquisition/relative-calibration",
        "POST /api/stations/{station}/acquisition/reset-calibration",
        "POST /api/stations/{station}/acquisition/start",
        "POST /api/stations/{station}/acquisition/stop",
        "POST /api/stations/{station}/devices",
        "POST /api/stations/{station}/devices/disconnect",
        "POST /api/stations/{station}/devices/gyro-calibration",
        "POST /api/tokens",
        "POST /api/users",
        "POST /api/users/{id}/unlock",
        "PUT /api/me/password",
        "PUT /api/patients/{id}",
        "PUT /api/sessions/{id}",
        "PUT /api/stations/{station}/devices/role",
        "PUT /api/users/{id}",
    ];
    assert_eq!(documented, expected);
    // The accounts' routes are their own test's (tests/accounts.rs); the
    // clinical ones must all sit behind a login, which the document says.
    assert!(doc["components"]["securitySchemes"]["session"]["in"] == "cookie", "{}", doc["components"]);
    // Every documented route is served: no 405, and no "no such route".
    for entry in &documented {
        let (method, path) = entry.split_once(' ').unwrap();
        if path == "/api/stations/1/live"
            || path == "/api/logout"
            || path.contains("acquisition/")
            || path.contains("devices/")
        {
            continue; // these need devices; their handlers are exercised elsewhere
        }
        let uri = path.replace("{id}", "1");
        let (st, v) = call(&r, method, &uri, Some(json!({}))).await;
        assert_ne!(st, StatusCode::METHOD_NOT_ALLOWED, "{entry}");
        assert!(v["error"] != "no such API route", "{entry} is documented but not routed");
    }
    // And every documented operation says what its errors look like.
    for (path, item) in paths {
        for (method, op) in item.as_object().unwrap() {
            assert!(op["responses"].as_object().is_some_and(|r| !r.is_empty()), "{method} {path} has no responses");
        }
    }
}

#[tokio::test]
async fn validating_a_stored_session_stores_its_results() {
    let (r, store, _t) = setup().await;
    let (_, s) = call(&r, "POST", "/api/sessions", Some(json!({}))).await;
    let sid = s["id"].as_i64().unwrap();
    let (st, v) = call(&r, "POST", &format!("/api/sessions/{sid}/validate"), None).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "nothing recorded yet: {v}");
    // 3 s rest, 4 repetitions of 4 s (0→120°), 3 s rest; the IMU reads 2°
    // high throughout.
    let angle = |t: f64| {
        if (3.0..19.0).contains(&t) {
            60.0 * (1.0 - (std::f64::consts::TAU * (t - 3.0) / 4.0).cos())
        } else {
            0.0
        }
    };
    let joint: Vec<Record> = (0..2200)
        .map(|i| {
            let t = f64::from(i) / 100.0;
            Record::Joint(JointRecord {
                t,
                angle_deg: (angle(t) + 2.0) as f32,
                euler_deg: [0.0; 3],
                uncertainty_deg: Some(1.0),
                flags: 1,
            })
        })
        .collect();
    let enc: Vec<Record> = (0..4400)
        .map(|i| {
            let t = f64::from(i) / 200.0;
            let counts = (angle(t) / 360.0 * 4096.0).round() as i64;
            Record::Encoder(EncoderRecord { t, time_us: i * 5000, position: counts.rem_euclid(4096) as u16 })
        })
        .collect();
    let chunks = vec![
        Chunk { session_id: sid, stream: Stream::Joint, seq: 1, records: joint },
        Chunk { session_id: sid, stream: Stream::Encoder, seq: 1, records: enc },
    ];
    store.write_chunks(&chunks).await.unwrap();
    let (st, v) = call(&r, "POST", &format!("/api/sessions/{sid}/validate"), None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert_eq!(v["repetitions"].as_array().unwrap().len(), 4, "{v}");
    let (_, res) = call(&r, "GET", &format!("/api/sessions/{sid}/results"), None).await;
    let items = res["items"].as_array().unwrap();
    let session = items.iter().find(|i| i["segment"] == "session").unwrap();
    // The 2° bias, plus the encoder's 12-bit quantisation (0.088°).
    assert!((session["rmse_deg"].as_f64().unwrap() - 2.0).abs() < 0.05, "{session}");
    assert!((session["mean_error_deg"].as_f64().unwrap() - 2.0).abs() < 0.05);
    assert!(session["correlation"].as_f64().unwrap() > 0.999);
    assert_eq!(items.iter().filter(|i| i["segment"].as_str().unwrap().starts_with("rep-")).count(), 4);
    // Validating again replaces, it does not duplicate.
    call(&r, "POST", &format!("/api/sessions/{sid}/validate"), None).await;
    let (_, again) = call(&r, "GET", &format!("/api/sessions/{sid}/results"), None).await;
    assert_eq!(again["items"].as_array().unwrap().len(), items.len());
    // The list carries each session's whole-session figures (one query for
    // the page, not one request per session).
    let (_, list) = call(&r, "GET", "/api/sessions", None).await;
    let listed = list["items"].as_array().unwrap().iter().find(|x| x["id"] == sid).unwrap();
    let figures = listed["validation"].as_array().unwrap();
    assert_eq!(figures.len(), 1, "{listed}");
    assert_eq!(
        figures[0]["rmse_deg"],
        again["items"].as_array().unwrap().iter().find(|i| i["segment"] == "session").unwrap()["rmse_deg"]
    );
}

/// The session page's plot and range of motion, and a patient's progress:
/// untrusted angles (here a wild provisional value) do not count.
#[tokio::test]
async fn session_summary_and_patient_progress() {
    let (r, store, _t) = setup().await;
    let (_, p) = call(&r, "POST", "/api/patients", Some(json!({ "name": "ROM patient" }))).await;
    let pid = p["id"].as_i64().unwrap();
    let mut ids = Vec::new();
    for (k, peak) in [(0, 90.0), (1, 110.0)] {
        let (_, s) = call(&r, "POST", "/api/sessions", Some(json!({ "patient_id": pid }))).await;
        let sid = s["id"].as_i64().unwrap();
        let joint: Vec<Record> = (0..3000)
            .map(|i| {
                let t = f64::from(i) / 100.0;
                let (angle, flags) = if i < 100 { (170.0, 1 | 4) } else { (peak * (t * 0.5).sin().abs() - 2.0, 1) };
                Record::Joint(JointRecord {
                    t,
                    angle_deg: angle as f32,
                    euler_deg: [0.0; 3],
                    uncertainty_deg: None,
                    flags,
                })
            })
            .collect();
        store.write_chunks(&[Chunk { session_id: sid, stream: Stream::Joint, seq: 1, records: joint }]).await.unwrap();
        ids.push((k, sid, peak));
    }
    let (_, sid0, peak0) = ids[0];
    let (st, v) = call(&r, "GET", &format!("/api/sessions/{sid0}/summary?points=200"), None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let rom = &v["range_of_motion"];
    assert!((rom["max_deg"].as_f64().unwrap() - (peak0 - 2.0)).abs() < 0.1, "{rom}");
    assert!((rom["min_deg"].as_f64().unwrap() + 2.0).abs() < 0.1, "{rom}");
    assert_eq!(v["untrusted_samples"], 100);
    assert!(v["joint"]["t"].as_array().unwrap().len() <= 202);
    let (st, _) = call(&r, "GET", &format!("/api/sessions/{sid0}/summary?points=3"), None).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY);
    // The same angles assessed: |sin| repetitions of 2π s from −2° to the
    // peak − 2°; the first begins in the untrusted second (its trusted part
    // starts half way up) and the last is cut by the end: three whole ones.
    let (st, a) = call(&r, "GET", &format!("/api/sessions/{sid0}/assessment"), None).await;
    assert_eq!(st, StatusCode::OK, "{a}");
    let reps = a["repetitions"].as_array().unwrap();
    assert_eq!(reps.len(), 3, "{a}");
    assert!((a["max_flexion_deg"].as_f64().unwrap() - (peak0 - 2.0)).abs() < 0.1, "{a}");
    assert!((a["hyperextension_deg"].as_f64().unwrap() - 2.0).abs() < 0.1, "{a}");
    assert_eq!(a["extension_deficit_deg"], 0.0);
    assert!(a["flexion_vs_normal"][0]["source"].as_str().unwrap().contains("Orthopaedic"), "{a}");
    let (st, _) = call(&r, "GET", "/api/sessions/999/summary", None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
    let (st, prog) = call(&r, "GET", &format!("/api/patients/{pid}/progress"), None).await;
    assert_eq!(st, StatusCode::OK);
    let items = prog["items"].as_array().unwrap();
    assert_eq!(items.len(), 2);
    let roms: Vec<f64> = items.iter().map(|i| i["range_of_motion"]["rom_deg"].as_f64().unwrap()).collect();
    assert!((roms[0] - 90.0).abs() < 0.2 && (roms[1] - 110.0).abs() < 0.2, "{roms:?}: oldest first");
    // Computed once, then kept with the finished session.
    let (_, s0) = call(&r, "GET", &format!("/api/sessions/{sid0}"), None).await;
    assert!((s0["range_of_motion"]["rom_deg"].as_f64().unwrap() - roms[0]).abs() < 1e-9, "{s0}");
    let (st, _) = call(&r, "GET", "/api/patients/999/progress", None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
    // A session with nothing trusted says so.
    let (_, empty) = call(&r, "POST", "/api/sessions", Some(json!({ "patient_id": pid }))).await;
    let (st, e) = call(&r, "GET", &format!("/api/sessions/{}/assessment", empty["id"]), None).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    assert!(e["error"].as_str().unwrap_or_default().contains("no trusted"), "{e}");
}

#[tokio::test]
async fn health_says_503_when_the_database_does_not_answer() {
    let (r, store, _t) = setup().await;
    let (st, v) = call(&r, "GET", "/api/health", None).await;
    assert_eq!((st, v["database"].as_str()), (StatusCode::OK, Some("ok")), "{v}");
    store.close().await;
    let (st, v) = call(&r, "GET", "/api/health", None).await;
    assert_eq!(st, StatusCode::SERVICE_UNAVAILABLE, "{v}");
    assert_eq!(v["status"], "unavailable");
    assert!(v["database"].as_str().is_some_and(|d| d != "ok"), "{v}");
}

#[tokio::test]
async fn a_database_url_is_refused_not_taken_for_a_file_name() {
    let cwd = std::env::current_dir().unwrap();
    for url in ["postgres://gonio:gonio@127.0.0.1/clinic", "postgresql://h/db", "sqlite://x.db"] {
        let e = Store::open(std::path::Path::new(url)).await.err().expect(url).to_string();
        assert!(e.contains("database URL"), "{url}: {e}");
    }
    assert!(!cwd.join("postgres:").exists(), "no file was made for the URL");
}

/// A session of `peaks` repetitions (|sin|, 2π s each, trusted throughout).
async fn session_with_reps(r: &Api, store: &Store, body: Value, peak: f64) -> i64 {
    let (st, s) = call(r, "POST", "/api/sessions", Some(body)).await;
    assert_eq!(st, StatusCode::CREATED, "{s}");
    let sid = s["id"].as_i64().unwrap();
    let joint: Vec<Record> = (0..3000)
        .map(|i| {
            let t = f64::from(i) / 100.0;
            Record::Joint(JointRecord {
                t,
                angle_deg: (peak * (t * 0.5).sin().abs() + 5.0) as f32,
                euler_deg: [0.0; 3],
                uncertainty_deg: Some(1.0),
                flags: 1,
            })
        })
        .collect();
    store.write_chunks(&[Chunk { session_id: sid, stream: Stream::Joint, seq: 1, records: joint }]).await.unwrap();
    sid
}

#[tokio::test]
async fn clinical_fields_and_the_reports() {
    let (r, store, _t) = setup().await;
    // A patient as a clinic records them; a wrong vocabulary is refused.
    let (st, e) = call(&r, "POST", "/api/patients", Some(json!({ "name": "X", "sex": "F" }))).await;
    assert!(is_error(&e, StatusCode::UNPROCESSABLE_ENTITY), "{st} {e}");
    let (st, e) = call(&r, "POST", "/api/patients", Some(json!({ "name": "X", "diagnosis": "d".repeat(501) }))).await;
    assert!(
        is_error(&e, StatusCode::UNPROCESSABLE_ENTITY) && e["error"].as_str().unwrap().contains("diagnosis"),
        "{st} {e}"
    );
    let (st, p) = call(
        &r,
        "POST",
        "/api/patients",
        Some(json!({ "name": "Anna Bianchi", "code": "MRN-0042", "date_of_birth": "1961-03-09", "sex": "female",
                     "side": "left", "diagnosis": "distal humerus fracture, 6 weeks post-op" })),
    )
    .await;
    assert_eq!(st, StatusCode::CREATED, "{p}");
    assert_eq!((p["sex"].as_str(), p["side"].as_str()), (Some("female"), Some("left")), "{p}");
    let pid = p["id"].as_i64().unwrap();
    let (st, p2) = call(&r, "PUT", &format!("/api/patients/{pid}"), Some(json!({ "sex": "other" }))).await;
    assert_eq!(
        (st, p2["sex"].as_str(), p2["diagnosis"].as_str()),
        (StatusCode::OK, Some("other"), p["diagnosis"].as_str())
    );
    // Sessions carry the side measured and the movement.
    let (st, e) = call(&r, "POST", "/api/sessions", Some(json!({ "patient_id": pid, "movement": "abduction" }))).await;
    assert!(is_error(&e, StatusCode::UNPROCESSABLE_ENTITY), "{st} {e}");
    let left =
        session_with_reps(&r, &store, json!({ "patient_id": pid, "side": "left", "therapist": "Dr Verdi" }), 100.0)
            .await;
    let right = session_with_reps(&r, &store, json!({ "patient_id": pid, "side": "right" }), 125.0).await;
    let pron = session_with_reps(
        &r,
        &store,
        json!({ "patient_id": pid, "side": "left", "movement": "pronation_supination" }),
        60.0,
    )
    .await;
    let (_, s) = call(&r, "GET", &format!("/api/sessions/{left}"), None).await;
    assert_eq!((s["side"].as_str(), s["movement"].as_str()), (Some("left"), Some("flexion_extension")), "{s}");

    // The session's report: the patient, the session, the figures.
    let (st, rep) = call(&r, "GET", &format!("/api/sessions/{left}/report"), None).await;
    assert_eq!(st, StatusCode::OK, "{rep}");
    assert_eq!(rep["format"], "gonio-report/1");
    assert_eq!(rep["patient"]["code"], "MRN-0042");
    assert_eq!(rep["patient"]["affected_side"], "left");
    assert_eq!(rep["session"]["therapist"], "Dr Verdi");
    let age = rep["session"]["age_years"].as_u64().unwrap();
    assert!((64..=67).contains(&age), "{age}: born 1961, seen now");
    let a = &rep["session"]["assessment"];
    assert!((a["max_flexion_deg"].as_f64().unwrap() - 105.0).abs() < 0.1, "{a}");
    assert!((a["extension_deficit_deg"].as_f64().unwrap() - 5.0).abs() < 0.1, "{a}");
    assert_eq!(a["extension_norm"]["degrees"], 0.0);
    assert!(rep["session"]["validation"].as_array().unwrap().is_empty(), "not validated");
    // Pronation–supination recorded with the flexion angle is not assessed
    // (its figure is the `pronation` angle's), and says why instead of a
    // number.
    let (_, rep) = call(&r, "GET", &format!("/api/sessions/{pron}/report"), None).await;
    assert!(rep["session"]["assessment"].is_null(), "{rep}");
    assert!(rep["session"]["not_assessed"].as_str().unwrap().contains("joint angle `pronation`"), "{rep}");
    let (st, e) = call(&r, "GET", &format!("/api/sessions/{pron}/assessment"), None).await;
    assert!(is_error(&e, StatusCode::UNPROCESSABLE_ENTITY), "{st} {e}");

    // The patient's report: every session oldest first, left against right.
    let (st, rep) = call(&r, "GET", &format!("/api/patients/{pid}/report"), None).await;
    assert_eq!(st, StatusCode::OK, "{rep}");
    let ids: Vec<i64> = rep["sessions"].as_array().unwrap().iter().map(|s| s["id"].as_i64().unwrap()).collect();
    assert_eq!(ids, vec![left, right, pron]);
    let y = &rep["asymmetry"];
    assert_eq!((y["left_session_id"].as_i64(), y["right_session_id"].as_i64()), (Some(left), Some(right)), "{y}");
    // Maximum flexion 105° against 130°: 19.2 % of the better side.
    assert!((y["max_flexion_percent"].as_f64().unwrap() - 100.0 * 25.0 / 130.0).abs() < 0.2, "{y}");
    let (st, _) = call(&r, "GET", "/api/patients/999/report", None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
    let (st, _) = call(&r, "GET", "/api/sessions/999/report", None).await;
    assert_eq!(st, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn the_definitions_a_client_needs_are_the_servers_own() {
    // The dashboard reads the flag bits and stream names from here instead
    // of copying them (web/definitions.js): they must be the code's.
    use gonio::pipeline::joint_flags as f;
    let (r, _store, _t) = setup().await;
    let (st, v) = call(&r, "GET", "/api/definitions", None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let flag = |k: &str| v["joint_flags"][k].as_u64().map(|b| b as u8);
    assert_eq!(
        [flag("referenced"), flag("dedrifted"), flag("untrusted"), flag("still")],
        [Some(f::REFERENCED), Some(f::DEDRIFTED), Some(f::UNTRUSTED), Some(f::STILL)]
    );
    assert_eq!(v["streams"], json!(Stream::ALL));
    assert_eq!(v["sides"], json!(["left", "right"]));
    assert_eq!(v["methods"], json!(gonio::pipeline::METHODS));
    assert_eq!(v["trust_deg"]["stays_trusted_up_to"], json!(gonio::pipeline::flexion::LOSE_TRUST_DEG));
    assert_eq!(
        v["trust_deg_by_method"]["pronation"]["becomes_trusted_at_most"],
        json!(gonio::pipeline::pronation::MAX_TRUSTED_DEG)
    );
}
