//! Joint angles against a reference, scored the way issue 17 asks: the
//! real hinge recordings in `tests/data/hinge` (optical reference) and
//! simulated sessions (the simulator's truth), each through the very
//! pipeline the server runs (`validation::joint_angles`).
//!
//! Per session: RMSE over every sample and over the trusted ones, the share
//! of movement left untrusted, values outside (−180°, 180°], how often the
//! error is within twice the reported uncertainty, and how long the method
//! took to trust its value. A session that scores no sample is an error.

use std::path::{Path, PathBuf};

use gonio_firmware::fusion::Algorithm;

use crate::analysis::validation::{read_angle_csv, read_imu_csv, How};
use crate::pipeline::flexion::wrap_deg;
use crate::pipeline::JointSample;

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Score {
    pub name: String,
    /// Samples scored (in movement, with a valid reference).
    pub samples: usize,
    pub rmse_all_deg: f64,
    /// `None` when no scored sample was trusted.
    pub rmse_trusted_deg: Option<f64>,
    pub untrusted_share: f64,
    /// Output values outside (−180°, 180°] (over every sample).
    pub outside: usize,
    /// Share of scored samples whose error is within 2 × the uncertainty.
    pub within_2u: Option<f64>,
    /// Seconds from the first movement to the first trusted value.
    pub trusted_after_s: Option<f64>,
    /// Repetitions begun before the first trusted value (simulated
    /// sessions, whose repetitions are known).
    pub trusted_after_reps: Option<usize>,
    /// Reference samples left out as impossible (see [`reference_glitches`]).
    pub excluded: usize,
}

/// Scores `samples` against `truth` (degrees, same sense and zero as the
/// method's), at the samples `scored` picks; `first_movement_s` starts the
/// convergence clock.
fn score(
    name: &str,
    samples: &[JointSample],
    truth: impl Fn(f64) -> Option<f64>,
    first_movement_s: f64,
    excluded: usize,
) -> Result<Score, String> {
    let mut n = 0usize;
    let (mut all, mut trusted, mut n_trusted, mut within, mut n_u) = (0.0, 0.0, 0usize, 0usize, 0usize);
    for j in samples {
        let Some(r) = truth(j.t) else { continue };
        let e = wrap_deg(j.angle_deg - r);
        n += 1;
        all += e * e;
        if j.trusted() {
            trusted += e * e;
            n_trusted += 1;
        }
        if let Some(u) = j.uncertainty_deg {
            n_u += 1;
            within += usize::from(e.abs() <= 2.0 * u);
        }
    }
    if n == 0 {
        return Err(format!("{name}: no sample to score"));
    }
    Ok(Score {
        name: name.to_string(),
        samples: n,
        rmse_all_deg: (all / n as f64).sqrt(),
        rmse_trusted_deg: (n_trusted > 0).then(|| (trusted / n_trusted as f64).sqrt()),
        untrusted_share: 1.0 - n_trusted as f64 / n as f64,
        outside: samples.iter().filter(|j| !(j.angle_deg > -180.0 && j.angle_deg <= 180.0)).count(),
        within_2u: (n_u > 0).then(|| within as f64 / n_u as f64),
        trusted_after_s: samples
            .iter()
            .find(|j| j.trusted() && j.t >= first_movement_s)
            .map(|j| j.t - first_movement_s),
        trusted_after_reps: None,
        excluded,
    })
}

/// The hinge recordings this repository carries.
pub fn hinge_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/hinge")
}

/// Every `hinge_*` folder in `dir`, sorted.
pub fn hinge_trials(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("reference.csv").is_file())
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(format!("{}: no recording (a folder with reference.csv)", dir.display()));
    }
    Ok(out)
}

/// A reference step this large between consecutive samples, degrees per
/// second, no hinge moved by hand makes (the gyroscopes read ≤ 350 °/s):
/// the optical tracking lost the markers. Such samples and their
/// neighbours are not scored.
pub const MAX_REFERENCE_RATE_DPS: f64 = 1000.0;

