//! Orientation accuracy against an optical reference, with the metric of
//! the BROAD benchmark (Laidig et al. 2021): inclination error and total
//! error after removing one constant heading offset ("total*").

use std::path::{Path, PathBuf};

pub struct Trial {
    pub name: String,
    pub t: Vec<f64>,
    pub gyr: Vec<[f32; 3]>,
    pub acc: Vec<[f32; 3]>,
    /// Optical reference (sensor → earth, ENU), `None` where tracking was lost.
    pub reference: Vec<Option<[f64; 4]>>,
    pub movement: Vec<bool>,
}

impl Trial {
    pub fn rate(&self) -> f64 {
        (self.t.len() - 1) as f64 / (self.t[self.t.len() - 1] - self.t[0])
    }
}

/// Where the full set comes from: BROAD (Laidig, Caruso, Cereatti & Seel,
/// Data 6(7):72, 2021, CC BY 4.0), published with its authors' code
/// (github.com/dlaidig/broad), as `.mat` files to convert to this CSV layout.
pub const BROAD_SOURCE: &str = "BROAD (Laidig et al., Data 6(7):72, 2021; github.com/dlaidig/broad)";

/// The BROAD trials this repository carries (`tests/data/broad`: two of
/// them, gzipped, with their attribution). The benchmarks take a folder of
/// the full set as their argument.
pub fn broad_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/broad")
}

/// Every trial in `dir` (`*.csv` or `*.csv.gz`), sorted by name.
pub fn load_trials(dir: &Path) -> Result<Vec<Trial>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        format!("{}: {e} (a folder of BROAD trials in CSV: this repository has two in tests/data/broad; the full set is {BROAD_SOURCE})", dir.display())
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".csv") || p.to_string_lossy().ends_with(".csv.gz"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no BROAD trial (*.csv, *.csv.gz) in it", dir.display()));
    }
    files.iter().map(|f| load_trial(f)).collect()
}

/// A file's text, gunzipped if its name ends in `.gz`.
fn read_text(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut text = String::new();
    let r = if path.extension().is_some_and(|x| x == "gz") {
        flate2::read::GzDecoder::new(f).read_to_string(&mut text)
    } else {
        std::io::BufReader::new(f).read_to_string(&mut text)
    };
    r.map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(text)
}

/// One trial in the BROAD CSV layout `t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,movement`
/// (empty reference where the cameras lost track).
pub fn load_trial(path: &Path) -> Result<Trial, String> {
    let text = read_text(path)?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    if !header.starts_with("t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,movement") {
        return Err(format!("{}: line 1: not a BROAD trial header: `{header}`", path.display()));
    }
    let file = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = file.trim_end_matches(".gz").trim_end_matches(".csv").to_string();
    let mut tr = Trial { name, t: vec![], gyr: vec![], acc: vec![], reference: vec![], movement: vec![] };
    for (i, line) in lines.enumerate() {
        let bad = |what: &str| format!("{}: line {}: {what}", path.display(), i + 2);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 12 {
            return Err(bad("expected 12 columns"));
        }
        let num = |k: usize| f[k].trim().parse::<f64>().map_err(|_| bad(&format!("column {} is not a number", k + 1)));
        tr.t.push(num(0)?);
        tr.gyr.push([num(1)? as f32, num(2)? as f32, num(3)? as f32]);
        tr.acc.push([num(4)? as f32, num(5)? as f32, num(6)? as f32]);
        tr.reference.push(if f[7].trim().is_empty() { None } else { Some([num(7)?, num(8)?, num(9)?, num(10)?]) });
        tr.movement.push(f[11].trim() == "1");
    }
    if tr.t.len() < 2 {
        return Err(format!("{}: fewer than two samples", path.display()));
    }
    Ok(tr)
}

fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn normalized(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a + std::f64::consts::PI) / tau).floor()
}

/// BROAD's two figures for one trial, degrees: (inclination RMSE, total*
/// RMSE after removing the best constant heading offset).
pub fn broad_errors(trial: &Trial, estimate: &[[f64; 4]]) -> (f64, f64) {
    let mut errs = Vec::new();
    for i in 0..trial.t.len() {
        if let (true, Some(r)) = (trial.movement[i], trial.reference[i]) {
            let q = normalized(estimate[i]);
            let r = normalized(r);
            errs.push(qmul(q, [r[0], -r[1], -r[2], -r[3]]));
        }
    }
    let n = errs.len() as f64;
    let incl = (errs.iter().map(|e| (2.0 * (e[0] * e[0] + e[3] * e[3]).sqrt().min(1.0).acos()).powi(2)).sum::<f64>()
        / n)
        .sqrt();
    // Heading offset minimising the RMS of the wrapped heading error: start
    // at the circular mean, then a few Gauss–Newton steps on the residuals.
    let heading: Vec<f64> = errs.iter().map(|e| wrap(2.0 * e[3].atan2(e[0]))).collect();
    let (s, c) = heading.iter().fold((0.0, 0.0), |(s, c), h| (s + h.sin(), c + h.cos()));
    let mut delta = -s.atan2(c);
    for _ in 0..20 {
        let m = heading.iter().map(|h| wrap(h + delta)).sum::<f64>() / n;
        delta -= m;
        if m.abs() < 1e-12 {
            break;
        }
    }
    let rz = [(delta / 2.0).cos(), 0.0, 0.0, (delta / 2.0).sin()];
    let total = (errs
        .iter()
        .map(|e| {
            let e2 = qmul(rz, *e);
            (2.0 * e2[0].abs().min(1.0).acos()).powi(2)
        })
        .sum::<f64>()
        / n)
        .sqrt();
    (incl.to_degrees(), total.to_degrees())
}
