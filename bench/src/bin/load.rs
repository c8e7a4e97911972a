//! Load: one server process ingesting and recording many board pairs at
//! 104 Hz, through the real code path — pty serial links opened by
//! tokio-serial, the device links and frame decoder, one acquisition hub
//! per pair (a therapist's station: clock sync, pairing, the flexion
//! pipeline, live feed), the recorder and one shared SQLite file.
//!
//! The virtual boards (the real firmware on emulated sensors) run in a
//! child process, so the CPU measured here (getrusage of this process) is
//! the server's alone. A 1-pair run in the same process is the baseline.
//! After each run every recorded stream is checked sample by sample.
//!
//!   cargo run --release -p gonio-bench --bin load [-- PAIRS SECONDS]
//!   (default 50 pairs, 60 s; GONIO_LOAD_DATABASE_URL=postgres://… to store
//!   in PostgreSQL instead of a SQLite file: two of these at once on one
//!   database are two servers of 8 stations sharing it)

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use gonio::records::store::{Record, Store, Stream, Target};
use gonio::station::{BoardSetup, HubCmd, HubHandle};

fn wall_nanos() -> u32 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().subsec_nanos()
}

fn cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// The child: `load --rigs N DIR` runs N virtual rigs until killed.
fn run_rigs(n: usize, dir: &Path) -> ! {
    let rigs: Vec<_> = (0..n)
        .map(|k| {
            gonio::sim::pty::VirtualRig::start(&dir.join(format!("pair-{k}")), 100 + k as u64, Default::default())
                .expect("a virtual rig")
        })
        .collect();
    std::fs::write(dir.join("ready"), b"").expect("ready file");
    loop {
        std::thread::sleep(Duration::from_secs(3600));
        let _ = &rigs;
    }
}

