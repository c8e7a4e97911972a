//! Abuse: `gonio serve --simulate` in its own process on loopback, and
//! what it holds against a hostile client on this machine. Prints one row
//! per scenario: what was sent, what came back, `/api/health` latency
//! (median and 99th percentile of requests made meanwhile, against a
//! baseline taken first in the same run) and the server's peak memory
//! (VmHWM) and memory now (VmRSS).
//!
//!   cargo build --release -p gonio && cargo run --release -p gonio-bench --bin abuse
//!
//! Every request goes to 127.0.0.1 only; every loop is bounded in count
//! and time.

use std::io::{Read, Write};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const PASSWORD: &str = "abuse-bench-password";

fn gonio() -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("own path");
    let bin = exe.parent().expect("target dir").join("gonio");
    assert!(bin.exists(), "{} is missing: build it first (cargo build --release -p gonio)", bin.display());
    bin
}

fn add_user(db: &std::path::Path, name: &str, role: &str) {
    let mut c = Command::new(gonio())
        .args(["user", "add", name, "--role", role, "--db"])
        .arg(db)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("gonio user add");
    c.stdin.take().unwrap().write_all(format!("{PASSWORD}\n").as_bytes()).unwrap();
    assert!(c.wait().unwrap().success());
}

/// (VmHWM, VmRSS) of a process, MB.
fn memory_mb(pid: u32) -> (f64, f64) {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .map_or(0.0, |kb| kb / 1024.0)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

fn raise_own_file_limit() {
    // SAFETY: getrlimit/setrlimit read and write the struct given.
    unsafe {
        let mut r: libc::rlimit = std::mem::zeroed();
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut r);
        r.rlim_cur = r.rlim_max;
        libc::setrlimit(libc::RLIMIT_NOFILE, &r);
    }
}

/// One blocking HTTP/1.1 exchange: status and body.
fn http(port: u16, method: &str, path: &str, body: &str, cookie: &str) -> Option<(u16, String)> {
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(30))).ok()?;
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nCookie: {cookie}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).ok()?;
    let mut out = String::new();
    s.read_to_string(&mut out).ok()?;
    let status = out.split_whitespace().nth(1)?.parse().ok()?;
    Some((status, out))
}

