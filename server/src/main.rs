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
            io::stdout().lock().write_all(&out).map_err(|e| format!("writing output: {e}"))
        }
    }
}
