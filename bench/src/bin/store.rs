//! Storage and export of a one-hour two-board session: 2 × 104 Hz raw
//! samples, the 104 Hz joint angles and the 200 Hz encoder (≈ 750 k board
//! samples), written the way the recorder writes them (one transaction of
//! ~1 s chunks per second), then exported as CSV through the same code as
//! `GET /api/sessions/{id}/export` and `gonio export`.
//! `cargo run --release -p gonio-bench --bin store`

use std::time::Instant;

use gonio::store::chunk::{EncoderRecord, ImuRecord, JointRecord};
use gonio::store::{Chunk, NewSession, Record, Store};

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
    let id = store.create_session(&NewSession { configuration: "P1".into(), ..Default::default() }).await.unwrap();
    let seconds = 3600;
    let t0 = Instant::now();
    let mut board_samples = 0u64;
    let mut seqs = [0i64; 4];
    for s in 0..seconds {
        let mut chunks = Vec::new();
        for (k, stream) in ["upper", "forearm"].into_iter().enumerate() {
            let recs: Vec<Record> = (0..104)
                .map(|i| {
                    let n = (s * 104 + i) as u32;
                    let t = f64::from(n) / 104.0 + k as f64 * 0.003;
                    let w = (t * 0.7).sin();
                    Record::Imu(ImuRecord {
                        t,
                        seq: n,
                        ticks: n.wrapping_mul(385),
                        flags: 7,
                        gyro: [(w * 3000.0) as i16, (w * 800.0) as i16, -12],
                        accel: [(w * 4000.0) as i16, 310, 7900],
                    })
                })
                .collect();
            board_samples += recs.len() as u64;
            seqs[k] += 1;
            chunks.push(Chunk { session_id: id, stream: stream.into(), seq: seqs[k], records: recs });
        }
        let joint: Vec<Record> = (0..104)
            .map(|i| {
                let t = f64::from(s * 104 + i) / 104.0;
                let a = 60.0 + 55.0 * (t * 0.7).sin();
                Record::Joint(JointRecord { t, angle_deg: a as f32, euler_deg: [a as f32, 1.5, -2.0], flags: 3 })
            })
            .collect();
        seqs[2] += 1;
        chunks.push(Chunk { session_id: id, stream: "joint".into(), seq: seqs[2], records: joint });
        let enc: Vec<Record> = (0..200)
            .map(|i| {
                let t = f64::from(s * 200 + i) / 200.0;
                let a = 60.0 + 55.0 * (t * 0.7).sin();
                Record::Encoder(EncoderRecord { t, time_us: (t * 1e6) as u32, position: (a / 360.0 * 4096.0) as u16 })
            })
            .collect();
        seqs[3] += 1;
        chunks.push(Chunk { session_id: id, stream: "encoder".into(), seq: seqs[3], records: enc });
        store.write_chunks(&chunks).await.unwrap();
    }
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
    for stream in gonio::export::STREAMS {
        let mut pages = gonio::export::CsvPages::new(store.clone(), id, stream, &session.devices);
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