fn login(port: u16, user: &str, password: &str) -> Option<String> {
    let (st, out) =
        http(port, "POST", "/api/login", &format!(r#"{{"username":"{user}","password":"{password}"}}"#), "")?;
    (st == 200).then(|| {
        let line = out.lines().find(|l| l.to_ascii_lowercase().starts_with("set-cookie: ")).unwrap();
        line[12..].split(';').next().unwrap().to_string()
    })
}

/// `/api/health` `n` times, `gap` apart: (median, p99) in ms, and failures.
async fn health_latency(port: u16, n: usize, gap: Duration) -> (f64, f64, usize) {
    let mut ms = Vec::new();
    let mut failed = 0;
    for _ in 0..n {
        let t = Instant::now();
        let ok = tokio::task::spawn_blocking(move || http(port, "GET", "/api/health", "", "").map(|r| r.0 == 200))
            .await
            .unwrap()
            .unwrap_or(false);
        if ok {
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        } else {
            failed += 1;
        }
        tokio::time::sleep(gap).await;
    }
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms.get(((ms.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    (at(0.5), at(0.99), failed)
}

struct Server {
    child: Child,
    port: u16,
    _dir: tempfile::TempDir,
}

fn start_server(accounts: usize) -> Server {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("g.db");
    add_user(&db, "admin", "admin");
    for k in 0..accounts {
        add_user(&db, &format!("t{k}"), "therapist");
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let child = Command::new(gonio())
        .args(["serve", "--simulate", "--bind", &format!("127.0.0.1:{port}"), "--db"])
        .arg(&db)
        .stdout(Stdio::null())
        .spawn()
        .expect("gonio serve");
    for _ in 0..200 {
        if http(port, "GET", "/api/health", "", "").is_some_and(|r| r.0 == 200) {
            return Server { child, port, _dir: dir };
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the server did not start");
}

/// The kernel's count of connections dropped from full accept queues on
/// this machine (a dropped SYN is retried after 1 s).
fn listen_overflows() -> u64 {
    let text = std::fs::read_to_string("/proc/net/netstat").unwrap_or_default();
    let mut lines = text.lines().filter(|l| l.starts_with("TcpExt:"));
    let (Some(names), Some(values)) = (lines.next(), lines.next()) else { return 0 };
    names
        .split_whitespace()
        .zip(values.split_whitespace())
        .find(|(n, _)| *n == "ListenOverflows")
        .map_or(0, |(_, v)| v.parse().unwrap_or(0))
}

fn row(what: &str, result: &str, lat: (f64, f64, usize), base: (f64, f64, usize), pid: u32, overflows: &mut u64) {
    let (hwm, rss) = memory_mb(pid);
    let now = listen_overflows();
    println!(
        "| {what} | {result} | {:.1} / {:.1} ({} failed) | {:.1}× | {hwm:.0} | {rss:.0} | {} |",
        lat.0,
        lat.1,
        lat.2,
        lat.1 / base.1,
        now - *overflows
    );
    *overflows = now;
}

/// A child: opens `n` connections to the server, says how many, holds
/// them until its standard input closes.
fn hold(n: usize, port: u16) -> ! {
    let mut held = Vec::new();
    let t = Instant::now();
    while held.len() < n && t.elapsed() < Duration::from_secs(60) {
        match std::net::TcpStream::connect(("127.0.0.1", port)) {
            Ok(s) => held.push(s),
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
    println!("{}", held.len());
    let _ = std::io::stdin().read_to_end(&mut Vec::new());
    std::process::exit(0);
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    raise_own_file_limit();
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--hold") {
        hold(args[2].parse().expect("N"), args[3].parse().expect("PORT"));
    }
    // 25 therapists for 200 live views at the per-account limit of 8.
    let mut server = start_server(25);
    let port = server.port;
    let pid = server.child.id();
    tokio::time::sleep(Duration::from_secs(3)).await;
    println!("| scenario | outcome | /api/health meanwhile, median / p99 (ms) | p99 against the baseline | server peak memory (MB) | server memory after (MB) | accept-queue overflows |");
    println!("|---|---|---|---|---|---|---|");
    let mut overflows = listen_overflows();
    let base = health_latency(port, 200, Duration::from_millis(10)).await;
    row("baseline (nothing else)", "–", base, base, pid, &mut overflows);

    // 250 parallel wrong logins from one address.
    let t = Instant::now();
    let tasks: Vec<_> = (0..250)
        .map(|i| {
            tokio::task::spawn_blocking(move || {
                let name = if i % 2 == 0 { "t0".to_string() } else { format!("user{i}") };
                http(
                    port,
                    "POST",
                    "/api/login",
                    &format!(r#"{{"username":"{name}","password":"wrong password!"}}"#),
                    "",
                )
                .map_or(0, |r| r.0)
            })
        })
        .collect();
    let lat = health_latency(port, 50, Duration::from_millis(20)).await;
    let mut statuses = std::collections::BTreeMap::new();
    for t in tasks {
        *statuses.entry(t.await.unwrap()).or_insert(0) += 1;
    }
    let outcome = format!(
        "{} counted as attempts (401), {} × 429, {} × 503, in {:.1} s",
        statuses.get(&401).unwrap_or(&0),
        statuses.get(&429).unwrap_or(&0),
        statuses.get(&503).unwrap_or(&0),
        t.elapsed().as_secs_f64()
    );
    row("250 parallel wrong logins, one address", &outcome, lat, base, pid, &mut overflows);

    // 20 000 idle connections, held by two child processes (one process
    // may have 20 000 files here, and this one must still measure).
    let t = Instant::now();
    let mut holders: Vec<Child> = (0..2)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .args(["--hold", "10000", &port.to_string()])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .spawn()
                .expect("a holder")
        })
        .collect();
    let mut opened = 0;
    for h in &mut holders {
        let mut line = String::new();
        let mut out = std::io::BufReader::new(h.stdout.take().unwrap());
        std::io::BufRead::read_line(&mut out, &mut line).unwrap();
        opened += line.trim().parse::<usize>().unwrap_or(0);
    }
    let lat = health_latency(port, 100, Duration::from_millis(20)).await;
    row(
        "20 000 idle TCP connections",
        &format!("{opened} opened in {:.1} s", t.elapsed().as_secs_f64()),
        lat,
        base,
        pid,
        &mut overflows,
    );
    for mut h in holders {
        drop(h.stdin.take());
        let _ = h.wait();
    }
    tokio::time::sleep(Duration::from_secs(2)).await;

    // 1 000 slow clients: half a header, then a byte a second.
    let mut slow = Vec::new();
    for _ in 0..1000 {
        if let Ok(mut s) = tokio::net::TcpStream::connect(("127.0.0.1", port)).await {
            use tokio::io::AsyncWriteExt;
            let _ = s.write_all(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").await;
            slow.push(s);
        }
    }
    let drip = tokio::spawn(async move {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let mut open = 0;
        for _ in 0..15 {
            tokio::time::sleep(Duration::from_secs(1)).await;
            for s in &mut slow {
                let _ = s.write_all(b"a").await;
            }
        }
        // How many the server still holds after 15 s of dripping: nothing
        // to read yet (neither an answer nor a close) means still held.
        for s in &mut slow {
            let mut b = [0u8; 64];
            if tokio::time::timeout(Duration::from_millis(5), s.read(&mut b)).await.is_err() {
                open += 1;
            }
        }
        open
    });
    let lat = health_latency(port, 100, Duration::from_millis(100)).await;
    let still = drip.await.unwrap();
    row(
        "1 000 slow-header clients (a byte a second)",
        &format!("{still} of 1 000 still served after 15 s"),
        lat,
        base,
        pid,
        &mut overflows,
    );

    // 200 live views (25 accounts × 8).
    let mut sockets = Vec::new();
    for k in 0..25 {
        let cookie = tokio::task::spawn_blocking(move || login(port, &format!("t{k}"), PASSWORD)).await.unwrap();
        let Some(cookie) = cookie else { continue };
        for _ in 0..8 {
            use tokio_tungstenite::tungstenite::client::IntoClientRequest;
            let mut req = format!("ws://127.0.0.1:{port}/api/stations/1/live").into_client_request().unwrap();
            req.headers_mut().insert("cookie", cookie.parse().unwrap());
            if let Ok((ws, _)) = tokio_tungstenite::connect_async(req).await {
                sockets.push(ws);
            }
        }
    }
    // Read them all meanwhile, as dashboards do.
    let n = sockets.len();
    let readers: Vec<_> = sockets
        .into_iter()
        .map(|mut ws| {
            tokio::spawn(async move {
                use futures_util::StreamExt;
                let mut msgs = 0u64;
                let end = tokio::time::Instant::now() + Duration::from_secs(12);
                while let Ok(Some(Ok(_))) = tokio::time::timeout_at(end, ws.next()).await {
                    msgs += 1;
                }
                msgs
            })
        })
        .collect();
    let lat = health_latency(port, 100, Duration::from_millis(100)).await;
    let mut msgs = 0;
    for r in readers {
        msgs += r.await.unwrap();
    }
    row(
        "200 live views (25 accounts × 8)",
        &format!("{n} open, {msgs} messages received"),
        lat,
        base,
        pid,
        &mut overflows,
    );

    let _ = server.child.kill();
    let _ = server.child.wait();
}
