//! Accounts and access through the router: nothing but health, the
//! document, login and setup without a login; the first-run setup; the
//! cookie; expiry and logout; failed-login limits; roles; cross-site
//! requests; read-only API tokens; the audit trail; and two people editing
//! the same session at once.

use axum::body::Body as HttpBody;
use axum::http::{Request, StatusCode};
use gonio::auth::{Auth, Lifetimes};
use gonio::records::store::Store;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

mod common;
use common::{login, login_as, PASSWORD};

async fn setup_with(auth: Auth) -> (axum::Router, Store, tempfile::TempDir) {
    common::router_with(auth, vec![]).await
}

async fn setup() -> (axum::Router, Store, tempfile::TempDir) {
    setup_with(Auth::default()).await
}

/// A request with these headers; status, headers, JSON body.
async fn send(
    r: &axum::Router,
    method: &str,
    uri: &str,
    headers: &[(&str, &str)],
    body: Option<Value>,
) -> (StatusCode, axum::http::HeaderMap, Value) {
    let mut req = Request::builder().method(method).uri(uri).header("content-type", "application/json");
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let resp = r
        .clone()
        .oneshot(req.body(HttpBody::from(body.map(|b| b.to_string()).unwrap_or_default())).unwrap())
        .await
        .unwrap();
    let (st, h) = (resp.status(), resp.headers().clone());
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    (st, h, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

async fn as_(r: &axum::Router, cookie: &str, method: &str, uri: &str, body: Option<Value>) -> (StatusCode, Value) {
    let (st, _, v) = send(r, method, uri, &[("cookie", cookie)], body).await;
    (st, v)
}

const OPEN: [&str; 4] = ["/api/health", "/api/openapi.json", "/api/login", "/api/setup"];

#[tokio::test]
async fn every_route_but_the_open_ones_needs_a_login() {
    let (r, store, _t) = setup().await;
    let (st, _, doc) = send(&r, "GET", "/api/openapi.json", &[], None).await;
    assert_eq!(st, StatusCode::OK, "the document is open");
    let mut closed = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in ["get", "post", "put", "delete"] {
            if item.get(method).is_none() {
                continue;
            }
            let uri = path.replace("{id}", "1");
            let (st, _, v) = send(&r, &method.to_uppercase(), &uri, &[], Some(json!({}))).await;
            if OPEN.contains(&path.as_str()) {
                assert_ne!(st, StatusCode::UNAUTHORIZED, "{method} {path} is open");
                assert!(item[method]["security"] == json!([{}]), "{method} {path}: the document says it is open");
            } else {
                assert_eq!(st, StatusCode::UNAUTHORIZED, "{method} {path} without a login: {v}");
                assert!(v["error"].as_str().unwrap().contains("log in"), "{v}");
                closed += 1;
            }
        }
    }
    assert!(closed >= 39, "{closed} closed operations");
    // Unknown routes, a made-up cookie and a made-up token are no way in.
    let (st, _, v) = send(&r, "GET", "/api/nothing-here", &[], None).await;
    assert_eq!(st, StatusCode::UNAUTHORIZED, "{v}");
    let forged = [("cookie", "gonio_session=0000000000000000000000000000000000000000000000000000000000000000")];
    assert_eq!(send(&r, "GET", "/api/patients", &forged, None).await.0, StatusCode::UNAUTHORIZED);
    let bearer = [("authorization", "Bearer gonio_0123456789abcdef")];
    assert_eq!(send(&r, "GET", "/api/patients", &bearer, None).await.0, StatusCode::UNAUTHORIZED);
    // The WebSocket too: an upgrade without a login is refused before it is one.
    let ws = [
        ("connection", "upgrade"),
        ("upgrade", "websocket"),
        ("sec-websocket-version", "13"),
        ("sec-websocket-key", "dGhlIHNhbXBsZSBub25jZQ=="),
    ];
    assert_eq!(send(&r, "GET", "/api/stations/1/live", &ws, None).await.0, StatusCode::UNAUTHORIZED);
    // Nothing was stored in the clear: the hash is argon2id.
    login_as(&r, &store, "ana", "therapist").await;
    let hash = common::query_strings(&store, "SELECT password_hash FROM users", None).await.remove(0);
    assert!(hash.starts_with("$argon2id$") && !hash.contains(PASSWORD), "{hash}");
}

#[tokio::test]
async fn first_run_setup_with_the_console_secret_once() {
    let auth = Auth::default();
    let secret = auth.arm_setup();
    let (r, store, _t) = setup_with(auth).await;
    let (_, _, v) = send(&r, "GET", "/api/setup", &[], None).await;
    assert_eq!(v["needed"], true);
    let body = |token: &str, pw: &str| Some(json!({ "token": token, "username": "clinic-admin", "password": pw }));
    let (st, _, _) = send(&r, "POST", "/api/setup", &[], body("not-the-secret", PASSWORD)).await;
    assert_eq!(st, StatusCode::FORBIDDEN);
    let (st, _, v) = send(&r, "POST", "/api/setup", &[], body(&secret, "short")).await;
    assert_eq!(st, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    let (st, h, v) = send(&r, "POST", "/api/setup", &[], body(&secret, PASSWORD)).await;
    assert_eq!(st, StatusCode::CREATED, "a bad password does not use up the secret: {v}");
    assert_eq!(v["user"]["role"], "admin");
    let cookie = h["set-cookie"].to_str().unwrap().split(';').next().unwrap().to_string();
    let (st, me) = as_(&r, &cookie, "GET", "/api/me", None).await;
    assert_eq!((st, me["user"]["username"].as_str()), (StatusCode::OK, Some("clinic-admin")));
    // Used up: neither the secret nor a second setup works.
    let (st, _, _) = send(&r, "POST", "/api/setup", &[], body(&secret, PASSWORD)).await;
    assert_eq!(st, StatusCode::CONFLICT);
    assert_eq!(send(&r, "GET", "/api/setup", &[], None).await.2["needed"], false);
    assert_eq!(store.user_count().await.unwrap(), 1);
}

#[tokio::test]
async fn login_cookie_logout_and_expiry() {
    let (r, store, _t) = setup().await;
    gonio::auth::create_user(&store, "ana", PASSWORD, "therapist").await.unwrap();
    let (st, h, v) =
        send(&r, "POST", "/api/login", &[], Some(json!({ "username": "ana", "password": PASSWORD }))).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let set = h["set-cookie"].to_str().unwrap();
    for attr in ["HttpOnly", "SameSite=Strict", "Path=/", "Max-Age=43200"] {
        assert!(set.contains(attr), "{attr} missing: {set}");
    }
    assert!(!set.contains("Secure"), "not behind a TLS proxy");
    let cookie = set.split(';').next().unwrap().to_string();
    assert_eq!(as_(&r, &cookie, "GET", "/api/patients", None).await.0, StatusCode::OK);
    // The database holds only the token's digest.
    let secret = cookie.split_once('=').unwrap().1;
    let n = common::query_i64(&store, "SELECT COUNT(*) FROM login_sessions WHERE token_hash = $1", Some(secret)).await;
    assert_eq!(n, 0);

    let (st, h, _) = send(&r, "POST", "/api/logout", &[("cookie", &cookie)], None).await;
    assert_eq!(st, StatusCode::OK);
    assert!(h["set-cookie"].to_str().unwrap().contains("Max-Age=0"));
    assert_eq!(as_(&r, &cookie, "GET", "/api/patients", None).await.0, StatusCode::UNAUTHORIZED, "logged out");

    // A login ends at its expiry. Times are whole Unix seconds, so a
    // 1-second lifetime can already be over at the next request (a login
    // at 100.95 s expires at 101): 3 s leaves the first request 2 s.
    let (r, store, _t) = setup_with(Auth::new(Lifetimes { absolute_s: 3, ..Default::default() }, true)).await;
    gonio::auth::create_user(&store, "ana", PASSWORD, "therapist").await.unwrap();
    let (_, h, _) = send(&r, "POST", "/api/login", &[], Some(json!({ "username": "ana", "password": PASSWORD }))).await;
    assert!(h["set-cookie"].to_str().unwrap().contains("; Secure"), "Secure behind a TLS proxy");
    let cookie = h["set-cookie"].to_str().unwrap().split(';').next().unwrap().to_string();
    assert_eq!(as_(&r, &cookie, "GET", "/api/me", None).await.0, StatusCode::OK);
    tokio::time::sleep(std::time::Duration::from_millis(3100)).await;
    let (st, v) = as_(&r, &cookie, "GET", "/api/me", None).await;
    assert_eq!(st, StatusCode::UNAUTHORIZED, "{v}");
    assert!(v["error"].as_str().unwrap().contains("expired"), "{v}");
}

#[tokio::test]
async fn failed_logins_are_limited_and_audited() {
    let (r, store, _t) = setup().await;
    gonio::auth::create_user(&store, "ana", PASSWORD, "therapist").await.unwrap();
    gonio::auth::create_user(&store, "bruno", PASSWORD, "therapist").await.unwrap();
    let free = gonio::auth::limiter::FREE_FAILURES + 1;
    for _ in 0..free {
        assert_eq!(login(&r, "ana", "wrong password!").await, Err(StatusCode::UNAUTHORIZED));
    }
    // That account from this address waits now, even with the right
    // password; Retry-After says how long: a growing delay, not a block.
    let (st, h, v) =
        send(&r, "POST", "/api/login", &[], Some(json!({ "username": "ana", "password": PASSWORD }))).await;
    assert_eq!(st, StatusCode::TOO_MANY_REQUESTS, "{v}");
    let wait: u64 = h["retry-after"].to_str().unwrap().parse().unwrap();
    assert_eq!(wait, 1, "the first delay");
    // Another account is not held up.
    assert!(login(&r, "bruno", PASSWORD).await.is_ok());
    // After the delay the right password works, and clears the count.
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    assert!(login(&r, "ana", PASSWORD).await.is_ok());
    assert_eq!(login(&r, "ana", "wrong password!").await, Err(StatusCode::UNAUTHORIZED));
    // An unknown username gets the same answer as a wrong password.
    assert_eq!(login(&r, "nobody", PASSWORD).await, Err(StatusCode::UNAUTHORIZED));
    let n = common::query_i64(&store, "SELECT COUNT(*) FROM audit_log WHERE action = 'login.failed'", None).await;
    assert_eq!(n, i64::from(free) + 2);
}

#[tokio::test]
async fn roles_and_the_last_admin() {
    let (r, store, _t) = setup().await;
    let admin = login_as(&r, &store, "admin", "admin").await;
    let ther = login_as(&r, &store, "ana", "therapist").await;
    let new_admin = json!({ "username": "x1", "password": PASSWORD, "role": "admin" });
    let promote = json!({ "role": "admin" });
    for (m, uri, body) in [
        ("GET", "/api/users", None),
        ("GET", "/api/audit", None),
        ("POST", "/api/users", Some(new_admin)),
        ("PUT", "/api/users/2", Some(promote)),
    ] {
        let (st, v) = as_(&r, &ther, m, uri, body).await;
        assert_eq!(st, StatusCode::FORBIDDEN, "{m} {uri} as a therapist: {v}");
    }
    let (_, p) = as_(&r, &ther, "POST", "/api/patients", Some(json!({ "name": "P" }))).await;
    let pid = p["id"].as_i64().unwrap();
    assert_eq!(as_(&r, &ther, "DELETE", &format!("/api/patients/{pid}"), None).await.0, StatusCode::FORBIDDEN);
    assert_eq!(as_(&r, &admin, "DELETE", &format!("/api/patients/{pid}"), None).await.0, StatusCode::OK);

    // Accounts: made by the admin, names unique, passwords with a minimum.
    let new = |name: &str, pw: &str| Some(json!({ "username": name, "password": pw, "role": "therapist" }));
    assert_eq!(as_(&r, &admin, "POST", "/api/users", new("carla", PASSWORD)).await.0, StatusCode::CREATED);
    assert_eq!(as_(&r, &admin, "POST", "/api/users", new("carla", PASSWORD)).await.0, StatusCode::CONFLICT);
    assert_eq!(as_(&r, &admin, "POST", "/api/users", new("dario", "1234")).await.0, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(
        as_(&r, &admin, "POST", "/api/users", new("bad name!", PASSWORD)).await.0,
        StatusCode::UNPROCESSABLE_ENTITY
    );
    // The only admin can be neither demoted nor disabled.
    let (st, v) = as_(&r, &admin, "PUT", "/api/users/1", Some(json!({ "disabled": true }))).await;
    assert_eq!(st, StatusCode::CONFLICT, "{v}");
    assert_eq!(
        as_(&r, &admin, "PUT", "/api/users/1", Some(json!({ "role": "therapist" }))).await.0,
        StatusCode::CONFLICT
    );
    // Disabling an account ends its logins at once.
    assert_eq!(as_(&r, &admin, "PUT", "/api/users/2", Some(json!({ "disabled": true }))).await.0, StatusCode::OK);
    assert_eq!(as_(&r, &ther, "GET", "/api/me", None).await.0, StatusCode::UNAUTHORIZED);
    assert_eq!(login(&r, "ana", PASSWORD).await, Err(StatusCode::UNAUTHORIZED));
    // A password change ends the other logins and renews this one.
    let second = login(&r, "admin", PASSWORD).await.unwrap();
    let (st, h, _) = send(
        &r,
        "PUT",
        "/api/me/password",
        &[("cookie", &admin)],
        Some(json!({ "current": PASSWORD, "new": "a-new-long-password" })),
    )
    .await;
    assert_eq!(st, StatusCode::OK);
    assert_eq!(as_(&r, &second, "GET", "/api/me", None).await.0, StatusCode::UNAUTHORIZED);
    let renewed = h["set-cookie"].to_str().unwrap().split(';').next().unwrap().to_string();
    assert_eq!(as_(&r, &renewed, "GET", "/api/me", None).await.0, StatusCode::OK);
}

#[tokio::test]
async fn cross_site_requests_are_refused() {
    let (r, store, _t) = setup().await;
    let c = login_as(&r, &store, "ana", "therapist").await;
    let evil = [("cookie", c.as_str()), ("host", "127.0.0.1:8080"), ("origin", "https://evil.example")];
    let (st, _, v) = send(&r, "POST", "/api/patients", &evil, Some(json!({ "name": "X" }))).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "{v}");
    let (st, _, _) =
        send(&r, "POST", "/api/login", &evil[1..], Some(json!({ "username": "ana", "password": PASSWORD }))).await;
    assert_eq!(st, StatusCode::FORBIDDEN, "no login from another site's page");
    let fetch_meta = [("cookie", c.as_str()), ("sec-fetch-site", "cross-site")];
    assert_eq!(send(&r, "DELETE", "/api/sessions/1", &fetch_meta, None).await.0, StatusCode::FORBIDDEN);
    // The dashboard's own requests pass.
    let own = [("cookie", c.as_str()), ("host", "127.0.0.1:8080"), ("origin", "http://127.0.0.1:8080")];
    assert_eq!(send(&r, "POST", "/api/patients", &own, Some(json!({ "name": "X" }))).await.0, StatusCode::CREATED);
    // A WebSocket opened by another site's page is refused too.
    let ws = [
        ("cookie", c.as_str()),
        ("host", "127.0.0.1:8080"),
        ("origin", "https://evil.example"),
        ("connection", "upgrade"),
        ("upgrade", "websocket"),
        ("sec-websocket-version", "13"),
        ("sec-websocket-key", "dGhlIHNhbXBsZSBub25jZQ=="),
    ];
    assert_eq!(send(&r, "GET", "/api/stations/1/live", &ws, None).await.0, StatusCode::FORBIDDEN);
    // Reading is not state-changing: a plain GET is not refused for lack of an Origin.
    assert_eq!(as_(&r, &c, "GET", "/api/patients", None).await.0, StatusCode::OK);
}

#[tokio::test]
async fn api_tokens_read_and_only_read() {
    let (r, store, _t) = setup().await;
    let c = login_as(&r, &store, "researcher", "therapist").await;
    let (_, s) = as_(&r, &c, "POST", "/api/sessions", Some(json!({}))).await;
    let sid = s["id"].as_i64().unwrap();
    let (st, t) = as_(&r, &c, "POST", "/api/tokens", Some(json!({ "name": "nightly export", "days": 30 }))).await;
    assert_eq!(st, StatusCode::CREATED, "{t}");
    let token = t["token"].as_str().unwrap().to_string();
    assert!(token.starts_with("gonio_"));
    let bearer = format!("Bearer {token}");
    let auth = [("authorization", bearer.as_str())];
    let (st, _, _) = send(&r, "GET", &format!("/api/sessions/{sid}/export?format=json"), &auth, None).await;
    assert_eq!(st, StatusCode::OK, "a token exports");
    assert_eq!(send(&r, "GET", "/api/sessions", &auth, None).await.0, StatusCode::OK);
    for (m, uri) in
        [("POST", "/api/patients"), ("DELETE", &format!("/api/sessions/{sid}") as &str), ("POST", "/api/tokens")]
    {
        let (st, _, v) = send(&r, m, uri, &auth, Some(json!({ "name": "x" }))).await;
        assert_eq!(st, StatusCode::FORBIDDEN, "{m} {uri} with a token: {v}");
    }
    // Listed without the secret; once revoked, refused.
    let (_, list) = as_(&r, &c, "GET", "/api/tokens", None).await;
    assert_eq!(list["items"][0]["name"], "nightly export");
    assert!(!list.to_string().contains(&token[6..]), "{list}");
    let n =
        common::query_i64(&store, "SELECT COUNT(*) FROM api_tokens WHERE token_hash = $1", Some(token.as_str())).await;
    assert_eq!(n, 0, "stored as a digest only");
    let id = t["id"].as_i64().unwrap();
    assert_eq!(as_(&r, &c, "DELETE", &format!("/api/tokens/{id}"), None).await.0, StatusCode::OK);
    assert_eq!(send(&r, "GET", "/api/sessions", &auth, None).await.0, StatusCode::UNAUTHORIZED);
    assert_eq!(as_(&r, &c, "DELETE", &format!("/api/tokens/{id}"), None).await.0, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn the_audit_log_says_who_touched_which_patient() {
    let (r, store, _t) = setup().await;
    let admin = login_as(&r, &store, "admin", "admin").await;
    let ana = login_as(&r, &store, "ana", "therapist").await;
    let (_, p) = as_(&r, &ana, "POST", "/api/patients", Some(json!({ "name": "Rossi" }))).await;
    let pid = p["id"].as_i64().unwrap();
    let (_, s) = as_(&r, &ana, "POST", "/api/sessions", Some(json!({ "patient_id": pid }))).await;
    let sid = s["id"].as_i64().unwrap();
    as_(&r, &ana, "GET", &format!("/api/patients/{pid}"), None).await;
    as_(&r, &ana, "PUT", &format!("/api/patients/{pid}"), Some(json!({ "notes": "left elbow" }))).await;
    as_(&r, &ana, "GET", &format!("/api/sessions/{sid}/export?format=csv&stream=joint"), None).await;
    as_(&r, &admin, "DELETE", &format!("/api/patients/{pid}?with_sessions=true"), None).await;

    let (st, v) = as_(&r, &admin, "GET", &format!("/api/audit?patient_id={pid}"), None).await;
    assert_eq!(st, StatusCode::OK, "{v}");
    let trail: Vec<(String, String)> = v["items"]
        .as_array()
        .unwrap()
        .iter()
        .rev()
        .map(|e| (e["username"].as_str().unwrap().into(), e["action"].as_str().unwrap().into()))
        .collect();
    let expect = [
        ("ana", "patient.create"),
        ("ana", "session.create"),
        ("ana", "patient.view"),
        ("ana", "patient.update"),
        ("ana", "session.export"),
        ("admin", "patient.delete"),
    ];
    let expect: Vec<(String, String)> = expect.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    assert_eq!(trail, expect);
    let export = &v["items"][1];
    assert_eq!((export["session_id"].as_i64(), export["detail"].as_str()), (Some(sid), Some("csv joint")));
    assert!(export["at"].as_str().unwrap().ends_with('Z'));
    // The trail outlives the patient; filters work; the admin's reading is paged.
    let (_, v) = as_(&r, &admin, "GET", "/api/audit?username=ana&action=patient.view", None).await;
    assert_eq!(v["total"], 1);
    assert_eq!(as_(&r, &admin, "GET", "/api/audit?limit=0", None).await.0, StatusCode::UNPROCESSABLE_ENTITY);
}

#[tokio::test]
async fn two_people_editing_one_session_at_once() {
    let (r, store, _t) = setup().await;
    let ana = login_as(&r, &store, "ana", "therapist").await;
    let bruno = login_as(&r, &store, "bruno", "therapist").await;
    let (_, s) = as_(&r, &ana, "POST", "/api/sessions", Some(json!({ "notes": "" }))).await;
    let (sid, v0) = (s["id"].as_i64().unwrap(), s["version"].as_i64().unwrap());
    let uri = format!("/api/sessions/{sid}");
    // Both loaded version v0 and save at the same moment: one wins, the
    // other is told, and nothing is silently overwritten.
    let a = as_(&r, &ana, "PUT", &uri, Some(json!({ "notes": "ana's note", "version": v0 })));
    let b = as_(&r, &bruno, "PUT", &uri, Some(json!({ "notes": "bruno's note", "version": v0 })));
    let ((sa, va), (sb, vb)) = tokio::join!(a, b);
    let mut statuses = [sa, sb];
    statuses.sort();
    assert_eq!(statuses, [StatusCode::OK, StatusCode::CONFLICT], "{va} {vb}");
    let (winner, loser) = if sa == StatusCode::OK { (va, vb) } else { (vb, va) };
    assert!(loser["error"].as_str().unwrap().contains("reload"), "{loser}");
    let (_, now) = as_(&r, &ana, "GET", &uri, None).await;
    assert_eq!(now["notes"], winner["notes"]);
    assert_eq!(now["version"], v0 + 1);
    // The loser reloads and saves on the new version.
    let (st, _) = as_(&r, &bruno, "PUT", &uri, Some(json!({ "notes": "merged", "version": v0 + 1 }))).await;
    assert_eq!(st, StatusCode::OK);

    // Many writers at once, through the real pool: every edit with the
    // right version lands exactly once, the rest are refused.
    let mut tasks = Vec::new();
    for i in 0..12 {
        let (r, c, uri) = (r.clone(), if i % 2 == 0 { ana.clone() } else { bruno.clone() }, uri.clone());
        tasks.push(tokio::spawn(async move {
            as_(&r, &c, "PUT", &uri, Some(json!({ "notes": format!("t{i}"), "version": v0 + 2 }))).await.0
        }));
    }
    let mut ok = 0;
    for t in tasks {
        match t.await.unwrap() {
            StatusCode::OK => ok += 1,
            StatusCode::CONFLICT => {}
            other => panic!("{other}"),
        }
    }
    assert_eq!(ok, 1);
    // A patient edit the same way.
    let (_, p) = as_(&r, &ana, "POST", "/api/patients", Some(json!({ "name": "Bianchi" }))).await;
    let puri = format!("/api/patients/{}", p["id"]);
    assert_eq!(as_(&r, &ana, "PUT", &puri, Some(json!({ "side": "left", "version": 1 }))).await.0, StatusCode::OK);
    assert_eq!(
        as_(&r, &bruno, "PUT", &puri, Some(json!({ "side": "right", "version": 1 }))).await.0,
        StatusCode::CONFLICT
    );
    assert_eq!(as_(&r, &bruno, "GET", &puri, None).await.1["side"], "left");
}

#[tokio::test]
async fn logging_out_ends_an_open_live_view() {
    use futures_util::StreamExt;
    let tmp = tempfile::tempdir().unwrap();
    let store = common::fresh_store(&tmp.path().join("g.db")).await;
    let s = common::server_with(store, Auth::new(Lifetimes { live_recheck_s: 1, ..Default::default() }, false)).await;
    let mut ws = common::live(&s).await;
    let first = ws.next().await.unwrap().unwrap();
    assert!(first.to_text().unwrap().contains(r#""type":"status""#));
    let (st, _, _) = send(&s.router, "POST", "/api/logout", &[("cookie", &s.cookie)], None).await;
    assert_eq!(st, StatusCode::OK);
    let mut ended = false;
    while let Ok(Some(m)) = tokio::time::timeout(std::time::Duration::from_secs(5), ws.next()).await {
        match m {
            Ok(m) if m.to_text().is_ok_and(|t| t.contains("logged_out")) => ended = true,
            Ok(m) if m.is_close() => break,
            Ok(_) => {}
            Err(_) => break,
        }
    }
    assert!(ended, "the live view was told the login ended, and closed");
}

#[test]
fn serve_refuses_a_public_address_without_tls() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gonio"))
        .args(["serve", "--bind", "0.0.0.0:0", "--db", "/nonexistent/never-opened.db"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("without TLS") && err.contains("--behind-tls-proxy"), "{err}");
}

/// `gonio user` works on the database without the server, reads the
/// password from standard input and holds the same rules as the API.
#[test]
fn the_user_command_on_the_database() {
    use std::io::Write;
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("g.db");
    let gonio = |args: &[&str], stdin: &str| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_gonio"))
            .args(args)
            .arg("--db")
            .arg(&db)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        c.stdin.take().unwrap().write_all(stdin.as_bytes()).unwrap();
        let out = c.wait_with_output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
        )
    };
    assert!(gonio(&["user", "add", "ana", "--role", "admin"], "a-long-password\n").0);
    let (ok, msg) = gonio(&["user", "add", "ana", "--role", "therapist"], "another-password\n");
    assert!(!ok && msg.contains("taken"), "{msg}");
    let (ok, msg) = gonio(&["user", "add", "bruno", "--role", "therapist"], "short\n");
    assert!(!ok && msg.contains("at least 10"), "{msg}");
    assert!(gonio(&["user", "add", "bruno", "--role", "therapist"], "bruno-password-1\n").0);
    let (ok, msg) = gonio(&["user", "disable", "ana"], "");
    assert!(!ok && msg.contains("no enabled admin"), "the last admin stays: {msg}");
    assert!(gonio(&["user", "disable", "bruno"], "").0);
    let (_, list) = gonio(&["user", "list"], "");
    assert!(
        list.contains("ana") && list.contains("admin") && list.contains("bruno") && list.contains("(disabled)"),
        "{list}"
    );
    assert!(gonio(&["user", "passwd", "ana"], "a-new-long-password\n").0);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let store = Store::open(&db).await.unwrap();
        let (_, hash) = store.user_with_hash("ana").await.unwrap().unwrap();
        assert!(gonio::auth::password::verify("a-new-long-password", &hash));
        let (items, _) = store
            .audit_log(&gonio::records::store::accounts::AuditQuery { limit: 100, ..Default::default() })
            .await
            .unwrap();
        assert_eq!(items.iter().filter(|e| e.username == "(console)").count(), 4, "{items:?}");
    });
}

/// Behind the TLS proxy the per-address limit counts the client the proxy
/// names, not the proxy; without the proxy flag that header is ignored.
#[tokio::test]
async fn behind_the_proxy_the_address_limit_counts_clients() {
    let body = |i: usize| Some(json!({ "username": format!("u{i}"), "password": "wrong password!" }));
    let (r, _store, _t) = setup_with(Auth::new(Lifetimes::default(), true)).await;
    for i in 0..20 {
        let st = send(&r, "POST", "/api/login", &[("x-forwarded-for", "198.51.100.1, 203.0.113.5")], body(i)).await.0;
        assert_eq!(st, StatusCode::UNAUTHORIZED);
    }
    let st = send(&r, "POST", "/api/login", &[("x-forwarded-for", "198.51.100.1, 203.0.113.5")], body(99)).await.0;
    assert_eq!(st, StatusCode::TOO_MANY_REQUESTS, "that client is blocked");
    let st = send(&r, "POST", "/api/login", &[("x-forwarded-for", "203.0.113.6")], body(99)).await.0;
    assert_eq!(st, StatusCode::UNAUTHORIZED, "another client is not");

    let (r, _store, _t) = setup().await;
    for i in 0..25 {
        let st = send(&r, "POST", "/api/login", &[("x-forwarded-for", "203.0.113.5")], body(i)).await.0;
        assert_eq!(st, StatusCode::UNAUTHORIZED, "not behind a proxy, the header names nobody");
    }
}
