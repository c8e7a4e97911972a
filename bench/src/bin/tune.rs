//! The tuning procedure behind the filters' defaults: a grid search on the
//! BROAD trials, ranking by mean inclination + mean total* error.
//! `cargo run --release -p gonio-bench --bin tune -- <algorithm> [DIR]`
//! (Other BROAD trials, which we do not have, are the real test of it.)

use gonio_bench::*;
use gonio_firmware::fusion::Algorithm;

fn grid(a: Algorithm) -> Vec<[f32; 4]> {
    let mut g = Vec::new();
    match a {
        Algorithm::Madgwick => {
            for beta in [0.005, 0.01, 0.02, 0.033, 0.041, 0.05, 0.1] {
                g.push([beta, 0.0, 0.0, 0.0]);
            }
        }
        Algorithm::Complementary => {
            for gain in [0.1, 0.2, 0.3, 0.5] {
                for rej in [5.0, 10.0, 20.0] {
                    for timeout in [2.0, 5.0, 10.0] {
                        g.push([gain, rej, 3.0, timeout]);
                    }
                }
            }
        }
        Algorithm::Ekf => {
            for gn in [0.03, 0.1, 0.3] {
                for an in [0.1, 0.3, 0.5, 1.0] {
                    for rej in [0.1, 0.2, 0.5, 1.0, 100.0] {
                        g.push([gn, an, rej, 0.0]);
                    }
                }
            }
        }
        Algorithm::Gonio => {
            for tau_acc in [2.0, 3.0, 4.5] {
                for tau_bias in [20.0, 40.0, 80.0, 160.0, 1e9] {
                    for rest_g in [1.0, 2.0, 3.0] {
                        g.push([tau_acc, tau_bias, rest_g, 0.5]);
                    }
                }
            }
        }
    }
    g
}

fn main() {
    let mut args = std::env::args().skip(1);
    let a = args
        .next()
        .and_then(|s| Algorithm::from_name(&s))
        .expect("usage: tune <madgwick|complementary|ekf|gonio> [DIR]");
    let dir = args.next().map(Into::into).unwrap_or_else(|| {
        eprintln!(
            "no folder given: the two BROAD trials in tests/data/broad only (the full set: {})",
            gonio::analysis::accuracy::BROAD_SOURCE
        );
        broad_dir()
    });
    let trials = load_trials(&dir).unwrap_or_else(|e| panic!("{e}"));
    let mut results = Vec::new();
    for p in grid(a) {
        let (mut inc, mut tot) = (0.0, 0.0);
        for tr in &trials {
            let q = run(&mut Ours::new(a, p), tr);
            let (i, t) = broad_errors(tr, &q);
            inc += i;
            tot += t;
        }
        let n = trials.len() as f64;
        results.push((inc / n + tot / n, inc / n, tot / n, p));
    }
    results.sort_by(|x, y| x.0.total_cmp(&y.0));
    println!("{} on {} trials, best first (inclination / total*, degrees):", a.name(), trials.len());
    for (_, i, t, p) in results.iter().take(10) {
        println!("  {i:.2} / {t:.2}  params {p:?}  ({:?})", a.param_names());
    }
}
