//! `flexion`: the elbow's anatomical flexion/extension (and pronation/
//! supination), drift-free, whatever the arm's elevation and however the
//! boards sit on the segments.
//!
//! 1. [`axes`]: the flexion axis in each board's frame and the boards'
//!    relative heading, from the hinge constraint over the movements so far
//!    (refitted every second of movement, so it is refined online);
//! 2. [`heading`]: the relative heading drift where the constraint cannot
//!    see it (axis vertical), from the still periods;
//! 3. the angles: anatomical frames built on the axes (upper arm: Z along
//!    the flexion axis; forearm: Y perpendicular to it), the relative
//!    orientation decomposed Z–X′–Y″ as ISB recommends for the elbow (Wu et
//!    al. 2005): flexion (Z), carrying/varus–valgus (X′), pronation (Y″), each
//!    relative to the reference pose, as the encoder is. Flexion is positive
//!    in the direction the elbow moves from the reference (extension).
//!
//! 4. [`carry`]: the flexion angle carried by the gyroscopes about the
//!    fitted axes and anchored to the orientation-based angle as far as the
//!    axis is horizontal, with its uncertainty;
//! 5. [`provisional`]: before the first fit, the rotation from the
//!    reference projected on its own mean axis; it fixes the sign (the
//!    direction of the first movement is positive), which the fit then
//!    takes and never flips;
//! 6. [`wobble`]: the boards' motion on the skin, seen across the axis,
//!    taken as as large about it: it widens the carried angle's
//!    uncertainty while the muscles work;
//! 7. [`settle`]: the boards' filters against their gyroscopes: while a
//!    filter settles (one started in motion), every angle read from the
//!    orientations is as uncertain as it moves beyond them.
//!
//! Every value is in (−180°, 180°]. A value is trusted only when its
//! uncertainty is at most [`MAX_TRUSTED_DEG`] and: before the fit, the
//! provisional angle has seen [`MIN_RANGE_DEG`] of movement (its
//! uncertainty counts the off-axis rotation over the last
//! `PROVISIONAL_MEMORY_S`, the upper arm's own turn, through which an
//! unknown heading leaks in, and the filters' settling); after it, the axis has
//! converged (three stable refits, enough range, the fit's sign agreeing
//! with the angle shown so far) and the carried angle's uncertainty, which
//! includes the disagreement between gyroscopes and orientations, says so.

pub mod axes;
pub mod bias;
pub mod carry;
pub mod heading;
pub mod provisional;
pub mod rejoin;
pub mod settle;
pub mod since;
pub mod wobble;

use nalgebra::Matrix3;

use self::axes::{HingeFit, HingeSums};
use self::bias::RestBias;
use self::carry::Carry;
use self::heading::HeadingDrift;
use self::provisional::Provisional;
use self::rejoin::{Kept, Rejoin};
use self::settle::Settle;
use self::since::SinceReference;
use self::wobble::Wobble;
use super::{joint_flags, mean_q, BoardSample, JointMethod, JointSample, Q, V};

/// A forearm faster than this, rad/s, is a movement sample for the fit.
pub const MOVING_RAD_S: f64 = 0.15;
/// Refit after this much new movement, s (whatever the sample rate);
/// four times as often until the axis has converged, to converge sooner.
const REFIT_S: f64 = 1.0;
/// Old movement fades from the fit with this time constant, s of movement.
const FORGET_S: f64 = 180.0;
/// The prior's weight on the heading (see [`HingeSums::fit`]).
const HEADING_PULL: f64 = 1e-6;
/// Range of flexion the fit must have seen before it is trusted, degrees.
/// More than the skin moves the boards by alone, so that the range is the
/// joint's: at rest between repetitions, soft tissue ×2.5 swung a fresh
/// fit's angle through 8.5° (`joints trace 54`, which at 8°, before
/// `AGREE_CLEAR`, converged on that and was trusted 74° off; with it, right
/// at 8° too: 12° is the margin). Less than an arm swings while walking:
/// 20°, as before, left every swing of under ±10° untrusted for good
/// (walking-tune 80: untrusted 70.2 → 53.2 %, never trusted 41 → 23 with
/// `MIN_GAP` scaled with it; the flexion splits within 0.02° and 0.2
/// points of untrusted share, the real hinge recordings unchanged).
pub const MIN_RANGE_DEG: f64 = 12.0;
/// A refit that moves an axis by less than this is stable, degrees.
const STABLE_DEG: f64 = 3.0;
/// After convergence, a refit moving an axis by more than this means the
/// fit changed (or a board moved on the skin): the carried angle's
/// uncertainty grows by the move.
const JUMP_DEG: f64 = 10.0;
/// Time constant of the hinge's heading tracking, s (with the axis
/// horizontal; longer as it tilts towards the vertical).
const TRACK_S: f64 = 10.0;

/// How fast the heading tracking takes out a heading error, 1/s, where the
/// two axes' horizontal parts multiply to `w` (0 with an axis vertical).
fn tracking_per_s(w: f64) -> f64 {
    w * w / TRACK_S
}
/// The provisional angle's uncertainty is never less than its RMS over
/// about this long, s: a tenth of a second, the least that is evidence. On
/// the holdouts its instantaneous value dipped under [`MAX_TRUSTED_DEG`]
/// for single samples while the skin's wobble held the angle 6–7° off
/// (holdout H `1200019`, trusted at 6.28° RMSE); with this, holdout H
/// 17 → 14 sessions trusted over 2°, C 13 → 11, F 14 → 12, I 11 → 9, tune
/// 21 → 19, each 1.5–3 points more untrusted, 36–38 of 40 trusted within
/// 10 s or 3 repetitions where 40 were (0.25 s: H 10 sessions over 2°, but
/// 34 of 40 in time).
const PROVISIONAL_MEMORY_S: f64 = 0.1;
/// A value is trusted from when its uncertainty (one standard deviation)
/// is at most this, degrees, until it exceeds [`LOSE_TRUST_DEG`]: the gap
/// keeps the flag from flickering with each fast repetition.
pub const MAX_TRUSTED_DEG: f64 = 3.0;
pub const LOSE_TRUST_DEG: f64 = 4.0;
/// The squared horizontal part of the axis above which a newly converged
/// fit's orientation-based angle is taken as the start (cos² 60°).
const START_HORIZONTAL: f64 = 0.25;
/// Seconds of movement after a restart's fit took over during which a
/// jumping refit, or its angle straying from the carried one, withdraws it
/// (see [`rejoin`]). Short: a wrong heading shows within a second or two,
/// while the carried angle of a board that restarted without its gyroscope
/// calibration drifts by up to ~0.5 °/s, and a longer probation withdrew
/// good fits for that drift (a browser test's replug flapped between
/// trusted and untrusted for 20 s).
const REJOIN_PROBATION_S: f64 = 5.0;
/// On probation, how far the fit's angle may stray from the carried one,
/// degrees (the carried angle's drift over the probation included).
const PROBATION_DEG: f64 = 6.0;
/// How far a restart's new fit's heading may be off, degrees: where the
/// board's restart hid movement, the offset the rejoin gives the carried
/// angle is as uncertain as this times the axis' vertical part (the
/// replug sweep's rejoins were up to 39° off in heading).
const REJOIN_HEADING_DEG: f64 = 45.0;
/// The fit's heading information (see [`HingeFit::heading_information`])
/// above which its heading is known: the first fits of a walk, from a
/// quarter second of swing, are below it and their headings anywhere.
const HEADING_KNOWN: f64 = 0.005;
/// Seconds of movement the fit's sign must have agreed with the angle.
const AGREE_S: f64 = 0.5;
/// ... and clearly: by at least this share of what it would be were every
/// sample to agree, for the fit to converge (or disagree as clearly, for it
/// to be turned). Over a rest the angles are the skin's noise and their
/// product's sign is a coin: `joints trace 54`, its fit reset by a refit
/// that moved, converged on the noise of the rest that followed with the
/// wrong sign.
const AGREE_CLEAR: f64 = 0.5;
/// Where the heading is barely observable (an arm swinging about the
/// flexion axis while walking: information 0.001–0.002), a heading that
/// stays put refit after refit is taken all the same: this many refits in a
/// row within [`STEADY_HEADING_DEG`] of the one before ...
const STEADY_REFITS: u32 = 4;
const STEADY_HEADING_DEG: f64 = 3.0;
/// ... with at least this information (a fifth of [`HEADING_KNOWN`]: below
/// it the early fits of a swing wander by tens of degrees and may hold
/// still for a second by chance).
const HEADING_HINTED: f64 = 0.0005;
/// The fit's gap (see [`HingeFit::gap`]) from which it can converge. It
/// grows with the square of the range moved (~0.1 at 90°, ~0.005 at 20°):
/// this is a clean hinge's at [`MIN_RANGE_DEG`], scaled from 0.005 at 20°
/// (0.01, before that, asked for ~28° and left arm swings of 20–28° never
/// converged: walking-tune 80, 33 never trusted → 27). Where the range is
/// small so is what an axis error costs the angle (θ·(1 − cos ε)); what
/// the skin adds across the axis the carried angle's uncertainty counts.
const MIN_GAP: f64 = 0.0018;
/// Before the fit's heading is known, the boards' accelerations give it
/// where they agree this well at it (see
/// [`HingeSums::heading_from_accelerations`]: 0.98–0.997 while walking,
/// 0.3–0.8 on the real hinge moved by hand) ...
const ACCEL_TOGETHER: f64 = 0.95;
/// ... after this much movement, s: the first few samples' accelerations
/// point one way and agree at almost any heading (taken from the first
/// sample, the real hinge cuts that start in motion were 2.49 → 2.72° off
/// over all, the worst 7.45 → 9.70°; from 0.1 s on they are unchanged).
const ACCEL_AFTER_S: f64 = 0.1;
/// A fit whose heading is barely known does not converge this far from
/// the accelerations' (see [`Flexion::heading_disputed`]), degrees: of
/// the walks traced, right fits were 23° (`walking-trace 4`) and 31° (19)
/// from them; at 30° as at 45°, only walk 73 of walking-tune 80 changed.
const DISPUTED_DEG: f64 = 45.0;
/// The headings the data allow (see [`HingeSums::heading_ends`]): the
/// fit's misfit over this long, s of movement, is one independent look at
/// it (soft tissue and a forearm's turn about its own long axis change over
/// seconds) ...
const MISFIT_CORRELATION_S: f64 = 2.0;
/// ... and a heading is allowed as far as this many standard deviations of
/// those looks leave it. On the second simulator's seeds 1–40
/// (`scripts/second_sim.py`, in hindsight): trusted RMSE mean 3.15 →
/// 2.31°, the worst 13.0 → 6.0°, untrusted 4.4 → 14 % (tune 80: 1.54 →
/// 1.48°, 6.6 → 9.9 %; the real hinge recordings unchanged). A draft's
/// twice this gave 1.88° and 41 % untrusted, its half 2.68° and 14 %
/// (docs/accuracy.md#heading-ends).
const HEADING_ENDS_SIGMA: f64 = 1.0;
/// How often the angle is computed at the heading ends, s of samples' time.
const SPREAD_EVERY_S: f64 = 0.05;

