//! Accuracy on the BROAD trials: every filter, every trial, one run.
//! `cargo run --release -p gonio-bench --bin broad [DIR]`: DIR holds the
//! trials as CSV; without it, the two this repository carries
//! (`tests/data/broad`). The full set: see `gonio::analysis::accuracy::BROAD_SOURCE`.
//!
//! `… --bin broad -- rest-bias [DIR]`: how fast a real board's gyroscope
//! bias walks — the mean reading over the middle half of each rest phase
//! (at least 1 s of it), and between consecutive rests of a trial the
//! largest per-axis change over the square root of the time between them
//! (°/s/√s; what `flexion`'s bias and drift estimates assume,
//! `gonio::pipeline::flexion::bias::GYRO_WALK_DPS_PER_RT_S`).

use gonio_bench::*;

/// Each rest phase's middle half (≥ 1 s): its midpoint, s, and mean gyroscope reading, °/s.
fn rest_means(tr: &gonio::analysis::accuracy::Trial) -> Vec<(f64, [f64; 3])> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < tr.t.len() {
        if tr.movement[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < tr.t.len() && !tr.movement[i] {
            i += 1;
        }
        let (a, b) = (start + (i - start) / 4, i - (i - start) / 4);
        if b <= a || tr.t[b - 1] - tr.t[a] < 1.0 {
            continue;
        }
        let mut sum = [0.0; 3];
        for g in &tr.gyr[a..b] {
            for k in 0..3 {
                sum[k] += f64::from(g[k]).to_degrees();
            }
        }
        out.push((0.5 * (tr.t[a] + tr.t[b - 1]), sum.map(|s| s / (b - a) as f64)));
    }
    out
}

fn rest_bias(trials: &[gonio::analysis::accuracy::Trial]) {
    println!("| trial | rests (midpoint s: mean gyroscope °/s) | largest change, °/s/√s |");
    println!("|---|---|---|");
    let mut worst = None::<f64>;
    for tr in trials {
        let rests = rest_means(tr);
        let cells: Vec<String> =
            rests.iter().map(|(t, m)| format!("{t:.0}: {:.3} {:.3} {:.3}", m[0], m[1], m[2])).collect();
        let walk = rests
            .windows(2)
            .map(|w| (0..3).map(|k| (w[1].1[k] - w[0].1[k]).abs()).fold(0.0, f64::max) / (w[1].0 - w[0].0).sqrt())
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        println!(
            "| {} | {} | {} |",
            tr.name,
            cells.join("; "),
            walk.map_or("— (one rest)".into(), |w| format!("{w:.4}"))
        );
        if let Some(w) = walk {
            worst = Some(worst.map_or(w, |m: f64| m.max(w)));
        }
    }
    match worst {
        Some(w) => println!("\nlargest change between two rests: {w:.4} °/s/√s"),
        None => panic!("no trial has two rests of at least 1 s: nothing measured"),
    }
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let bias = args.first().is_some_and(|a| a == "rest-bias");
    if bias {
        args.remove(0);
    }
    let dir = args.first().map(Into::into).unwrap_or_else(|| {
        eprintln!(
            "no folder given: the two BROAD trials in tests/data/broad only (the full set: {})",
            gonio::analysis::accuracy::BROAD_SOURCE
        );
        broad_dir()
    });
    let trials = load_trials(&dir).unwrap_or_else(|e| panic!("{e}"));
    if bias {
        return rest_bias(&trials);
    }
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
