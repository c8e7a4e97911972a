//! Joint angles on data they were not tuned on (issue 17): the real hinge
//! recordings (`tests/data/hinge`, or a folder of them) and the widened
//! simulated cohort in two splits — `tune` (seeds 1…N, the one looked at
//! while developing), `holdout` (seeds 100 001…, never tuned on: run it
//! to report, not to adjust) and `holdout-b` (seeds 200 001…: the first
//! holdout, run once, showed a failure that was then fixed; `holdout-b`
//! likewise; `holdout-c`, seeds 300 001…, run once on session 6's final
//! build, then looked at; `holdout-d`, seeds 400 001…, run once in
//! session 7 and seen before a last change; `holdout-e`, seeds 500 001…,
//! run once on session 7's final build; `holdout-f`, seeds 700 001…, run
//! once on session 13's build and once on session 14's, which added the
//! skin's wobble; `holdout-g`, seeds 1 000 001…, run once on session 15's
//! final build and again on session 19's, the same to the last digit;
//! `holdout-h`, seeds 1 200 001…, run once on session 19's final build;
//! `holdout-i`, seeds 1 400 001…, run once on session 23's final build).
//!
//! `cargo run --release -p gonio-bench --bin joints -- [tune|holdout|hinge] [N] [HINGE_DIR]`
//! (default: every part, N = 40 sessions per split; `total-tune`,
//! `total-holdout`: the thesis' `total` angle on the same sessions);
//! `… --bin joints -- trace SEED [METHOD]` prints one session of the widened cohort
//! every half second (truth, angle, uncertainty, trust) and the method's
//! status at the end (`TRACE_EVERY=0.1` in the environment: every 0.1 s);
//! `… -- replug [SEED…]` replugs the forearm board at every 3 s of a
//! session (seed 0, the default: `gonio serve --simulate`'s subject) and
//! says how soon the angle is trusted again and how right.
//!
//! `… -- lag SEED…` and `… -- hinge-lag [HINGE_DIR]` say how far the
//! angle leads or lags its truth: the RMSE over trusted samples against the
//! truth shifted by −40…40 ms (a minimum at −10 ms: the angle at t is the
//! truth at t + 10 ms).
//!
//! `… -- tilt SEED` prints each board's orientation error against the
//! simulator's truth every 25 s, on the `gonio` filter and the EKF: its
//! tilt and its turn about the vertical (degrees), to tell a filter's
//! drift from the method's.
//!
//! `… -- hinge-moving [HINGE_DIR]` cuts the real hinge recordings so that
//! they are never still (rows from 1.5–30 s to 2 or 15 s before the end)
//! and scores each from its functional reference (`validation::joint_angles`).
//!
//! `… -- walking-tune [N]` and `… -- walking-holdout [N]` score `flexion` on
//! simulated arm swing while walking (`gonio::sim::arm::walking_scenario`:
//! never still, measured from a functional reference, the sign that fits;
//! seeds 1…N, looked at while developing; seeds 800 001…, run to report);
//! `… -- walking-trace SEED` prints one.
//!
//! `… -- pronation-tune [N]` and `… -- pronation-holdout [N]` score the
//! `pronation` method on simulated pronation–supination tests
//! (`gonio::sim::arm::pronation_scenario`: seeds 1…N, looked at while
//! developing; seeds 600 001…, run to report); `… -- pronation-trace SEED`
//! prints one.
//!
//! Options, before the part: `--algorithm NAME` (the orientation filter,
//! default `gonio`: run the same sessions on `ekf` to tell a filter's error
//! from the method's) and `--soft-tissue X` (every session's soft-tissue
//! scale set to X, e.g. 0: what the method does where the skin does not
//! move — errors the skin's noise hid were found that way) and
//! `--pronation-coupling X` (the forearm's pronation during flexion tests
//! scaled by X, e.g. 0: how much of the error is the pronation seen about
//! the hinge through the carrying angle — see docs/accuracy.md) and
//! `--carrying DEG` (every session's carrying angle set to DEG: at 0 the
//! pronation turns about an axis square to the hinge and none of it is
//! seen about it), and `--hindsight` (every recording run twice, as
//! `gonio joint` does: see docs/accuracy.md, "Hindsight").

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use gonio::analysis::joint_accuracy::{
    hinge_dir, hinge_trials, mean_worst, score_hinge_as, score_pronation, score_recording, score_walking, Score,
};
use gonio::sim::arm::{wide_rate, wide_scenario};
use gonio::sim::record::{record, HostSetup};
use gonio_firmware::fusion::Algorithm;