#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
struct Reference {
    qu: Q,
    qf: Q,
    /// Heading drift correction at the reference.
    correction: f64,
    /// Set by the therapist (false: the first pose seen, provisionally).
    confirmed: bool,
    /// The reference's relative orientation (upper sensor → forearm
    /// sensor), frozen when the boards' relative heading was lost: it no
    /// longer follows the heading estimate, which starts afresh.
    #[serde(default)]
    frozen: Option<Q>,
    /// A pose from ahead of the stream (a recording re-processed from a
    /// later still moment, or a functional one): the heading correction
    /// at that time is not known when it is set, and follows the current
    /// one until the stream reaches it (then it is the correction there).
    #[serde(default)]
    pending_until: Option<f64>,
    /// How far the zero itself may be off, degrees: 0 for a still pose; for
    /// one taken in movement (a functional reference), what the joint
    /// turned within its window, and the filters' tilt error while the
    /// boards accelerate. Every angle measured from it carries it.
    #[serde(default)]
    zero_u_deg: f64,
}

/// A moving pose's tilt error at best, degrees: each board's filter leans
/// on its accelerometer, which reads the movement's acceleration too.
const MOVING_ZERO_FLOOR_DEG: f64 = 1.0;

/// A restart's fit that took over: when, and what it did to the carried
/// angle (undone if it fails its probation).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
struct Rejoined {
    /// `moving_s` then.
    at: f64,
    offset_deg: f64,
    /// The carried angle's variance before.
    p: f64,
}

#[derive(Default, serde::Serialize, serde::Deserialize)]
pub struct Flexion {
    sums: HingeSums,
    fit: Option<HingeFit>,
    drift: HeadingDrift,
    /// Sensor axes the frames' second axes are built from: chosen once
    /// (the least aligned with the flexion axis), so the frames move
    /// continuously as the axis is refined.
    upper_seed: Option<usize>,
    forearm_seed: Option<usize>,
    reference: Option<Reference>,
    /// Heading drift seen by the hinge constraint in movement, rad: the
    /// instantaneous misalignment of the two boards' axes about the
    /// vertical, low-passed. A constant heading is the fit's δ; this follows
    /// its changes, which a fit of constant δ cannot.
    tracked: f64,
    #[serde(default)]
    since_fit_s: f64,
    stable_fits: u32,
    /// Refits in a row whose heading moved less than [`STEADY_HEADING_DEG`].
    #[serde(default)]
    steady_headings: u32,
    /// The boards' residual gyroscope biases, from the still periods.
    #[serde(default)]
    rest_bias: RestBias,
    /// The angle carried by the gyroscopes (from the first convergence on).
    #[serde(default)]
    carry: Option<Carry>,
    /// The axes (j1, j2) of the last converged fit: what the carried angle
    /// turns about and what a new fit's sense is judged against. They are
    /// the boards' own, so a filter's restart does not change them, while
    /// the fits that follow it, from a few samples, may be anything.
    #[serde(default)]
    carry_axes: Option<(V, V)>,
    #[serde(default)]
    provisional: Provisional,
    /// The provisional angle's last uncertainty, degrees.
    #[serde(default)]
    provisional_u: f64,
    /// Its variance over the last [`PROVISIONAL_MEMORY_S`] (low-passed).
    #[serde(default)]
    provisional_var: f64,
    /// The relative heading the rotation since the reference was last
    /// taken at, rad (see [`Flexion::shown_heading`]): the provisional
    /// angle's axes are expressed at it.
    #[serde(default)]
    shown_delta: f64,
    /// Seconds of movement seen, and when the axis converged.
    moving_s: f64,
    pub converged_after_s: Option<f64>,
    /// ∫θ_fit·θ_shown dt over movement while converging: its sign says
    /// whether the fit's axis points the way the angle shown so far does.
    #[serde(default)]
    agreement: f64,
    #[serde(default)]
    agreement_s: f64,
    /// ∫|θ_fit·θ_shown| dt over the same samples: what `agreement` would be
    /// if every sample agreed.
    #[serde(default)]
    agreement_abs: f64,
    range: Option<(f64, f64)>,
    last_t: Option<f64>,
    /// Whether the last value was trusted (see [`MAX_TRUSTED_DEG`]).
    #[serde(default)]
    was_trusted: bool,
    /// After a restart, until the new fit has converged: what it is
    /// checked against (see [`rejoin`]).
    #[serde(default)]
    rejoin: Rejoin,
    /// Seconds of movement (`moving_s`) when a fit after a restart took over:
    /// for [`REJOIN_PROBATION_S`] after it, a refit that jumps sends it back
    /// to being checked (its heading was not yet what it seemed).
    #[serde(default)]
    rejoined: Option<Rejoined>,
    /// What the data's gaps since the last restart may have hidden, °²
    /// (how far a restart's fit may move the carried angle).
    #[serde(default)]
    hidden_var: f64,
    /// The boards' wobble on the skin about the fitted axes.
    #[serde(default)]
    wobble: Wobble,
    /// The gyroscopes since a still reference, while unbroken by a gap:
    /// where the axis is vertical, what the carried angle starts from.
    #[serde(default)]
    since_reference: Option<SinceReference>,
    /// The filters against the gyroscopes (see [`settle`]).
    #[serde(default)]
    settle: Settle,
    /// What a first pass over the whole recording learnt of the joint,
    /// taken on with the reference (see [`JointMethod::hindsight`]).
    #[serde(default)]
    learnt: Option<Box<Learnt>>,
    /// When a value was first trusted with the axis converged (s, the
    /// samples' time): from then on, what the rest of the recording would
    /// teach the fit changes little (see [`JointMethod::hindsight`]).
    #[serde(default)]
    trusted_converged_at: Option<f64>,
    /// The fits at the ends of the headings the data cannot tell from the
    /// fit's (see [`HingeSums::heading_ends`]), refreshed with each refit.
    #[serde(default)]
    heading_ends: Option<Vec<HingeFit>>,
    /// Seconds of movement in the sums a first pass gave (see
    /// [`JointMethod::hindsight`]): the heading ends count it as evidence.
    #[serde(default)]
    learnt_moving_s: f64,
    /// When the heading spread was last looked at, s.
    #[serde(default)]
    spread_t: Option<f64>,
}

/// What a first pass over a whole recording learnt of the joint: its axes
/// and their sense, not anything of the moment (see
/// [`JointMethod::hindsight`]).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Learnt {
    sums: HingeSums,
    fit: HingeFit,
    seeds: (Option<usize>, Option<usize>),
    carry_axes: Option<(V, V)>,
    stable_fits: u32,
    steady_headings: u32,
    range: Option<(f64, f64)>,
    agreement: (f64, f64, f64),
    /// Seconds of movement in the sums.
    #[serde(default)]
    moving_s: f64,
}

/// A unit vector perpendicular to `axis`, built from sensor axis `seed`.
fn perpendicular(axis: &V, seed: usize) -> V {
    let e = V::ith(seed, 1.0);
    (e - axis * axis.dot(&e)).normalize()
}

fn least_aligned(axis: &V) -> usize {
    (0..3).min_by(|&i, &j| axis[i].abs().total_cmp(&axis[j].abs())).unwrap_or(0)
}

/// The fitted axes of both boards in the earth frame, the forearm's turned
/// by the fitted heading and `correction`: one vector for a rigid hinge.
fn world_axes(fit: &HingeFit, qu: &Q, qf: &Q, correction: f64) -> (V, V) {
    (qu * fit.j1, turn_forearm(fit.delta, qf, correction) * fit.j2)
}

/// The forearm's orientation turned by the heading `delta` and the drift
/// `correction` about the vertical.
fn turn_forearm(delta: f64, qf: &Q, correction: f64) -> Q {
    Q::from_axis_angle(&V::z_axis(), delta + correction) * qf
}

/// An angle in (−180°, 180°].
pub fn wrap_deg(a: f64) -> f64 {
    180.0 - (180.0 - a).rem_euclid(360.0)
}

impl Flexion {
    fn forearm_turned(&self, qf: &Q, correction: f64) -> Q {
        turn_forearm(self.fit.map_or(0.0, |f| f.delta), qf, correction)
    }

    /// The headings the data cannot tell apart from the fit's, as far as
    /// the misfit is evidence: its mean square over [`MISFIT_CORRELATION_S`]
    /// is one independent look, and the ends are [`HEADING_ENDS_SIGMA`] of
    /// them away (a likelihood ratio: the score's loss at a heading, in
    /// shares of the misfit, times the looks).
    fn refresh_heading_ends(&mut self) {
        // The sums' movement: a first pass's (taken on in hindsight) too.
        let looks = ((self.moving_s + self.learnt_moving_s).min(FORGET_S) / MISFIT_CORRELATION_S).max(1.0);
        let share = HEADING_ENDS_SIGMA.powi(2) / looks;
        self.heading_ends = self.fit.map(|fit| self.sums.heading_ends(&fit, share));
    }

