//! `gonio`: the Gonio host binary.

use std::fs::File;
use std::io::{self, BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use gonio_firmware::fusion::Algorithm;

#[derive(Parser)]
#[command(name = "gonio", version, about = "Gonio: wearable IMU goniometer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Offline orientation estimation: CSV `t,gx,gy,gz,ax,ay,az` (s, rad/s,
    /// m/s²) in, `t,qw,qx,qy,qz` out (sensor → earth, z up).
    Fuse {
        /// madgwick, complementary or ekf.
        #[arg(long, value_parser = parse_algorithm)]
        algorithm: Algorithm,
        /// Algorithm parameter as NAME=VALUE (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Input CSV (standard input if absent).
        input: Option<PathBuf>,
    },
    /// Virtual devices: a simulated subject performing the validation
    /// protocol, with the real firmware on emulated sensors.
    Sim(SimArgs),
    /// The server: devices, live joint angles, recording, API, dashboard.
    Serve(ServeArgs),
    /// Offline joint angle from two boards' CSVs (`gonio fuse` layout, one
    /// time base), relative to the first seconds' pose:
    /// `t,angle_deg,euler1_deg,euler2_deg,euler3_deg,uncertainty_deg,trusted`
    /// (uncertainty empty where the method cannot tell).
    Joint {
        #[arg(long)]
        upper: PathBuf,
        #[arg(long)]
        forearm: PathBuf,
        #[arg(long, default_value = "gonio", value_parser = parse_algorithm)]
        algorithm: Algorithm,
        #[arg(long, default_value = "flexion")]
        method: String,
        /// The still reference pose at the start, seconds.
        #[arg(long = "rest-seconds", default_value_t = 8.0)]
        rest_seconds: f64,
    },
    /// The thesis' validation on recording folders (`gonio sim --record`
    /// layout): RMSE against the encoder per repetition, block and session,
    /// and the table over subjects.
    Validate {
        dirs: Vec<PathBuf>,
        /// One algorithm, or `all`.
        #[arg(long, default_value = "all")]
        algorithm: String,
        /// A joint-angle method, several (comma-separated), or `all`.
        #[arg(long, default_value = "all")]
        method: String,
        #[arg(long = "rest-seconds", default_value_t = 8.0)]
        rest_seconds: f64,
        /// Also write the table as CSV here (and FILE.json with every figure).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Validate stored sessions (by id) instead of folders; their
        /// figures are stored as their results.
        #[arg(long = "session", value_name = "ID")]
        sessions: Vec<i64>,
        #[arg(long)]
        db: Option<String>,
    },
    /// Online backup of the database into a new file (safe while the server
    /// records). Restore: stop the server, copy the backup over the database.
    Backup {
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        #[arg(long)]
        db: Option<String>,
    },
    /// Accounts, straight in the database (the server need not run).
    #[command(subcommand)]
    User(UserCommand),
    /// Write a stored session into a folder: one CSV per stream (units in
    /// the headers) and session.json, straight from the database.
    Export {
        session_id: i64,
        /// Only csv for now (one file per stream).
        #[arg(long, default_value = "csv", value_parser = ["csv"])]
        format: String,
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        #[arg(long)]
        db: Option<String>,
    },
}

#[derive(Subcommand)]
enum UserCommand {
    /// A new account; its password is the first line of standard input
    /// (`read -rs PW; echo "$PW" | gonio user add ana --role therapist`).
    Add {
        name: String,
        #[arg(long, value_parser = ["admin", "therapist"])]
        role: String,
        #[arg(long)]
        db: Option<String>,
    },
    /// A new password (from standard input); the account's logins end.
    Passwd {
        name: String,
        #[arg(long)]
        db: Option<String>,
    },
    /// Disables (or with --enable, enables again) an account.
    Disable {
        name: String,
        #[arg(long)]
        enable: bool,
        #[arg(long)]
        db: Option<String>,
    },
    /// Every account.
    List {
        #[arg(long)]
        db: Option<String>,
    },
}

