//! Re-processing a one-hour two-board session from its raw samples with
//! each of the three thesis algorithms, plus the validation analysis on
//! each result, on one core. `cargo run --release -p gonio-bench --bin reprocess`

use std::time::Instant;

use gonio::records::store::{Record, Store, Stream};
use gonio_firmware::fusion::Algorithm;

#[tokio::main(flavor = "current_thread")]
async fn main() {
    let tmp = tempfile::tempdir().unwrap();
    let store = Store::open(&tmp.path().join("hour.db")).await.unwrap();
    let (id, samples) = gonio_bench::synthetic_hour(&store).await;
    let encoder: Vec<(f64, f64)> = store
        .read_stream(id, Stream::Encoder)
        .await
        .unwrap()
        .iter()
        .filter_map(|r| {
            if let Record::Encoder(e) = r {
                Some((e.t, gonio_firmware::encoder::position_degrees(e.position)))
            } else {
                None
            }
        })
        .collect();
    println!("| step | seconds |");
    println!("|---|---|");
    let all = Instant::now();
    for a in [Algorithm::Madgwick, Algorithm::Complementary, Algorithm::Ekf] {
        let t0 = Instant::now();
        let joints = gonio::analysis::validation::reprocess_session(&store, id, Some(a)).await.unwrap();
        let t1 = t0.elapsed().as_secs_f64();
        let angles: Vec<(f64, f64, bool)> = joints.iter().map(|j| (j.t, j.angle_deg, j.trusted())).collect();
        let t2 = Instant::now();
        let f = gonio::analysis::validation::analyse(
            &angles,
            &encoder,
            a.name(),
            "total",
            gonio::analysis::validation::TimeBase::Shared { max_lag_s: gonio::analysis::validation::MAX_SESSION_LAG_S },
        )
        .expect("the session validates");
        println!(
            "| {} re-processing ({} pairs from {samples} samples) | {t1:.2} |\n| {} validation ({} repetitions) | {:.2} |",
            a.name(),
            joints.len(),
            a.name(),
            f.repetitions.len(),
            t2.elapsed().as_secs_f64()
        );
    }
    println!("| **all three, with validation** | **{:.2}** |", all.elapsed().as_secs_f64());
}
