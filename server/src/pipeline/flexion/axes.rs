//! The elbow's flexion axis in both sensor frames, and the boards' relative
//! heading, from the hinge constraint (Seel et al. 2014; Laidig et al.
//! 2017): the flexion axis is one line in space, so the upper-arm board's
//! axis j1 and the forearm board's axis j2, both turned into the earth
//! frame, coincide — once the forearm's heading is turned by the boards'
//! unknown relative heading δ about the vertical:
//!
//!   R_u·j1 = Rz(δ)·R_f·j2        for every sample.
//!
//! For a fixed δ, the unit vectors minimising Σ‖R_u·j1 − Rz(δ)·R_f·j2‖² =
//! 2N − 2·j1ᵀ·M(δ)·j2, with M(δ) = Σ R_uᵀ·Rz(δ)·R_f, are M(δ)'s first
//! singular pair, and the cost is 2·(N − σ₁). As
//! Rz(δ) = zzᵀ + cos δ·(I − zzᵀ) + sin δ·[z]×,
//! M(δ) = C + cos δ·A + sin δ·B: three 3×3 running sums
//! hold everything the fit needs, however long the recording. δ is then a
//! one-dimensional search. δ is observable only as far as the upper arm
//! rotates about non-vertical axes: with the upper arm still, every δ fits
//! (and the flexion angle is the same for all of them); with the axis
//! vertical (arm abducted 90°) none is better. A weak prior keeps δ where it
//! was then, and the reference pose absorbs it.
//!
//! With the axis horizontal throughout (an arm hanging and swinging while
//! walking), δ and δ + 180° with j2 reversed fit exactly alike: turning the
//! forearm half a turn about the vertical reverses a horizontal axis. The
//! two readings are both rigid hinges, consistent with every gyroscope and
//! gravity, but the wrong one has the segments turning against each other:
//! the upper arm's swing counted twice into the angle (a ±14° elbow swing
//! read as ±70°, trusted, on the walks of `joints walking-tune`). What
//! tells them apart is where the boards go: both ride one arm, so their
//! accelerations across the vertical point the same way (the upper arm
//! swings the forearm with it); the wrong reading turns the forearm's
//! backwards. Where the fit cannot choose, the accelerations do
//! ([`HingeSums::add`], [`TIE`]).

use nalgebra::Matrix3;

use crate::pipeline::{Q, V};

/// Sums for the hinge fit, with forgetting so the estimate follows the
/// straps shifting slowly over a long session.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct HingeSums {
    a: Matrix3<f64>,
    b: Matrix3<f64>,
    c: Matrix3<f64>,
    /// Σ weights (the effective number of samples).
    w: f64,
    /// Σ p·q and Σ (p × q)·z of the boards' horizontal specific forces in
    /// the earth frame (p the upper board's, q the forearm's before its
    /// heading is turned), m²/s⁴: their agreement at a heading δ is
    /// cos δ·Σp·q − sin δ·Σ(p × q)·z.
    #[serde(default)]
    acc_dot: f64,
    #[serde(default)]
    acc_cross: f64,
    /// Σ|p|² and Σ|q|².
    #[serde(default)]
    acc_uu: f64,
    #[serde(default)]
    acc_ff: f64,
}

/// Two headings whose fits score within this of each other (σ₁/N) are one
/// fit twice, over: the boards' accelerations choose between them ...
pub const TIE: f64 = 0.01;
/// ... where the upper arm swings the forearm with it: the upper board's
/// horizontal acceleration at least this share of the forearm board's
/// (RMS). Where the upper arm is nearly still (a seated protocol) the two
/// readings give nearly the same angle, and the upper board's little
/// motion — the shoulder easing back as the elbow flexes — points against
/// the forearm's, so it says nothing of the heading.
pub const SWING_SHARE: f64 = 0.1;
/// ... and their accelerations clearly together at the heading chosen
/// (correlation): a shoulder's random wander is neither.
pub const TOGETHER: f64 = 0.7;

