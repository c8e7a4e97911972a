//! The server under abuse, a test per finding of the probe (issue 18):
//! parallel logins, lockouts turned on the real user, headers and hosts,
//! credentials that outlived a password, ports that are not serial ports,
//! roles, the audit trail and forwarded addresses. Each failed on the code
//! before. (Memory, connection floods and slow clients are measured by
//! `cargo run --release -p gonio-bench --bin abuse`, not timed here.)

use std::net::SocketAddr;

use axum::body::Body as HttpBody;
use axum::extract::ConnectInfo;
use axum::http::{Request, StatusCode};
use gonio::auth::{Auth, Lifetimes};
use gonio::records::store::Store;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

mod common;
use common::PASSWORD;

struct Api {
    router: axum::Router,
    store: Store,
    _tmp: tempfile::TempDir,
}

async fn api_with(auth: Auth, hosts: Vec<String>) -> Api {
    let (router, store, tmp) = common::router_with(auth, hosts).await;
    Api { router, store, _tmp: tmp }
}

async fn api() -> Api {
    api_with(Auth::default(), vec![]).await
}

/// A request from `peer` (as a real connection would carry it).
async fn send(
    a: &Api,
    peer: [u8; 4],
    method: &str,
    uri: &str,
    headers: &[(&str, &str)],
    body: Option<Value>,
) -> (StatusCode, axum::http::HeaderMap, Value) {
    let mut req = Request::builder().method(method).uri(uri).header("content-type", "application/json");
    // As a browser at the default address sends it, unless the test says.
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        req = req.header("host", "127.0.0.1:8080");
    }
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let mut req = req.body(HttpBody::from(body.map(|b| b.to_string()).unwrap_or_default())).unwrap();
    req.extensions_mut().insert(ConnectInfo(SocketAddr::from((peer, 40_000))));
    let resp = a.router.clone().oneshot(req).await.unwrap();
    let (st, h) = (resp.status(), resp.headers().clone());
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    (st, h, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

const HERE: [u8; 4] = [127, 0, 0, 1];

async fn login(a: &Api, peer: [u8; 4], user: &str, password: &str) -> Result<String, StatusCode> {
    let (st, h, _) =
        send(a, peer, "POST", "/api/login", &[], Some(json!({ "username": user, "password": password }))).await;
    if st != StatusCode::OK {
        return Err(st);
    }
    Ok(h["set-cookie"].to_str().unwrap().split(';').next().unwrap().to_string())
}

async fn user(a: &Api, name: &str, role: &str) -> String {
    gonio::auth::create_user(&a.store, name, PASSWORD, role).await.unwrap();
    login(a, HERE, name, PASSWORD).await.unwrap()
}

async fn as_(a: &Api, cookie: &str, method: &str, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    let (st, _, v) = send(a, HERE, method, uri, &[("cookie", cookie)], body).await;
    (st, v)
}

async fn count(a: &Api, sql: &str) -> i64 {
    common::query_i64(&a.store, sql, None).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parallel_wrong_logins_get_their_share_of_hashing_and_no_more() {
    let a = std::sync::Arc::new(api().await);
    gonio::auth::create_user(&a.store, "ana", PASSWORD, "therapist").await.unwrap();
    let tasks: Vec<_> = (0..250)
        .map(|i| {
            let a = a.clone();
            tokio::spawn(async move {
                let name = if i % 2 == 0 { "ana".to_string() } else { format!("user{i}") };
                login(&a, [10, 0, 0, 66], &name, "wrong password!").await.unwrap_err()
            })
        })
        .collect();
    let mut by_status = std::collections::BTreeMap::new();
    for t in tasks {
        *by_status.entry(t.await.unwrap().as_u16()).or_insert(0) += 1;
    }
    let hashed = by_status.get(&401).copied().unwrap_or(0);
    assert!(hashed <= gonio::auth::limiter::PER_ADDRESS, "{by_status:?}");
    assert!(hashed >= 1, "{by_status:?}");
    assert!(by_status.keys().all(|s| [401, 429, 503].contains(s)), "{by_status:?}");
    let failed = count(&a, "SELECT COUNT(*) FROM audit_log WHERE action = 'login.failed'").await;
    assert_eq!(failed, hashed as i64);
    // The real user, elsewhere, is not affected.
    assert!(login(&a, [10, 0, 0, 2], "ana", PASSWORD).await.is_ok());
}

#[tokio::test]
async fn an_attacker_cannot_lock_the_real_user_out() {
    let a = api().await;
    let admin = user(&a, "admin", "admin").await;
    gonio::auth::create_user(&a.store, "ana", PASSWORD, "therapist").await.unwrap();
    let attacker = [10, 0, 0, 66];
    let mut refused = 0;
    for _ in 0..10 {
        if login(&a, attacker, "ana", "wrong password!").await == Err(StatusCode::TOO_MANY_REQUESTS) {
            refused += 1;
        }
    }
    assert!(refused > 0, "the attacker's pair waits");
    assert_eq!(login(&a, attacker, "ana", PASSWORD).await.unwrap_err(), StatusCode::TOO_MANY_REQUESTS);
    // Ana, from her own computer, logs in at once.
    assert!(login(&a, [10, 0, 0, 2], "ana", PASSWORD).await.is_ok());
    // An admin lifts every wait on the account.
    let (st, v) = as_(&a, &admin, "GET", "/api/users", None).await;
    assert_eq!(st, StatusCode::OK);
    let id = v["items"].as_array().unwrap().iter().find(|u| u["username"] == "ana").unwrap()["id"].as_i64().unwrap();
    let (st, v) = as_(&a, &admin, "POST", &format!("/api/users/{id}/unlock"), None).await;
    assert_eq!((st, v["addresses"].as_u64()), (StatusCode::OK, Some(1)), "{v}");
    assert!(login(&a, attacker, "ana", PASSWORD).await.is_ok(), "unlocked");
    assert_eq!(count(&a, "SELECT COUNT(*) FROM audit_log WHERE action = 'user.unlock'").await, 1);
}

#[tokio::test]
async fn failed_logins_do_not_use_up_the_setup_secret() {
    let a = api().await;
    // Logins as "(setup)" (or anything) count for logins, not for setup.
    for _ in 0..30 {
        let _ = login(&a, HERE, "(setup)", "wrong password!").await;
    }
    let (st, _, v) = send(&a, HERE, "GET", "/api/setup", &[], None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    // No secret armed in this router: a wrong one is a 403, not a 429.
    let body = json!({ "token": "wrong", "username": "admin", "password": PASSWORD });
    let (st, _, v) = send(&a, HERE, "POST", "/api/setup", &[], Some(body)).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "{v}");
}

#[tokio::test]
async fn every_answer_carries_the_security_headers_and_api_answers_are_not_stored() {
    let a = api().await;
    let cookie = user(&a, "ana", "therapist").await;
    for (uri, api) in [("/api/health", true), ("/api/sessions", true), ("/api/nowhere", true), ("/index.html", false)] {
        let (_, h, _) = send(&a, HERE, "GET", uri, &[("cookie", &cookie)], None).await;
        let csp = h.get("content-security-policy").map(|v| v.to_str().unwrap().to_string()).unwrap_or_default();
        for part in ["default-src 'self'", "frame-ancestors 'none'", "object-src 'none'", "base-uri 'none'"] {
            assert!(csp.contains(part), "{uri}: CSP `{csp}` lacks {part}");
        }
        assert_eq!(h["x-content-type-options"], "nosniff", "{uri}");
        assert_eq!(h["x-frame-options"], "DENY", "{uri}");
        assert_eq!(h["referrer-policy"], "no-referrer", "{uri}");
        assert_eq!(h.get("cache-control").is_some_and(|v| v == "no-store"), api, "{uri}");
    }
}

#[tokio::test]
async fn a_host_the_server_is_not_is_refused_and_the_origin_scheme_counts() {
    let hosts = gonio::api::guard::hosts_for("127.0.0.1:8080".parse().unwrap(), &[]);
    let a = api_with(Auth::default(), hosts).await;
    let cookie = user(&a, "ana", "therapist").await;
    // DNS rebinding: a page on evil.example, its name resolving here.
    let (st, _, v) =
        send(&a, HERE, "GET", "/api/sessions", &[("host", "evil.example:8080"), ("cookie", &cookie)], None).await;
    assert_eq!(st, StatusCode::MISDIRECTED_REQUEST, "{v}");
    for ok in ["127.0.0.1:8080", "localhost:8080", "LOCALHOST:8080"] {
        let (st, _, v) = send(&a, HERE, "GET", "/api/sessions", &[("host", ok), ("cookie", &cookie)], None).await;
        assert_eq!(st, StatusCode::OK, "{ok}: {v}");
    }
    let h = [("host", "127.0.0.1:8080"), ("cookie", &cookie as &str), ("origin", "ftp://127.0.0.1:8080")];
    let (st, _, v) = send(&a, HERE, "POST", "/api/patients", &h, Some(json!({ "name": "P" }))).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "another scheme is another origin: {v}");
}

#[tokio::test]
async fn api_tokens_end_with_the_password_and_the_account() {
    let a = api().await;
    let admin = user(&a, "admin", "admin").await;
    let ana = user(&a, "ana", "therapist").await;
    let token = |cookie: String| {
        let a = &a;
        async move {
            let (st, v) = as_(a, &cookie, "POST", "/api/tokens", Some(json!({ "name": "export" }))).await;
            assert_eq!(st, StatusCode::CREATED, "{v}");
            format!("Bearer {}", v["token"].as_str().unwrap())
        }
    };
    let works = |t: String| {
        let a = &a;
        async move { send(a, HERE, "GET", "/api/sessions", &[("authorization", &t)], None).await.0 == StatusCode::OK }
    };
    let ana_id = count(&a, "SELECT id FROM users WHERE username = 'ana'").await;
    // Her own new password.
    let t = token(ana.clone()).await;
    assert!(works(t.clone()).await);
    let new_pw = "another-password-1";
    let (st, v) = as_(&a, &ana, "PUT", "/api/me/password", Some(json!({ "current": PASSWORD, "new": new_pw }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    assert!(!works(t).await, "a password change revokes the tokens");
    // An admin's reset.
    let ana = login(&a, HERE, "ana", new_pw).await.unwrap();
    let t = token(ana.clone()).await;
    let (st, _) = as_(&a, &admin, "PUT", &format!("/api/users/{ana_id}"), Some(json!({ "password": PASSWORD }))).await;
    assert_eq!(st, StatusCode::OK);
    assert!(!works(t).await, "a reset revokes the tokens");
    // Disabled, then enabled again.
    let ana = login(&a, HERE, "ana", PASSWORD).await.unwrap();
    let t = token(ana).await;
    for disabled in [true, false] {
        let (st, _) =
            as_(&a, &admin, "PUT", &format!("/api/users/{ana_id}"), Some(json!({ "disabled": disabled }))).await;
        assert_eq!(st, StatusCode::OK);
    }
    assert!(!works(t).await, "a disable revokes the tokens for good");
}

#[tokio::test]
async fn wrong_current_passwords_are_limited_and_audited() {
    let a = api().await;
    let ana = user(&a, "ana", "therapist").await;
    let mut statuses = Vec::new();
    for _ in 0..8 {
        let body = json!({ "current": "not my password", "new": "another-password-1" });
        statuses.push(as_(&a, &ana, "PUT", "/api/me/password", Some(body)).await.0.as_u16());
    }
    assert!(statuses.contains(&429), "{statuses:?}");
    let failed = count(&a, "SELECT COUNT(*) FROM audit_log WHERE action = 'user.password.failed'").await;
    assert_eq!(failed, statuses.iter().filter(|s| **s == 403).count() as i64, "{statuses:?}");
}

/// A pseudo-terminal, as a USB serial adapter's device shows up.
fn pty() -> (std::os::fd::OwnedFd, std::os::fd::OwnedFd, String) {
    use std::os::fd::FromRawFd;
    let (mut m, mut s) = (0, 0);
    // SAFETY: openpty writes two descriptors; the other arguments may be null.
    let rc = unsafe { libc::openpty(&mut m, &mut s, std::ptr::null_mut(), std::ptr::null(), std::ptr::null()) };
    assert_eq!(rc, 0);
    // SAFETY: the descriptors are ours, just opened.
    let (m, s) = unsafe { (std::os::fd::OwnedFd::from_raw_fd(m), std::os::fd::OwnedFd::from_raw_fd(s)) };
    let path = std::fs::read_link(format!("/proc/self/fd/{}", std::os::fd::AsRawFd::as_raw_fd(&s))).unwrap();
    (m, s, path.to_string_lossy().into_owned())
}

#[tokio::test]
async fn only_serial_ports_are_opened_and_only_so_many() {
    let a = api().await;
    let ana = user(&a, "ana", "therapist").await;
    let mut answers = Vec::new();
    for port in ["/etc/shadow", "/etc/no-such-file", "/dev/null", "/tmp", "relative/path"] {
        let (st, v) = as_(&a, &ana, "POST", "/api/stations/1/devices", Some(json!({ "port": port }))).await;
        assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{port}: {v}");
        answers.push(v["error"].as_str().unwrap().replace(port, "PORT"));
    }
    answers.dedup();
    assert_eq!(answers.len(), 1, "one answer for every non-port, existing or not: {answers:?}");
    let ptys: Vec<_> = (0..=gonio::station::MAX_DEVICES).map(|_| pty()).collect();
    for (k, (_, _, path)) in ptys.iter().enumerate() {
        let (st, v) = as_(&a, &ana, "POST", "/api/stations/1/devices", Some(json!({ "port": path }))).await;
        let expected = if k < gonio::station::MAX_DEVICES { StatusCode::CREATED } else { StatusCode::CONFLICT };
        assert_eq!(st, expected, "device {k} ({path}): {v}");
    }
}

#[tokio::test]
async fn a_therapist_cannot_delete_a_recorded_session_nor_rename_its_therapist() {
    let a = api().await;
    let admin = user(&a, "admin", "admin").await;
    let ana = user(&a, "ana", "therapist").await;
    let (_, s) = as_(&a, &ana, "POST", "/api/sessions", Some(json!({}))).await;
    let uri = format!("/api/sessions/{}", s["id"]);
    let (st, v) = as_(&a, &ana, "DELETE", &uri, None).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "{v}");
    let (st, v) = as_(&a, &ana, "PUT", &uri, Some(json!({ "therapist": "bruno" }))).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "{v}");
    // Both refusals are on the audit trail.
    assert_eq!(count(&a, "SELECT COUNT(*) FROM audit_log WHERE action = 'refused' AND username = 'ana'").await, 2);
    let (st, _) = as_(&a, &admin, "PUT", &uri, Some(json!({ "therapist": "bruno" }))).await;
    assert_eq!(st, StatusCode::OK, "an admin corrects it");
    let (st, _) = as_(&a, &admin, "DELETE", &uri, None).await;
    assert_eq!(st, StatusCode::OK);
}

#[tokio::test]
async fn the_audit_trail_tells_tokens_from_logins_and_cuts_long_input() {
    let a = api().await;
    let ana = user(&a, "ana", "therapist").await;
    let (_, v) = as_(&a, &ana, "POST", "/api/tokens", Some(json!({ "name": "export" }))).await;
    let bearer = format!("Bearer {}", v["token"].as_str().unwrap());
    let (_, p) = as_(&a, &ana, "POST", "/api/patients", Some(json!({ "name": "P" }))).await;
    let uri = format!("/api/patients/{}", p["id"]);
    assert_eq!(send(&a, HERE, "GET", &uri, &[("authorization", &bearer)], None).await.0, StatusCode::OK);
    assert_eq!(as_(&a, &ana, "GET", &uri, None).await.0, StatusCode::OK);
    let vias =
        common::query_strings(&a.store, "SELECT via FROM audit_log WHERE action = 'patient.view' ORDER BY id", None)
            .await;
    assert_eq!(vias, ["token", "session"]);
    let long = "x".repeat(60_000);
    assert_eq!(login(&a, HERE, &long, "wrong password!").await.unwrap_err(), StatusCode::UNAUTHORIZED);
    let stored = count(&a, "SELECT CAST(MAX(LENGTH(username)) AS BIGINT) FROM audit_log").await;
    assert!(stored < 300, "{stored} characters stored");
}

#[tokio::test]
async fn behind_the_proxy_only_the_proxy_names_clients() {
    let proxy = [10, 9, 9, 9];
    let a = api_with(Auth::with_trusted_proxies(Lifetimes::default(), vec![proxy.into()]), vec![]).await;
    let body = |i: usize| Some(json!({ "username": format!("u{i}"), "password": "wrong password!" }));
    // A client reaching the backend directly names a new address each time:
    // it is counted as itself.
    let mut last = StatusCode::OK;
    for i in 0..=gonio::auth::limiter::PER_ADDRESS {
        let xff = format!("198.51.100.{i}");
        last = send(&a, [192, 0, 2, 1], "POST", "/api/login", &[("x-forwarded-for", &xff)], body(i)).await.0;
    }
    assert_eq!(last, StatusCode::TOO_MANY_REQUESTS);
    // Through the proxy each client is its own.
    for i in 0..=gonio::auth::limiter::PER_ADDRESS {
        let xff = format!("198.51.100.{i}");
        let st = send(&a, proxy, "POST", "/api/login", &[("x-forwarded-for", &xff)], body(i)).await.0;
        assert_eq!(st, StatusCode::UNAUTHORIZED, "client {i}");
    }
}

/// The API behind the real server loop (`gonio serve`'s), on a loopback port.
async fn served(limits: gonio::api::serve::Limits) -> (SocketAddr, Api) {
    let a = api().await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = a.router.clone();
    tokio::spawn(gonio::api::serve::serve(listener, router, limits, std::future::pending()));
    (addr, a)
}

/// What the server sends back on a raw connection within `within`: the
/// bytes, and whether it closed the connection.
async fn read_for(s: &mut tokio::net::TcpStream, within: std::time::Duration) -> (String, bool) {
    use tokio::io::AsyncReadExt;
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return (String::from_utf8_lossy(&out).into_owned(), true),
            Ok(Ok(n)) => out.extend_from_slice(&buf[..n]),
            Err(_) => return (String::from_utf8_lossy(&out).into_owned(), false),
        }
    }
}

