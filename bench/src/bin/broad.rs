//! Accuracy on the BROAD trials: every filter, every trial, one run.
//! `cargo run --release -p gonio-bench --bin broad [DIR]`: DIR holds the
//! trials as CSV; without it, the two this repository carries
//! (`tests/data/broad`). The full set: see `gonio::analysis::accuracy::BROAD_SOURCE`.

use gonio_bench::*;

fn main() {
    let dir = std::env::args().nth(1).map(Into::into).unwrap_or_else(|| {
        eprintln!(
            "no folder given: the two BROAD trials in tests/data/broad only (the full set: {})",
            gonio::analysis::accuracy::BROAD_SOURCE
        );
        broad_dir()
    });
    let trials = load_trials(&dir).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<String> = all_estimators(100.0).iter().map(|e| e.name()).collect();
    let mut sums = vec![(0.0, 0.0); names.len()];
    println!("| trial | {} |", names.join(" | "));
    println!("|---|{}", "---|".repeat(names.len()));
    for tr in &trials {
        let mut cells = Vec::new();
        for (k, mut est) in all_estimators(tr.rate()).into_iter().enumerate() {
            let q = run(est.as_mut(), tr);
            let (inc, tot) = broad_errors(tr, &q);
            sums[k].0 += inc;
            sums[k].1 += tot;
            cells.push(format!("{inc:.2} / {tot:.2}"));
        }
        println!("| {} | {} |", tr.name, cells.join(" | "));
    }
    let n = trials.len() as f64;
    let means: Vec<String> = sums.iter().map(|(i, t)| format!("**{:.2} / {:.2}**", i / n, t / n)).collect();
    println!("| mean ({} trials) | {} |", trials.len(), means.join(" | "));
    println!("\ncells: inclination RMSE / total* RMSE, degrees (BROAD metric, movement phases)");
}
