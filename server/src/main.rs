//! `gonio`: the Gonio host binary. Each subcommand is a module of `cli/`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