fn row(s: &Score) -> String {
    let o = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.2}"));
    format!(
        "| {} | {} | {:.2} | {} | {:.1} % | {} | {} | {} | {} |",
        s.name,
        s.samples,
        s.rmse_all_deg,
        o(s.rmse_trusted_deg),
        100.0 * s.untrusted_share,
        s.outside,
        s.within_2u.map_or("—".into(), |v| format!("{:.0} %", 100.0 * v)),
        o(s.trusted_after_s),
        s.trusted_after_reps.map_or("—".into(), |r| r.to_string()),
    )
}

const HEADER: &str = "| session | samples | RMSE all (°) | RMSE trusted (°) | untrusted | outside ±180° | error ≤ 2u | trusted after (s) | repetitions begun by then |\n|---|---|---|---|---|---|---|---|---|";

fn summary(label: &str, scores: &[Score]) {
    let all = mean_worst(scores.iter().map(|s| s.rmse_all_deg)).expect("scores");
    let tr = mean_worst(scores.iter().filter_map(|s| s.rmse_trusted_deg));
    let un = mean_worst(scores.iter().map(|s| s.untrusted_share)).expect("scores");
    let outside: usize = scores.iter().map(|s| s.outside).sum();
    let mut conv: Vec<f64> = scores.iter().filter_map(|s| s.trusted_after_s).collect();
    conv.sort_by(f64::total_cmp);
    let q = |p: f64| conv.get(((conv.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    println!(
        "\n**{label}** ({} sessions): RMSE all mean {:.2}° worst {:.2}°; trusted mean {} worst {}; untrusted mean {:.1} % worst {:.1} %; outside ±180°: {outside}; sessions with trusted RMSE > 2°: {}; all RMSE > 3°: {}; untrusted > 10 %: {}; never trusted: {}",
        scores.len(),
        all.0,
        all.1,
        tr.map_or("—".into(), |t| format!("{:.2}°", t.0)),
        tr.map_or("—".into(), |t| format!("{:.2}°", t.1)),
        100.0 * un.0,
        100.0 * un.1,
        scores.iter().filter(|s| s.rmse_trusted_deg.is_some_and(|r| r > 2.0)).count(),
        scores.iter().filter(|s| s.rmse_all_deg > 3.0).count(),
        scores.iter().filter(|s| s.untrusted_share > 0.10).count(),
        scores.len() - conv.len(),
    );
    println!(
        "trusted after (s from the first movement): median {:.1}, 90th percentile {:.1}, worst {:.1}; within 10 s or 3 repetitions: {} of {}",
        q(0.5),
        q(0.9),
        conv.last().copied().unwrap_or(f64::NAN),
        scores
            .iter()
            .filter(|s| s.trusted_after_s.is_some_and(|c| c <= 10.0) || s.trusted_after_reps.is_some_and(|r| r <= 3))
            .count(),
        scores.len()
    );
}

/// The options (see the module's comment), set once in `main`.
struct Options {
    algorithm: Algorithm,
    soft_tissue: Option<f64>,
    pronation_coupling: Option<f64>,
    carrying_deg: Option<f64>,
    /// `--hindsight`: every recording run twice (see
    /// `validation::How::hindsight`).
    hindsight: bool,
}

impl Options {
    fn how(&self) -> gonio::analysis::validation::How {
        gonio::analysis::validation::How { replug: None, hindsight: self.hindsight }
    }
}

static OPTIONS: OnceLock<Options> = OnceLock::new();

fn options() -> &'static Options {
    OPTIONS.get_or_init(|| Options {
        algorithm: Algorithm::Gonio,
        soft_tissue: None,
        pronation_coupling: None,
        carrying_deg: None,
        hindsight: false,
    })
}

/// Which simulated sessions a split draws.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// The widened flexion cohort (`wide_scenario`).
    Flexion,
    /// Pronation–supination tests (`pronation_scenario`).
    Pronation,
    /// Arm swing while walking (`walking_scenario`).
    Walking,
}

fn scenario_of(kind: Kind, seed: u64) -> gonio::sim::arm::Scenario {
    let mut sc = match kind {
        Kind::Flexion => wide_scenario(seed),
        Kind::Pronation => gonio::sim::arm::pronation_scenario(seed),
        Kind::Walking => gonio::sim::arm::walking_scenario(seed),
    };
    if let Some(s) = options().soft_tissue {
        sc.soft_tissue_scale = s;
    }
    if let Some(s) = options().pronation_coupling {
        sc.pronation_coupling_scale = s;
    }
    if let Some(c) = options().carrying_deg {
        sc.carrying_deg = Some(c);
    }
    sc
}

fn scenario(seed: u64) -> gonio::sim::arm::Scenario {
    scenario_of(Kind::Flexion, seed)
}

fn host_for(seed: u64) -> HostSetup {
    let rate = wide_rate(seed);
    // The gyroscope calibration: 4 s of the still start.
    HostSetup { odr: rate as u8, gyro_cal_samples: (rate.hz() * 4.0) as u16, ..HostSetup::default() }
}

fn trace(kind: Kind, seed: u64, method: &str) {
    let sc = scenario_of(kind, seed);
    println!("{sc:?}");
    let rec = record(seed, sc, host_for(seed)).unwrap_or_else(|e| panic!("{e}"));
    let run = gonio::analysis::joint_accuracy::recording_run_as(&rec, options().algorithm, method, options().how())
        .unwrap_or_else(|e| panic!("{e}"));
    if kind == Kind::Walking {
        let truth = gonio::analysis::joint_accuracy::walking_truth(&rec, &run).unwrap_or_else(|e| panic!("{e}"));
        print_trace_with(&truth, run.samples.iter(), trace_every());
        println!("reference: {:?}", run.reference);
    } else if kind == Kind::Pronation {
        let truth = gonio::analysis::joint_accuracy::pronation_truth(&rec, run.status["zero_at_s"].as_f64());
        print_trace_with(&truth, run.samples.iter(), trace_every());
    } else {
        print_trace(&rec, run.samples.iter(), trace_every());
    }
    println!("{}", run.status);
}

/// A trace's step, s: `TRACE_EVERY` in the environment, else 0.5.
fn trace_every() -> f64 {
    std::env::var("TRACE_EVERY").ok().and_then(|v| v.parse().ok()).unwrap_or(0.5)
}

/// One line per `every` seconds: truth, angle, uncertainty, trust, Euler.
fn print_trace<'a>(
    rec: &gonio::sim::record::Recording,
    samples: impl Iterator<Item = &'a gonio::pipeline::JointSample>,
    every: f64,
) {
    print_trace_with(&|t| gonio::analysis::joint_accuracy::recording_truth(rec, t), samples, every)
}