async fn health(addr: SocketAddr) -> Option<String> {
    use tokio::io::AsyncWriteExt;
    let mut s = tokio::net::TcpStream::connect(addr).await.ok()?;
    s.write_all(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").await.ok()?;
    let (text, _) = read_for(&mut s, std::time::Duration::from_secs(5)).await;
    text.lines().next().map(str::to_string)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_announced_too_large_is_refused_before_it_is_awaited() {
    use tokio::io::AsyncWriteExt;
    let (addr, _a) = served(Default::default()).await;
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    let head = "POST /api/login HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 99999999999\r\n\r\n{\"a\":1234}\r\n";
    s.write_all(head.as_bytes()).await.unwrap();
    let (text, _) = read_for(&mut s, std::time::Duration::from_secs(5)).await;
    assert!(text.starts_with("HTTP/1.1 413"), "{text:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_and_idle_clients_are_closed_and_health_answers_meanwhile() {
    use tokio::io::AsyncWriteExt;
    let limits = gonio::api::serve::Limits { connections: 20, header_read: std::time::Duration::from_secs(1) };
    let (addr, _a) = served(limits).await;
    // 50 clients: some send half a header and stop (slowloris), the rest
    // say nothing at all.
    let mut clients = Vec::new();
    for k in 0..50 {
        let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
        if k % 2 == 0 {
            s.write_all(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").await.unwrap();
        }
        clients.push(s);
    }
    // Past the cap they were closed at once; the others within the
    // header-read time (1 s here, 10 s in `gonio serve`).
    let mut closed = 0;
    for s in &mut clients {
        if read_for(s, std::time::Duration::from_secs(4)).await.1 {
            closed += 1;
        }
    }
    assert_eq!(closed, 50, "every slow or idle client was closed");
    assert_eq!(health(addr).await.as_deref(), Some("HTTP/1.1 200 OK"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_holding_every_slot_make_room_for_a_real_client() {
    // The header-read time is long here: the idle ones are not timed out,
    // they are the longest idle when a client needs the room.
    let limits = gonio::api::serve::Limits { connections: 20, header_read: std::time::Duration::from_secs(60) };
    let (addr, _a) = served(limits).await;
    let mut idle = Vec::new();
    for _ in 0..50 {
        idle.push(tokio::net::TcpStream::connect(addr).await.unwrap());
    }
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    for _ in 0..5 {
        assert_eq!(health(addr).await.as_deref(), Some("HTTP/1.1 200 OK"), "while 20 idle connections hold the slots");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_account_opens_so_many_live_views_and_no_more() {
    let tmp = tempfile::tempdir().unwrap();
    let s = common::server(&tmp.path().join("g.db")).await;
    let mut open = Vec::new();
    for _ in 0..gonio::api::live::MAX_PER_USER {
        open.push(common::live(&s).await);
    }
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://{}/api/stations/1/live", s.addr).into_client_request().unwrap();
    req.headers_mut().insert("cookie", s.cookie.parse().unwrap());
    match tokio_tungstenite::connect_async(req).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => assert_eq!(r.status(), StatusCode::TOO_MANY_REQUESTS),
        other => panic!("a live view past the limit: {:?}", other.map(|_| ())),
    }
    // Closing one frees its place.
    drop(open.pop());
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    open.push(common::live(&s).await);
}
