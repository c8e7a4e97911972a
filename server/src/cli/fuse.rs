//! `gonio fuse`: a board's fusion filter over a CSV of raw samples.

use std::fs::File;
use std::io::{self, BufReader};
use std::path::PathBuf;

use gonio_firmware::fusion::Algorithm;

use super::{parse_algorithm, write_stdout};

#[derive(clap::Args)]
pub struct Args {
    /// madgwick, complementary, ekf or gonio.
    #[arg(long, value_parser = parse_algorithm)]
    algorithm: Algorithm,
    /// Algorithm parameter as NAME=VALUE (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Input CSV (standard input if absent).
    input: Option<PathBuf>,
}

pub fn run(Args { algorithm, params, input }: Args) -> Result<(), String> {
    let params = gonio::analysis::fuse::parse_params(algorithm, &params)?;
    let out = match &input {
        Some(path) => {
            let f = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
            gonio::analysis::fuse::fuse(BufReader::with_capacity(1 << 16, f), algorithm, params)
        }
        None => gonio::analysis::fuse::fuse(io::stdin().lock(), algorithm, params),
    }
    .map_err(|e| match &input {
        Some(p) => format!("{}: {e}", p.display()),
        None => format!("<stdin>: {e}"),
    })?;
    write_stdout(&out)
}