fn print_trace_with<'a>(
    truth: &dyn Fn(f64) -> Option<f64>,
    samples: impl Iterator<Item = &'a gonio::pipeline::JointSample>,
    every: f64,
) {
    let mut next = f64::MIN;
    for j in samples {
        if j.t >= next {
            next = j.t + every;
            let truth = truth(j.t);
            println!(
                "{:7.2} truth {:>7} angle {:7.2} ± {:5.2} {} euler [{:6.1} {:6.1}]",
                j.t,
                truth.map_or("–".into(), |v| format!("{v:.2}")),
                j.angle_deg,
                j.uncertainty_deg.unwrap_or(f64::NAN),
                if j.trusted() { "trusted" } else { "-------" },
                j.euler_deg[1],
                j.euler_deg[2]
            );
        }
    }
}

fn split(label: &str, first_seed: u64, n: usize, method: &str) {
    split_of(Kind::Flexion, label, first_seed, n, method)
}

fn split_of(kind: Kind, label: &str, first_seed: u64, n: usize, method: &str) {
    let next = AtomicUsize::new(0);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut scores: Vec<(usize, Result<Score, String>)> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            return out;
                        }
                        let seed = first_seed + i as u64;
                        let sc = scenario_of(kind, seed);
                        let host = host_for(seed);
                        let name = format!(
                            "{label}-{seed} ({:.0}° in plane {:.0}°, carrying {:.0}°, {}, {} Hz)",
                            sc.inclination_deg,
                            sc.elevation_plane_deg.unwrap_or(0.0),
                            sc.carrying_deg.unwrap_or(0.0),
                            match (sc.walking.is_some(), sc.free_movement) {
                                // A walk follows no protocol; how its boards sit is what varies.
                                (true, _) => format!("walking, {:?} mounting", sc.mounting).to_lowercase(),
                                (false, true) => "free".into(),
                                (false, false) => "protocol".into(),
                            },
                            gonio_firmware::lsm6dso32::registers::DataRate::from_bits(host.odr).map_or(0.0, |r| r.hz())
                        );
                        let r = record(seed, sc, host).and_then(|rec| match kind {
                            Kind::Flexion => score_recording(&name, &rec, options().algorithm, method, options().how()),
                            Kind::Pronation => score_pronation(&name, &rec, options().algorithm, options().how()),
                            Kind::Walking => score_walking(&name, &rec, options().algorithm, options().how()),
                        });
                        eprintln!("{label}: {} of {n} done", i + 1);
                        out.push((i, r));
                    }
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().expect("worker")).collect()
    });
    scores.sort_by_key(|s| s.0);
    println!("\n### {label}\n\n{HEADER}");
    let mut ok = Vec::new();
    for (_, s) in scores {
        match s {
            Ok(s) => {
                println!("{}", row(&s));
                ok.push(s);
            }
            Err(e) => println!("| error | {e} |"),
        }
    }
    summary(label, &ok);
}