/// Indices of reference samples that jump impossibly (see
/// [`MAX_REFERENCE_RATE_DPS`]): both ends of every such step.
pub fn reference_glitches(reference: &[(f64, f64)]) -> Vec<bool> {
    let mut bad = vec![false; reference.len()];
    for i in 1..reference.len() {
        let (a, b) = (reference[i - 1], reference[i]);
        let dt = (b.0 - a.0).max(1e-6);
        if wrap_deg(b.1 - a.1).abs() / dt > MAX_REFERENCE_RATE_DPS {
            bad[i - 1] = true;
            bad[i] = true;
        }
    }
    bad
}

/// One hinge recording: the first `REST_S` are still and give the
/// reference pose; the optical reference, relative to its mean there, with
/// the sign that fits (its sign is arbitrary, see the data's README).
pub fn score_hinge(dir: &Path, algorithm: Algorithm) -> Result<Score, String> {
    score_hinge_as(dir, algorithm, How::default())
}

/// [`score_hinge`], run as `how` says.
pub fn score_hinge_as(dir: &Path, algorithm: Algorithm, how: How) -> Result<Score, String> {
    score_hinge_part(dir, algorithm, how, 0.0..f64::INFINITY).map(|(s, _)| s)
}

/// [`score_hinge`] on the rows whose time is in `keep` only (s): with the
/// still start cut away, a recording that is never still, whose reference
/// pose is found in its movement (see `validation::joint_angles`). The
/// optical reference's zero is its mean over the very window the method
/// took as its zero.
pub fn score_hinge_part(
    dir: &Path,
    algorithm: Algorithm,
    how: How,
    keep: std::ops::Range<f64>,
) -> Result<(Score, crate::pipeline::reference::ReferencePose), String> {
    use crate::pipeline::reference::{ReferencePose, FUNCTIONAL_REFERENCE_S, LATER_REFERENCE_S};
    const REST_S: f64 = 0.8;
    let name = dir.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let cut = |rows: Vec<[f64; 7]>| -> Vec<[f64; 7]> { rows.into_iter().filter(|r| keep.contains(&r[0])).collect() };
    let upper = cut(read_imu_csv(&dir.join("upper.csv"))?);
    let forearm = cut(read_imu_csv(&dir.join("forearm.csv"))?);
    let reference = read_angle_csv(&dir.join("reference.csv"))?;
    let run = crate::analysis::validation::joint_angles_as(&upper, &forearm, algorithm, "flexion", REST_S, how)
        .map_err(|e| format!("{name}: {e}"))?;
    let t0 = forearm.first().map_or(0.0, |r| r[0]);
    let (zero_from, zero_s, score_from) = match run.reference {
        // The reference period itself is not scored.
        ReferencePose::Start => (t0, REST_S, t0 + REST_S),
        ReferencePose::LaterStill { at_s } => (t0 + at_s, LATER_REFERENCE_S, t0),
        ReferencePose::Functional { at_s, .. } => (t0 + at_s, FUNCTIONAL_REFERENCE_S, t0),
    };
    let glitch = reference_glitches(&reference);
    let at_rest: Vec<f64> = reference
        .iter()
        .zip(&glitch)
        .filter(|(r, g)| !**g && r.0 >= zero_from && r.0 < zero_from + zero_s)
        .map(|(r, _)| r.1)
        .collect();
    if at_rest.is_empty() {
        return Err(format!("{name}: no reference sample in the reference pose's {zero_s} s from {zero_from:.2} s"));
    }
    let zero = at_rest.iter().sum::<f64>() / at_rest.len() as f64;
    let lookup = |sign: f64| {
        let (reference, glitch) = (&reference, &glitch);
        move |t: f64| {
            let i = reference.partition_point(|r| r.0 < t - 1e-4);
            (i < reference.len() && (reference[i].0 - t).abs() < 1e-4 && !glitch[i] && t >= score_from)
                .then(|| sign * wrap_deg(reference[i].1 - zero))
        }
    };
    let moved = first_movement(&forearm, score_from);
    let excluded = glitch.iter().filter(|g| **g).count();
    let plus = score(&name, &run.samples, lookup(1.0), moved, excluded)?;
    let minus = score(&name, &run.samples, lookup(-1.0), moved, excluded)?;
    Ok((if plus.rmse_all_deg <= minus.rmse_all_deg { plus } else { minus }, run.reference))
}

