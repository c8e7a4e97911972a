//! What several integration tests share: an account and its login, made
//! the way a user makes them (the account in the database, the login
//! through `POST /api/login`), and a server in-process on a real port
//! with a logged-in therapist.
#![allow(dead_code)]

use std::time::Duration;

use axum::body::Body as HttpBody;
use axum::http::{Request, StatusCode};
use gonio::api::{app, AppState};
use gonio::records::store::Store;
use gonio::sim::pty::VirtualRig;
use gonio::station::BoardSetup;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

pub const PASSWORD: &str = "elbow-flexion-42";

/// `$body` once per backend with `$p` the store's concrete pool (as
/// `gonio::records::store`'s own `on_pool!`, which is private to the crate).
macro_rules! on_test_pool {
    ($store:expr, $p:ident => $body:block) => {
        match $store.pool() {
            gonio::records::store::Pool::Sqlite($p) => $body,
            gonio::records::store::Pool::Postgres($p) => $body,
        }
    };
}

/// The PostgreSQL server the tests use instead of SQLite files, when set
/// (`postgres://USER:PASSWORD@HOST:PORT`, no database: each test gets a new
/// one). `.ci/run` runs the whole suite once without it and once with it,
/// on a server it starts (`scripts/pg-test.sh`).
pub const DATABASE_URL_VAR: &str = "GONIO_TEST_DATABASE_URL";

/// A new, empty database for one test's store: on the test PostgreSQL
/// server when [`DATABASE_URL_VAR`] is set, else a SQLite file at `path`.
pub fn fresh_target(path: &std::path::Path) -> gonio::records::store::Target {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    match std::env::var(DATABASE_URL_VAR) {
        Ok(base) => {
            let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
            let name = format!("gonio_test_{}_{}_{nanos}", std::process::id(), N.fetch_add(1, Ordering::Relaxed));
            gonio::records::store::Target::Postgres(format!("{}/{name}", base.trim_end_matches('/')))
        }
        Err(_) => gonio::records::store::Target::Sqlite(path.to_path_buf()),
    }
}

/// A store on [`fresh_target`].
pub async fn fresh_store(path: &std::path::Path) -> Store {
    let target = fresh_target(path);
    Store::connect(&target).await.unwrap_or_else(|e| panic!("{target}: {e}"))
}

/// Whether the tests run on PostgreSQL.
pub fn on_postgres() -> bool {
    std::env::var(DATABASE_URL_VAR).is_ok()
}

/// One integer a test reads straight from the database (`$1` bound to
/// `bind` when given).
pub async fn query_i64(store: &Store, sql: &str, bind: Option<&str>) -> i64 {
    // A parameter the statement does not name is an error on PostgreSQL.
    on_test_pool!(store, p => {
        let q = sqlx::query_as::<_, (i64,)>(sql);
        let q = match bind { Some(b) => q.bind(b), None => q };
        q.fetch_one(p).await.unwrap().0
    })
}

/// A column of text a test reads straight from the database.
pub async fn query_strings(store: &Store, sql: &str, bind: Option<i64>) -> Vec<String> {
    let rows: Vec<(String,)> = on_test_pool!(store, p => {
        let q = sqlx::query_as(sql);
        let q = match bind { Some(b) => q.bind(b), None => q };
        q.fetch_all(p).await.unwrap()
    });
    rows.into_iter().map(|r| r.0).collect()
}

/// Creates the account and logs it in; returns the `Cookie` header value.
pub async fn login_as(router: &axum::Router, store: &Store, name: &str, role: &str) -> String {
    gonio::auth::create_user(store, name, PASSWORD, role).await.unwrap();
    login(router, name, PASSWORD).await.expect("the new account logs in")
}

/// Logs in; the `Cookie` header value, or the refusal's status.
pub async fn login(router: &axum::Router, name: &str, password: &str) -> Result<String, StatusCode> {
    let body = serde_json::json!({ "username": name, "password": password }).to_string();
    let req =
        Request::post("/api/login").header("content-type", "application/json").body(HttpBody::from(body)).unwrap();
    let resp = router.clone().oneshot(req).await.unwrap();
    if resp.status() != StatusCode::OK {
        return Err(resp.status());
    }
    let cookie = resp.headers().get("set-cookie").expect("a login sets the cookie").to_str().unwrap();
    Ok(cookie.split(';').next().unwrap().to_string())
}

/// The router alone (for `oneshot`), on a fresh database, with these
/// login settings and `Host` names (empty: any).
pub async fn router_with(auth: gonio::auth::Auth, hosts: Vec<String>) -> (axum::Router, Store, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let store = fresh_store(&tmp.path().join("g.db")).await;
    let hub = gonio::station::start(store.clone(), BoardSetup::default(), gonio::clock::Clock::default());
    let (tx, shutdown) = tokio::sync::watch::channel(false);
    std::mem::forget(tx);
    let mut state = AppState::new(hub, store.clone(), vec![], shutdown);
    state.auth = auth;
    state.hosts = std::sync::Arc::new(hosts);
    (app(state, None), store, tmp)
}

