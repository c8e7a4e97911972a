//! The `gonio` binary's command line: one module per subcommand, and here
//! what they share — the database a `--db` names, opened on a runtime of
//! its own ([`with_store`]), the console's audit entries, Ctrl-C.

mod backup;
mod export;
mod fuse;
mod joint;
mod serve;
mod sim;
mod user;
mod validate;

use std::future::Future;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use gonio::records::store::{Store, Target};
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
    Fuse(fuse::Args),
    /// Virtual devices: a simulated subject performing the validation
    /// protocol, with the real firmware on emulated sensors.
    Sim(sim::SimArgs),
    /// The server: devices, live joint angles, recording, API, dashboard.
    Serve(serve::ServeArgs),
    /// Offline joint angle from two boards' CSVs (`gonio fuse` layout, one
    /// time base), relative to the first seconds' pose:
    /// `t,angle_deg,euler1_deg,euler2_deg,euler3_deg,uncertainty_deg,trusted`
    /// (uncertainty empty where the method cannot tell).
    Joint(joint::Args),
    /// The thesis' validation on recording folders (`gonio sim --record`
    /// layout): RMSE against the encoder per repetition, block and session,
    /// and the table over subjects.
    Validate(validate::Args),
    /// Online backup of the database into a new file (safe while the server
    /// records). Restore: stop the server, copy the backup over the database.
    Backup(backup::Args),
    /// Accounts, straight in the database (the server need not run).
    #[command(subcommand)]
    User(user::UserCommand),
    /// Write a stored session into a folder: one CSV per stream (units in
    /// the headers) and session.json, straight from the database.
    Export(export::Args),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Fuse(args) => fuse::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Joint(args) => joint::run(args),
        Command::Validate(args) => validate::run(args),
        Command::Backup(args) => backup::run(args),
        Command::User(cmd) => user::run(cmd),
        Command::Export(args) => export::run(args),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gonio: {e}");
            ExitCode::FAILURE
        }
    }
}

/// A runtime for a console command (one thread: nothing runs beside it).
fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())
}

/// The server's runtime, on every core.
fn runtime_multi() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| e.to_string())
}

/// Runs `f` with the database a `--db` names, opened (an error says which).
fn with_store<T, F, Fut>(db: Option<String>, f: F) -> Result<T, String>
where
    F: FnOnce(Store, Target) -> Fut,
    Fut: Future<Output = Result<T, String>>,
{
    runtime()?.block_on(async move {
        let target = db_target(db);
        let store = Store::connect(&target).await.map_err(|e| format!("{target}: {e}"))?;
        f(store, target).await
    })
}

/// The database a `--db` names (the default file without one).
fn db_target(db: Option<String>) -> Target {
    match db {
        Some(text) => Target::parse(&text),
        None => Target::Sqlite(default_db()),
    }
}

/// The default database: $XDG_DATA_HOME/gonio/gonio.db (~/.local/share/…).
fn default_db() -> PathBuf {
    let base = std::env::var_os("XDG_DATA_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .unwrap_or_else(|| PathBuf::from("."));
    base.join("gonio").join("gonio.db")
}

fn parse_algorithm(s: &str) -> Result<Algorithm, String> {
    Algorithm::from_name(s).ok_or_else(|| format!("unknown algorithm `{s}` (madgwick, complementary, ekf)"))
}

/// Writes a command's output; `gonio … | head` closing the pipe is not an error.
fn write_stdout(out: &[u8]) -> Result<(), String> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(out) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(|e| format!("writing output: {e}")),
    }
}

/// An audit entry for something done from the console (no account): the
/// operating-system user who ran it goes into the detail.
async fn console_audit(
    store: &Store,
    action: &str,
    patient_id: Option<i64>,
    session_id: Option<i64>,
    detail: String,
) -> Result<(), String> {
    let os_user = std::env::var("USER").unwrap_or_else(|_| "unknown".into());
    let entry = gonio::records::store::accounts::AuditEntry {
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

/// Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = async { match term.as_mut() { Some(t) => { t.recv().await; } None => std::future::pending().await } } => {}
    }
}