/// What a replug of the forearm board does, at every 3 s of a session
/// (a gap of 1.5 s, as the browser test's unplug and replug): how long
/// until trusted again, how much of the next minute is trusted, and the
/// worst trusted error after it. Seed 0 is `gonio serve --simulate`'s
/// subject (seed 1, the thesis' protocol); others are the widened cohort's.
fn replug(seeds: &[u64]) {
    use gonio::analysis::joint_accuracy::{recording_run_as, worst_trusted_after};
    use gonio::analysis::validation::How;
    println!(
        "| session | replug at s | trusted again after s | trusted in the minute after | worst trusted error after ° |"
    );
    println!("|---|---|---|---|---|");
    let mut firsts = Vec::new();
    let mut never = 0;
    let mut worst_all = 0.0f64;
    for &seed in seeds {
        let (sc, host, rec_seed) = if seed == 0 {
            (gonio::sim::arm::Scenario::default(), HostSetup::default(), 1)
        } else {
            (scenario(seed), host_for(seed), seed)
        };
        let rec = record(rec_seed, sc, host).unwrap_or_else(|e| panic!("{e}"));
        let moved = rec.truth.iter().find(|r| r.block >= 0).map_or(0.0, |r| r.t);
        let end = rec.truth.last().map_or(0.0, |r| r.t);
        let mut at = moved + 15.0;
        // For scale: the same session without a replug.
        let plain =
            recording_run_as(&rec, options().algorithm, "flexion", options().how()).unwrap_or_else(|e| panic!("{e}"));
        let plain_worst = worst_trusted_after(&rec, &plain.samples, at);
        println!("| {seed} | no replug | | | {plain_worst:.1} |");
        while at + 60.0 < end {
            let gap = 1.5;
            let r = gonio::analysis::validation::Replug { at_s: at, gap_s: gap };
            let run = recording_run_as(&rec, options().algorithm, "flexion", How::replugged(r))
                .unwrap_or_else(|e| panic!("{e}"));
            let back = at + gap;
            let after: Vec<_> = run.samples.iter().filter(|j| j.t >= back && j.t < back + 60.0).collect();
            let first = after.iter().find(|j| j.trusted()).map(|j| j.t - back);
            let share = after.iter().filter(|j| j.trusted()).count() as f64 / after.len().max(1) as f64;
            let worst = worst_trusted_after(&rec, &run.samples, back);
            worst_all = worst_all.max(worst);
            if std::env::var("REPLUG_TRACE")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .is_some_and(|v| (v - at).abs() < 0.5)
            {
                print_trace(&rec, run.samples.iter().filter(|j| j.t >= at - 5.0 && j.t < back + 60.0), 0.25);
            }
            match first {
                Some(f) => firsts.push(f),
                None => never += 1,
            }
            println!(
                "| {seed} | {at:.0} | {} | {:.0} % | {worst:.1} |",
                first.map_or("never".into(), |f| format!("{f:.1}")),
                100.0 * share
            );
            at += 3.0;
        }
    }
    firsts.sort_by(f64::total_cmp);
    let q = |p: f64| firsts.get(((firsts.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    println!(
        "\nreplugs: {}, never trusted again within 60 s: {never}; trusted again after median {:.1} s, 90th percentile {:.1} s, worst {:.1} s; worst trusted error after a replug {worst_all:.1}°",
        firsts.len() + never,
        q(0.5),
        q(0.9),
        firsts.last().copied().unwrap_or(f64::NAN)
    );
}

/// The real hinge recordings cut so that they are never still: rows from
/// `from` s (1.5–30 s: the still first second and then some) to 2 s or
/// 15 s before the end (`02` ends with a still second). Each is measured
/// from its functional reference (the moment the arm moves least) and
/// scored against the optical angle relative to its mean there; each cut
/// starts every board's filter in motion.
fn hinge_moving(dir: &std::path::Path) {
    use gonio::analysis::joint_accuracy::score_hinge_part;
    use gonio::pipeline::reference::ReferencePose;
    println!("| recording | rows from – to (s) | reference | samples | RMSE all (°) | RMSE trusted (°) | untrusted | outside ±180° |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut scores = Vec::new();
    for d in hinge_trials(dir).unwrap_or_else(|e| panic!("{e}")) {
        let rows = gonio::analysis::validation::read_imu_csv(&d.join("forearm.csv")).unwrap_or_else(|e| panic!("{e}"));
        let end = rows.last().map_or(0.0, |r| r[0]);
        for from in [1.5, 4.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0] {
            for to in [end - 2.0, end - 15.0] {
                let (s, r) = match score_hinge_part(&d, options().algorithm, options().how(), from..to) {
                    Ok(x) => x,
                    Err(e) => {
                        println!("| error | {e} |");
                        continue;
                    }
                };
                let reference = match r {
                    ReferencePose::Functional { at_s, turning_deg_s } => {
                        format!("moving, at {:.1} s ({turning_deg_s:.1} °/s)", from + at_s)
                    }
                    other => format!("{other:?}"),
                };
                println!(
                    "| {} | {from:.1} – {to:.1} | {reference} | {} | {:.2} | {} | {:.1} % | {} |",
                    s.name,
                    s.samples,
                    s.rmse_all_deg,
                    s.rmse_trusted_deg.map_or("never trusted".into(), |v| format!("{v:.2}")),
                    100.0 * s.untrusted_share,
                    s.outside
                );
                scores.push(s);
            }
        }
    }
    summary("hinge, never still", &scores);
}

/// The real hinge recordings with the forearm board replugged (1.5 s)
/// at every 5 s from 10 s to 45 s: each run's trusted RMSE and untrusted
/// share against the same recording without a replug. The recordings
/// have no replug of their own; this is the real sensors' data under the
/// replug the simulated sweep models.
fn replug_hinge(dir: &std::path::Path) {
    use gonio::analysis::validation::How;
    println!("| recording | replug at s | trusted RMSE ° | untrusted | without a replug: trusted RMSE °, untrusted |");
    println!("|---|---|---|---|---|");
    let mut worst = 0.0f64;
    for d in hinge_trials(dir).unwrap_or_else(|e| panic!("{e}")) {
        let plain = score_hinge_as(&d, options().algorithm, options().how()).unwrap_or_else(|e| panic!("{e}"));
        let mut at = 10.0;
        while at <= 45.0 {
            let r = gonio::analysis::validation::Replug { at_s: at, gap_s: 1.5 };
            let s = score_hinge_as(&d, options().algorithm, How::replugged(r)).unwrap_or_else(|e| panic!("{e}"));
            let t = s.rmse_trusted_deg.unwrap_or(f64::NAN);
            worst = worst.max(t);
            println!(
                "| {} | {at:.0} | {t:.2} | {:.0} % | {:.2}, {:.0} % |",
                s.name,
                100.0 * s.untrusted_share,
                plain.rmse_trusted_deg.unwrap_or(f64::NAN),
                100.0 * plain.untrusted_share
            );
            at += 5.0;
        }
    }
    println!("\nworst trusted RMSE of a replugged recording: {worst:.2}°");
}

/// The RMSE of `samples` against `truth` shifted by each of `ms` (every
/// 5 ms): " ms:RMSE" for each shift, and the least RMSE. A shift that
/// scores no sample says so ("—"), not 0.
fn shifted_rmse(
    samples: &[&gonio::pipeline::JointSample],
    truth: impl Fn(f64) -> Option<f64>,
    ms: std::ops::RangeInclusive<i32>,
) -> (String, f64) {
    let (mut line, mut least) = (String::new(), f64::INFINITY);
    for ms in ms.step_by(5) {
        let errors: Vec<f64> =
            samples.iter().filter_map(|j| truth(j.t - f64::from(ms) / 1000.0).map(|tr| j.angle_deg - tr)).collect();
        if errors.is_empty() {
            line += &format!(" {ms}:—");
            continue;
        }
        let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        least = least.min(rmse);
        line += &format!(" {ms}:{rmse:.2}");
    }
    (line, least)
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut opts = Options {
        algorithm: Algorithm::Gonio,
        soft_tissue: None,
        pronation_coupling: None,
        carrying_deg: None,
        hindsight: false,
    };
    while let Some(flag) = args.first().filter(|a| a.starts_with("--")).cloned() {
        if flag == "--hindsight" {
            opts.hindsight = true;
            args.remove(0);
            continue;
        }
        let value = args.get(1).cloned().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--algorithm" => {
                opts.algorithm = Algorithm::from_name(&value).unwrap_or_else(|| panic!("unknown algorithm {value}"))
            }
            "--soft-tissue" => {
                opts.soft_tissue = Some(value.parse().unwrap_or_else(|_| panic!("--soft-tissue {value}")))
            }
            "--pronation-coupling" => {
                opts.pronation_coupling = Some(value.parse().unwrap_or_else(|_| panic!("--pronation-coupling {value}")))
            }
            "--carrying" => opts.carrying_deg = Some(value.parse().unwrap_or_else(|_| panic!("--carrying {value}"))),
            _ => panic!("unknown option {flag}"),
        }
        args.drain(..2);
    }
    if OPTIONS.set(opts).is_err() {
        unreachable!("options are set once, here");
    }
    let part = args.first().map(String::as_str).unwrap_or("all");
    if part == "trace" {
        let method = args.get(2).map_or("flexion", String::as_str);
        return trace(Kind::Flexion, args.get(1).and_then(|a| a.parse().ok()).expect("trace SEED [METHOD]"), method);
    }
    if part == "tilt" {
        use gonio::sim::arm::{Arm, Subject};
        let seed: u64 = args.get(1).and_then(|a| a.parse().ok()).expect("tilt SEED");
        let sc = scenario(seed);
        let rec = record(seed, sc.clone(), host_for(seed)).unwrap_or_else(|e| panic!("{e}"));
        let arm = Arm::new(sc, Subject::generate(seed));
        let rows = |r: &[gonio::sim::record::ImuRow]| -> Vec<[f64; 7]> { r.iter().map(|s| s.row()).collect() };
        let z = nalgebra::Vector3::z();
        for alg in [Algorithm::Gonio, Algorithm::Ekf] {
            for (k, board) in [&rec.upper, &rec.forearm].into_iter().enumerate() {
                let fused = gonio::analysis::validation::fuse(&rows(board), alg).unwrap();
                let mut line = format!("{alg:?} {}:", ["upper", "forearm"][k]);
                let mut next = 0.0;
                for s in &fused {
                    if s.t < next {
                        continue;
                    }
                    next = s.t + 25.0;
                    let pose = arm.pose(s.t);
                    let truth = if k == 0 { pose.upper_sensor } else { pose.forearm_sensor };
                    let tilt = (s.q.inverse() * z).angle(&(truth.inverse() * z)).to_degrees();
                    // The error's turn about the vertical (world frame).
                    let e = s.q * truth.inverse();
                    let x = e * nalgebra::Vector3::x();
                    let yaw = x.y.atan2(x.x).to_degrees();
                    line += &format!(" {:.0}s:{tilt:.1}/{yaw:.0}", s.t);
                }
                println!("{line}");
            }
        }
        return;
    }
    if part == "hinge-lag" {
        use gonio::analysis::joint_accuracy::reference_glitches;
        use gonio::analysis::validation::{joint_angles, read_angle_csv, read_imu_csv};
        let dir = args.get(1).map(std::path::PathBuf::from).unwrap_or_else(hinge_dir);
        for trial in hinge_trials(&dir).expect("hinge trials") {
            let up = read_imu_csv(&trial.join("upper.csv")).unwrap_or_else(|e| panic!("{e}"));
            let fo = read_imu_csv(&trial.join("forearm.csv")).unwrap_or_else(|e| panic!("{e}"));
            let reference = read_angle_csv(&trial.join("reference.csv")).unwrap_or_else(|e| panic!("{e}"));
            let run = joint_angles(&up, &fo, options().algorithm, "flexion", 0.8).unwrap_or_else(|e| panic!("{e}"));
            // The optical reference relative to the still start, between
            // its samples, leaving out its tracking glitches.
            let glitch = reference_glitches(&reference);
            let zero = reference.iter().find(|r| r.0 >= fo[0][0] + 0.4).map_or(0.0, |r| r.1);
            let at = |t: f64| {
                let i = reference.partition_point(|r| r.0 < t);
                let (k, a, b) = (i.checked_sub(1)?, reference.get(i.checked_sub(1)?)?, reference.get(i)?);
                (!glitch[k] && !glitch[i]).then(|| a.1 + (t - a.0) / (b.0 - a.0) * (b.1 - a.1) - zero)
            };
            let scored: Vec<_> = run.samples.iter().filter(|j| j.trusted() && j.t > fo[0][0] + 1.0).collect();
            // The reference's sign is arbitrary: the one that fits.
            let line = [1.0, -1.0]
                .map(|sign| shifted_rmse(&scored, |t| at(t).map(|v| sign * v), -30..=30))
                .into_iter()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(String::new(), |l| l.0);
            println!("{}:{line}", trial.display());
        }
        return;
    }
    if part == "lag" {
        for seed in args[1..].iter().filter_map(|a| a.parse::<u64>().ok()) {
            let rec = record(seed, scenario(seed), host_for(seed)).unwrap_or_else(|e| panic!("{e}"));
            let run = gonio::analysis::joint_accuracy::recording_run_as(
                &rec,
                options().algorithm,
                "flexion",
                options().how(),
            )
            .unwrap_or_else(|e| panic!("{e}"));
            let scored: Vec<_> = run.samples.iter().filter(|j| j.trusted()).collect();
            let truth = |t| gonio::analysis::joint_accuracy::recording_truth(&rec, t);
            println!("{seed} {:?}:{}", wide_rate(seed), shifted_rmse(&scored, truth, -40..=40).0);
        }
        return;
    }
    if part == "pronation-trace" {
        let seed = args.get(1).and_then(|a| a.parse().ok()).expect("pronation-trace SEED");
        return trace(Kind::Pronation, seed, "pronation");
    }
    if part == "hinge-moving" {
        return hinge_moving(&args.get(1).map(Into::into).unwrap_or_else(hinge_dir));
    }
    if part == "replug-hinge" {
        return replug_hinge(&args.get(1).map(Into::into).unwrap_or_else(hinge_dir));
    }
    if part == "replug" {
        let seeds: Vec<u64> = args[1..].iter().map(|a| a.parse().expect("replug SEED…")).collect();
        return replug(if seeds.is_empty() { &[0] } else { &seeds });
    }
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    if part == "walking-tune" {
        return split_of(Kind::Walking, "walking-tune", 1, n, "flexion");
    }
    // Never looked at before it was run to report (see docs/accuracy.md).
    if part == "walking-holdout" {
        return split_of(Kind::Walking, "walking-holdout", 800_001, n, "flexion");
    }
    if part == "walking-trace" {
        let seed = args.get(1).and_then(|a| a.parse().ok()).expect("walking-trace SEED");
        return trace(Kind::Walking, seed, "flexion");
    }
    if part == "pronation-tune" {
        return split_of(Kind::Pronation, "pronation-tune", 1, n, "pronation");
    }
    // Never looked at before it was run to report (see docs/accuracy.md).
    if part == "pronation-holdout" {
        return split_of(Kind::Pronation, "pronation-holdout", 600_001, n, "pronation");
    }
    if part == "all" || part == "hinge" {
        let dir = args.get(2).map(Into::into).unwrap_or_else(hinge_dir);
        println!("### real hinge recordings ({})\n\n{HEADER}", dir.display());
        let mut ok = Vec::new();
        for d in hinge_trials(&dir).unwrap_or_else(|e| panic!("{e}")) {
            match score_hinge_as(&d, options().algorithm, options().how()) {
                Ok(s) => {
                    println!("{} (reference samples left out: {})", row(&s), s.excluded);
                    ok.push(s);
                }
                Err(e) => println!("| error | {e} |"),
            }
        }
        summary("hinge", &ok);
    }
    // `total-tune`, `total-holdout`: the thesis' angle on the same splits.
    let (method, part) = match part.strip_prefix("total-") {
        Some(p) => ("total", p),
        None => ("flexion", part),
    };
    if part == "all" || part == "tune" {
        split("tune", 1, n, method);
    }
    // More of the tune split (seeds 41…), to look at while developing.
    if part == "tune-more" {
        split("tune", 41, n, method);
    }
    if part == "all" || part == "holdout" {
        split("holdout", 100_001, n, method);
    }
    // Further holdouts, each kept until the one before it had been looked
    // at (see docs/accuracy.md for which were seen when).
    if part == "all" || part == "holdout-b" {
        split("holdout-b", 200_001, n, method);
    }
    if part == "all" || part == "holdout-c" {
        split("holdout-c", 300_001, n, method);
    }
    if part == "all" || part == "holdout-d" {
        split("holdout-d", 400_001, n, method);
    }
    if part == "all" || part == "holdout-e" {
        split("holdout-e", 500_001, n, method);
    }
    if part == "all" || part == "holdout-f" {
        split("holdout-f", 700_001, n, method);
    }
    if part == "all" || part == "holdout-g" {
        split("holdout-g", 1_000_001, n, method);
    }
    if part == "all" || part == "holdout-h" {
        split("holdout-h", 1_200_001, n, method);
    }
    if part == "all" || part == "holdout-i" {
        split("holdout-i", 1_400_001, n, method);
    }
}