/// The password for `gonio user`: the first line of standard input.
fn password_from_stdin() -> Result<String, String> {
    use std::io::IsTerminal;
    if io::stdin().is_terminal() {
        eprint!("password (it will show; pipe it in to hide it): ");
    }
    let mut line = String::new();
    io::stdin().read_line(&mut line).map_err(|e| format!("reading the password: {e}"))?;
    // The policy is checked where the hash is made.
    Ok(line.trim_end_matches(['\n', '\r']).to_string())
}

/// An audit entry for something done from the console (no account): the
/// operating-system user who ran it goes into the detail.
async fn console_audit(
    store: &gonio::store::Store,
    action: &str,
    patient_id: Option<i64>,
    session_id: Option<i64>,
    detail: String,
) -> Result<(), String> {
    let os_user = std::env::var("USER").unwrap_or_else(|_| "unknown".into());
    let entry = gonio::store::accounts::AuditEntry {
        username: "(console)",
        via: "console",
        action,
        patient_id,
        session_id,
        detail: format!("{detail} (as {os_user})"),
        ..Default::default()
    };
    store.audit(&entry).await.map_err(|e| format!("audit log: {e}"))
}

fn user(cmd: UserCommand) -> Result<(), String> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(async {
        let open = |db: Option<String>| async move { open_db(db).await.map(|(store, _)| store) };
        let find = |store: gonio::store::Store, name: String| async move {
            match store.user_with_hash(&name).await.map_err(|e| e.to_string())? {
                Some((u, _)) => Ok(u),
                None => Err(format!("no account `{name}`")),
            }
        };
        match cmd {
            UserCommand::Add { name, role, db } => {
                let store = open(db).await?;
                let pw = password_from_stdin()?;
                let u = gonio::auth::create_user(&store, &name, &pw, &role).await.map_err(|e| e.to_string())?;
                console_audit(&store, "user.create", None, None, format!("{} ({})", u.username, u.role)).await?;
                println!("created {} ({})", u.username, u.role);
            }
            UserCommand::Passwd { name, db } => {
                let store = open(db).await?;
                let u = find(store.clone(), name).await?;
                let pw = password_from_stdin()?;
                let hash = gonio::auth::new_password_hash(&pw).await?;
                store.update_user(u.id, None, None, Some(&hash)).await.map_err(|e| e.to_string())?;
                console_audit(&store, "user.update", None, None, format!("{}: password reset", u.username)).await?;
                println!("new password for {}; their logins ended", u.username);
            }
            UserCommand::Disable { name, enable, db } => {
                let store = open(db).await?;
                let u = find(store.clone(), name).await?;
                store.update_user(u.id, None, Some(!enable), None).await.map_err(|e| e.to_string())?;
                let what = if enable { "enabled" } else { "disabled" };
                console_audit(&store, "user.update", None, None, format!("{}: {what}", u.username)).await?;
                println!("{} {what}", u.username);
            }
            UserCommand::List { db } => {
                let store = open(db).await?;
                for u in store.users().await.map_err(|e| e.to_string())? {
                    println!(
                        "{:<24} {:<10} {}{}",
                        u.username,
                        u.role,
                        u.created_at,
                        if u.disabled { "  (disabled)" } else { "" }
                    );
                }
            }
        }
        Ok(())
    })
}

