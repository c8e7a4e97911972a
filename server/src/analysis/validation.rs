//! The thesis' validation against the encoder (§4.3): joint angles from a
//! recording's board data through the very pipeline the server runs live,
//! the encoder aligned to them (its own clock: offset by cross-correlation)
//! and resampled onto their time stamps, the repetitions found as the
//! thesis did (peaks and the nearest minima around them, rest excluded),
//! grouped into the protocol's velocity blocks, and RMSE, mean and maximum
//! error and correlation per repetition, per block and per session.

use std::path::Path;

use gonio_firmware::fusion::Algorithm;
use serde::Serialize;

use crate::pipeline::reference::{first_still, quietest, ReferencePose, FUNCTIONAL_REFERENCE_S, LATER_REFERENCE_S};
use crate::pipeline::{method_by_name, BoardSample, JointMethod, JointSample, Pairer};
use crate::records::csv::NumericRows;
use crate::records::store::{Figures, Stream};

/// One board's CSV (`t,gx,gy,gz,ax,ay,az`).
pub fn read_imu_csv(path: &Path) -> Result<Vec<[f64; 7]>, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = NumericRows::new(std::io::BufReader::new(f), crate::records::csv::IMU_COLUMNS)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    while let Some(r) = rows.next_row() {
        out.push(r.map_err(|e| format!("{}: {e}", path.display()))?);
    }
    Ok(out)
}

/// `t,angle_deg` CSV.
pub fn read_angle_csv(path: &Path) -> Result<Vec<(f64, f64)>, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = NumericRows::new(std::io::BufReader::new(f), ["t", "angle_deg"])
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    while let Some(r) = rows.next_row() {
        let [t, a] = r.map_err(|e| format!("{}: {e}", path.display()))?;
        out.push((t, a));
    }
    Ok(out)
}

/// Orientation of every row with a board filter, as the board would.
pub fn fuse(rows: &[[f64; 7]], algorithm: Algorithm) -> Result<Vec<BoardSample>, String> {
    let mut f = crate::analysis::fuse::RowFilter::new(algorithm, algorithm.default_params());
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            // Row i is line i + 2 of its file (the header is line 1).
            let q = f.step(r).map_err(|e| format!("line {}: {e}", i + 2))?;
            let g = [r[1] as f32, r[2] as f32, r[3] as f32];
            let a = [r[4] as f32, r[5] as f32, r[6] as f32];
            Ok(BoardSample::new(r[0], q.to_array(), g, a))
        })
        .collect()
}

/// What a method made of a recording: every joint sample, and the
/// method's own account of itself at the end (see [`JointMethod::status`]).
pub struct JointRun {
    pub samples: Vec<JointSample>,
    pub status: serde_json::Value,
    /// Where the reference pose came from (see [`joint_angles`]).
    pub reference: ReferencePose,
    /// Whether the samples are the second run's, in hindsight (see
    /// [`How::hindsight`]; asked for, a method that learnt nothing that
    /// holds for the whole recording runs once).
    pub hindsight: bool,
}

impl JointRun {
    /// `(t, angle, trusted)` for [`analyse`].
    pub fn points(&self) -> Vec<(f64, f64, bool)> {
        self.samples.iter().map(|j| (j.t, j.angle_deg, j.trusted())).collect()
    }
}

/// `gonio joint`: the joint angle of two boards' data on a common time
/// base, relative to the pose of the first `rest_s` seconds — or, when the
/// arm moved then (a recording that starts in motion), of the first still
/// [`LATER_REFERENCE_S`] later on, as the therapist would have calibrated
/// at the first pause. When the arm is never still (an arm swinging while
/// walking), a method that can ([`crate::pipeline::JointMethod::set_moving_reference`])
/// measures from the quietest [`FUNCTIONAL_REFERENCE_S`] of the movement;
/// one that cannot refuses, with the reason. One run: the live pipeline's
/// values (`gonio joint` adds hindsight: [`joint_angles_as`], [`How`]).
pub fn joint_angles(
    upper: &[[f64; 7]],
    forearm: &[[f64; 7]],
    algorithm: Algorithm,
    method: &str,
    rest_s: f64,
) -> Result<JointRun, String> {
    joint_angles_as(upper, forearm, algorithm, method, rest_s, How::default())
}

/// The forearm board unplugged at `at_s` (s on the rows' time base) and
/// back `gap_s` later: nothing arrives in between, and its filter starts
/// again from nothing, its heading carried across as the hub carries it
/// ([`crate::pipeline::stream::HeadingContinuity`]) — what a replug does
/// to the method, for sweeps over when it happens.
#[derive(Clone, Copy, Debug)]
pub struct Replug {
    pub at_s: f64,
    pub gap_s: f64,
}

