//! `gonio serve --simulate` killed with SIGKILL in the middle of a
//! recording: after a restart the database opens clean and holds the
//! session up to at most about a second before the kill.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use gonio::records::store::Stream;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A bare HTTP/1.1 request with the login cookie; returns the status and
/// the body (with the response's headers in front, for the login).
fn http(port: u16, method: &str, path: &str, body: &str) -> Option<(u16, String)> {
    http_with(port, method, path, body, &COOKIE.lock().unwrap()).map(|(s, _, b)| (s, b))
}

static COOKIE: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());

fn http_with(port: u16, method: &str, path: &str, body: &str, cookie: &str) -> Option<(u16, String, String)> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\nCookie: {cookie}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).ok()?;
    let mut out = String::new();
    s.read_to_string(&mut out).ok()?;
    let status = out.split_whitespace().nth(1)?.parse().ok()?;
    let (head, body) = out.split_once("\r\n\r\n").map(|(h, b)| (h.to_string(), b.to_string())).unwrap_or_default();
    Some((status, head, body))
}

/// The account made with `gonio user add` (password on standard input, as
/// a script would), then logged in over HTTP.
fn add_account_and_login(db: &std::path::Path, port: u16) {
    let mut add = Command::new(env!("CARGO_BIN_EXE_gonio"))
        .args(["user", "add", "kim", "--role", "therapist", "--db"])
        .arg(db)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    add.stdin.take().unwrap().write_all(b"kill-test-password\n").unwrap();
    assert!(add.wait().unwrap().success(), "gonio user add");
    let (status, head, body) =
        http_with(port, "POST", "/api/login", r#"{"username":"kim","password":"kill-test-password"}"#, "").unwrap();
    assert_eq!(status, 200, "{body}");
    let cookie = head.lines().find_map(|l| l.strip_prefix("set-cookie: ")).expect("Set-Cookie");
    *COOKIE.lock().unwrap() = cookie.split(';').next().unwrap().to_string();
}

fn spawn(db: &std::path::Path, port: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_gonio"))
        .args(["serve", "--simulate", "--bind", &format!("127.0.0.1:{port}"), "--db"])
        .arg(db)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_for_streaming(port: u16) {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        if let Some((200, body)) = http(port, "GET", "/api/stations/1/devices", "") {
            if body.matches("\"streaming\"").count() == 3 {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("server never streamed");
}

#[test]
fn sigkill_mid_recording_loses_at_most_the_last_second() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("gonio.db");
    let port = free_port();
    let mut child = spawn(&db, port);
    let t0 = Instant::now();
    while http(port, "GET", "/api/health", "").is_none() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    add_account_and_login(&db, port);
    wait_for_streaming(port);
    let (status, body) = http(port, "POST", "/api/stations/1/acquisition/start", "{}").expect("start");
    assert_eq!(status, 201, "{body}");
    std::thread::sleep(Duration::from_millis(4300));
    let killed_after = 4.3;
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    // Restart on the same database: it opens (integrity check) and serves.
    let port2 = free_port();
    let mut child = spawn(&db, port2);
    let t0 = Instant::now();
    while http(port2, "GET", "/api/health", "").is_none() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let (status, body) = http(port2, "GET", "/api/health", "").expect("restarted server answers");
    assert_eq!(status, 200, "{body}");
    child.kill().unwrap();
    child.wait().unwrap();

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let store = gonio::records::store::Store::open(&db).await.unwrap();
        // An online backup of what survived opens as a database of its own.
        let copy = tmp.path().join("backup.db");
        store.backup(&copy).await.unwrap();
        let restored = gonio::records::store::Store::open(&copy).await.unwrap();
        assert_eq!(restored.stream_counts(1).await.unwrap(), store.stream_counts(1).await.unwrap());
        let status = store.session_status(1).await.unwrap();
        assert_eq!(status, "interrupted", "the restart marks the killed session");
        for stream in [Stream::Upper, Stream::Forearm, Stream::Joint] {
            let recs = store.read_stream(1, stream).await.unwrap();
            let span = recs.last().unwrap().t() - recs.first().unwrap().t();
            println!("{stream}: {} rows kept, {span:.2} s of {killed_after} s recorded", recs.len());
            assert!(span >= killed_after - 1.5, "{stream}: only {span:.2} s of {killed_after} s survived");
        }
    });
}