#[derive(clap::Args)]
struct ServeArgs {
    /// Address to listen on. Anything but loopback needs --behind-tls-proxy.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: std::net::SocketAddr,
    /// The database: a SQLite file (created and migrated if missing), or a
    /// PostgreSQL database shared by several servers,
    /// `postgres://USER:PASSWORD@HOST/NAME` (created if missing when the
    /// account may; migrated).
    #[arg(long)]
    db: Option<String>,
    /// Serial ports to open at start (repeatable), e.g. /dev/ttyACM0.
    #[arg(long = "port", value_name = "PATH")]
    ports: Vec<String>,
    /// Also start virtual devices (a simulated subject) and connect them:
    /// on each of N stations (`--simulate` alone: one).
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "1")]
    simulate: Option<usize>,
    /// A station's name ("Room 2"), once per station, in order (ids from
    /// 1). Default: as many as --simulate asks for, or one, named
    /// "Station 1", "Station 2", …
    #[arg(long = "station", value_name = "NAME")]
    stations: Vec<String>,
    /// Dashboard files to serve.
    #[arg(long)]
    web: Option<PathBuf>,
    /// FIFO watermark in samples for every board (latency: one ODR period
    /// per sample; the thesis used 39 = 375 ms at 104 Hz).
    #[arg(long, default_value_t = 2)]
    watermark: u16,
    /// The server sits behind a TLS-terminating proxy: allows a
    /// non-loopback --bind.
    #[arg(long)]
    behind_tls_proxy: bool,
    /// A name (`host[:port]`, as the browser's address bar has it) by which
    /// the proxy reaches this server (repeatable). Requests for any other
    /// host are refused; without --behind-tls-proxy the bound address and,
    /// on loopback, `localhost` are the names.
    #[arg(long = "public-host", value_name = "HOST")]
    public_hosts: Vec<String>,
    /// Address of the TLS proxy (repeatable): only its X-Forwarded-For is
    /// believed (default: a proxy on this machine, loopback).
    #[arg(long = "trusted-proxy", value_name = "IP")]
    trusted_proxies: Vec<std::net::IpAddr>,
    /// Cap the database at this many MiB: beyond it recordings are kept in
    /// memory and reported as "disk full" until space is freed (deleting
    /// sessions frees it), instead of filling the computer's disk.
    #[arg(long, value_name = "MIB")]
    max_db_mib: Option<u64>,
}

#[derive(clap::Args)]
struct SimArgs {
    /// Write a whole session into DIR (faster than real time, no ports):
    /// upper.csv, forearm.csv, encoder.csv, truth.csv, meta.json.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Live mode: folder for the devices' links (default: a new temp folder).
    #[arg(long, value_name = "DIR", conflicts_with = "record")]
    dir: Option<PathBuf>,
    /// Subject seed (the same seed gives the same subject and session).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Board placement: p1 (near shoulder and elbow) or p2 (muscle bellies).
    #[arg(long, default_value = "p1", value_parser = ["p1", "p2", "P1", "P2"])]
    placement: String,
    /// Mounting: protocol (±10°) or free (any rotation on the segment).
    #[arg(long, default_value = "protocol", value_parser = ["protocol", "free"])]
    mounting: String,
    /// Upper-arm elevation in degrees (thesis: 0, 45, 90).
    #[arg(long, default_value_t = 0.0)]
    inclination: f64,
    /// Plane of the elevation: sagittal or frontal.
    #[arg(long, default_value = "sagittal", value_parser = ["sagittal", "frontal"])]
    plane: String,
    /// Repetitions per velocity block.
    #[arg(long, default_value_t = 10)]
    reps: usize,
    /// Mean forearm angular speeds of the blocks, °/s, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [37.284, 42.746, 104.234])]
    velocities: Vec<f64>,
    /// Ablation: scale the soft-tissue motion under the boards (0 = none).
    #[arg(long = "soft-tissue", default_value_t = 1.0)]
    soft_tissue: f64,
    /// Ablation: scale the gyroscopes' bias random walk (0 = none).
    #[arg(long = "gyro-drift", default_value_t = 1.0)]
    gyro_drift: f64,
}

impl SimArgs {
    fn scenario(&self) -> gonio::sim::arm::Scenario {
        use gonio::sim::arm::*;
        Scenario {
            placement: if self.placement.eq_ignore_ascii_case("p2") { Placement::P2 } else { Placement::P1 },
            mounting: if self.mounting == "free" { Mounting::Free } else { Mounting::Protocol },
            inclination_deg: self.inclination,
            plane: if self.plane == "frontal" { Plane::Frontal } else { Plane::Sagittal },
            reps: self.reps,
            velocities_dps: self.velocities.clone(),
            soft_tissue_scale: self.soft_tissue,
            gyro_drift_scale: self.gyro_drift,
            ..Scenario::default()
        }
    }
}

