//! `gonio validate`: the thesis' validation — on recording folders (the
//! table over subjects), or on stored sessions (their figures stored as
//! their results).

use std::path::PathBuf;

use gonio_firmware::fusion::Algorithm;

use super::{parse_algorithm, with_store};

#[derive(clap::Args)]
pub struct Args {
    dirs: Vec<PathBuf>,
    /// One algorithm, or `all`.
    #[arg(long, default_value = "all")]
    algorithm: String,
    /// A joint-angle method, several (comma-separated), or `all` (every
    /// method the encoder can check: `total` and `flexion`).
    #[arg(long, default_value = "all")]
    method: String,
    #[arg(long = "rest-seconds", default_value_t = 8.0)]
    rest_seconds: f64,
    /// Validate the angles re-processed in hindsight (as `gonio joint`
    /// gives them) rather than the live pipeline's.
    #[arg(long)]
    hindsight: bool,
    /// Also write the table as CSV here (and FILE.json with every figure).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Validate stored sessions (by id) instead of folders; their figures
    /// are stored as their results.
    #[arg(long = "session", value_name = "ID")]
    sessions: Vec<i64>,
    #[arg(long)]
    db: Option<String>,
}

pub fn run(a: Args) -> Result<(), String> {
    if a.sessions.is_empty() {
        let how = gonio::analysis::validation::How { hindsight: a.hindsight, ..Default::default() };
        folders(&a.dirs, &a.algorithm, &a.method, a.rest_seconds, how, a.out)
    } else {
        sessions(a.sessions, a.db)
    }
}

fn sessions(ids: Vec<i64>, db: Option<String>) -> Result<(), String> {
    with_store(db, |store, _| async move {
        println!("| session | algorithm | method | repetitions | RMSE (°) | mean error (°) | correlation |");
        println!("|---|---|---|---|---|---|---|");
        for id in ids {
            let f = gonio::analysis::validation::validate_session(&store, id)
                .await
                .map_err(|e| format!("session {id}: {e}"))?;
            println!(
                "| {id} | {} | {} | {} | {:.2} | {:.2} | {:.4} |",
                f.algorithm,
                f.method,
                f.repetitions.len(),
                f.session.rmse_deg,
                f.session.mean_error_deg,
                f.session.correlation
            );
        }
        Ok(())
    })
}