/// How a recording is run through its method.
#[derive(Clone, Copy, Debug, Default)]
pub struct How {
    /// The forearm board replugged once.
    pub replug: Option<Replug>,
    /// Run twice: the second time knowing from the first sample what the
    /// first run learnt by the last ([`JointMethod::hindsight`]): no longer
    /// the angles the live feed showed, but each sample as the whole
    /// recording knows it. Not with a replug (a restart's fits are of
    /// different headings).
    pub hindsight: bool,
}

impl How {
    pub fn replugged(replug: Replug) -> How {
        How { replug: Some(replug), hindsight: false }
    }
}

/// [`joint_angles`], as `how` says.
pub fn joint_angles_as(
    upper: &[[f64; 7]],
    forearm: &[[f64; 7]],
    algorithm: Algorithm,
    method: &str,
    rest_s: f64,
    how: How,
) -> Result<JointRun, String> {
    let replug = how.replug;
    let mut m = method_by_name(method)
        .ok_or_else(|| format!("unknown method `{method}` ({})", crate::pipeline::METHODS.join(", ")))?;
    let mut pairer = Pairer::default();
    for s in fuse(upper, algorithm).map_err(|e| format!("upper: {e}"))? {
        pairer.push_upper(s);
    }
    // When the replugged board's first sample came after a gap the arm may
    // have moved in: the method is told before that sample, as live.
    let mut uncertain_from: Option<f64> = None;
    match replug {
        None => {
            for s in fuse(forearm, algorithm).map_err(|e| format!("forearm: {e}"))? {
                pairer.push_forearm(s);
            }
        }
        Some(r) => {
            let before = forearm.partition_point(|row| row[0] < r.at_s);
            let after = forearm.partition_point(|row| row[0] < r.at_s + r.gap_s);
            let mut heading = crate::pipeline::stream::HeadingContinuity::default();
            for (k, run) in [&forearm[..before], &forearm[after..]].into_iter().enumerate() {
                if k == 1 {
                    heading.restart();
                }
                // A new filter for each run: the board starts from nothing.
                for (i, mut s) in fuse(run, algorithm).map_err(|e| format!("forearm: {e}"))?.into_iter().enumerate() {
                    let (q, uncertain) = heading.apply(s.t, s.q);
                    s.q = q;
                    if k == 1 && i == 0 && uncertain {
                        uncertain_from = Some(s.t);
                    }
                    pairer.push_forearm(s);
                }
            }
        }
    }
    let mut pairs = Vec::new();
    pairer.drain(&mut pairs);
    let reference = take_reference(&mut *m, &pairs, rest_s)?;
    let run = |m: &mut dyn JointMethod| {
        let mut uncertain_from = uncertain_from;
        pairs
            .iter()
            .map(|(u, f)| {
                if uncertain_from.is_some_and(|t| f.t >= t) {
                    uncertain_from = None;
                    m.heading_uncertain();
                }
                m.update(u, f)
            })
            .collect::<Vec<_>>()
    };
    let mut samples = run(&mut *m);
    // The status is the first run's: what the method did as the data came
    // (when its axes converged, and on what).
    let status = m.status();
    let mut hindsight = false;
    if let Some(mut again) = m.hindsight().filter(|_| how.hindsight && replug.is_none()) {
        take_reference(&mut *again.method, &pairs, rest_s)?;
        let earlier = run(&mut *again.method);
        hindsight = splice(&mut samples, &earlier, again.until_t);
    }
    Ok(JointRun { samples, status, reference, hindsight })
}

/// The second run's values take the first's place before `until_t`, where
/// the two agree there (within the larger of their uncertainties); over
/// the last [`SPLICE_S`] before it they are moved onto the first run's, so
/// the angle does not jump. Returns whether anything was taken.
fn splice(first: &mut [JointSample], second: &[JointSample], until_t: f64) -> bool {
    let k = first.partition_point(|j| j.t < until_t);
    if k == 0 || first.len() != second.len() {
        return false;
    }
    let step = match (first.get(k), second.get(k)) {
        (Some(a), Some(b)) => {
            let step = crate::pipeline::flexion::wrap_deg(a.angle_deg - b.angle_deg);
            let (ua, ub) = (a.uncertainty_deg.unwrap_or(0.0), b.uncertainty_deg.unwrap_or(0.0));
            if step.abs() > ua.max(ub) {
                return false;
            }
            step
        }
        _ => 0.0,
    };
    let end_t = first.get(k).map_or(f64::INFINITY, |j| j.t);
    for (a, b) in first[..k].iter_mut().zip(&second[..k]) {
        let w = (1.0 - (end_t - b.t) / SPLICE_S).clamp(0.0, 1.0);
        let mut j = *b;
        j.angle_deg = crate::pipeline::flexion::wrap_deg(b.angle_deg + w * step);
        j.euler_deg[0] = j.angle_deg;
        j.uncertainty_deg = b.uncertainty_deg.map(|u| u.hypot(w * step));
        *a = j;
    }
    true
}