/// A server in-process: the router (for `oneshot`) and a real listening
/// port (for WebSockets), with a logged-in therapist's cookie.
pub struct Server {
    pub router: axum::Router,
    pub addr: std::net::SocketAddr,
    pub store: Store,
    pub cookie: String,
    pub clock: gonio::clock::Clock,
    _shutdown: tokio::sync::watch::Sender<bool>,
}

/// A server on a fresh store (see [`fresh_store`]; `db` is the SQLite file).
pub async fn server(db: &std::path::Path) -> Server {
    server_on(fresh_store(db).await).await
}

pub async fn server_on(store: Store) -> Server {
    server_with(store, gonio::auth::Auth::default()).await
}

pub async fn server_with(store: Store, auth: gonio::auth::Auth) -> Server {
    start(store, auth, true).await
}

/// A second server on a store another test server already made its
/// therapist in (a shared database): it logs that account in.
pub async fn server_joining(store: Store) -> Server {
    start(store, gonio::auth::Auth::default(), false).await
}

async fn start(store: Store, auth: gonio::auth::Auth, make_account: bool) -> Server {
    let clock = gonio::clock::Clock::default();
    let hub = gonio::station::start(store.clone(), BoardSetup::default(), clock);
    let (tx, shutdown) = tokio::sync::watch::channel(false);
    let mut state = AppState::new(hub, store.clone(), vec![], shutdown);
    state.auth = auth;
    let router = app(state, None);
    let cookie = if make_account {
        login_as(&router, &store, "therapist", "therapist").await
    } else {
        login(&router, "therapist", PASSWORD).await.expect("the shared account logs in")
    };
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let r = router.clone();
    tokio::spawn(async move { axum::serve(listener, r).await.unwrap() });
    Server { router, addr, store, cookie, clock, _shutdown: tx }
}

pub async fn call(s: &Server, method: &str, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    call_as(s, &s.cookie, method, uri, body).await
}

/// [`call`] with another login's cookie.
pub async fn call_as(s: &Server, cookie: &str, method: &str, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    call_router(&s.router, cookie, method, uri, body).await
}

/// A request to a router with a login's cookie: `(status, JSON body)`.
pub async fn call_router(
    router: &axum::Router,
    cookie: &str,
    method: &str,
    uri: &str,
    body: Option<Value>,
) -> (StatusCode, Value) {
    let req =
        Request::builder().method(method).uri(uri).header("content-type", "application/json").header("cookie", cookie);
    let req = req.body(HttpBody::from(body.map(|b| b.to_string()).unwrap_or_default())).unwrap();
    let resp = router.clone().oneshot(req).await.unwrap();
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    (status, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

pub async fn wait_streaming(s: &Server, n: usize) -> Vec<Value> {
    for _ in 0..100 {
        let (_, v) = call(s, "GET", "/api/stations/1/devices", None).await;
        let d = v["devices"].as_array().cloned().unwrap_or_default();
        if d.len() == n && d.iter().all(|d| d["state"] == "streaming" && d["rate_hz"].as_f64().unwrap_or(0.0) > 50.0) {
            return d;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    panic!("devices never all streamed");
}

pub fn port_of(devices: &[Value], role: &str) -> String {
    devices.iter().find(|d| d["role"] == role).unwrap_or_else(|| panic!("no {role} in {devices:?}"))["port"]
        .as_str()
        .unwrap()
        .to_string()
}

/// Connects the rig's three devices and assigns their roles.
pub async fn connect_rig(s: &Server, rig: &VirtualRig) -> Vec<Value> {
    for (d, role) in [(&rig.upper, "upper_arm"), (&rig.forearm, "forearm"), (&rig.encoder, "encoder")] {
        let port = d.link.to_string_lossy().to_string();
        let (st, _) = call(s, "POST", "/api/stations/1/devices", Some(json!({ "port": port }))).await;
        assert_eq!(st, StatusCode::CREATED);
        let (st, v) = call(s, "PUT", "/api/stations/1/devices/role", Some(json!({ "port": port, "role": role }))).await;
        assert_eq!(st, StatusCode::OK, "{v}");
    }
    wait_streaming(s, 3).await
}

/// Starts a recording with `body` as its session's fields; its session id.
pub async fn start_recording(s: &Server, body: Value) -> i64 {
    let (st, v) = call(s, "POST", "/api/stations/1/acquisition/start", Some(body)).await;
    assert_eq!(st, StatusCode::CREATED, "{v}");
    v["session_id"].as_i64().unwrap()
}

/// The live feed, opened with the server's login.
pub async fn live(
    s: &Server,
) -> tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>> {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://{}/api/stations/1/live", s.addr).into_client_request().unwrap();
    req.headers_mut().insert("cookie", s.cookie.parse().unwrap());
    tokio_tungstenite::connect_async(req).await.unwrap().0
}
