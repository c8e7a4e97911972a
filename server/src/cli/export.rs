//! `gonio export`: a stored session into a folder, one CSV per stream and
//! session.json, straight from the database.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;

use gonio::records::export::CsvPages;
use gonio::records::setup::SessionSetup;
use gonio::records::store::Stream;

use super::{console_audit, with_store};

#[derive(clap::Args)]
pub struct Args {
    session_id: i64,
    /// Only csv for now (one file per stream).
    #[arg(long, default_value = "csv", value_parser = ["csv"])]
    format: String,
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[arg(long)]
    db: Option<String>,
}

pub fn run(Args { session_id: id, out, db, .. }: Args) -> Result<(), String> {
    with_store(db, |store, db| async move {
        let session = store.session(id).await.map_err(|_| format!("session {id} not found in {db}"))?;
        // Health data leaving the database by the console is on the audit
        // trail too.
        console_audit(&store, "session.export", session.patient_id, Some(id), format!("csv to {}", out.display()))
            .await?;
        std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let meta =
            serde_json::to_string_pretty(&gonio::api::records::session_json(&session)).map_err(|e| e.to_string())?;
        std::fs::write(out.join("session.json"), meta + "\n").map_err(|e| e.to_string())?;
        let setup = SessionSetup::parse(&session.devices).unwrap_or_else(|e| {
            eprintln!("session {id}: {e}; the boards' columns in units are left empty");
            Default::default()
        });
        for stream in Stream::ALL {
            let path = out.join(format!("{stream}.csv"));
            let mut f = std::io::BufWriter::new(File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?);
            let mut pages = CsvPages::new(store.clone(), id, stream, &setup);
            while let Some(text) = pages.next_text().await.map_err(|e| e.to_string())? {
                f.write_all(text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            f.flush().map_err(|e| format!("{}: {e}", path.display()))?;
            println!("{}: {} rows", path.display(), pages.rows);
        }
        Ok(())
    })
}