/// One fit of the axes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HingeFit {
    /// Flexion axis, upper-arm sensor frame (unit).
    pub j1: V,
    /// Flexion axis, forearm sensor frame (unit), at δ.
    pub j2: V,
    /// Relative heading to apply to the forearm board, rad.
    pub delta: f64,
    /// (σ₁ − σ₂)/N: how well the data single the axis out (0 for no
    /// movement; ~0.1 for a 90° flexion).
    pub gap: f64,
    /// RMS distance of the two axes in the earth frame, rad (~0 for a
    /// hinge; grows with soft tissue and pronation).
    pub residual: f64,
    /// Curvature of the normalised cost in δ: how observable the heading
    /// is. It grows with the upper arm's own rotations (with the upper arm
    /// still, any heading fits, and none changes the flexion angle) and
    /// vanishes with the axis vertical.
    pub heading_information: f64,
}

fn skew_z() -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl HingeSums {
    /// Adds one sample (orientations sensor → earth; the forearm's already
    /// corrected for the heading drift measured at rest; specific forces in
    /// the sensor frames, m/s²).
    pub fn add(&mut self, qu: &Q, qf: &Q, (au, af): (&V, &V), forget: f64) {
        // Gravity is vertical: the horizontal parts are the movement's own
        // (and a tilt error's share of gravity).
        let (p, q) = (qu * au, qf * af);
        self.acc_dot = self.acc_dot * forget + p.x * q.x + p.y * q.y;
        self.acc_cross = self.acc_cross * forget + p.x * q.y - p.y * q.x;
        self.acc_uu = self.acc_uu * forget + p.x * p.x + p.y * p.y;
        self.acc_ff = self.acc_ff * forget + q.x * q.x + q.y * q.y;
        let ru = qu.to_rotation_matrix().into_inner();
        let rf = qf.to_rotation_matrix().into_inner();
        let zz = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let rut = ru.transpose();
        let zzf = zz * rf;
        self.a = self.a * forget + rut * (rf - zzf);
        self.b = self.b * forget + rut * (skew_z() * rf);
        self.c = self.c * forget + rut * zzf;
        self.w = self.w * forget + 1.0;
    }

    /// The relative heading at which the boards' horizontal accelerations
    /// agree best, and how well (their correlation there, 1 = the same
    /// direction at every sample), where the upper arm swings the forearm
    /// with it ([`SWING_SHARE`]); `None` elsewhere. Both boards ride one
    /// arm carried by the body and swung from the shoulder: while walking
    /// they accelerate the same way, and this heading is known from the
    /// first swing, where the fit's, with the arm swinging about the
    /// flexion axis, is barely observable for good.
    pub fn heading_from_accelerations(&self) -> Option<(f64, f64)> {
        let norm = (self.acc_uu * self.acc_ff).sqrt();
        if norm < 1e-9 || !self.swinging() {
            return None;
        }
        // cos δ·Σp·q − sin δ·Σ(p × q)·z is largest here.
        let delta = (-self.acc_cross).atan2(self.acc_dot);
        Some((delta, self.acc_dot.hypot(self.acc_cross) / norm))
    }

    /// How well the boards' horizontal accelerations agree at heading
    /// `delta` (their correlation: 1 = the same direction at every sample).
    fn agreement(&self, delta: f64) -> f64 {
        (delta.cos() * self.acc_dot - delta.sin() * self.acc_cross) / (self.acc_uu * self.acc_ff).sqrt().max(1e-9)
    }

    /// Whether the upper arm swings the forearm with it ([`SWING_SHARE`]).
    fn swinging(&self) -> bool {
        self.acc_uu >= SWING_SHARE * SWING_SHARE * self.acc_ff
    }

    pub fn weight(&self) -> f64 {
        self.w
    }

    fn m(&self, delta: f64) -> Matrix3<f64> {
        self.c + self.a * delta.cos() + self.b * delta.sin()
    }

    /// Singular values (descending) and the first pair.
    fn svd(&self, delta: f64) -> ([f64; 3], V, V) {
        let svd = self.m(delta).svd(true, true);
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let s = idx.map(|i| svd.singular_values[i]);
        let u = svd.u.expect("requested").column(idx[0]).into_owned();
        let vt = svd.v_t.expect("requested").row(idx[0]).transpose();
        (s, u, vt)
    }

    /// Normalised score of δ: σ₁/N, less a weak pull towards `prior`.
    fn score(&self, delta: f64, prior: f64, pull: f64) -> f64 {
        self.svd(delta).0[0] / self.w - 0.5 * pull * wrap(delta - prior).powi(2)
    }

    /// The best axes and heading, `prior` being the heading so far. `pull`
    /// is the prior's weight against the data's curvature (≈ 1 for a
    /// horizontal axis).
    pub fn fit(&self, prior: f64, pull: f64) -> Option<HingeFit> {
        if self.w < 1.0 {
            return None;
        }
        // Coarse grid, then golden-section refinement around the best.
        let steps = 72;
        let mut best = (f64::MIN, prior);
        for k in 0..steps {
            let d = prior + wrap(k as f64 * std::f64::consts::TAU / steps as f64);
            let s = self.score(d, prior, pull);
            if s > best.0 {
                best = (s, d);
            }
        }
        let h = std::f64::consts::TAU / steps as f64;
        let (mut lo, mut hi) = (best.1 - h, best.1 + h);
        let g = 0.618_033_988_749_895;
        let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut f1, mut f2) = (self.score(x1, prior, pull), self.score(x2, prior, pull));
        for _ in 0..30 {
            if f1 > f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = self.score(x1, prior, pull);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = self.score(x2, prior, pull);
            }
        }
        let mut delta = wrap(0.5 * (lo + hi));
        // The same fit half a turn on (see the module's comment): where
        // it scores as well, the heading at which the boards accelerate
        // together.
        let flipped = wrap(delta + std::f64::consts::PI);
        let raw = |d: f64| self.svd(d).0[0] / self.w;
        if self.swinging() && raw(flipped) > raw(delta) - TIE && self.agreement(flipped) > TOGETHER {
            delta = flipped;
        }
        let (s, j1, j2) = self.svd(delta);
        let e = 0.02;
        let f = |d: f64| self.svd(d).0[0] / self.w;
        let curvature = (2.0 * f(delta) - f(delta + e) - f(delta - e)) / (e * e);
        Some(HingeFit {
            j1: j1.normalize(),
            j2: j2.normalize(),
            delta,
            gap: (s[0] - s[1]) / self.w,
            residual: (2.0 * (1.0 - (s[0] / self.w).min(1.0))).sqrt(),
            heading_information: curvature.max(0.0),
        })
    }
}