/// How long the second run's values are moved over onto the first's, s.
const SPLICE_S: f64 = 1.0;

/// The reference pose for a whole recording: the first `rest_s` if still,
/// else the first still moment later on, else the quietest moment of the
/// movement (see [`joint_angles`]).
fn take_reference(
    m: &mut dyn JointMethod,
    pairs: &[(BoardSample, BoardSample)],
    rest_s: f64,
) -> Result<ReferencePose, String> {
    let t0 = pairs.first().ok_or("no overlapping samples from the two boards")?.1.t;
    let first: Vec<_> = pairs.iter().copied().filter(|p| p.1.t < t0 + rest_s).collect();
    Ok(match m.set_reference(&first) {
        Ok(_) => ReferencePose::Start,
        Err(e) => {
            match first_still(pairs, LATER_REFERENCE_S) {
                Some(later) => {
                    m.set_reference(later).map_err(|e| format!("reference pose: {e}"))?;
                    ReferencePose::LaterStill { at_s: later[0].1.t - t0 }
                }
                None => {
                    let refused = |why: String| {
                        format!("reference pose (first {rest_s} s): {e}; no still {LATER_REFERENCE_S} s later on; and {why}")
                    };
                    let (window, turning) = quietest(pairs, FUNCTIONAL_REFERENCE_S, 1.0)
                        .ok_or_else(|| refused(format!("the recording is shorter than {FUNCTIONAL_REFERENCE_S} s")))?;
                    m.set_moving_reference(window).map_err(refused)?;
                    ReferencePose::Functional { at_s: window[0].1.t - t0, turning_deg_s: turning.to_degrees() }
                }
            }
        }
    })
}

/// Linear interpolation of `series` (sorted by t) at `t`.
fn interp(series: &[(f64, f64)], t: f64) -> Option<f64> {
    let i = series.partition_point(|s| s.0 < t);
    if i == 0 || i >= series.len() {
        return None;
    }
    let (a, b) = (series[i - 1], series[i]);
    Some(a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0))
}

