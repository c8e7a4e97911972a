//! Speed: ns per update of our filters and the public implementations on
//! the same recorded samples (one BROAD trial), in one run; and `gonio fuse`
//! end to end (CSV text in, CSV text out) in samples per second.
//! `cargo bench -p gonio-bench`
//!
//! Besides criterion's own report, a table of medians over repeated full
//! passes is printed at the end, with each of ours against the peer of the
//! same algorithm (measured in the same process).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use gonio_bench::*;
use gonio_firmware::fusion::Algorithm;

fn trial() -> Trial {
    load_trial(&broad_dir().join("21_undisturbed_fast_combined.csv")).unwrap_or_else(|e| panic!("{e}"))
}

fn pass(est: &mut dyn Estimator, tr: &Trial) -> f64 {
    let dt = (1.0 / tr.rate()) as f32;
    let mut acc = 0.0;
    for i in 0..tr.t.len() {
        acc += est.step(black_box(tr.gyr[i]), black_box(tr.acc[i]), dt)[0];
    }
    acc
}

/// The fuse input layout, in memory.
fn fuse_csv(tr: &Trial) -> Vec<u8> {
    let mut s = String::from("t,gx,gy,gz,ax,ay,az\n");
    for i in 0..tr.t.len() {
        let (g, a) = (tr.gyr[i], tr.acc[i]);
        s.push_str(&format!("{},{},{},{},{},{},{}\n", tr.t[i], g[0], g[1], g[2], a[0], a[1], a[2]));
    }
    s.into_bytes()
}

fn criterion_benches(c: &mut Criterion, tr: &Trial) {
    let mut g = c.benchmark_group("update");
    g.throughput(Throughput::Elements(tr.t.len() as u64));
    for proto in all_estimators(tr.rate()) {
        let name = proto.name();
        g.bench_function(&name, |b| {
            b.iter_batched_ref(
                || all_estimators(tr.rate()).into_iter().find(|e| e.name() == name).unwrap(),
                |est| pass(est.as_mut(), tr),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
    let csv = fuse_csv(tr);
    let mut g = c.benchmark_group("gonio fuse");
    g.throughput(Throughput::Elements(tr.t.len() as u64));
    for a in Algorithm::ALL {
        g.bench_function(a.name(), |b| {
            b.iter(|| gonio::analysis::fuse::fuse(&csv[..], a, a.default_params()).unwrap())
        });
    }
    g.finish();
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn table(tr: &Trial) {
    const REPS: usize = 21;
    let n = tr.t.len() as f64;
    // Interleaved (every filter once per round, REPS rounds) so that the
    // machine's noise falls on all of them alike.
    let names: Vec<String> = all_estimators(tr.rate()).iter().map(|e| e.name()).collect();
    let mut times = vec![Vec::new(); names.len()];
    for _ in 0..REPS {
        for (k, mut est) in all_estimators(tr.rate()).into_iter().enumerate() {
            let t0 = Instant::now();
            black_box(pass(est.as_mut(), tr));
            times[k].push(t0.elapsed().as_secs_f64() * 1e9 / n);
        }
    }
    let rows: Vec<(String, f64)> = names.into_iter().zip(times.into_iter().map(median)).collect();
    let ns = |name: &str| rows.iter().find(|r| r.0 == name).map(|r| r.1).unwrap();
    println!("\n## ns per update, median of {REPS} interleaved passes over {} samples ({})", tr.t.len(), tr.name);
    println!("| filter | ns/update | peer | ratio ours/peer |");
    println!("|---|---|---|---|");
    let peers = [
        ("gonio madgwick", "ahrs Madgwick"),
        ("gonio complementary", "imu-fusion (x-io Fusion)"),
        ("gonio ekf", ""),
        ("gonio gonio", "vqf-rs (VQF)"),
    ];
    for (ours, peer) in peers {
        let (o, p) = (ns(ours), if peer.is_empty() { f64::NAN } else { ns(peer) });
        let peer_cell = if peer.is_empty() { "–".to_string() } else { format!("{peer}: {p:.1}") };
        println!("| {ours} | {o:.1} | {peer_cell} | {:.2} |", o / p);
    }
    let csv = fuse_csv(tr);
    println!("\n## gonio fuse end to end (CSV in memory → CSV), median of {REPS}");
    println!("| algorithm | samples/s |");
    println!("|---|---|");
    for a in Algorithm::ALL {
        let times: Vec<f64> = (0..REPS)
            .map(|_| {
                let t0 = Instant::now();
                black_box(gonio::analysis::fuse::fuse(&csv[..], a, a.default_params()).unwrap());
                t0.elapsed().as_secs_f64()
            })
            .collect();
        println!("| {} | {:.2} M |", a.name(), n / median(times) / 1e6);
    }
}

fn main() {
    let tr = trial();
    let mut c = Criterion::default()
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3))
        .configure_from_args();
    criterion_benches(&mut c, &tr);
    c.final_summary();
    table(&tr);
}