impl HingeSums {
    /// The fits at the ends of the headings the data cannot tell from
    /// `fit`'s: those whose score (σ₁/N) is within `share` of the misfit
    /// (1 − σ₁/N) of the best, on a grid over the whole turn (the score may
    /// have more than one maximum). Where the misfit is large against what
    /// the heading changes, the best heading is one of many, and the angles
    /// at the ends say what choosing it may cost. This is so where the
    /// upper arm tilts in step with the elbow (a shoulder that lifts as the
    /// elbow flexes): the leak a wrong heading lets in is then a turn in
    /// step with the flexion too, which another pair of axes fits as well
    /// as the right one — only a forearm that turns about its own long
    /// axis (the misfit) scores them apart, and it may score the wrong one
    /// higher. The boards' accelerations could tell, were the elbow to
    /// accelerate; seated, it barely moves.
    pub fn heading_ends(&self, fit: &HingeFit, share: f64) -> Vec<HingeFit> {
        // Only the largest singular value is scored: no singular vectors.
        let raw = |d: f64| self.m(d).singular_values().max() / self.w;
        let best = raw(fit.delta);
        let floor = best - share * (1.0 - best).max(MIN_MISFIT);
        // The same fit half a turn on, its forearm axis reversed (see the
        // module's comment), is told apart where the arm swings the
        // forearm with it and the boards accelerate together at the fit's
        // heading: then it is not one of the headings allowed.
        let told = self.swinging() && self.agreement(fit.delta) > TOGETHER;
        let twin = |d: f64| wrap(d - fit.delta - std::f64::consts::PI).abs() < std::f64::consts::FRAC_PI_2;
        let allowed = |d: f64| raw(d) >= floor && !(told && twin(d));
        // Every heading on a grid from the fit's, and the ends of each run
        // of allowed ones: the cost may have more than one maximum.
        let steps = (std::f64::consts::TAU / ENDS_STEP).round() as usize;
        let grid: Vec<bool> = (0..steps).map(|k| k == 0 || allowed(fit.delta + k as f64 * ENDS_STEP)).collect();
        // With every heading allowed there are no ends: a heading every
        // [`ALL_EVERY`] grid steps stands for them.
        let all = grid.iter().all(|&g| g);
        let mut ends = Vec::new();
        for k in 0..steps {
            let (before, after) = (grid[(k + steps - 1) % steps], grid[(k + 1) % steps]);
            let end = if all { k % ALL_EVERY == 0 } else { !before || !after };
            if grid[k] && end {
                let delta = wrap(fit.delta + k as f64 * ENDS_STEP);
                let (_, j1, j2) = self.svd(delta);
                // (A singular pair's sense is arbitrary: the angles are
                // compared in both, see `Flexion::heading_spread_deg`.)
                ends.push(HingeFit { j1: j1.normalize(), j2: j2.normalize(), delta, ..*fit });
            }
        }
        ends
    }
}