    /// How far the angle may be off for the heading alone, degrees: the
    /// largest difference between the angle at the fit's heading and at the
    /// ends of the headings the data allow (see [`HingeSums::heading_ends`]).
    fn heading_spread_deg(&self, a: &[f64; 3], qu: &Q, qf: &Q, correction: f64) -> f64 {
        let Some(ends) = &self.heading_ends else { return 0.0 };
        ends.iter()
            .filter_map(|end| self.angles_with(end, qu, qf, correction))
            // In whichever sense is the fit's: the axes' sense flips the
            // angle's sign, and the sense is what the angle shown fixed.
            .map(|e| wrap_deg(e[0] - a[0]).abs().min(wrap_deg(e[0] + a[0]).abs()))
            .fold(0.0, f64::max)
    }

    /// ISB Z–X′–Y″ angles (degrees) of the relative orientation, absolute
    /// (not yet relative to the reference).
    fn isb(&self, fit: &HingeFit, qu: &Q, qf_turned: &Q) -> [f64; 3] {
        self.isb_rel(fit, &(qu.inverse() * qf_turned))
    }

    fn isb_rel(&self, fit: &HingeFit, relative: &Q) -> [f64; 3] {
        let (j1, j2) = (fit.j1, fit.j2);
        let x_u = perpendicular(&j1, self.upper_seed.unwrap_or(0));
        let upper = Matrix3::from_columns(&[x_u, j1.cross(&x_u), j1]);
        let y_f = perpendicular(&j2, self.forearm_seed.unwrap_or(0));
        let forearm = Matrix3::from_columns(&[y_f.cross(&j2), y_f, j2]);
        let rel = relative.to_rotation_matrix().into_inner();
        let r = upper.transpose() * rel * forearm;
        // R = Rz(a)·Rx(b)·Ry(c): R01 = −sa·cb, R11 = ca·cb, R21 = sb,
        // R20 = −cb·sc, R22 = cb·cc.
        let a = (-r[(0, 1)]).atan2(r[(1, 1)]);
        let b = r[(2, 1)].clamp(-1.0, 1.0).asin();
        let c = (-r[(2, 0)]).atan2(r[(2, 2)]);
        [a.to_degrees(), b.to_degrees(), c.to_degrees()]
    }

    /// The angles relative to the reference, if there is a fit.
    fn angles(&self, qu: &Q, qf: &Q, correction: f64) -> Option<[f64; 3]> {
        self.angles_with(self.fit.as_ref()?, qu, qf, correction)
    }

    /// The same, on `fit`'s axes and heading.
    fn angles_with(&self, fit: &HingeFit, qu: &Q, qf: &Q, correction: f64) -> Option<[f64; 3]> {
        let r = self.reference.as_ref()?;
        let now = self.isb(fit, qu, &turn_forearm(fit.delta, qf, correction));
        let at_ref = match &r.frozen {
            Some(rel) => self.isb_rel(fit, rel),
            None => self.isb(fit, &r.qu, &turn_forearm(fit.delta, &r.qf, r.correction)),
        };
        Some([0, 1, 2].map(|i| wrap_deg(now[i] - at_ref[i])))
    }

    /// One step of the heading tracking: the angle about the vertical that
    /// would bring the forearm's axis onto the upper arm's, weighted by how
    /// horizontal both are (a vertical axis says nothing about heading).
    fn track(&mut self, fit: &HingeFit, qu: &Q, qf: &Q, correction: f64, dt: f64) {
        let (a, b) = world_axes(fit, qu, qf, correction + self.tracked);
        let (ah, bh) = (V::new(a.x, a.y, 0.0), V::new(b.x, b.y, 0.0));
        let w = ah.norm() * bh.norm();
        if w < 1e-6 {
            return;
        }
        let mismatch = bh.cross(&ah).z.atan2(bh.dot(&ah));
        self.tracked += dt * tracking_per_s(w) * mismatch;
    }

    /// The hinge's rate from the gyroscopes about axes (j1, j2), °/s.
    fn rate_dps(&self, axes: (V, V), u: &BoardSample, f: &BoardSample) -> f64 {
        carry::about_axes_deg(axes, &u.gyro, &f.gyro, &self.rest_bias.bias)
    }

    fn refit(&mut self) {
        let prior = self.fit.map_or(0.0, |f| f.delta);
        let Some(mut new) = self.sums.fit(prior, HEADING_PULL) else { return };
        let mut withdraw = false;
        match self.fit {
            Some(old) => {
                // A singular pair's sign is arbitrary: keep the old one,
                // judged on both axes together.
                let (s1, s2) = self.carry_axes.unwrap_or((old.j1, old.j2));
                if new.j1.dot(&s1) + new.j2.dot(&s2) < 0.0 {
                    new.j1 = -new.j1;
                    new.j2 = -new.j2;
                }
                // (A refit whose two axes disagree in sense with the old ones
                // is taken as well: with the upper arm still, the upper
                // axis's sense and the heading trade half a turn, and
                // refusing such refits kept an early, worse fit — 7° off in
                // one subject of the project's own cohort. The check after
                // each refit, that the fit says what the angle shown says,
                // keeps the sense.)
                let angle = |a: &V, b: &V| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
                if wrap_deg((new.delta - old.delta).to_degrees()).abs() < STEADY_HEADING_DEG {
                    self.steady_headings = self.steady_headings.saturating_add(1);
                } else {
                    self.steady_headings = 0;
                }
                let moved = angle(&new.j1, &old.j1).max(angle(&new.j2, &old.j2));
                // Once converged, soft tissue moves the refits by a degree or
                // two: only a jump (a strap slipped) starts convergence again.
                let limit = if self.converged_after_s.is_some() { JUMP_DEG } else { STABLE_DEG };
                let on_probation = self.on_probation();
                if moved < limit {
                    self.stable_fits += 1;
                } else if on_probation && self.converged_after_s.is_some() {
                    // A fit that took over after a restart moves: it was not
                    // settled.
                    withdraw = true;
                } else if let Some(c) = self.carry.as_mut().filter(|_| self.converged_after_s.is_some()) {
                    // The axis moved after convergence (more data refining
                    // an early fit, or a strap that slipped): the sign is
                    // kept (above), and the carried angle is made as
                    // uncertain as the move, so the orientations re-anchor
                    // it where they can and the value is untrusted until
                    // the two agree again.
                    self.stable_fits = 0;
                    c.p += moved * moved;
                } else {
                    // A different axis: what was seen about the old one (its
                    // range, the sign of its angles) says nothing now.
                    self.stable_fits = 0;
                    self.converged_after_s = None;
                    self.agreement = 0.0;
                    self.agreement_s = 0.0;
                    self.agreement_abs = 0.0;
                    self.range = None;
                }
            }
            None => {
                self.upper_seed = Some(least_aligned(&new.j1));
                self.forearm_seed = Some(least_aligned(&new.j2));
            }
        }
        // The axes the gyroscopes carry the angle about follow the fit once
        // it has converged — but not a restart's fit on probation: the old
        // ones are the boards' own and still right.
        if self.converged_after_s.is_some() && !self.on_probation() {
            self.carry_axes = Some((new.j1, new.j2));
        }
        self.fit = Some(new);
        // Only a carried angle uses them: before, the next one needing
        // them finds them afresh (four refits a second while converging).
        if self.carry.is_some() {
            self.refresh_heading_ends();
        } else {
            self.heading_ends = None;
        }
        if withdraw {
            self.withdraw_rejoin();
        }
    }

    /// A restart's fit failed its probation: the carried angle is given back
    /// what the fit had moved it by, goes on untrusted, and the next fit is
    /// checked against it afresh.
    fn withdraw_rejoin(&mut self) {
        if let (Some(r), Some(c)) = (self.rejoined.take(), self.carry.as_mut()) {
            c.theta = wrap_deg(c.theta - r.offset_deg);
            c.p = c.p.max(r.p);
        }
        self.stable_fits = 0;
        self.converged_after_s = None;
        self.was_trusted = false;
    }

    fn flip(&mut self) {
        if let Some(f) = &mut self.fit {
            f.j1 = -f.j1;
            f.j2 = -f.j2;
        }
        self.agreement = -self.agreement;
        self.range = self.range.map(|(lo, hi)| (-hi, -lo));
    }

    /// Whether a fit that took over after a restart is still on probation.
    fn on_probation(&self) -> bool {
        self.rejoined.is_some_and(|r| self.moving_s - r.at < REJOIN_PROBATION_S)
    }

    /// Whether the axis fit can be relied on (its sign included).
    fn converged(&self) -> bool {
        let Some(fit) = &self.fit else { return false };
        if self.converged_after_s.is_some() {
            return true;
        }
        self.reference.is_some_and(|r| r.confirmed)
            && fit.gap >= MIN_GAP
            && self.stable_fits >= 3
            && self.agreement_s >= AGREE_S
            && self.agreement > AGREE_CLEAR * self.agreement_abs
            && self.range.is_some_and(|(lo, hi)| hi - lo >= MIN_RANGE_DEG)
            && !self.heading_disputed(fit)
    }

    /// Whether the fit's heading, barely known, is more than
    /// [`DISPUTED_DEG`] from the one the boards' accelerations agree at:
    /// two independent measures of the heading that disagree, so the fit's
    /// angle may count the shoulder's swing (`joints walking-trace 73`
    /// converged on a heading 61° from theirs, trusted at 8.2° RMSE, until a
    /// refit at theirs turned the angle's sign).
    fn heading_disputed(&self, fit: &HingeFit) -> bool {
        fit.heading_information <= HEADING_KNOWN
            && self
                .heading_from_accelerations()
                .is_some_and(|delta| wrap_deg((delta - fit.delta).to_degrees()).abs() > DISPUTED_DEG)
    }