/// `gonio sim` without --record: virtual devices on pseudo-terminals until
/// Ctrl-C.
fn run_live_sim(args: &SimArgs) -> Result<(), String> {
    let dir =
        args.dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("gonio-sim-{}", std::process::id())));
    let rig = gonio::sim::pty::VirtualRig::start(&dir, args.seed, args.scenario())
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    println!("virtual devices (460800 8N1; open them like USB serial ports):");
    for d in [&rig.upper, &rig.forearm, &rig.encoder] {
        println!(
            "  {:<8} {}  ->  {}",
            d.name,
            d.link.display(),
            d.slave_path().map(|p| p.display().to_string()).unwrap_or_default()
        );
    }
    println!("the subject repeats the validation protocol on a loop; Ctrl-C stops");
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(shutdown_signal());
    drop(rig);
    let _ = std::fs::remove_dir(&dir);
    Ok(())
}

/// The database a `--db` names (the default file without one).
fn db_target(db: Option<String>) -> gonio::store::Target {
    match db {
        Some(text) => gonio::store::Target::parse(&text),
        None => gonio::store::Target::Sqlite(default_db()),
    }
}

/// Opens the database a `--db` names; an error says which.
async fn open_db(db: Option<String>) -> Result<(gonio::store::Store, gonio::store::Target), String> {
    let target = db_target(db);
    let store = gonio::store::Store::connect(&target).await.map_err(|e| format!("{target}: {e}"))?;
    Ok((store, target))
}