/// When the forearm first turns faster than the movement threshold.
fn first_movement(forearm: &[[f64; 7]], after_s: f64) -> f64 {
    forearm
        .iter()
        .find(|r| {
            r[0] >= after_s && (r[1] * r[1] + r[2] * r[2] + r[3] * r[3]).sqrt() > crate::pipeline::flexion::MOVING_RAD_S
        })
        .map_or(after_s, |r| r[0])
}

/// A simulated session through the pipeline, its reference pose the still
/// start less a second for the arm to settle.
pub fn recording_run(
    rec: &crate::sim::record::Recording,
    algorithm: Algorithm,
    method: &str,
) -> Result<crate::analysis::validation::JointRun, String> {
    recording_run_as(rec, algorithm, method, How::default())
}

/// [`recording_run`], run as `how` says.
pub fn recording_run_as(
    rec: &crate::sim::record::Recording,
    algorithm: Algorithm,
    method: &str,
    how: How,
) -> Result<crate::analysis::validation::JointRun, String> {
    let rows = |r: &[crate::sim::record::ImuRow]| -> Vec<[f64; 7]> { r.iter().map(|s| s.row()).collect() };
    let rest = (rec.meta.scenario.rest_start_s - 1.0).max(1.0);
    crate::analysis::validation::joint_angles_as(&rows(&rec.upper), &rows(&rec.forearm), algorithm, method, rest, how)
}

/// The true flexion relative to the pose at Start (as the encoder reads
/// it) at `t`, inside the protocol's blocks only.
pub fn recording_truth(rec: &crate::sim::record::Recording, t: f64) -> Option<f64> {
    let truth = &rec.truth;
    let i = truth.partition_point(|r| r.t < t);
    if i == 0 || i >= truth.len() {
        return None;
    }
    let (a, b) = (&truth[i - 1], &truth[i]);
    if a.block < 0 || b.block < 0 {
        return None;
    }
    let s = (t - a.t) / (b.t - a.t).max(1e-9);
    Some(a.flexion_rel_deg + s * (b.flexion_rel_deg - a.flexion_rel_deg))
}

/// The largest error of a trusted angle from `from_s` on, against a
/// simulated session's truth, degrees (0 when nothing there is trusted).
pub fn worst_trusted_after(
    rec: &crate::sim::record::Recording,
    samples: &[crate::pipeline::JointSample],
    from_s: f64,
) -> f64 {
    samples
        .iter()
        .filter(|j| j.t >= from_s && j.trusted())
        .filter_map(|j| recording_truth(rec, j.t).map(|v| (j.angle_deg - v).abs()))
        .fold(0.0, f64::max)
}

/// A simulated session scored against its truth over the movement part
/// (the protocol's blocks).
pub fn score_recording(
    name: &str,
    rec: &crate::sim::record::Recording,
    algorithm: Algorithm,
    method: &str,
    how: How,
) -> Result<Score, String> {
    let run = recording_run_as(rec, algorithm, method, how).map_err(|e| format!("{name}: {e}"))?;
    let moved = rec.truth.iter().find(|r| r.block >= 0).map_or(0.0, |r| r.t);
    let mut s = score(name, &run.samples, |t| recording_truth(rec, t), moved, 0)?;
    s.trusted_after_reps =
        s.trusted_after_s.map(|after| rec.meta.repetitions.iter().filter(|r| r.start_s < moved + after).count());
    Ok(s)
}

/// A simulated walk ([`crate::sim::arm::Walking`]) scored against its truth
/// from its first sample (see [`walking_truth`]).
pub fn score_walking(
    name: &str,
    rec: &crate::sim::record::Recording,
    algorithm: Algorithm,
    how: How,
) -> Result<Score, String> {
    let run = recording_run_as(rec, algorithm, "flexion", how).map_err(|e| format!("{name}: {e}"))?;
    let t0 = run.samples.first().ok_or_else(|| format!("{name}: no joint angles"))?.t;
    let truth = walking_truth(rec, &run).map_err(|e| format!("{name}: {e}"))?;
    // Measured from a pose in mid-swing, the angle's sign is the first
    // movement's from there (`flexion`), not anatomy's: the sign that fits,
    // as on the hinge.
    let plus = score(name, &run.samples, &truth, t0, 0)?;
    let minus = score(name, &run.samples, |t| truth(t).map(|v| -v), t0, 0)?;
    Ok(if plus.rmse_all_deg <= minus.rmse_all_deg { plus } else { minus })
}

