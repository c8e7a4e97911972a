//! `gonio backup`: an online copy of a SQLite database (PostgreSQL's is
//! pg_dump's job, and the store says so).

use std::path::PathBuf;

use super::with_store;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    #[arg(long)]
    db: Option<String>,
}

pub fn run(Args { out, db }: Args) -> Result<(), String> {
    with_store(db, |store, target| async move {
        store.backup(&out).await.map_err(|e| e.to_string())?;
        println!("backed up {target} into {}", out.display());
        Ok(())
    })
}