/// The default database: $XDG_DATA_HOME/gonio/gonio.db (~/.local/share/…).
fn default_db() -> PathBuf {
    let base = std::env::var_os("XDG_DATA_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .unwrap_or_else(|| PathBuf::from("."));
    base.join("gonio").join("gonio.db")
}

/// The dashboard next to the sources (a development checkout), else ./web.
fn default_web() -> PathBuf {
    let dev = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../web");
    if dev.join("index.html").exists() {
        dev
    } else {
        PathBuf::from("web")
    }
}

fn validate(dirs: &[PathBuf], algorithm: &str, method: &str, rest_s: f64, out: Option<PathBuf>) -> Result<(), String> {
    use std::collections::BTreeMap;
    let algorithms: Vec<Algorithm> =
        if algorithm == "all" { Algorithm::ALL.to_vec() } else { vec![parse_algorithm(algorithm)?] };
    let methods: Vec<&str> =
        if method == "all" { gonio::pipeline::METHODS.to_vec() } else { method.split(',').map(str::trim).collect() };
    /// Per cell: each subject's RMSE, untrusted share and convergence.
    #[derive(Default)]
    struct Cell {
        rmse: Vec<f64>,
        untrusted: Vec<f64>,
        converged_s: Vec<f64>,
    }
    let mut table: BTreeMap<(String, &str), Cell> = BTreeMap::new();
    let mut convergence = Vec::new();
    let mut details = Vec::new();
    for (k, dir) in dirs.iter().enumerate() {
        let meta: serde_json::Value = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let sc = &meta["scenario"];
        let placement = sc["placement"].as_str().unwrap_or("P1");
        let incl = sc["inclination_deg"].as_f64().unwrap_or(0.0);
        let plane = if sc["plane"] == "Frontal" { "f" } else { "" };
        let free = if sc["mounting"] == "Free" { "-free" } else { "" };
        let suffix = if incl != 0.0 { format!("-{incl:.0}{plane}") } else { String::new() };
        for &m in &methods {
            for &a in &algorithms {
                let f = gonio::validation::validate_folder(dir, a, m, rest_s)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
                for (b, fig) in f.blocks.iter().enumerate() {
                    let label = format!("V{}-{placement}{suffix}{free}_{}", b + 1, a.name());
                    let fig = fig.ok_or_else(|| format!("{}: block {}: no trusted sample", dir.display(), b + 1))?;
                    let cell = table.entry((label, m)).or_default();
                    cell.rmse.push(fig.rmse_deg);
                    cell.untrusted.push(f.untrusted_fraction);
                    if let Some(c) = f.method_status["converged_after_s"].as_f64() {
                        cell.converged_s.push(c);
                    }
                }
                if let Some(c) = f.method_status["converged_after_s"].as_f64() {
                    convergence.push(c);
                }
                details.push(serde_json::json!({ "dir": dir.display().to_string(), "figures": f }));
            }
        }
        if dirs.len() >= 10 && (k + 1) % 10 == 0 {
            eprintln!("validated {} of {} recordings", k + 1, dirs.len());
        }
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
        (m, sd)
    };
    // Markdown: one row per configuration, one column per method and
    // algorithm, "mean ± std (worst)" over the subjects; the CSV has
    // every figure per cell.
    let mut columns: Vec<(&str, &str)> = Vec::new();
    for &m in &methods {
        for a in &algorithms {
            columns.push((m, a.name()));
        }
    }
    let mut rows: BTreeMap<String, BTreeMap<(&str, &str), String>> = BTreeMap::new();
    let mut csv = String::from(
        "configuration,algorithm,method,mean_rmse_deg,std_rmse_deg,worst_rmse_deg,subjects,untrusted_fraction,converged_after_s\n",
    );
    for ((label, method), c) in &table {
        let (m, sd) = stats(&c.rmse);
        let worst = c.rmse.iter().copied().fold(0.0, f64::max);
        let (u, _) = stats(&c.untrusted);
        let conv = if c.converged_s.is_empty() { String::new() } else { format!("{:.1}", stats(&c.converged_s).0) };
        let (config, alg) = label.rsplit_once('_').unwrap_or((label, ""));
        csv.push_str(&format!("{config},{alg},{method},{m:.4},{sd:.4},{worst:.4},{},{u:.4},{conv}\n", c.rmse.len()));
        let alg = algorithms.iter().map(|a| a.name()).find(|n| *n == alg).unwrap_or("");
        rows.entry(config.to_string()).or_default().insert((method, alg), format!("{m:.2} ± {sd:.2} ({worst:.2})"));
    }
    let header: Vec<String> = columns.iter().map(|(m, a)| format!("{m} {a}")).collect();
    println!("| configuration | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(columns.len()));
    for (config, cells) in &rows {
        let v: Vec<&str> = columns.iter().map(|k| cells.get(k).map_or("–", String::as_str)).collect();
        println!("| {config} | {} |", v.join(" | "));
    }
    if !convergence.is_empty() {
        convergence.sort_by(f64::total_cmp);
        let q = |p: f64| convergence[((convergence.len() - 1) as f64 * p).round() as usize];
        println!(
            "\nAxis convergence, seconds of movement: median {:.1}, 90th percentile {:.1}, max {:.1} ({} sessions)",
            q(0.5),
            q(0.9),
            q(1.0),
            convergence.len()
        );
    }
    if let Some(out) = out {
        std::fs::write(&out, csv).map_err(|e| format!("{}: {e}", out.display()))?;
        let json = out.with_extension("json");
        std::fs::write(&json, serde_json::to_string_pretty(&details).unwrap_or_default())
            .map_err(|e| format!("{}: {e}", json.display()))?;
    }
    Ok(())
}

fn export(id: i64, out: &std::path::Path, db: Option<String>) -> Result<(), String> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(async {
        let (store, db) = open_db(db).await?;
        let session = store.session(id).await.map_err(|_| format!("session {id} not found in {db}"))?;
        // Health data leaving the database by the console is on the audit
        // trail too.
        console_audit(&store, "session.export", session.patient_id, Some(id), format!("csv to {}", out.display()))
            .await?;
        std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
        let meta =
            serde_json::to_string_pretty(&gonio::api::records::session_json(&session)).map_err(|e| e.to_string())?;
        std::fs::write(out.join("session.json"), meta + "\n").map_err(|e| e.to_string())?;
        for stream in gonio::export::STREAMS {
            let path = out.join(format!("{stream}.csv"));
            let mut f = std::io::BufWriter::new(File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?);
            let mut pages = gonio::export::CsvPages::new(store.clone(), id, stream, &session.devices);
            while let Some(text) = pages.next_text().await.map_err(|e| e.to_string())? {
                f.write_all(text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            f.flush().map_err(|e| format!("{}: {e}", path.display()))?;
            println!("{}: {} rows", path.display(), pages.rows);
        }
        Ok(())
    })
}

fn serve(args: ServeArgs) -> Result<(), String> {
    if !args.bind.ip().is_loopback() && !args.behind_tls_proxy {
        return Err(format!(
            "refusing to listen on {} without TLS: health data would cross the network in clear. \
             Put the server behind a TLS proxy and pass --behind-tls-proxy (see README)",
            args.bind
        ));
    }
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(async move {
        let db = db_target(args.db.clone());
        let quota = args.max_db_mib.map(|m| m * 1024 * 1024);
        let store = match (&db, quota) {
            (gonio::store::Target::Sqlite(path), quota) => gonio::store::Store::open_with_quota(path, quota).await,
            (gonio::store::Target::Postgres(_), Some(_)) => {
                return Err(
                    "--max-db-mib caps a SQLite file; a PostgreSQL database's size is its server's to limit".into()
                )
            }
            (target, None) => gonio::store::Store::connect(target).await,
        }
        .map_err(|e| format!("{db}: {e}"))?;
        let simulated = args.simulate.unwrap_or(0);
        let count = args.stations.len().max(simulated).max(1);
        let mut stations = Vec::new();
        let mut port_dirs = Vec::new();
        let mut rigs = Vec::new();
        for k in 0..count {
            let name = args.stations.get(k).cloned().unwrap_or_else(|| format!("Station {}", k + 1));
            if name.trim().is_empty() || name.chars().count() > 200 {
                return Err(format!("--station {name:?}: a station's name has 1 to 200 characters"));
            }
            // Each station its own clock: its samples' time base, as a
            // station on its own server would have.
            let setup = gonio::acquisition::BoardSetup { watermark: args.watermark, ..Default::default() };
            let hub = gonio::acquisition::start(store.clone(), setup, gonio::clock::Clock::default());
            // The ports named on the command line are the first station's.
            let mut ports = if k == 0 { args.ports.clone() } else { Vec::new() };
            if k < simulated {
                let dir = std::env::temp_dir().join(format!("gonio-sim-{}-{}", std::process::id(), k + 1));
                // A long rest first, so a 30 s relative calibration fits in it.
                let scenario = gonio::sim::arm::Scenario { rest_start_s: 40.0, ..Default::default() };
                let rig = gonio::sim::pty::VirtualRig::start(&dir, 1 + k as u64, scenario).map_err(|e| e.to_string())?;
                for d in [&rig.upper, &rig.forearm, &rig.encoder] {
                    ports.push(d.link.to_string_lossy().into_owned());
                }
                port_dirs.push(dir);
                rigs.push(std::sync::Arc::new(rig));
            }
            for p in &ports {
                let port = p.clone();
                hub.call(|reply| gonio::acquisition::HubCmd::Connect { port, reply }).await?;
            }
            if k < simulated {
                // The virtual boards' roles are known by their links' names.
                for (p, role) in ports.iter().rev().take(3).zip(["encoder", "forearm", "upper_arm"]) {
                    let (port, role) = (p.clone(), role.to_string());
                    hub.call(|reply| gonio::acquisition::HubCmd::SetRole { port, role, reply }).await?;
                }
            }
            stations.push(gonio::api::station::Station { id: k as u32 + 1, name, hub });
        }
        // Practising a dropped board (training, the browser tests): SIGUSR1
        // unplugs the first station's simulated forearm board, the next one
        // plugs it back.
        if let Some(rig) = rigs.first().cloned() {
            tokio::spawn(async move {
                use tokio::signal::unix::{signal, SignalKind};
                let Ok(mut usr1) = signal(SignalKind::user_defined1()) else { return };
                let mut plugged = true;
                while usr1.recv().await.is_some() {
                    if plugged {
                        rig.forearm.unplug();
                    } else {
                        rig.forearm.replug();
                    }
                    plugged = !plugged;
                    println!("  simulated forearm board {}", if plugged { "plugged back in" } else { "unplugged" });
                }
            });
        }
        let (shutdown_tx, shutdown) = tokio::sync::watch::channel(false);
        let auth = if args.behind_tls_proxy {
            gonio::auth::Auth::with_trusted_proxies(gonio::auth::Lifetimes::default(), args.trusted_proxies.clone())
        } else {
            gonio::auth::Auth::new(gonio::auth::Lifetimes::default(), false)
        };
        let _ = store.purge_login_sessions(gonio::auth::unix_now()).await;
        let setup =
            if store.user_count().await.map_err(|e| e.to_string())? == 0 { Some(auth.arm_setup()) } else { None };
        let web = args.web.clone().unwrap_or_else(default_web);
        let listener = gonio::api::serve::bind(args.bind).map_err(|e| format!("{}: {e}", args.bind))?;
        let bound = listener.local_addr().map_err(|e| e.to_string())?;
        // Behind the proxy the names are the public ones, which only the
        // operator knows: without them the Host is not checked.
        let hosts = if args.behind_tls_proxy && args.public_hosts.is_empty() {
            println!("  warning: behind a TLS proxy without --public-host: requests for any host name are answered");
            Vec::new()
        } else {
            gonio::api::guard::hosts_for(bound, &args.public_hosts)
        };
        // Sessions left "recording" by a crash of this server (on a shared
        // database, of its own stations only: the others may be recording).
        let own: Vec<String> = stations.iter().map(|st| st.name.clone()).collect();
        let shared = matches!(db, gonio::store::Target::Postgres(_));
        let cut = store.mark_interrupted(shared.then_some(own.as_slice())).await.map_err(|e| e.to_string())?;
        if cut > 0 {
            println!("gonio serve: {cut} session(s) were cut short by a crash; their data up to it is kept");
        }
        let hubs: Vec<_> = stations.iter().map(|st| st.hub.clone()).collect();
        let names: Vec<String> = stations.iter().map(|st| format!("{} ({})", st.name, st.id)).collect();
        let mut state = gonio::api::AppState::with_stations(stations, store, port_dirs, shutdown);
        state.auth = auth;
        state.hosts = std::sync::Arc::new(hosts);
        println!("gonio serve: http://{} (database {db}, dashboard {})", args.bind, web.display());
        println!("  stations: {}", names.join(", "));
        if simulated > 0 {
            println!("  virtual devices connected on {simulated} station(s) (a simulated subject repeats the validation protocol)");
        }
        if let Some(secret) = setup {
            // The one way in on a fresh database: whoever can read this
            // console (the person who started the server) creates the
            // first account. Never a default password.
            println!("  no account yet: create the first (admin) account within this run at");
            println!("    http://{}/#setup={secret}", args.bind);
            println!("  (one-time secret; or stop the server and run `gonio user add NAME --role admin`)");
        }
        let files = gonio::api::serve::raise_file_limit();
        let limits = gonio::api::serve::Limits::default();
        println!("  at most {} connections at once (open-file limit {files})", limits.connections);
        let app = gonio::api::app(state, Some(web));
        gonio::api::serve::serve(listener, app, limits, async move {
            shutdown_signal().await;
            let _ = shutdown_tx.send(true);
        })
        .await;
        // The recordings (if any) are flushed and closed before we exit.
        for hub in hubs {
            hub.shutdown().await;
        }
        drop(rigs);
        println!("gonio serve: stopped");
        Ok(())
    })
}

/// Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = async { match term.as_mut() { Some(t) => { t.recv().await; } None => std::future::pending().await } } => {}
    }
}

fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    Algorithm::from_name(s).ok_or_else(|| format!("unknown algorithm `{s}` (madgwick, complementary, ekf)"))
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gonio: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Fuse { algorithm, params, input } => {
            let params = gonio::offline::fuse::parse_params(algorithm, &params)?;
            let out = match &input {
                Some(path) => {
                    let f = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
                    gonio::offline::fuse::fuse(BufReader::with_capacity(1 << 16, f), algorithm, params)
                }
                None => gonio::offline::fuse::fuse(io::stdin().lock(), algorithm, params),
            }
            .map_err(|e| match &input {
                Some(p) => format!("{}: {e}", p.display()),
                None => format!("<stdin>: {e}"),
            })?;
            match io::stdout().lock().write_all(&out) {
                // `gonio fuse … | head` is not an error.
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                r => r.map_err(|e| format!("writing output: {e}")),
            }
        }
        Command::Serve(args) => serve(args),
        Command::User(cmd) => user(cmd),
        Command::Export { session_id, format: _, out, db } => export(session_id, &out, db),
        Command::Backup { out, db } => {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
            rt.block_on(async {
                let (store, db) = open_db(db).await?;
                store.backup(&out).await.map_err(|e| e.to_string())?;
                println!("backed up {db} into {}", out.display());
                Ok(())
            })
        }
        Command::Joint { upper, forearm, algorithm, method, rest_seconds } => {
            let u = gonio::validation::read_imu_csv(&upper)?;
            let f = gonio::validation::read_imu_csv(&forearm)?;
            let run = gonio::validation::joint_angles(&u, &f, algorithm, &method, rest_seconds)?;
            if run.reference_from_s > 0.0 {
                eprintln!(
                    "the arm moved in the first {rest_seconds} s: the reference pose is the first still moment, {:.2} s in",
                    run.reference_from_s
                );
            }
            // Euler angles: the method's three components (for `flexion`,
            // ISB flexion, carrying, pronation); trusted 0 marks values
            // the method does not stand by yet.
            let mut out = String::from("t,angle_deg,euler1_deg,euler2_deg,euler3_deg,uncertainty_deg,trusted\n");
            let mut b = ryu::Buffer::new();
            for j in &run.samples {
                for v in [j.t, j.angle_deg, j.euler_deg[0], j.euler_deg[1], j.euler_deg[2]] {
                    out.push_str(b.format(v));
                    out.push(',');
                }
                if let Some(u) = j.uncertainty_deg {
                    out.push_str(b.format(u));
                }
                out.push(',');
                out.push_str(if j.trusted() { "1\n" } else { "0\n" });
            }
            match io::stdout().lock().write_all(out.as_bytes()) {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                r => r.map_err(|e| format!("writing output: {e}")),
            }
        }
        Command::Validate { sessions, db, .. } if !sessions.is_empty() => {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
            rt.block_on(async {
                let (store, _) = open_db(db).await?;
                println!("| session | algorithm | method | repetitions | RMSE (°) | mean error (°) | correlation |");
                println!("|---|---|---|---|---|---|---|");
                for id in sessions {
                    let f = gonio::validation::validate_session(&store, id)
                        .await
                        .map_err(|e| format!("session {id}: {e}"))?;
                    println!(
                        "| {id} | {} | {} | {} | {:.2} | {:.2} | {:.4} |",
                        f.algorithm,
                        f.method,
                        f.repetitions.len(),
                        f.session.rmse_deg,
                        f.session.mean_error_deg,
                        f.session.correlation
                    );
                }
                Ok(())
            })
        }
        Command::Validate { dirs, algorithm, method, rest_seconds, out, .. } => {
            validate(&dirs, &algorithm, &method, rest_seconds, out)
        }
        Command::Sim(args) => {
            let Some(dir) = &args.record else {
                return run_live_sim(&args);
            };
            let rec = gonio::sim::record::record(args.seed, args.scenario(), Default::default())?;
            rec.write(dir)?;
            let m = &rec.meta;
            println!("recorded {} ({:.1} s) into {}", m.format, m.duration_s, dir.display());
            println!(
                "  upper {} samples at {:.3} Hz, forearm {} samples at {:.3} Hz, encoder {:.1} Hz",
                m.upper.samples, m.upper.rate_hz, m.forearm.samples, m.forearm.rate_hz, m.encoder_rate_hz
            );
            println!("  flexion {:.1}°..{:.1}°", m.flexion_range_deg[0], m.flexion_range_deg[1]);
            for b in &m.blocks {
                println!(
                    "  block {:.1} °/s: mean forearm gyro norm {:.1} °/s ({:.1}–{:.1} s)",
                    b.velocity_target_dps, b.forearm_gyro_norm_mean_dps, b.start_s, b.end_s
                );
            }
            Ok(())
        }
    }
}
