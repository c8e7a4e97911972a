//! `gonio serve`: the server — stations, devices, live joint angles,
//! recording, the API and the dashboard.

use std::path::PathBuf;

use super::{db_target, runtime_multi, shutdown_signal};

#[derive(clap::Args)]
pub struct ServeArgs {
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
    /// What the simulated subject does: `flexion_extension` (the thesis'
    /// protocol) or `pronation_supination` (the clinical test, the forearm
    /// board on the back of the hand).
    #[arg(long, value_name = "MOVEMENT", default_value = "flexion_extension", value_parser = parse_movement)]
    simulate_movement: gonio::records::store::clinical::Movement,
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

fn parse_movement(s: &str) -> Result<gonio::records::store::clinical::Movement, String> {
    use gonio::records::store::clinical::Movement;
    Movement::parse(s).ok_or_else(|| {
        format!("unknown movement `{s}` ({})", Movement::ALL.iter().map(|m| m.as_str()).collect::<Vec<_>>().join(", "))
    })
}

pub fn run(args: ServeArgs) -> Result<(), String> {
    if !args.bind.ip().is_loopback() && !args.behind_tls_proxy {
        return Err(format!(
            "refusing to listen on {} without TLS: health data would cross the network in clear. \
             Put the server behind a TLS proxy and pass --behind-tls-proxy (see README)",
            args.bind
        ));
    }
    runtime_multi()?.block_on(async move {
        let db = db_target(args.db.clone());
        let quota = args.max_db_mib.map(|m| m * 1024 * 1024);
        let store = match (&db, quota) {
            (gonio::records::store::Target::Sqlite(path), quota) => gonio::records::store::Store::open_with_quota(path, quota).await,
            (gonio::records::store::Target::Postgres(_), Some(_)) => {
                return Err(
                    "--max-db-mib caps a SQLite file; a PostgreSQL database's size is its server's to limit".into()
                )
            }
            (target, None) => gonio::records::store::Store::connect(target).await,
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
            let setup = gonio::station::BoardSetup { watermark: args.watermark, ..Default::default() };
            let hub = gonio::station::start(store.clone(), setup, gonio::clock::Clock::default());
            // The ports named on the command line are the first station's.
            let mut ports = if k == 0 { args.ports.clone() } else { Vec::new() };
            if k < simulated {
                let dir = std::env::temp_dir().join(format!("gonio-sim-{}-{}", std::process::id(), k + 1));
                // A long rest first, so a 30 s relative calibration fits in it.
                let scenario = gonio::sim::arm::Scenario {
                    rest_start_s: 40.0,
                    ..gonio::sim::arm::demonstration(args.simulate_movement)
                };
                let rig = gonio::sim::pty::VirtualRig::start(&dir, 1 + k as u64, scenario).map_err(|e| e.to_string())?;
                for d in [&rig.upper, &rig.forearm, &rig.encoder] {
                    ports.push(d.link.to_string_lossy().into_owned());
                }
                port_dirs.push(dir);
                rigs.push(std::sync::Arc::new(rig));
            }
            for p in &ports {
                let port = p.clone();
                hub.call(|reply| gonio::station::HubCmd::Connect { port, reply }).await.map_err(|e| e.to_string())?;
            }
            if k < simulated {
                // The virtual boards' roles are known by their links' names.
                use gonio_firmware::protocol::Role;
                for (p, role) in ports.iter().rev().take(3).zip([Role::Encoder, Role::Forearm, Role::UpperArm]) {
                    let port = p.clone();
                    hub.call(|reply| gonio::station::HubCmd::SetRole { port, role, reply })
                        .await
                        .map_err(|e| e.to_string())?;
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
        // Ended logins are refused anyway; purging them only frees room.
        if let Err(e) = store.purge_login_sessions(gonio::auth::unix_now()).await {
            eprintln!("gonio serve: ended logins could not be purged: {e}");
        }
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
        let shared = matches!(db, gonio::records::store::Target::Postgres(_));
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

/// The dashboard next to the sources (a development checkout), else ./web.
fn default_web() -> PathBuf {
    let dev = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../web");
    if dev.join("index.html").exists() {
        dev
    } else {
        PathBuf::from("web")
    }
}
