//! Storage and export of a one-hour two-board session: 2 × 104 Hz raw
//! samples, the 104 Hz joint angles and the 200 Hz encoder (≈ 750 k board
//! samples), written the way the recorder writes them (one transaction of
//! ~1 s chunks per second), then exported as CSV through the same code as
//! `GET /api/sessions/{id}/export` and `gonio export`.
//! `cargo run --release -p gonio-bench --bin store`

use std::time::Instant;

use gonio::records::store::Store;

fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

#[tokio::main(flavor = "current_thread")]
async fn main() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("hour.db");
    let store = Store::open(&path).await.unwrap();
    let t0 = Instant::now();
    let (id, board_samples) = gonio_bench::synthetic_hour(&store).await;
    let write_s = t0.elapsed().as_secs_f64();
    let size = |p: &std::path::Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    // Checkpoint so the size is the database's, not database + WAL.
    store.checkpoint().await.unwrap();
    let db_bytes = size(&path) + size(&path.with_extension("db-wal"));
    let session = store.session(id).await.unwrap();
    let rss_before = peak_rss_kb();
    let t1 = Instant::now();
    let mut csv_bytes = 0u64;
    let mut rows = 0u64;
    let setup = gonio::records::setup::SessionSetup::parse(&session.devices).unwrap();
    for stream in gonio::records::store::Stream::ALL {
        let mut pages = gonio::records::export::CsvPages::new(store.clone(), id, stream, &setup);
        while let Some(text) = pages.next_text().await.unwrap() {
            csv_bytes += text.len() as u64;
        }
        rows += pages.rows;
    }
    let export_s = t1.elapsed().as_secs_f64();
    println!("| figure | value |");
    println!("|---|---|");
    println!("| board samples (2 × 104 Hz, 1 h) | {board_samples} |");
    println!("| rows in all streams | {rows} |");
    println!("| database size | {:.1} MB |", db_bytes as f64 / 1e6);
    println!("| recording at 1 commit/s, total write time | {write_s:.1} s |");
    println!("| CSV export of every stream | {export_s:.2} s ({:.0} MB of CSV) |", csv_bytes as f64 / 1e6);
    println!("| peak RSS before / after export | {} / {} MB |", rss_before / 1024, peak_rss_kb() / 1024);
}