/// A walk's true flexion at `t`: never still, it is measured from a
/// functional reference, so relative to the truth's mean over the very
/// window the method took as its zero (as [`score_hinge_part`] does with
/// the optical reference).
pub fn walking_truth<'a>(
    rec: &'a crate::sim::record::Recording,
    run: &crate::analysis::validation::JointRun,
) -> Result<impl Fn(f64) -> Option<f64> + 'a, String> {
    use crate::pipeline::reference::{ReferencePose, FUNCTIONAL_REFERENCE_S, LATER_REFERENCE_S};
    let t0 = run.samples.first().ok_or("no joint angles")?.t;
    let (from, span) = match run.reference {
        ReferencePose::Start => (t0, (rec.meta.scenario.rest_start_s - 1.0).max(1.0)),
        ReferencePose::LaterStill { at_s } => (t0 + at_s, LATER_REFERENCE_S),
        ReferencePose::Functional { at_s, .. } => (t0 + at_s, FUNCTIONAL_REFERENCE_S),
    };
    let window: Vec<f64> =
        rec.truth.iter().filter(|r| r.t >= from && r.t < from + span).map(|r| r.flexion_deg).collect();
    if window.is_empty() {
        return Err(format!("no truth in the reference pose's {span} s from {from:.2} s"));
    }
    let zero = window.iter().sum::<f64>() / window.len() as f64;
    Ok(move |t: f64| {
        let i = rec.truth.partition_point(|r| r.t < t);
        let (a, b) = (rec.truth.get(i.checked_sub(1)?)?, rec.truth.get(i)?);
        let s = (t - a.t) / (b.t - a.t).max(1e-9);
        Some(a.flexion_deg + s * (b.flexion_deg - a.flexion_deg) - zero)
    })
}

/// The true pronation relative to the pose the `pronation` method took as
/// its zero (`zero_at_s`; the subject's thumb-up pose when it found none),
/// at `t`, inside the test's blocks only.
pub fn pronation_truth(
    rec: &crate::sim::record::Recording,
    zero_at_s: Option<f64>,
) -> impl Fn(f64) -> Option<f64> + '_ {
    let at = |t: f64| -> Option<(f64, i32)> {
        let truth = &rec.truth;
        let i = truth.partition_point(|r| r.t < t);
        let (a, b) = (truth.get(i.checked_sub(1)?)?, truth.get(i)?);
        let s = (t - a.t) / (b.t - a.t).max(1e-9);
        Some((a.pronation_deg + s * (b.pronation_deg - a.pronation_deg), a.block.min(b.block)))
    };
    let first_block = rec.meta.blocks.first().map_or(0.0, |b| b.start_s);
    let zero = at(zero_at_s.unwrap_or(first_block - 0.5)).map_or(0.0, |z| z.0);
    move |t| at(t).filter(|v| v.1 >= 0).map(|v| v.0 - zero)
}

/// A simulated pronation–supination test scored against its truth over
/// the test's blocks.
pub fn score_pronation(
    name: &str,
    rec: &crate::sim::record::Recording,
    algorithm: Algorithm,
    how: How,
) -> Result<Score, String> {
    let run = recording_run_as(rec, algorithm, "pronation", how).map_err(|e| format!("{name}: {e}"))?;
    let moved = rec.truth.iter().find(|r| r.block >= 0).map_or(0.0, |r| r.t);
    let zero = run.status["zero_at_s"].as_f64();
    let mut s = score(name, &run.samples, pronation_truth(rec, zero), moved, 0)?;
    s.trusted_after_reps =
        s.trusted_after_s.map(|after| rec.meta.repetitions.iter().filter(|r| r.start_s < moved + after).count());
    Ok(s)
}

/// Summary of several scores: (mean, worst) of a figure.
pub fn mean_worst(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64, v.iter().fold(f64::MIN, |a, b| a.max(*b))))
}