    /// The heading the boards' accelerations agree at, where they agree
    /// well ([`ACCEL_TOGETHER`]) over more than the first instants
    /// ([`ACCEL_AFTER_S`]).
    fn heading_from_accelerations(&self) -> Option<f64> {
        self.sums
            .heading_from_accelerations()
            .filter(|&(_, together)| together >= ACCEL_TOGETHER && self.moving_s >= ACCEL_AFTER_S)
            .map(|(delta, _)| delta)
    }

    fn trusted(&self) -> bool {
        let limit = if self.was_trusted { LOSE_TRUST_DEG } else { MAX_TRUSTED_DEG };
        let confirmed = self.reference.is_some_and(|r| r.confirmed);
        if self.converged_after_s.is_none() {
            // Before the first fit: the projection, once it has seen the
            // range a fit needs and says it is close (little off-axis
            // rotation, the upper arm nearly where it was). Not after a
            // board's restart (a carried angle exists): the projection is
            // measured from a reference whose heading the restart lost, and
            // only the re-converged fit re-earns trust.
            return self.carry.is_none()
                && confirmed
                && self.provisional.axis().is_some()
                && self.provisional.range_deg() >= MIN_RANGE_DEG
                && self.provisional_u <= limit;
        }
        // A restart's fit that moved the carried angle by more than its own
        // error could (the joint moved while the board was away) is not
        // trusted until its probation is served: its offset is only as
        // right as its heading, and a sweep of replugs over a simulated
        // session (`joints replug`) had it trusted 35° off for a second
        // before the probation withdrew it.
        let guessed =
            self.on_probation() && self.rejoined.is_some_and(|r| r.offset_deg.abs() > rejoin::MAX_OFFSET_NO_GAP_DEG);
        self.converged() && confirmed && !guessed && self.carry.is_some_and(|c| c.uncertainty_deg() <= limit)
    }

    /// The pose of `pairs` as the angle's zero; a still one also measures
    /// the heading drift rate, unless one is known already.
    fn take_reference(&mut self, pairs: &[(BoardSample, BoardSample)], still: bool) -> Result<f64, String> {
        let qu = mean_q(pairs.iter().map(|p| p.0.q)).ok_or("no samples from both boards")?;
        let qf = mean_q(pairs.iter().map(|p| p.1.q)).ok_or("no samples from both boards")?;
        // The reference period is a long still period: the best measure of
        // the drift rate there is.
        if still && self.drift.rate.is_none() {
            let mut d = HeadingDrift::default();
            for (u, f) in pairs {
                d.update(u.t, &u.q, &f.q, true);
            }
            if let Some((u, f)) = pairs.last() {
                d.update(u.t, &u.q, &f.q, false);
            }
            self.drift.adopt(&d);
        }
        let middle = pairs[pairs.len() / 2].1.t;
        let pending_until = self.last_t.is_none_or(|t| t < middle).then_some(middle);
        let zero_u_deg = if still {
            0.0
        } else {
            // The joint's spread about its mean pose in the window.
            let rel = qu.inverse() * qf;
            let n = pairs.len() as f64;
            let ms =
                pairs.iter().map(|(u, f)| (u.q.inverse() * f.q).angle_to(&rel).to_degrees().powi(2)).sum::<f64>() / n;
            ms.sqrt().hypot(MOVING_ZERO_FLOOR_DEG)
        };
        self.reference = Some(Reference {
            qu,
            qf,
            correction: self.drift.correction + self.tracked,
            confirmed: true,
            frozen: None,
            pending_until,
            zero_u_deg,
        });
        // Only a still pose is 0° at an instant the gyroscopes can start from.
        self.since_reference = still.then(|| SinceReference::from_window(pairs, middle, self.last_t)).flatten();
        self.agreement = 0.0;
        self.agreement_s = 0.0;
        self.agreement_abs = 0.0;
        self.range = None;
        // The reference pose is 0° from now on; a converged fit keeps its
        // sign (it was fixed before anything was trusted).
        let sense = self.fit.filter(|_| self.converged_after_s.is_some()).map(|f| self.at_shown_heading(f.j1, f.delta));
        self.provisional.restart(sense);
        if let Some(c) = &mut self.carry {
            *c = Carry::with_bias(0.0, carry::FLOOR_DEG, zero_u_deg);
        }
        if let Some(l) = self.learnt.take() {
            self.take_learnt(*l);
        }
        Ok(0.0)
    }

    /// A first pass's axes, their sense and what they were judged on: the
    /// fit has converged by the first sample it is given (see
    /// [`JointMethod::hindsight`]).
    fn take_learnt(&mut self, l: Learnt) {
        self.sums = l.sums;
        self.fit = Some(l.fit);
        (self.upper_seed, self.forearm_seed) = l.seeds;
        self.carry_axes = l.carry_axes;
        self.stable_fits = l.stable_fits;
        self.steady_headings = l.steady_headings;
        self.range = l.range;
        (self.agreement, self.agreement_s, self.agreement_abs) = l.agreement;
        self.learnt_moving_s = l.moving_s;
        self.refresh_heading_ends();
    }

    /// The relative heading the rotation since the reference is taken at
    /// (besides the heading correction): none until the fit's heading is
    /// known ([`HEADING_KNOWN`]) and its axes agree with the fit before,
    /// then the fitted heading δ: with the boards' relative heading wrong, the upper
    /// arm's own turn leaks into the relative one (an arm swinging ±14° at
    /// the shoulder while walking added up to ±12° to a ±5° elbow swing;
    /// walking-tune 80's mean RMSE 15.2 → 9.8° with δ and the sense taken
    /// from the fit). A δ barely known does harm: taken from the second
    /// stable fit on whatever its information, it raised the tuning
    /// cohort's mean RMSE 1.7 → 7.4° (worst 106°); taken always, it left
    /// the live exercise test's repetitions uncounted; taken from a fit
    /// that agreed with none before, it was half a turn out for the first
    /// second of the real hinge cut in motion (`hinge_1D_02` from 25 s,
    /// untrusted but 14° RMSE over the cut, 1.2° without). Where the
    /// heading stays barely observable for good (an arm swinging about the
    /// flexion axis while walking), left at 0 it was 166° out for a whole
    /// walk, the angle swinging ±27° about a ±8° elbow swing (`joints
    /// walking-trace 12`): there, until the fit's heading is known, the
    /// boards' accelerations say it where they agree ([`ACCEL_TOGETHER`]),
    /// and else a fit's heading that holds still over [`STEADY_REFITS`]
    /// refits is taken (walking-tune 80's mean RMSE over all 7.9 → 3.6°).
    fn shown_heading(&self) -> f64 {
        let known = |f: &&HingeFit| self.stable_fits >= 1 && f.heading_information > HEADING_KNOWN;
        if let Some(f) = self.fit.as_ref().filter(known) {
            return f.delta;
        }
        if let Some(delta) = self.heading_from_accelerations() {
            return delta;
        }
        self.fit
            .filter(|f| self.steady_headings >= STEADY_REFITS && f.heading_information > HEADING_HINTED)
            .map_or(0.0, |f| f.delta)
    }

    /// The heading the provisional angle is measured at becomes `delta`:
    /// its axes turn with it. With the boards' heading turned by Δ, the
    /// rotation since the reference is the same rotation about an axis
    /// turned by Δ about the vertical (as far as the upper arm is where it
    /// was then); the projection on the old axis is not. A fit's heading
    /// first taken 112° from the one before, mid-repetition, turned the
    /// projection's axis by as much: the angle flipped sign and, the sense
    /// check agreeing with it, stayed flipped, trusted 64° from the
    /// encoder (`joints --soft-tissue 0 trace 1200033`).
    fn turn_shown_heading(&mut self, delta: f64) {
        let change = wrap_deg((delta - self.shown_delta).to_degrees()).to_radians();
        self.shown_delta = delta;
        if change == 0.0 {
            return;
        }
        let turn = self.heading_turn(change);
        self.provisional.turn(&turn);
    }

    /// What turning the boards' relative heading by `angle` does to the
    /// rotation since the reference: a turn about the vertical, in the
    /// upper board's frame at the reference.
    fn heading_turn(&self, angle: f64) -> Q {
        self.reference.map_or_else(Q::identity, |r| r.qu.inverse() * Q::from_axis_angle(&V::z_axis(), angle) * r.qu)
    }

    /// `axis`, a fit's (at the fit's heading), expressed where the
    /// provisional angle is: at the shown heading.
    fn at_shown_heading(&self, axis: V, fit_delta: f64) -> V {
        self.heading_turn(self.shown_delta - fit_delta) * axis
    }

    /// The rotation from the reference pose to now, upper sensor frame,
    /// with the heading correction, at the shown heading.
    fn since_reference(&self, u: &BoardSample, f: &BoardSample, correction: f64) -> Q {
        let r = self.reference.expect("set before");
        let delta = self.shown_delta;
        let turn = |c: f64| Q::from_axis_angle(&V::z_axis(), c + delta);
        let now = u.q.inverse() * turn(correction) * f.q;
        let then = r.qu.inverse() * turn(r.correction) * r.qf;
        let d = now * then.inverse();
        if d.scalar() < 0.0 {
            Q::new_unchecked(-d.into_inner())
        } else {
            d
        }
    }

    /// The axis estimate so far (for status displays and reports).
    pub fn fit(&self) -> Option<&HingeFit> {
        self.fit.as_ref()
    }
}