/// The least misfit (1 − σ₁/N) [`HingeSums::heading_ends`] counts: the
/// boards' noise and their filters' errors leave at least this (an RMS
/// distance of the axes of 0.26°), so a fit as good as that tells headings
/// apart by no less.
const MIN_MISFIT: f64 = 1e-5;
/// The headings [`HingeSums::heading_ends`] looks at are this far apart, rad.
const ENDS_STEP: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// With every heading allowed, one heading every this many grid steps
/// (30°) stands for the ends.
const ALL_EVERY: usize = 15;

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: V, deg: f64) -> Q {
        Q::from_scaled_axis(axis.normalize() * deg.to_radians())
    }

    /// A hinge about `axis_e` (earth), the upper board at `mu`, the forearm
    /// board at `mf` (sensor → segment), forearm heading off by `delta`.
    fn hinge_sums(axis_e: V, mu: Q, mf: Q, delta_deg: f64, wobble: bool) -> HingeSums {
        let mut s = HingeSums::default();
        for k in 0..600 {
            let t = k as f64 * 0.01;
            let theta = 60.0 * (1.0 - (t * 2.0).cos());
            // The upper arm swings about another axis (or stays still):
            // only its movement makes the heading observable.
            let w = if wobble { rot(V::new(1.0, 0.3, 0.0), 25.0 * (t * 3.1).sin()) } else { Q::identity() };
            let upper_seg = w;
            let forearm_seg = w * rot(axis_e, theta);
            let qu = upper_seg * mu;
            let qf = rot(V::z(), -delta_deg) * forearm_seg * mf;
            s.add(&qu, &qf, (&V::zeros(), &V::zeros()), 1.0);
        }
        s
    }

    #[test]
    fn finds_a_horizontal_axis_and_the_heading_from_arbitrary_mountings() {
        let axis = V::new(0.0, -1.0, 0.0);
        let mu = rot(V::new(0.3, -1.0, 0.5), 130.0);
        let mf = rot(V::new(-0.7, 0.2, 1.0), 75.0);
        let s = hinge_sums(axis, mu, mf, 40.0, true);
        let fit = s.fit(0.0, 1e-6).unwrap();
        let j1_true = mu.inverse() * axis;
        let j2_true = mf.inverse() * axis;
        let sign = fit.j1.dot(&j1_true).signum();
        assert!((fit.j1 * sign - j1_true).norm() < 1e-3, "{fit:?} vs {j1_true:?}");
        assert!((fit.j2 * sign - j2_true).norm() < 1e-3, "{:?} vs {j2_true:?}", fit.j2);
        assert!((fit.delta.to_degrees() - 40.0).abs() < 0.1, "{}", fit.delta.to_degrees());
        assert!(fit.heading_information > 0.005, "{}", fit.heading_information);
        assert!(fit.gap > 0.05 && fit.residual < 1e-3);
    }

    #[test]
    fn an_arm_swinging_about_the_hinge_itself_is_read_with_the_boards_accelerating_together() {
        // Walking: the upper arm swings ±25° about the flexion axis (kept
        // horizontal throughout), the elbow ±10° with it; both boards are
        // carried forward and back together (3 m/s² along the swing).
        let axis = V::new(0.0, -1.0, 0.0);
        let forward = V::x();
        let (mu, mf) = (rot(V::new(0.3, -1.0, 0.5), 130.0), rot(V::new(-0.7, 0.2, 1.0), 75.0));
        for delta_deg in [40.0, -100.0, 170.0] {
            let mut s = HingeSums::default();
            for k in 0..600 {
                let t = k as f64 * 0.01;
                let upper_seg = rot(axis, 25.0 * (t * 5.7).sin());
                let forearm_seg = upper_seg * rot(axis, 30.0 + 10.0 * (t * 5.7 - 0.3).sin());
                let a_world = forward * (3.0 * (t * 5.7).sin()) + V::new(0.0, 0.0, 9.81);
                let (qu, qf) = (upper_seg * mu, rot(V::z(), -delta_deg) * forearm_seg * mf);
                let (au, af) = ((upper_seg * mu).inverse() * a_world, (forearm_seg * mf).inverse() * a_world);
                s.add(&qu, &qf, (&au, &af), 1.0);
            }
            // The accelerations alone say the heading.
            let (from_acc, together) = s.heading_from_accelerations().unwrap();
            assert!(wrap(from_acc - delta_deg.to_radians()).abs() < 1e-6, "{delta_deg}: {}", from_acc.to_degrees());
            assert!(together > 0.999, "{together}");
            let fit = s.fit(0.0, 1e-6).unwrap();
            // Half a turn off, j2 reversed, would fit the orientations as
            // well and count the upper arm's swing twice.
            assert!(wrap(fit.delta - delta_deg.to_radians()).abs() < 0.01, "{delta_deg}: {}", fit.delta.to_degrees());
            let sign = fit.j1.dot(&(mu.inverse() * axis)).signum();
            assert!((fit.j2 * sign - mf.inverse() * axis).norm() < 1e-2, "{delta_deg}: {fit:?}");
        }
    }

    #[test]
    fn a_vertical_axis_leaves_the_heading_at_its_prior() {
        let s = hinge_sums(V::z(), rot(V::x(), 20.0), rot(V::y(), -35.0), 25.0, false);
        let fit = s.fit(0.3, 1e-6).unwrap();
        assert!(fit.heading_information < 1e-6, "{}", fit.heading_information);
        assert!((fit.delta - 0.3).abs() < 1e-3, "{}", fit.delta);
        // The forearm axis is still found exactly; the upper one up to the
        // unobservable heading, which keeps it vertical in the earth frame.
        let j2_true = rot(V::y(), -35.0).inverse() * V::z();
        assert!((fit.j2 * fit.j2.dot(&j2_true).signum() - j2_true).norm() < 1e-3);
    }

    #[test]
    fn no_movement_does_not_single_out_an_axis() {
        let mut s = HingeSums::default();
        for _ in 0..500 {
            s.add(&rot(V::x(), 10.0), &rot(V::y(), 50.0), (&V::zeros(), &V::zeros()), 1.0);
        }
        assert!(s.fit(0.0, 1e-6).unwrap().gap < 1e-9);
        // Nothing accelerates: no heading from the accelerations either.
        assert!(s.heading_from_accelerations().is_none());
        assert!(HingeSums::default().fit(0.0, 0.01).is_none());
    }
}