/// The folders' table.
fn folders(
    dirs: &[PathBuf],
    algorithm: &str,
    method: &str,
    rest_s: f64,
    how: gonio::analysis::validation::How,
    out: Option<PathBuf>,
) -> Result<(), String> {
    use std::collections::BTreeMap;
    let algorithms: Vec<Algorithm> =
        if algorithm == "all" { Algorithm::ALL.to_vec() } else { vec![parse_algorithm(algorithm)?] };
    let methods: Vec<&str> = if method == "all" {
        gonio::pipeline::FLEXION_METHODS.to_vec()
    } else {
        method.split(',').map(str::trim).collect()
    };
    let mut table: BTreeMap<(String, &str), Cell> = BTreeMap::new();
    let mut convergence = Vec::new();
    let mut details = Vec::new();
    for (k, dir) in dirs.iter().enumerate() {
        let meta: serde_json::Value = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let sc = &meta["scenario"];
        let placement = sc["placement"].as_str().unwrap_or("P1");
        let incl = sc["inclination_deg"].as_f64().unwrap_or(0.0);
        let plane = if sc["plane"] == "Frontal" { "f" } else { "" };
        let free = if sc["mounting"] == "Free" { "-free" } else { "" };
        let suffix = if incl != 0.0 { format!("-{incl:.0}{plane}") } else { String::new() };
        for &m in &methods {
            for &a in &algorithms {
                let f = gonio::analysis::validation::validate_folder(dir, a, m, rest_s, how)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
                for (b, fig) in f.blocks.iter().enumerate() {
                    let label = format!("V{}-{placement}{suffix}{free}_{}", b + 1, a.name());
                    let cell = table.entry((label, m)).or_default();
                    match fig {
                        Some(fig) => cell.rmse.push(fig.rmse_deg),
                        None => {
                            // The method flagged the whole block untrusted:
                            // there is no trusted angle to score, which the
                            // table says rather than the run stopping.
                            eprintln!(
                                "{}: block {}, {} {m}: no trusted sample, not scored",
                                dir.display(),
                                b + 1,
                                a.name()
                            );
                            cell.unscored += 1;
                        }
                    }
                    cell.untrusted.push(f.untrusted_fraction);
                    if let Some(c) = f.method_status["converged_after_s"].as_f64() {
                        cell.converged_s.push(c);
                    }
                }
                if let Some(c) = f.method_status["converged_after_s"].as_f64() {
                    convergence.push(c);
                }
                details.push(serde_json::json!({ "dir": dir.display().to_string(), "figures": f }));
            }
        }
        if dirs.len() >= 10 && (k + 1) % 10 == 0 {
            eprintln!("validated {} of {} recordings", k + 1, dirs.len());
        }
    }
    // Markdown: one row per configuration, one column per method and
    // algorithm, "mean ± std (worst)" over the subjects; the CSV has
    // every figure per cell.
    let mut columns: Vec<(&str, &str)> = Vec::new();
    for &m in &methods {
        for a in &algorithms {
            columns.push((m, a.name()));
        }
    }
    let mut rows: BTreeMap<String, BTreeMap<(&str, &str), String>> = BTreeMap::new();
    let mut csv = String::from(
        "configuration,algorithm,method,mean_rmse_deg,std_rmse_deg,worst_rmse_deg,subjects,untrusted_fraction,converged_after_s,unscored\n",
    );
    for ((label, method), c) in &table {
        let (config, alg) = label.rsplit_once('_').unwrap_or((label, ""));
        let alg_name = algorithms.iter().map(|a| a.name()).find(|n| *n == alg).unwrap_or("");
        let (line, shown) = c.figures();
        csv.push_str(&format!("{config},{alg},{method},{line}\n"));
        rows.entry(config.to_string()).or_default().insert((method, alg_name), shown);
    }
    let header: Vec<String> = columns.iter().map(|(m, a)| format!("{m} {a}")).collect();
    println!("| configuration | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(columns.len()));
    for (config, cells) in &rows {
        let v: Vec<&str> = columns.iter().map(|k| cells.get(k).map_or("–", String::as_str)).collect();
        println!("| {config} | {} |", v.join(" | "));
    }
    if !convergence.is_empty() {
        convergence.sort_by(f64::total_cmp);
        let q = |p: f64| convergence[((convergence.len() - 1) as f64 * p).round() as usize];
        println!(
            "\nAxis convergence, seconds of movement: median {:.1}, 90th percentile {:.1}, max {:.1} ({} sessions)",
            q(0.5),
            q(0.9),
            q(1.0),
            convergence.len()
        );
    }
    if let Some(out) = out {
        std::fs::write(&out, csv).map_err(|e| format!("{}: {e}", out.display()))?;
        let json = out.with_extension("json");
        std::fs::write(&json, serde_json::to_string_pretty(&details).unwrap_or_default())
            .map_err(|e| format!("{}: {e}", json.display()))?;
    }
    Ok(())
}

/// Per cell: each scored subject's RMSE, every subject's untrusted
/// share and convergence, and how many subjects had nothing trusted in
/// the block to score (said, never counted as an RMSE).
#[derive(Default)]
struct Cell {
    rmse: Vec<f64>,
    untrusted: Vec<f64>,
    converged_s: Vec<f64>,
    unscored: usize,
}

/// Mean and sample standard deviation.
fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (m, sd)
}

impl Cell {
    /// The CSV's figures (from `mean_rmse_deg` on) and the Markdown cell.
    /// A cell no subject scored has empty figures and says so: an RMSE
    /// over no sample is no RMSE, never 0.
    fn figures(&self) -> (String, String) {
        let (u, _) = stats(&self.untrusted);
        let conv =
            if self.converged_s.is_empty() { String::new() } else { format!("{:.1}", stats(&self.converged_s).0) };
        if self.rmse.is_empty() {
            return (
                format!(",,,0,{u:.4},{conv},{}", self.unscored),
                format!("not scored ({} subjects)", self.unscored),
            );
        }
        let (m, sd) = stats(&self.rmse);
        let worst = self.rmse.iter().copied().fold(0.0, f64::max);
        let unscored = if self.unscored > 0 { format!(", {} not scored", self.unscored) } else { String::new() };
        (
            format!("{m:.4},{sd:.4},{worst:.4},{},{u:.4},{conv},{}", self.rmse.len(), self.unscored),
            format!("{m:.2} ± {sd:.2} ({worst:.2}{unscored})"),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::Cell;

    #[test]
    fn a_block_nothing_was_trusted_in_is_said_not_scored_never_zero() {
        let some = Cell { rmse: vec![1.0, 3.0], untrusted: vec![0.1, 0.2, 1.0], converged_s: vec![], unscored: 1 };
        let (line, shown) = some.figures();
        assert_eq!(line, "2.0000,1.4142,3.0000,2,0.4333,,1");
        assert_eq!(shown, "2.00 ± 1.41 (3.00, 1 not scored)");
        let none = Cell { rmse: vec![], untrusted: vec![1.0], converged_s: vec![4.0], unscored: 1 };
        let (line, shown) = none.figures();
        assert_eq!(line, ",,,0,1.0000,4.0,1");
        assert_eq!(shown, "not scored (1 subjects)");
    }
}