/// Encoder time offset (seconds to add to encoder times) that best matches
/// the IMU angle, by cross-correlation over ±`max_lag` in 1 ms steps.
pub fn align(imu: &[(f64, f64)], encoder: &[(f64, f64)], max_lag: f64) -> f64 {
    let step = 0.001;
    let n = (max_lag / step) as i64;
    // A few thousand samples spread over the recording decide the lag as
    // well as all of them, at a cost independent of its length.
    let stride = (imu.len() / 6000).max(1);
    let sample: Vec<(f64, f64)> = imu.iter().step_by(stride).copied().collect();
    let mut best = (f64::MAX, 0.0);
    for k in -n..=n {
        let lag = k as f64 * step;
        let (mut se, mut count) = (0.0, 0usize);
        for &(t, a) in &sample {
            if let Some(e) = interp(encoder, t - lag) {
                // Sum of squared differences of the de-meaned signals is the
                // cross-correlation criterion without normalisation issues.
                se += (a - e).powi(2);
                count += 1;
            }
        }
        if count > sample.len() / 2 {
            let mse = se / count as f64;
            if mse < best.0 {
                best = (mse, lag);
            }
        }
    }
    best.1
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Repetition {
    pub block: usize,
    pub start_s: f64,
    pub peak_s: f64,
    pub end_s: f64,
    pub rom_deg: f64,
    pub peak_velocity_dps: f64,
    pub duration_s: f64,
}

/// Repetitions of a reference angle signal (sampled regularly enough): a
/// peak is a maximum at least `min_rom` above the minima around it; its
/// repetition runs from the nearest minimum before to the nearest after.
/// Repetitions more than `rest_gap_s` apart start a new block.
pub fn segment(signal: &[(f64, f64)], min_rom: f64, rest_gap_s: f64) -> Vec<Repetition> {
    if signal.len() < 3 {
        return Vec::new();
    }
    // Light smoothing (≈ 50 ms) so quantisation steps make no extrema.
    let w = 5usize;
    let sm: Vec<f64> = (0..signal.len())
        .map(|i| {
            let lo = i.saturating_sub(w);
            let hi = (i + w + 1).min(signal.len());
            signal[lo..hi].iter().map(|s| s.1).sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    // Alternating extrema with a hysteresis of min_rom / 2.
    let h = min_rom / 2.0;
    let mut ext: Vec<(usize, bool)> = Vec::new(); // (index, is_max)
    let (mut cand, mut rising) = (0usize, true);
    for i in 1..sm.len() {
        if rising {
            if sm[i] > sm[cand] {
                cand = i;
            } else if sm[cand] - sm[i] > h {
                ext.push((cand, true));
                cand = i;
                rising = false;
            }
        } else if sm[i] < sm[cand] {
            cand = i;
        } else if sm[i] - sm[cand] > h {
            ext.push((cand, false));
            cand = i;
            rising = true;
        }
    }
    // The last trough is not followed by a rise: it ends the signal.
    if !rising {
        ext.push((cand, false));
    }
    let mut reps = Vec::new();
    let mut block = 0usize;
    let mut last_end: Option<f64> = None;
    for (k, &(p, is_max)) in ext.iter().enumerate() {
        if !is_max {
            continue;
        }
        let before = ext[..k]
            .iter()
            .rev()
            .find(|e| !e.1)
            .map(|e| e.0)
            .unwrap_or_else(|| (0..p).min_by(|&a, &b| sm[a].total_cmp(&sm[b])).unwrap_or(0));
        let Some(after) = ext[k + 1..].iter().find(|e| !e.1).map(|e| e.0) else { continue };
        let rom = sm[p] - sm[before].max(sm[after]);
        if rom < min_rom {
            continue;
        }
        // Excluding rest: a trough that is a long still period is trimmed
        // to where the movement leaves it (5 % of the ROM above the minimum).
        let leave = |from: usize, dir: isize| {
            let base = sm[from];
            let mut i = from as isize;
            while i + dir >= 0 && ((i + dir) as usize) < sm.len() && (sm[(i + dir) as usize] - base) < 0.05 * rom {
                i += dir;
            }
            i as usize
        };
        let s = leave(before, 1);
        let e = leave(after, -1);
        let (ts, te) = (signal[s].0, signal[e].0);
        if let Some(le) = last_end {
            if ts - le > rest_gap_s {
                block += 1;
            }
        }
        last_end = Some(te);
        let v =
            (s..e).map(|i| (sm[i + 1] - sm[i]).abs() / (signal[i + 1].0 - signal[i].0).max(1e-6)).fold(0.0, f64::max);
        reps.push(Repetition {
            block,
            start_s: ts,
            peak_s: signal[p].0,
            end_s: te,
            rom_deg: rom,
            peak_velocity_dps: v,
            duration_s: te - ts,
        });
    }
    reps
}

/// Error figures of `imu` against `reference`, paired sample by sample;
/// `None` for no pairs: nothing scored is not a score of 0.
pub fn figures(pairs: &[(f64, f64)]) -> Option<Figures> {
    let n = pairs.len();
    if n == 0 {
        return None;
    }
    let nf = n as f64;
    let err: Vec<f64> = pairs.iter().map(|(a, e)| a - e).collect();
    let rmse = (err.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
    let mean = err.iter().sum::<f64>() / nf;
    let max = err.iter().map(|e| e.abs()).fold(0.0, f64::max);
    let (ma, me) = (pairs.iter().map(|p| p.0).sum::<f64>() / nf, pairs.iter().map(|p| p.1).sum::<f64>() / nf);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (a, e) in pairs {
        sab += (a - ma) * (e - me);
        saa += (a - ma).powi(2);
        sbb += (e - me).powi(2);
    }
    let corr = if saa > 0.0 && sbb > 0.0 { sab / (saa * sbb).sqrt() } else { 0.0 };
    Some(Figures { rmse_deg: rmse, mean_error_deg: mean, max_error_deg: max, correlation: corr, samples: n })
}

/// How the encoder's time base relates to the joint angles'.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeBase {
    /// One synchronised time base (a stored session: every stream on the
    /// host's, see `pipeline::sync`): scored as stored. The lag found by
    /// cross-correlation is reported; beyond `max_lag_s` the streams are
    /// not on one time base after all and nothing is scored.
    Shared { max_lag_s: f64 },
    /// Separate clocks (a recording folder whose devices' clocks were not
    /// synchronised): the encoder is shifted by the lag found within
    /// ±`search_s`, and the figures say so.
    Separate { search_s: f64 },
}

/// The encoder and the joint angles of a stored session may be this far
/// apart: twice what the time base guarantees between two streams (half a
/// sample period at 104 Hz), leaving room for a method's own latency.
pub const MAX_SESSION_LAG_S: f64 = 0.010;

#[derive(Clone, Debug, Serialize)]
pub struct SessionFigures {
    pub algorithm: String,
    pub method: String,
    /// The encoder's lag behind the joint angle that cross-correlation
    /// found (seconds; positive: the encoder is stamped late).
    pub encoder_lag_s: f64,
    /// Whether the encoder was shifted by that lag before scoring (only
    /// for recordings whose clocks were not synchronised).
    pub encoder_shifted: bool,
    /// Per repetition; `None` where the method trusted none of its samples.
    pub repetitions: Vec<(Repetition, Option<Figures>)>,
    pub blocks: Vec<Option<Figures>>,
    pub session: Figures,
    /// Share of the repetitions' samples the method flagged untrusted
    /// (left out of the figures: the dashboard shows them as provisional).
    pub untrusted_fraction: f64,
    /// The method's account of itself (e.g. when its axis converged).
    pub method_status: serde_json::Value,
}

/// The whole analysis of one recording folder (`gonio sim --record` layout).
/// Its devices' clocks were not synchronised, so the encoder is aligned
/// within ±0.5 s (and the figures say by how much).
/// Whether the encoder reads what `method` measures (the elbow's flexion):
/// else validation against it has nothing to score, and says why.
fn encoder_reads(method: &str) -> Result<(), String> {
    if crate::pipeline::FLEXION_METHODS.contains(&method) {
        return Ok(());
    }
    Err(format!(
        "the encoder reads the elbow's flexion, which the `{method}` angle is not: validate `{}` against it",
        crate::pipeline::FLEXION_METHODS.join("` or `")
    ))
}

pub fn validate_folder(
    dir: &Path,
    algorithm: Algorithm,
    method: &str,
    rest_s: f64,
    how: How,
) -> Result<SessionFigures, String> {
    // Refused before the recording is processed, not after.
    encoder_reads(method)?;
    let upper = read_imu_csv(&dir.join("upper.csv"))?;
    let forearm = read_imu_csv(&dir.join("forearm.csv"))?;
    let encoder = read_angle_csv(&dir.join("encoder.csv"))?;
    let run = joint_angles_as(&upper, &forearm, algorithm, method, rest_s, how)?;
    let mut f = analyse(&run.points(), &encoder, algorithm.name(), method, TimeBase::Separate { search_s: 0.5 })?;
    f.method_status = run.status;
    Ok(f)
}

const NO_REPETITION: &str = "the encoder shows no repetition of at least 30° (did the elbow move?): nothing to score";

/// The analysis of joint angles `(t, degrees, trusted)` against the
/// encoder `(t, degrees)`. All samples decide the encoder's lag; only
/// trusted ones count in the figures. Refused, with the reason, when the
/// streams are not on the time base they claim or nothing can be scored.
pub fn analyse(
    imu: &[(f64, f64, bool)],
    encoder: &[(f64, f64)],
    algorithm: &str,
    method: &str,
    time_base: TimeBase,
) -> Result<SessionFigures, String> {
    encoder_reads(method)?;
    // With no movement there is nothing to score, and nothing to measure a
    // lag on (cross-correlating two flat lines finds any lag at all): say
    // that, not that the streams are misaligned.
    if segment(encoder, 30.0, 2.5).is_empty() {
        return Err(NO_REPETITION.into());
    }
    // The lag is measured on the values the method stands by: an untrusted
    // stretch (a board's restart being relearned) is off by degrees, and
    // the cross-correlation would read that as a lag.
    let trusted: Vec<(f64, f64)> = imu.iter().filter(|p| p.2).map(|p| (p.0, p.1)).collect();
    let all_points: Vec<(f64, f64)> =
        if trusted.len() >= 100 { trusted } else { imu.iter().map(|p| (p.0, p.1)).collect() };
    let search = match time_base {
        TimeBase::Shared { max_lag_s } => (max_lag_s * 4.0).max(0.5),
        TimeBase::Separate { search_s } => search_s,
    };
    // `align` gives the shift to add to encoder times: the lag is its negative.
    let offset = align(&all_points, encoder, search);
    let lag = -offset;
    let shift = match time_base {
        TimeBase::Shared { max_lag_s } if lag.abs() > max_lag_s => {
            return Err(format!(
                "the encoder is {:.0} ms {} the joint angle (at most {:.0} ms on one time base): \
                 this session's streams are not aligned, so no figure would mean anything",
                lag.abs() * 1e3,
                if lag > 0.0 { "behind" } else { "ahead of" },
                max_lag_s * 1e3
            ));
        }
        TimeBase::Shared { .. } => 0.0,
        TimeBase::Separate { .. } => offset,
    };
    let shifted: Vec<(f64, f64)> = encoder.iter().map(|&(t, a)| (t + shift, a)).collect();
    let reps = segment(&shifted, 30.0, 2.5);
    if reps.is_empty() {
        return Err(NO_REPETITION.into());
    }
    let (mut total, mut untrusted) = (0usize, 0usize);
    // imu is in time order: a repetition's samples are one slice of it.
    let mut paired = |t0: f64, t1: f64| -> Vec<(f64, f64)> {
        let (i, j) = (imu.partition_point(|s| s.0 < t0), imu.partition_point(|s| s.0 <= t1));
        total += j - i;
        untrusted += imu[i..j].iter().filter(|s| !s.2).count();
        imu[i..j].iter().filter(|s| s.2).filter_map(|&(t, a, _)| interp(&shifted, t).map(|e| (a, e))).collect()
    };
    let per_rep: Vec<Vec<(f64, f64)>> = reps.iter().map(|r| paired(r.start_s, r.end_s)).collect();
    let repetitions: Vec<(Repetition, Option<Figures>)> =
        reps.iter().zip(&per_rep).map(|(r, p)| (*r, figures(p))).collect();
    let nblocks = reps.iter().map(|r| r.block + 1).max().unwrap_or(0);
    let blocks = (0..nblocks)
        .map(|b| {
            let all: Vec<(f64, f64)> =
                reps.iter().zip(&per_rep).filter(|(r, _)| r.block == b).flat_map(|(_, p)| p.iter().copied()).collect();
            figures(&all)
        })
        .collect();
    let all: Vec<(f64, f64)> = per_rep.concat();
    let session = figures(&all).ok_or_else(|| {
        format!(
            "the method trusted none of its {total} samples during the {} repetitions: nothing to score",
            reps.len()
        )
    })?;
    Ok(SessionFigures {
        algorithm: algorithm.into(),
        method: method.into(),
        encoder_lag_s: lag,
        encoder_shifted: shift != 0.0,
        repetitions,
        blocks,
        session,
        untrusted_fraction: if total > 0 { untrusted as f64 / total as f64 } else { 0.0 },
        method_status: serde_json::Value::Null,
    })
}

/// Re-processes a stored session from its raw samples: the boards' own
/// calibration and fusion code on the recorded counts and timestamps (with
/// the recorded algorithm, or `algorithm` instead), then the pipeline from
/// the method state stored at the recording's start. With the recorded
/// algorithm this gives back exactly the angles recorded live.
pub async fn reprocess_session(
    store: &crate::records::store::Store,
    id: i64,
    algorithm: Option<Algorithm>,
) -> Result<Vec<crate::pipeline::JointSample>, String> {
    use crate::pipeline::stream::BoardStream;
    use gonio_firmware::processing::ProcessingSetup;
    let session = store.session(id).await.map_err(|e| e.to_string())?;
    let mut method = method_by_name(&session.method).ok_or_else(|| format!("unknown method `{}`", session.method))?;
    let start = crate::records::setup::ReplayStart::parse(&store.method_state(id).await.map_err(|e| e.to_string())?);
    if !start.method.is_null() && !start.method.as_object().is_some_and(|o| o.is_empty()) {
        method.restore(&start.method)?;
    }
    let setups =
        crate::records::setup::SessionSetup::parse(&session.devices).map_err(|e| format!("session {id}: {e}"))?;
    let mut streams = Vec::new();
    for stream in Stream::BOARDS {
        let recorded =
            setups.board(stream).ok_or_else(|| format!("session {id}: no board set-up stored for {stream}"))?;
        let setup = match algorithm {
            Some(a) => {
                ProcessingSetup::new(recorded.config, recorded.freq_fine, recorded.calibration, a, a.default_params())
            }
            None => recorded,
        };
        let offset = start.heading_offset_rad.of(stream).unwrap_or(0.0);
        let mut board = BoardStream::replay(setup, offset);
        let skip = start.skip_samples.of(stream).unwrap_or(0) as usize;
        let mut out = Vec::new();
        for (k, r) in store.read_stream(id, stream).await.map_err(|e| e.to_string())?.into_iter().enumerate() {
            let crate::records::store::Record::Imu(raw) = r else { continue };
            // The orientation is the replay's own: the board's code again.
            let step = board.push(&raw, [1.0, 0.0, 0.0, 0.0], &setup);
            // The board's filter ran on every sample; the joint pipeline
            // only on those after it started.
            if let (true, Some(b)) = (k >= skip, step.sample) {
                out.push((b, step.heading_uncertain));
            }
        }
        streams.push(out);
    }
    // Both streams in time order, paired as they arrived live.
    let mut pipeline = crate::pipeline::Pipeline::new(method);
    let (upper, forearm) = (&streams[0], &streams[1]);
    let (mut i, mut j) = (0, 0);
    let mut joints = Vec::new();
    while i < upper.len() || j < forearm.len() {
        let take_upper = j >= forearm.len() || (i < upper.len() && upper[i].0.t <= forearm[j].0.t);
        let (sample, uncertain) = if take_upper { upper[i] } else { forearm[j] };
        // As live: a heading carried across a gap is said before the sample.
        if uncertain {
            pipeline.method.heading_uncertain();
        }
        if take_upper {
            pipeline.pairer.push_upper(sample);
            i += 1;
        } else {
            pipeline.pairer.push_forearm(sample);
            j += 1;
        }
        pipeline.step(&mut joints);
    }
    Ok(joints.into_iter().map(|(j, _, _)| j).collect())
}

/// Validates a stored session from its recorded joint angles and encoder,
/// and stores the figures as its results (replacing earlier ones of the
/// same algorithm and method).
pub async fn validate_session(store: &crate::records::store::Store, id: i64) -> Result<SessionFigures, String> {
    let session = store.session(id).await.map_err(|e| e.to_string())?;
    let joint = crate::records::summary::joint_angles(store, id).await.map_err(|e| e.to_string())?;
    let encoder = crate::records::summary::encoder_angles(store, id).await.map_err(|e| e.to_string())?;
    if joint.is_empty() || encoder.is_empty() {
        return Err(format!(
            "session {id} has no {} to validate",
            if joint.is_empty() { "joint angles" } else { "encoder data" }
        ));
    }
    let f = analyse(
        &joint,
        &encoder,
        &session.algorithm,
        &session.method,
        TimeBase::Shared { max_lag_s: MAX_SESSION_LAG_S },
    )?;
    let mut rows = vec![(
        "session".to_string(),
        f.session,
        serde_json::json!({
            "encoder_lag_s": f.encoder_lag_s,
            "samples": f.session.samples,
            "untrusted_fraction": f.untrusted_fraction,
        }),
    )];
    // Blocks and repetitions the method trusted nothing of have no figures
    // and no row (the session's row counts them in its untrusted share).
    for (b, fig) in f.blocks.iter().enumerate() {
        if let Some(fig) = fig {
            rows.push((format!("block-{}", b + 1), *fig, serde_json::json!({})));
        }
    }
    for (k, (r, fig)) in f.repetitions.iter().enumerate() {
        if let Some(fig) = fig {
            rows.push((format!("rep-{}", k + 1), *fig, serde_json::json!(r)));
        }
    }
    store.replace_results(id, &f.algorithm, &f.method, &rows).await.map_err(|e| e.to_string())?;
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, angle_deg: f64, u: f64, trusted: bool) -> JointSample {
        let flags = if trusted { 0 } else { crate::pipeline::joint_flags::UNTRUSTED };
        JointSample { t, angle_deg, euler_deg: [angle_deg, 0.0, 0.0], uncertainty_deg: Some(u), flags }
    }

    /// Before `until_t` the second run's values, moved onto the first's
    /// over the last second; from it on the first's; and nothing where the
    /// two disagree at the join by more than either is uncertain.
    #[test]
    fn hindsight_is_spliced_in_before_the_first_run_knew_as_much() {
        let first: Vec<_> =
            (0..100).map(|k| k as f64 * 0.1).map(|t| at(t, 30.0, if t < 5.0 { 9.0 } else { 1.0 }, t >= 5.0)).collect();
        let second: Vec<_> = (0..100).map(|k| at(k as f64 * 0.1, 29.0, 1.5, true)).collect();
        let mut spliced = first.clone();
        assert!(splice(&mut spliced, &second, 5.0));
        assert_eq!(spliced[50..], first[50..]);
        for j in &spliced[..50] {
            // 29° until a second before the join, then onto 30°.
            let expected = 29.0 + (1.0 - (5.0 - j.t) / SPLICE_S).clamp(0.0, 1.0);
            assert!((j.angle_deg - expected).abs() < 1e-9, "{j:?}");
            assert!(j.trusted() && j.uncertainty_deg.is_some_and(|u| u >= 1.5), "{j:?}");
        }
        let steps = spliced.windows(2).map(|w| (w[1].angle_deg - w[0].angle_deg).abs()).fold(0.0, f64::max);
        assert!(steps <= 0.1 + 1e-9, "{steps}");
        // The second run 5° from the first where the first is ±1°: not taken.
        let apart: Vec<_> = second.iter().map(|j| at(j.t, 35.0, 1.5, true)).collect();
        let mut kept = first.clone();
        assert!(!splice(&mut kept, &apart, 5.0));
        assert_eq!(kept, first);
        // Never as good as hindsight: all of it is the second run's.
        let mut all = first.clone();
        assert!(splice(&mut all, &second, f64::INFINITY));
        assert_eq!(all, second);
    }

    /// (block, start, end) of each synthetic repetition.
    type Truth = Vec<(f64, f64, f64)>;

    /// Known repetitions: 3 blocks of 4 cosine repetitions, rests between.
    fn synthetic() -> (Vec<(f64, f64)>, Truth) {
        let mut sig = Vec::new();
        let mut truth = Vec::new();
        let mut t = 0.0;
        let dt = 0.005;
        let rest = |sig: &mut Vec<(f64, f64)>, t: &mut f64, d: f64| {
            let end = *t + d;
            while *t < end {
                sig.push((*t, 10.0));
                *t += dt;
            }
        };
        rest(&mut sig, &mut t, 5.0);
        for (block, period) in [6.0, 5.0, 2.4].into_iter().enumerate() {
            for _ in 0..4 {
                let start = t;
                while t < start + period {
                    let s = (t - start) / period;
                    sig.push((t, 10.0 + 60.0 * (1.0 - (std::f64::consts::TAU * s).cos())));
                    t += dt;
                }
                truth.push((block as f64, start, start + period));
            }
            rest(&mut sig, &mut t, 5.0);
        }
        (sig, truth)
    }

    #[test]
    fn segmentation_finds_known_repetitions_and_blocks() {
        let (sig, truth) = synthetic();
        let reps = segment(&sig, 30.0, 2.5);
        assert_eq!(reps.len(), truth.len(), "{reps:?}");
        for (r, (b, s, e)) in reps.iter().zip(&truth) {
            assert_eq!(r.block as f64, *b);
            // Boundaries within the 5 %-of-ROM trimming of the true ones.
            assert!(
                (r.start_s - s).abs() < 0.15 * (e - s) && (r.end_s - e).abs() < 0.15 * (e - s),
                "{r:?} vs {s}..{e}"
            );
            assert!((r.rom_deg - 120.0).abs() < 2.0, "{r:?}");
            // Peak velocity of 60·(1 − cos) over period P: 60·2π/P.
            let v = 60.0 * std::f64::consts::TAU / (e - s);
            assert!((r.peak_velocity_dps / v - 1.0).abs() < 0.05, "{} vs {v}", r.peak_velocity_dps);
        }
    }

    #[test]
    fn figures_against_hand_computed_values() {
        assert_eq!(figures(&[]), None, "nothing scored is no score");
        let f = figures(&[(1.0, 0.0), (2.0, 0.0), (3.0, 6.0)]).unwrap();
        // Errors 1, 2, −3: RMSE √(14/3), mean 0, max 3.
        assert!((f.rmse_deg - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!(f.mean_error_deg.abs() < 1e-12);
        assert_eq!(f.max_error_deg, 3.0);
        // Correlation of (1,2,3) with (0,0,6): 6/(√2·√24) = 0.866…
        assert!((f.correlation - 0.866_025_403_784).abs() < 1e-9);
    }

    #[test]
    fn a_session_without_movement_is_refused_as_such_not_as_misaligned() {
        // The encoder and the angle at rest, with a little noise each: any
        // lag fits them equally badly.
        let still: Vec<(f64, f64)> =
            (0..1000).map(|i| (i as f64 / 104.0, 0.3 * ((i * 7919) % 13) as f64 / 13.0)).collect();
        let imu: Vec<(f64, f64, bool)> = still.iter().map(|&(t, a)| (t, a * 0.5, true)).collect();
        let e =
            analyse(&imu, &still, "gonio", "flexion", TimeBase::Shared { max_lag_s: MAX_SESSION_LAG_S }).unwrap_err();
        assert!(e.contains("no repetition") && !e.contains("aligned"), "{e}");
    }

    #[test]
    fn the_encoder_checks_only_the_angles_it_reads() {
        // A session's forearm rotation against the elbow's encoder would be
        // scored as wildly wrong (or, untrusted, as nothing): refuse it, and
        // say which methods can be validated.
        let (sig, _) = synthetic();
        let imu: Vec<(f64, f64, bool)> = sig.iter().map(|&(t, a)| (t, a, false)).collect();
        let e =
            analyse(&imu, &sig, "gonio", "pronation", TimeBase::Shared { max_lag_s: MAX_SESSION_LAG_S }).unwrap_err();
        assert!(e.contains("`pronation`") && e.contains("`total` or `flexion`"), "{e}");
        let imu: Vec<(f64, f64, bool)> = sig.iter().map(|&(t, a)| (t, a, true)).collect();
        for method in crate::pipeline::FLEXION_METHODS {
            let f = analyse(&imu, &sig, "gonio", method, TimeBase::Shared { max_lag_s: MAX_SESSION_LAG_S }).unwrap();
            assert!(f.session.rmse_deg < 1e-9, "{method}: {}", f.session.rmse_deg);
        }
    }

    #[test]
    fn alignment_recovers_a_clock_offset() {
        let (sig, _) = synthetic();
        let enc: Vec<(f64, f64)> = sig.iter().map(|&(t, a)| (t - 0.137, a)).collect();
        let lag = align(&sig, &enc, 0.5);
        assert!((lag - 0.137).abs() <= 0.005, "{lag}");
    }
}