fn spawn_rigs(n: usize, dir: &Path) -> Child {
    let mut child = Command::new(std::env::current_exe().expect("own path"))
        .arg("--rigs")
        .arg(n.to_string())
        .arg(dir)
        .spawn()
        .expect("the rig process");
    for _ in 0..600 {
        if dir.join("ready").exists() {
            return child;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("the virtual rigs did not start");
}

struct RunFigures {
    pairs: usize,
    seconds: f64,
    cpu_fraction: f64,
    samples_stored: usize,
    samples_expected: usize,
    /// Samples stamped within the measured window (each station's clock).
    in_window: usize,
    sequence_gaps: u64,
    line_drops: u64,
    frame_errors: u64,
    joints_stored: usize,
    /// Each station's 95th percentile of the delay from a row's time to its
    /// commit (over every row it wrote), sorted.
    write_p95_s: Vec<f64>,
}

async fn station(store: &Store, dir: &Path, k: usize) -> HubHandle {
    let hub = gonio::station::start(store.clone(), BoardSetup::default(), gonio::clock::Clock::default());
    for (name, role) in [("upper", "upper_arm"), ("forearm", "forearm")] {
        let port = dir.join(format!("pair-{k}")).join(name).to_string_lossy().into_owned();
        let p2 = port.clone();
        hub.call(|reply| HubCmd::Connect { port, reply }).await.expect("connect");
        hub.call(|reply| HubCmd::SetRole { port: p2, role: gonio::station::devices::parse_role(role).unwrap(), reply })
            .await
            .expect("role");
    }
    hub
}

async fn run(pairs: usize, seconds: f64) -> RunFigures {
    let tmp = tempfile::tempdir().unwrap();
    let dev: PathBuf = tmp.path().join("dev");
    std::fs::create_dir_all(&dev).unwrap();
    let mut child = spawn_rigs(pairs, &dev);
    // SQLite by default; a PostgreSQL server with GONIO_LOAD_DATABASE_URL
    // (`postgres://USER:PASSWORD@HOST:PORT`: a new database per run; with
    // `/NAME`, that database: several processes sharing one, as servers do).
    let store = match std::env::var("GONIO_LOAD_DATABASE_URL") {
        Ok(url) if url.trim_end_matches('/').matches('/').count() >= 3 => {
            Store::connect(&Target::Postgres(url)).await.unwrap()
        }
        Ok(base) => {
            let name = format!("gonio_load_{}_{pairs}_{}", std::process::id(), wall_nanos());
            Store::connect(&Target::Postgres(format!("{}/{name}", base.trim_end_matches('/')))).await.unwrap()
        }
        Err(_) => Store::open(&tmp.path().join("load.sqlite")).await.unwrap(),
    };
    let mut hubs = Vec::new();
    for k in 0..pairs {
        hubs.push(station(&store, &dev, k).await);
    }
    // Every board streaming before the clock starts.
    let t0 = Instant::now();
    loop {
        let streaming = hubs
            .iter()
            .map(|h| {
                h.snapshot.borrow().devices.iter().filter(|d| d.state == gonio::device::DeviceState::Streaming).count()
            })
            .sum::<usize>();
        if streaming == 2 * pairs {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "only {streaming} of {} boards streaming", 2 * pairs);
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // All stations start (and later stop) at once: one after the other, the
    // last of 50 recorded for minutes longer than the window measured, and
    // the samples counted were not those of the window (a 20 s run once
    // "stored 1 631 912 samples", 790 per board per second).
    let started = futures_util::future::join_all(
        hubs.iter().map(|h| h.call(|reply| HubCmd::StartRecording { session: Box::default(), reply })),
    )
    .await;
    let sessions: Vec<i64> =
        started.into_iter().map(|v| v.expect("start recording")["session_id"].as_i64().unwrap()).collect();
    // The window on each station's own clock (the samples' time base).
    let window: Vec<(f64, f64)> = hubs.iter().map(|h| (h.clock.now(), 0.0)).collect();
    let (cpu0, wall0) = (cpu_seconds(), Instant::now());
    tokio::time::sleep(Duration::from_secs_f64(seconds)).await;
    let (cpu, wall) = (cpu_seconds() - cpu0, wall0.elapsed().as_secs_f64());
    let window: Vec<(f64, f64)> = window.iter().zip(&hubs).map(|(w, h)| (w.0, h.clock.now())).collect();
    let mut figures = RunFigures {
        pairs,
        seconds: wall,
        cpu_fraction: cpu / wall,
        samples_stored: 0,
        samples_expected: 0,
        in_window: 0,
        sequence_gaps: 0,
        line_drops: 0,
        frame_errors: 0,
        joints_stored: 0,
        write_p95_s: Vec::new(),
    };
    for h in &hubs {
        for d in &h.snapshot.borrow().devices {
            figures.line_drops += d.dropped_samples;
            figures.frame_errors += d.frame_errors + d.crc_errors;
        }
    }
    for stopped in
        futures_util::future::join_all(hubs.iter().map(|h| h.call(|reply| HubCmd::StopRecording { reply }))).await
    {
        let f = stopped.expect("stop");
        figures.write_p95_s.push(f.write_delay.expect("rows were written").p95_s);
    }
    figures.write_p95_s.sort_by(f64::total_cmp);
    let _ = child.kill();
    let _ = child.wait();
    for (&id, &(w0, w1)) in sessions.iter().zip(&window) {
        for stream in Stream::BOARDS {
            let recs = store.read_stream(id, stream).await.unwrap();
            figures.in_window += recs.iter().filter(|r| (w0..w1).contains(&r.t())).count();
            let seqs: Vec<u32> =
                recs.iter().filter_map(|r| if let Record::Imu(x) = r { Some(x.seq) } else { None }).collect();
            figures.samples_stored += seqs.len();
            if let (Some(first), Some(last)) = (seqs.first(), seqs.last()) {
                figures.samples_expected += (last - first) as usize + 1;
            }
            figures.sequence_gaps += seqs.windows(2).filter(|w| w[1] != w[0] + 1).count() as u64;
        }
        figures.joints_stored += store.read_stream(id, Stream::Joint).await.unwrap().len();
    }
    for h in hubs {
        h.shutdown().await;
    }
    figures
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--rigs") {
        run_rigs(args[2].parse().expect("N"), Path::new(&args[3]));
    }
    let pairs: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(50);
    let seconds: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(60.0);
    println!(
        "Samples: stored / expected over the whole recordings (from each board's sequence numbers, Start to Stop);"
    );
    println!("per board per second: those stamped within the measured window, over its length (the boards run at ~104 Hz).\n");
    println!("Write delay: from a row's time to its commit (a commit a second, then the database's time), 95th");
    println!("percentile over each station's rows; the median and the worst station.\n");
    println!("| pairs | seconds | server CPU (cores) | per pair | samples stored / expected | per board per second | sequence gaps | line drops | frame errors | joint angles stored | p95 write delay, median / worst station (s) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut per_pair = Vec::new();
    for (p, s) in [(1, seconds.min(20.0)), (pairs, seconds)] {
        let f = run(p, s).await;
        per_pair.push(f.cpu_fraction / f.pairs as f64);
        println!(
            "| {} | {:.1} | {:.3} | {:.4} | {} / {} | {:.1} | {} | {} | {} | {} | {:.2} / {:.2} |",
            f.pairs,
            f.seconds,
            f.cpu_fraction,
            f.cpu_fraction / f.pairs as f64,
            f.samples_stored,
            f.samples_expected,
            f.in_window as f64 / (2 * f.pairs) as f64 / f.seconds,
            f.sequence_gaps,
            f.line_drops,
            f.frame_errors,
            f.joints_stored,
            f.write_p95_s[f.write_p95_s.len() / 2],
            f.write_p95_s[f.write_p95_s.len() - 1],
        );
    }
    println!("\nCPU per pair, {pairs} pairs against 1: {:.2}×", per_pair[1] / per_pair[0]);
}