impl JointMethod for Flexion {
    fn name(&self) -> &'static str {
        "flexion"
    }

    fn set_reference(&mut self, pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String> {
        let pairs = super::reference::still_part(pairs)?;
        self.take_reference(pairs, true)
    }

    /// The mean pose of a moving window is as good a zero as a still one:
    /// the fit, the sign and the heading are all learnt from the movement,
    /// not from the reference. Only the drift rate a still period measures
    /// is not there to take.
    fn set_moving_reference(&mut self, pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String> {
        self.take_reference(pairs, false)
    }

    fn update(&mut self, u: &BoardSample, f: &BoardSample) -> JointSample {
        let t = f.t;
        let gap = self.last_t.map_or(0.0, |l| t - l);
        let dt = gap.clamp(0.0, 0.1);
        self.last_t = Some(t);
        if let Some(c) = self.carry.as_mut().filter(|_| gap > 0.1) {
            // No gyroscope sample for a while: the joint may have moved
            // at up to a fast repetition's speed meanwhile.
            let hidden = (100.0 * (gap - 0.1)).powi(2);
            c.p += hidden;
            self.hidden_var += hidden;
        }
        if gap > 0.1 {
            // A gap hides what the joint did: the sum no longer starts at 0°.
            self.since_reference = None;
            self.settle.restart();
        }
        if self.reference.is_some_and(|r| r.pending_until.is_none()) {
            if let Some(s) = &mut self.since_reference {
                s.add(&u.gyro, &f.gyro, dt);
            }
        }
        let still = u.gyro.norm() < super::total::STILL_GYRO_RAD_S && f.gyro.norm() < super::total::STILL_GYRO_RAD_S;
        let moving = f.gyro.norm() > MOVING_RAD_S;
        let correction = self.drift.update(t, &u.q, &f.q, still);
        self.rest_bias.update(u, f, still);
        let settle_deg = self.settle.update(u, f, &self.rest_bias.bias, dt);
        if let Some(fit) = self.fit {
            self.track(&fit, &u.q, &f.q, correction, dt);
        }
        let correction = correction + self.tracked;
        let wobble = self.fit.map_or(0.0, |fit| {
            let (a, b) = world_axes(&fit, &u.q, &f.q, correction);
            self.wobble.update(&a, &b, dt)
        });
        if self.reference.is_none() {
            self.reference = Some(Reference {
                qu: u.q,
                qf: f.q,
                correction,
                confirmed: false,
                frozen: None,
                pending_until: None,
                zero_u_deg: 0.0,
            });
        }
        if let Some(r) = self.reference.as_mut().filter(|r| r.pending_until.is_some()) {
            r.correction = correction;
            if r.pending_until.is_some_and(|at| t >= at) {
                r.pending_until = None;
            }
        }
        let mut refitted = false;
        if moving {
            let qf = Q::from_axis_angle(&V::z_axis(), correction) * f.q;
            self.sums.add(&u.q, &qf, (&u.accel, &f.accel), (-dt / FORGET_S).exp());
            self.moving_s += dt;
            self.since_fit_s += dt;
            let every = if self.converged_after_s.is_some() { REFIT_S } else { REFIT_S / 4.0 };
            if self.since_fit_s >= every {
                self.since_fit_s = 0.0;
                self.refit();
                self.wobble.refitted();
                refitted = true;
            }
        }
        let confirmed = self.reference.is_some_and(|r| r.confirmed);
        let mut flags = if still { joint_flags::STILL } else { 0 };
        if confirmed {
            flags |= joint_flags::REFERENCED;
        }
        let upper_turn = self.reference.map_or(0.0, |r| (r.qu.inverse() * u.q).angle().to_degrees());
        let zero_u = self.reference.map_or(0.0, |r| r.zero_u_deg);
        self.turn_shown_heading(self.shown_heading());
        let d = self.since_reference(u, f, correction);
        if let Some(fit) =
            self.fit.filter(|_| moving && confirmed && self.stable_fits >= 2 && self.provisional.axis().is_none())
        {
            // A joint that never turns SIGN_DEG from the reference (an arm
            // swinging while walking) would be shown unsigned for good: once
            // it has turned SENSE_DEG about the fitted axis, the way it went
            // is positive, and the projection is on that axis.
            let axis = self.at_shown_heading(fit.j1, fit.delta);
            let along = crate::pipeline::twist_about(&d, &axis).to_degrees();
            if along.abs() >= provisional::SENSE_DEG {
                self.provisional.restart(Some(axis * along.signum()));
            }
        }
        let provisional = self.provisional.update(&d, moving, upper_turn);
        // A filter settling moves the relative orientation the projection
        // is read from (see [`settle`]).
        let provisional = (provisional.0, provisional.1.hypot(zero_u).hypot(settle_deg));
        // One sample's uncertainty is one look at the off-axis rotation; the
        // skin's wobble about the axis, which it stands for, is not seen,
        // and where the wobble passes through the axis for an instant the
        // off-axis part is small while the error is not: the uncertainty is
        // what the last [`PROVISIONAL_MEMORY_S`] said, not less.
        let a = (dt / PROVISIONAL_MEMORY_S).min(1.0);
        self.provisional_var += a * (provisional.1.powi(2) - self.provisional_var);
        let provisional = (provisional.0, provisional.1.max(self.provisional_var.sqrt()));
        self.provisional_u = provisional.1;
        // The gyroscopes carry the angle once an axis has been trusted.
        if let Some(axes) = self.carry_axes.or(self.fit.map(|f| (f.j1, f.j2))) {
            let rate = self.rate_dps(axes, u, f);
            if let Some(c) = &mut self.carry {
                let walk = carry::BiasWalk {
                    since_s: self.rest_bias.since_measured(t),
                    // The upper axis' squared horizontal part for `w`:
                    // the fitted axes agree in the world when converged.
                    track_per_s: tracking_per_s(c.horizontal),
                };
                c.predict(rate, dt, walk);
            }
        }
        let mut angles = self.angles(&u.q, &f.q, correction);
        // A refit's singular pair has an arbitrary sign, and a new fit can
        // differ from the old by more than its axes' dot products show (a
        // heading half a turn away flips the forearm's axis): the new fit
        // must say what the angle shown says, wherever that is clear.
        let shown = self.carry.map_or(provisional.0, |c| c.theta);
        if refitted && shown.abs() >= provisional::SIGN_DEG && angles.is_some_and(|a| a[0] * shown < 0.0) {
            self.flip();
            angles = self.angles(&u.q, &f.q, correction);
        }
        if let Some(a) = angles.filter(|_| moving && confirmed && self.converged_after_s.is_none()) {
            // Does the fit's axis point the way the angle shown so far does?
            self.agreement += a[0] * shown * dt;
            self.agreement_abs += (a[0] * shown).abs() * dt;
            self.agreement_s += dt;
            if self.agreement < -AGREE_CLEAR * self.agreement_abs && self.agreement_s >= AGREE_S {
                self.flip();
                angles = self.angles(&u.q, &f.q, correction);
            }
        }
        if let Some(a) = angles.filter(|_| moving && confirmed) {
            let (lo, hi) = self.range.unwrap_or((a[0], a[0]));
            self.range = Some((lo.min(a[0]), hi.max(a[0])));
        }
        // After a restart (an angle is carried, the fit is new): the recent
        // movement, to check a candidate fit on.
        match (&self.carry, self.converged_after_s) {
            (Some(c), None) => {
                self.rejoin.keep(Kept { t, qu: u.q, qf: f.q, correction, carried: c.theta });
            }
            _ => self.rejoin.clear(),
        }
        let mut rejoined = None;
        if self.converged_after_s.is_none() && self.carry.is_some() && self.converged() {
            // A fit converging after a restart takes over only if its
            // angles are the carried ones plus a constant (what the
            // joint did while the board was away, at most what the gaps
            // allow); else it is not ready.
            let verdict = self.rejoin.judge(|qu, qf, corr| self.angles(qu, qf, corr).map(|a| a[0]));
            // As far as the gaps since the restart may have moved the
            // joint unseen (with none, the carried angle is right and an
            // offset is the fit's own error).
            let bound = 3.0 * self.hidden_var.sqrt() + rejoin::MAX_OFFSET_NO_GAP_DEG;
            match verdict.filter(|v| v.accepts(bound)) {
                Some(v) => rejoined = Some(v),
                None => self.stable_fits = 0,
            }
        }
        if self.converged_after_s.is_none() && self.converged() {
            self.converged_after_s = Some(self.moving_s);
            if rejoined.is_none() {
                self.carry_axes = self.fit.map(|f| (f.j1, f.j2));
            }
            let measured = angles.map_or(provisional.0, |a| a[0]);
            // Where the axis is horizontal enough for the orientations to
            // know the angle, and nothing was trusted yet, start from the
            // fit's value (the one step between consecutive values, at the
            // moment the flag changes); elsewhere, and after a trusted
            // provisional value (which must not jump), from the value
            // shown, as uncertain as it is far from the fit's, for the pull
            // to close what it can.
            let from = self.carry.map_or(provisional.0, |c| c.theta);
            let axis = self.fit.map(|fit| u.q * fit.j1).unwrap_or_else(V::z);
            let horizontal = axis.x * axis.x + axis.y * axis.y;
            // Read only where the orientations cannot pull (see below).
            let since = (self.since_reference.filter(|_| horizontal < START_HORIZONTAL))
                .zip(self.fit)
                .map(|(s, fit)| s.angle_deg((fit.j1, fit.j2), &self.rest_bias.bias));
            self.rejoined =
                rejoined.zip(self.carry).map(|(v, c)| Rejoined { at: self.moving_s, offset_deg: v.offset_deg, p: c.p });
            self.carry = Some(if let Some(v) = rejoined {
                // The carried angle, moved by what the gap missed: as
                // certain as the fit and the carried angle agree — and,
                // where the gap hid movement, as the new fit's heading:
                // a heading error moves flexion about an axis by the
                // axis' vertical part, which the check above cannot see
                // (fit − carried stays constant). A replug sweep
                // (`joints replug`) found rejoins 10–35° off, trusted, with
                // the axis 0.8–0.95 vertical, and none with it horizontal.
                let heading_deg = (REJOIN_HEADING_DEG * axis.z.abs()).min(self.hidden_var.sqrt());
                Carry::with_bias(from + v.offset_deg, v.spread_deg.max(2.0), heading_deg)
            } else if horizontal >= START_HORIZONTAL && !self.was_trusted {
                Carry::new(measured, settle_deg.max(2.0))
            } else if let Some((gyro, gyro_u)) = since {
                // The axis too vertical for the orientations to pull: what
                // the start gets wrong stays, and the gyroscopes since the
                // reference say how much (see [`since`]). A trusted value
                // must not jump, so it stays, as uncertain as it is far
                // from theirs; else the start is theirs.
                if self.was_trusted {
                    Carry::new(from, wrap_deg(gyro - from).hypot(gyro_u).max(2.0))
                } else {
                    Carry::new(gyro, gyro_u.max(2.0))
                }
            } else {
                Carry::new(from, wrap_deg(measured - from).abs().max(provisional.1).max(2.0))
            });
            if let Some(c) = self.carry.as_mut().filter(|_| zero_u > 0.0) {
                // Measured from a zero that is itself uncertain, for good.
                c.bias_deg = c.bias_deg.hypot(zero_u);
                c.p = c.p.max(c.bias_deg * c.bias_deg);
            }
        }
        let on_probation = self.on_probation();
        // The spread follows the pose slowly: looked at every
        // SPREAD_EVERY_S, and after each refit (a dozen angles a sample
        // would cost more than the rest of the method).
        let due = refitted || self.spread_t.is_none_or(|t0| !(0.0..SPREAD_EVERY_S).contains(&(t - t0)));
        let spread = match angles {
            Some(a) if self.carry.is_some() && due => {
                if self.heading_ends.is_none() {
                    self.refresh_heading_ends();
                }
                self.spread_t = Some(t);
                Some(self.heading_spread_deg(&a, &u.q, &f.q, correction))
            }
            _ => None,
        };
        let mut withdraw = false;
        let (mut angle, mut uncertainty) = match (self.fit, self.carry.as_mut(), angles) {
            (Some(fit), Some(c), Some(a)) => {
                if self.converged_after_s.is_some() && on_probation {
                    // A fit that took over after a restart is on probation:
                    // the gyroscopes carry the angle alone, and the fit must
                    // keep saying the same; where it does not, its heading
                    // was not what it seemed, and it is checked afresh.
                    withdraw = wrap_deg(a[0] - c.theta).abs() > PROBATION_DEG;
                } else if self.converged_after_s.is_some() {
                    let axis = u.q * fit.j1;
                    c.settle_deg = settle_deg;
                    c.correct(a[0], axis.x * axis.x + axis.y * axis.y, dt);
                }
                c.wobble = wobble;
                if let Some(s) = spread {
                    c.heading_spread_deg = s;
                }
                (c.theta, c.uncertainty_deg())
            }
            (_, Some(c), _) => (c.theta, c.uncertainty_deg()),
            _ => provisional,
        };
        if withdraw {
            self.withdraw_rejoin();
            if let Some(c) = self.carry {
                (angle, uncertainty) = (c.theta, c.uncertainty_deg());
            }
        }
        self.was_trusted = self.trusted();
        if self.was_trusted && self.converged_after_s.is_some() && self.trusted_converged_at.is_none() {
            self.trusted_converged_at = Some(t);
        }
        if !self.was_trusted {
            flags |= joint_flags::UNTRUSTED;
        }
        if self.drift.rate.is_some() || self.fit.is_some_and(|f| f.heading_information > HEADING_KNOWN) {
            flags |= joint_flags::DEDRIFTED;
        }
        let mut euler = angles.unwrap_or([0.0; 3]);
        euler[0] = angle;
        JointSample { t, angle_deg: angle, euler_deg: euler, uncertainty_deg: Some(uncertainty), flags }
    }

    fn reference_deg(&self) -> Option<f64> {
        self.reference.filter(|r| r.confirmed).map(|_| 0.0)
    }

    /// Once a whole recording has been through: the axes it converged on,
    /// their sense and the sums they came from, in a method that starts
    /// afresh otherwise. Not after a board's restart (the axes before it
    /// and after it are fits of different headings), nor where the fit
    /// never converged.
    fn hindsight(&self) -> Option<super::Hindsight> {
        let restarted = self.reference.is_none_or(|r| r.frozen.is_some());
        let fit = self.fit.filter(|_| self.converged_after_s.is_some() && !restarted)?;
        let learnt = Learnt {
            sums: self.sums.clone(),
            fit,
            seeds: (self.upper_seed, self.forearm_seed),
            carry_axes: self.carry_axes,
            stable_fits: self.stable_fits.max(3),
            steady_headings: self.steady_headings,
            range: self.range,
            agreement: (self.agreement, self.agreement_s, self.agreement_abs),
            moving_s: self.moving_s + self.learnt_moving_s,
        };
        Some(super::Hindsight {
            method: Box::new(Flexion { learnt: Some(Box::new(learnt)), ..Flexion::default() }),
            until_t: self.trusted_converged_at.unwrap_or(f64::INFINITY),
        })
    }

    fn begin_recording(&mut self) {}

    /// The data before the restart and after it may disagree on the
    /// boards' relative heading: fit afresh (the last axes seed the frames)
    /// and say so until the new fit has converged.
    fn heading_uncertain(&mut self) {
        let frozen =
            self.reference.map(|r| r.frozen.unwrap_or(r.qu.inverse() * self.forearm_turned(&r.qf, r.correction)));
        if let Some(r) = &mut self.reference {
            r.frozen = frozen;
        }
        self.sums = HingeSums::default();
        self.wobble.reset();
        // The carried angle keeps its sense and its value (the axes in the
        // boards' own frames do not change with a filter's restart, and the
        // gyroscopes go on): what it missed is only what the data's gap
        // hid, which `update` adds to its variance. It is untrusted until
        // the new fit has converged and agrees with it (`rejoin`). (The
        // provisional angle, measured from a reference whose heading the
        // restart lost, is worse.)
        self.was_trusted = false;
        self.hidden_var = 0.0;
        self.rejoined = None;
        self.since_fit_s = 0.0;
        self.stable_fits = 0;
        self.steady_headings = 0;
        self.converged_after_s = None;
        self.agreement = 0.0;
        self.agreement_s = 0.0;
        self.agreement_abs = 0.0;
        self.range = None;
        self.tracked = 0.0;
    }

    fn status(&self) -> serde_json::Value {
        let fit = self.fit.as_ref();
        // After a board's restart: the new fit is still being checked
        // against the carried angle, or it took over with a heading no
        // movement can confirm (the axis too upright, the gap hid movement:
        // `Carry::bias_deg` with the floor above what is ever trusted) — then only a new
        // reference pose can make the angle known again.
        //
        // The carried angle's lasting error is the restart's and the zero's
        // in quadrature (see the convergence in `update`): a zero taken in
        // movement, however uncertain, is no restart (`joints walking-trace
        // 16`, never replugged, said "unrecoverable" for its blurred
        // functional zero). That is said apart, with its own remedy.
        let zero_u = self.reference.filter(|r| r.confirmed).map_or(0.0, |r| r.zero_u_deg);
        let from_restart = |c: &Carry| (c.bias_deg.powi(2) - zero_u.powi(2)).max(0.0).sqrt();
        let restart = match self.carry {
            Some(c) if from_restart(&c).hypot(carry::FLOOR_DEG) > MAX_TRUSTED_DEG => Some("unrecoverable"),
            Some(_) if self.converged_after_s.is_none() || self.on_probation() => Some("checking"),
            _ => None,
        };
        serde_json::json!({
            "trusted": self.trusted(),
            "after_restart": restart,
            // A reference pose taken in movement (a functional one): how far
            // its zero may be off, and whether that alone keeps every value
            // untrusted (only a still reference pose can do better).
            "zero_uncertainty_deg": (zero_u > 0.0).then_some(zero_u),
            "zero_blocks_trust": zero_u.hypot(carry::FLOOR_DEG) > MAX_TRUSTED_DEG,
            "uncertainty_deg": self.carry.map(|c| c.uncertainty_deg()),
            "movement_s": self.moving_s,
            "converged_after_s": self.converged_after_s,
            "range_deg": self.range.map(|(lo, hi)| hi - lo),
            "axis_gap": fit.map(|f| f.gap),
            "axis_residual_deg": fit.map(|f| f.residual.to_degrees()),
            "heading_information": fit.map(|f| f.heading_information),
            "heading_deg": fit.map(|f| f.delta.to_degrees()),
            // How far the angle moves over the headings the data allow.
            "heading_spread_deg": self.carry.map(|c| c.heading_spread_deg),
            "tracked_deg": self.tracked.to_degrees(),
            "drift_rate_dps": self.drift.rate.map(f64::to_degrees),
            "upper_axis": fit.map(|f| [f.j1.x, f.j1.y, f.j1.z]),
            "forearm_axis": fit.map(|f| [f.j2.x, f.j2.y, f.j2.z]),
        })
    }

    fn state(&self) -> serde_json::Value {
        super::serde_state(self)
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String> {
        super::serde_restore(self, state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(q: Q) -> BoardSample {
        BoardSample { t: 0.0, q, gyro: V::zeros(), accel: V::new(0.0, 0.0, 9.81) }
    }

    /// How far apart two rotations are, degrees.
    fn apart(a: &Q, b: &Q) -> f64 {
        (a.inverse() * b).angle().to_degrees()
    }

    /// A method with a confirmed, still reference pose and nothing else.
    fn referenced(qu: Q, qf: Q) -> Flexion {
        Flexion {
            reference: Some(Reference {
                qu,
                qf,
                correction: 0.0,
                confirmed: true,
                frozen: None,
                pending_until: None,
                zero_u_deg: 0.0,
            }),
            ..Flexion::default()
        }
    }

    /// A clean hinge swung through a little more than [`MIN_RANGE_DEG`]
    /// singles its axis out well enough to converge on (an arm swinging
    /// ±6.5° while walking); through a little less, it does not.
    #[test]
    fn a_clean_swing_through_the_range_a_fit_needs_converges() {
        let axis = V::new(0.2, -0.9, 0.3).normalize();
        for (swing_deg, converges) in [(6.5, true), (5.0, false)] {
            let mut j = referenced(Q::identity(), Q::identity());
            let mut lo_hi = (0.0f64, 0.0f64);
            for k in 0..500 {
                let deg: f64 = swing_deg * (k as f64 * 0.05).sin();
                let qf = Q::from_scaled_axis(axis * deg.to_radians());
                j.sums.add(&Q::identity(), &qf, (&V::zeros(), &V::zeros()), 1.0);
                lo_hi = (lo_hi.0.min(deg), lo_hi.1.max(deg));
            }
            j.fit = j.sums.fit(0.0, HEADING_PULL);
            (j.stable_fits, j.agreement, j.agreement_s, j.range) = (3, 1.0, 1.0, Some(lo_hi));
            assert_eq!(j.converged(), converges, "±{swing_deg}°: {:?}", j.fit);
        }
    }

    /// A joint moved for 12 s (the upper arm by `upper(θ, t)`, the
    /// forearm flexing about `axis` and turning about its own long axis by
    /// `pronation(t)` degrees), fitted, with the headings within `share` of
    /// the misfit allowed; how far the angle at 80° of flexion may be off
    /// for the heading, and the fit.
    fn spread_at_80(upper: impl Fn(f64, f64) -> Q, pronation: impl Fn(f64) -> f64, share: f64) -> (f64, HingeFit) {
        let axis = V::new(0.1, -1.0, 0.2).normalize();
        let long = V::new(1.0, 0.1, 0.0).normalize();
        let forearm = |theta: f64, t: f64| {
            upper(theta, t)
                * Q::from_scaled_axis(axis * theta.to_radians())
                * Q::from_scaled_axis(long * pronation(t).to_radians())
        };
        let flexion = |t: f64| 60.0 * (1.0 - (t * 1.3).cos());
        let mut j = referenced(upper(0.0, 0.0), forearm(0.0, 0.0));
        for k in 0..1200 {
            let t = k as f64 * 0.01;
            j.sums.add(&upper(flexion(t), t), &forearm(flexion(t), t), (&V::zeros(), &V::zeros()), 1.0);
        }
        let fit = j.sums.fit(0.0, HEADING_PULL).unwrap();
        j.fit = Some(fit);
        j.heading_ends = Some(j.sums.heading_ends(&fit, share));
        let (qu, qf) = (upper(80.0, 5.0), forearm(80.0, 5.0));
        let a = j.angles(&qu, &qf, 0.0).unwrap();
        (j.heading_spread_deg(&a, &qu, &qf, 0.0), fit)
    }

    /// What the heading can cost the angle is counted where the data
    /// cannot tell the heading: a shoulder that lifts in step with the
    /// elbow, a forearm turning about its own long axis (see
    /// [`HingeSums::heading_ends`]). Not where the heading does not matter
    /// (the upper arm still), nor where the data do tell it.
    #[test]
    fn what_the_heading_may_cost_the_angle_is_counted_where_the_data_cannot_tell_it() {
        let lift = V::new(1.0, 0.0, 0.3).normalize();
        let wander = |t: f64| 6.0 * (t * 0.7).sin() + 3.0 * (t * 1.9).cos();
        // The shoulder lifts 0.15° per degree of flexion: a wrong heading
        // lets that in as a turn in step with the flexion, which fits.
        let lifting = |theta: f64, _: f64| Q::from_scaled_axis(lift * (0.15 * theta).to_radians());
        let (spread, _) = spread_at_80(lifting, wander, 1.0);
        assert!(spread > 5.0, "{spread}");
        // The upper arm still: every heading fits, and gives the same angle.
        let (spread, fit) = spread_at_80(|_, _| Q::identity(), wander, 1.0);
        assert!(fit.heading_information < 1e-3, "{fit:?}");
        assert!(spread < 0.1, "{spread}");
        // The upper arm turning on its own, nothing else: the heading is
        // told, to within what the least misfit allows.
        let swaying = |_: f64, t: f64| Q::from_scaled_axis(lift * (20.0 * (t * 2.3).sin()).to_radians());
        let (spread, _) = spread_at_80(swaying, |_| 0.0, 1.0);
        assert!(spread < 1.5, "{spread}");
        // However small the misfit, a lift in step with the elbow leaves
        // the heading unknown: the wrong headings fit exactly as well.
        let (spread, _) = spread_at_80(lifting, |_| 0.0, 1.0);
        assert!(spread > 5.0, "{spread}");
        // The same lift with the upper arm swaying besides: told again.
        let both = |theta: f64, t: f64| lifting(theta, t) * swaying(theta, t);
        let (spread, _) = spread_at_80(both, |_| 0.0, 1.0);
        assert!(spread < 1.5, "{spread}");
    }

    /// Hindsight is offered only for axes that converged and hold for the
    /// whole recording: not before convergence, not after a board's
    /// restart; and what it offers has converged by its first sample.
    #[test]
    fn hindsight_knows_the_converged_axes_from_the_first_sample() {
        let axis = V::new(0.2, -0.9, 0.3).normalize();
        let mut j = referenced(Q::identity(), Q::identity());
        let mut lo_hi = (0.0f64, 0.0f64);
        for k in 0..500 {
            let deg: f64 = 40.0 * (k as f64 * 0.05).sin();
            let qf = Q::from_scaled_axis(axis * deg.to_radians());
            j.sums.add(&Q::identity(), &qf, (&V::zeros(), &V::zeros()), 1.0);
            lo_hi = (lo_hi.0.min(deg), lo_hi.1.max(deg));
        }
        j.fit = j.sums.fit(0.0, HEADING_PULL);
        (j.stable_fits, j.agreement, j.agreement_s, j.agreement_abs, j.range) = (3, 1.0, 1.0, 1.0, Some(lo_hi));
        assert!(j.hindsight().is_none(), "not converged");
        j.converged_after_s = Some(3.0);
        j.trusted_converged_at = Some(7.5);
        let h = j.hindsight().expect("converged");
        assert_eq!(h.until_t, 7.5);
        // Its reference taken again, as the first run's was: converged at once.
        let mut again = h.method;
        let pairs: Vec<_> = (0..50)
            .map(|k| {
                (
                    BoardSample { t: k as f64 * 0.01, ..still(Q::identity()) },
                    BoardSample { t: k as f64 * 0.01, ..still(Q::identity()) },
                )
            })
            .collect();
        again.set_reference(&pairs).unwrap();
        let (u, f) = (BoardSample { t: 0.5, ..still(Q::identity()) }, BoardSample { t: 0.5, ..still(Q::identity()) });
        again.update(&u, &f);
        let st = again.status();
        assert_eq!(st["converged_after_s"], 0.0, "{st}");
        assert_eq!(st["upper_axis"], j.status()["upper_axis"], "{st}");
        // After a board's restart the fits before and after it are of
        // different headings: none.
        j.heading_uncertain();
        j.converged_after_s = Some(9.0);
        assert!(j.hindsight().is_none(), "restarted, and converged again");
    }

    /// A zero taken in movement too blurred for anything measured from it
    /// to be trusted is said as such, not as a board's restart (there was
    /// none); a restart's lasting error still is.
    #[test]
    fn a_blurred_moving_zero_is_not_called_a_restart() {
        let pairs: Vec<_> = (0..25)
            .map(|k| {
                // The forearm turning 20° through the window.
                let deg = 20.0 * (k as f64 / 24.0 - 0.5);
                let f = BoardSample { t: k as f64 * 0.01, ..still(Q::from_scaled_axis(V::x() * deg.to_radians())) };
                (BoardSample { t: f.t, ..still(Q::identity()) }, f)
            })
            .collect();
        let mut j = Flexion { carry: Some(Carry::new(10.0, 1.0)), converged_after_s: Some(1.0), ..Flexion::default() };
        j.set_moving_reference(&pairs).unwrap();
        let st = j.status();
        assert_eq!(st["after_restart"], serde_json::Value::Null, "{st}");
        assert_eq!(st["zero_blocks_trust"], true, "{st}");
        assert!(st["zero_uncertainty_deg"].as_f64().is_some_and(|u| u > 5.0), "{st}");

        let mut j = referenced(Q::identity(), Q::identity());
        j.carry = Some(Carry::with_bias(0.0, 1.0, 4.0));
        let st = j.status();
        assert_eq!(st["after_restart"], "unrecoverable", "{st}");
        assert_eq!(st["zero_blocks_trust"], false, "{st}");
        assert_eq!(st["zero_uncertainty_deg"], serde_json::Value::Null, "{st}");
    }

    /// A fit whose angles agreed with the ones shown only on balance (as
    /// noise does over a rest: as many samples one way as the other) does
    /// not converge; one that agreed clearly does.
    #[test]
    fn a_sign_agreed_only_on_balance_does_not_converge() {
        let axis = V::new(0.2, -0.9, 0.3).normalize();
        let mut j = referenced(Q::identity(), Q::identity());
        for k in 0..500 {
            let deg: f64 = 30.0 * (k as f64 * 0.05).sin();
            j.sums.add(&Q::identity(), &Q::from_scaled_axis(axis * deg.to_radians()), (&V::zeros(), &V::zeros()), 1.0);
        }
        j.fit = j.sums.fit(0.0, HEADING_PULL);
        (j.stable_fits, j.agreement_s, j.range) = (3, 1.0, Some((-30.0, 30.0)));
        for (agreement, converges) in [(0.2, false), (0.8, true)] {
            (j.agreement, j.agreement_abs) = (agreement, 1.0);
            assert_eq!(j.converged(), converges, "agreement {agreement} of 1");
        }
    }

    /// A fit that has everything else it needs does not converge on a
    /// barely known heading the boards' accelerations dispute.
    #[test]
    fn a_heading_the_accelerations_dispute_does_not_converge() {
        let at = |deg: f64| {
            let qf = Q::from_axis_angle(&V::z_axis(), -deg.to_radians());
            let mut s = HingeSums::default();
            for k in 0..100 {
                let a = V::new(3.0 * (0.06 * k as f64).sin(), 0.0, 9.81);
                s.add(&Q::identity(), &qf, (&a, &a), 1.0);
            }
            s
        };
        let fit = |delta_deg: f64, information: f64| HingeFit {
            j1: V::x(),
            j2: V::x(),
            delta: delta_deg.to_radians(),
            gap: 0.1,
            residual: 0.0,
            heading_information: information,
        };
        let mut j = referenced(Q::identity(), Q::identity());
        (j.sums, j.stable_fits, j.agreement, j.agreement_s, j.range) = (at(115.0), 3, 1.0, 1.0, Some((0.0, 30.0)));
        j.moving_s = 1.0;
        j.fit = Some(fit(54.0, HEADING_KNOWN / 10.0));
        assert!(!j.converged(), "61° from the accelerations' heading");
        j.fit = Some(fit(90.0, HEADING_KNOWN / 10.0));
        assert!(j.converged(), "25° from it");
        j.fit = Some(fit(54.0, HEADING_KNOWN * 2.0));
        assert!(j.converged(), "a heading the fit knows");
    }

    /// Before any fit knows the heading, boards accelerating together say
    /// it — after the first instants, and only where they agree well.
    #[test]
    fn boards_accelerating_together_give_the_heading_before_the_fit_does() {
        let delta = 177f64.to_radians();
        let qf = Q::from_axis_angle(&V::z_axis(), -delta);
        let sums = |together: bool| {
            let mut s = HingeSums::default();
            for k in 0..100 {
                let t = k as f64 * 0.01;
                // Carried forward and back, and a little sideways, alike;
                // the forearm board truly sits as the upper one does, its
                // filter's heading off by −δ.
                let a = V::new(3.0 * (6.0 * t).sin(), (9.0 * t).cos(), 9.81);
                let own = V::new(3.0 * (13.0 * t + 1.0).sin(), 2.0 * (4.0 * t).cos(), 9.81);
                let af = if together { a } else { own };
                s.add(&Q::identity(), &qf, (&a, &af), 1.0);
            }
            s
        };
        let mut j = referenced(Q::identity(), qf);
        (j.sums, j.moving_s) = (sums(true), 1.0);
        assert!(wrap_deg((j.shown_heading() - delta).to_degrees()).abs() < 1e-6, "{}", j.shown_heading().to_degrees());
        j.moving_s = ACCEL_AFTER_S / 2.0;
        assert_eq!(j.shown_heading(), 0.0, "the first instants");
        (j.sums, j.moving_s) = (sums(false), 1.0);
        assert_eq!(j.shown_heading(), 0.0, "accelerations that do not agree");
    }

    /// The provisional angle is measured at the heading the fit last gave
    /// (or none): when that heading is first taken, or changes, the
    /// projection's axis turns with it, and the angle goes on as it was.
    #[test]
    fn the_provisional_angle_goes_on_when_the_heading_it_is_measured_at_changes() {
        let upper = Q::from_axis_angle(&V::x_axis(), 0.4);
        let forearm0 = Q::from_axis_angle(&V::z_axis(), 0.7) * Q::from_axis_angle(&V::y_axis(), 0.2);
        let hinge = V::y_axis();
        let at = |deg: f64| Q::from_axis_angle(&hinge, deg.to_radians()) * forearm0;
        let mut j = referenced(upper, forearm0);
        let angle = |j: &mut Flexion, deg: f64| {
            let d = j.since_reference(&still(upper), &still(at(deg)), 0.0);
            j.provisional.update(&d, true, 0.0).0
        };
        // The sense and the axis learnt at no heading, from 30–60°.
        for deg in [30.0, 40.0, 50.0, 60.0] {
            j.turn_shown_heading(j.shown_heading());
            angle(&mut j, deg);
        }
        let before = angle(&mut j, 60.0);
        assert!((before - 60.0).abs() < 1e-6, "{before}");
        // A fit whose heading is known is taken, 112° from none.
        j.fit = Some(HingeFit {
            j1: V::x(),
            j2: V::x(),
            delta: 112f64.to_radians(),
            gap: 0.1,
            residual: 0.0,
            heading_information: 0.05,
        });
        j.stable_fits = 1;
        let mut unturned: Flexion = serde_json::from_value(serde_json::to_value(&j).unwrap()).unwrap();
        j.turn_shown_heading(j.shown_heading());
        let after = angle(&mut j, 60.0);
        assert!((after - before).abs() < 1e-6, "{before:.2}° became {after:.2}°");
        // Measured at the new heading about the old axis, it was not.
        unturned.shown_delta = j.shown_delta;
        let stale = angle(&mut unturned, 60.0);
        assert!((stale - before).abs() > 10.0, "{stale:.2}°");
    }

    /// An early fit can be half a turn out in heading (the real hinge cut
    /// from 25 s: δ −177° between fits at 8° and −1°): its δ enters the
    /// relative rotation only once the fit's axes agree with the fit before
    /// and its heading is known.
    #[test]
    fn a_fitted_heading_is_taken_only_when_known_and_agreed() {
        let forearm = Q::from_axis_angle(&V::y_axis(), 0.3);
        let (upper_then, upper_now) = (Q::identity(), Q::from_axis_angle(&V::x_axis(), 0.6));
        let mut j = referenced(upper_then, forearm);
        // The whole arm turned at the shoulder, the elbow did not: any
        // turn in the relative rotation is the heading's leak.
        let d = |j: &mut Flexion| {
            j.turn_shown_heading(j.shown_heading());
            j.since_reference(&still(upper_now), &still(upper_now * forearm), 0.0)
        };
        let without = d(&mut j);
        assert!(without.angle() < 1e-9);
        let fit = |information: f64| HingeFit {
            j1: V::x(),
            j2: V::x(),
            delta: 177f64.to_radians(),
            gap: 0.1,
            residual: 0.0,
            heading_information: information,
        };
        j.fit = Some(fit(0.05));
        j.stable_fits = 0;
        assert!(apart(&d(&mut j), &without) < 1e-9, "a fit that agrees with none before");
        j.stable_fits = 1;
        let known = apart(&d(&mut j), &without);
        assert!(known > 30.0, "a known heading from an agreed fit: {known:.1}°");
        j.fit = Some(fit(HEADING_KNOWN / 2.0));
        j.stable_fits = 5;
        assert!(apart(&d(&mut j), &without) < 1e-9, "a heading barely known");
        // ... unless it has held still over refits; and never from
        // (almost) no information.
        j.steady_headings = STEADY_REFITS;
        assert!(apart(&d(&mut j), &without) > 30.0, "a barely known heading that holds still");
        j.fit = Some(fit(HEADING_HINTED / 2.0));
        assert!(apart(&d(&mut j), &without) < 1e-9, "a steady heading from no information");
    }

    /// A board's filter that settles after the stream began (it started
    /// while the arm moved) leans about the hinge itself, where the
    /// projection's off-axis rotation cannot see it: the gyroscopes can,
    /// and nothing is trusted until the filter agrees with them again.
    #[test]
    fn a_filter_settling_against_its_gyroscopes_is_not_trusted() {
        let hinge = V::y();
        let mut j = referenced(Q::identity(), Q::identity());
        let (mut wrong, mut late) = (Vec::new(), 0);
        let dt = 0.01;
        for k in 0..600 {
            let t = k as f64 * dt;
            let truth = 20.0 - 20.0 * (std::f64::consts::TAU * 0.8 * t).cos();
            let rate = 20.0 * std::f64::consts::TAU * 0.8 * (std::f64::consts::TAU * 0.8 * t).sin();
            // The filter's lean: 12° at 0.4 s, gone by 3 s.
            let lean = 12.0 * (t / 0.4) * (1.0 - t / 0.4).exp();
            let q = Q::from_scaled_axis(hinge * (truth + lean).to_radians());
            let upper = BoardSample { t, ..still(Q::identity()) };
            let forearm = BoardSample {
                t,
                q,
                gyro: hinge * rate.to_radians(),
                accel: Q::from_scaled_axis(hinge * truth.to_radians()).inverse() * V::new(0.0, 0.0, 9.81),
            };
            let s = j.update(&upper, &forearm);
            if s.trusted() && (s.angle_deg - truth).abs() > 3.0 {
                wrong.push((t, s.angle_deg - truth, s.uncertainty_deg));
            }
            late += usize::from(s.trusted() && t > 4.0);
        }
        assert!(wrong.is_empty(), "trusted while the filter settled (t, error, uncertainty): {wrong:?}");
        assert!(late > 100, "trusted once it has settled: {late} samples");
    }

    /// A board wobbling on the skin turns across the axis and about it in
    /// turn: the instant the wobble passes through the axis, the off-axis
    /// rotation is nothing and the error is all of it. Such an instant is
    /// not trusted.
    #[test]
    fn a_wobble_passing_through_the_axis_for_an_instant_is_not_trusted() {
        let (hinge, side) = (V::y(), V::x());
        let mut j = referenced(Q::identity(), Q::identity());
        let (mut wrong, mut last) = (Vec::new(), Q::identity());
        let dt = 0.01;
        for k in 0..300 {
            let t = k as f64 * dt;
            let truth = 20.0 - 20.0 * (std::f64::consts::TAU * 0.5 * t).cos();
            // 6° of wobble whose direction turns through the axis at 3 Hz.
            let phase = std::f64::consts::TAU * 3.0 * t;
            let wobble = (hinge * phase.cos() + side * phase.sin()) * 6f64.to_radians();
            let q = Q::from_scaled_axis(hinge * truth.to_radians()) * Q::from_scaled_axis(wobble);
            let gyro = if k == 0 { V::zeros() } else { (last.inverse() * q).scaled_axis() / dt };
            last = q;
            let upper = BoardSample { t, ..still(Q::identity()) };
            let forearm = BoardSample { t, q, gyro, accel: q.inverse() * V::new(0.0, 0.0, 9.81) };
            let s = j.update(&upper, &forearm);
            if s.trusted() && (s.angle_deg - truth).abs() > 4.0 {
                wrong.push((t, s.angle_deg - truth, s.uncertainty_deg));
            }
        }
        assert!(wrong.is_empty(), "trusted (t, error, uncertainty): {wrong:?}");
    }
}
