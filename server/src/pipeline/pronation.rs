//! `pronation`: forearm pronation–supination, the rotation of the forearm
//! about its own long axis relative to the upper arm, as a clinical angle:
//! 0° with the thumb up, pronation positive (ISB, Wu et al. 2005, mirrored
//! for a left arm so that positive is pronation on both sides).
//!
//! The test it serves is the clinical one (AAOS; Norkin & White): upper arm
//! against the side, elbow at 90°, forearm horizontal, the thumb up; then
//! the palm turned down as far as it goes and up as far as it goes. The
//! forearm board sits on the back of the hand (or is held in the fist): the
//! hand turns with the radius, while skin near the elbow follows a fifth of
//! the rotation (the simulator's P1) and no method on a board there can
//! recover the rest.
//!
//! 1. The reference pose (the station's relative calibration): the arm
//!    hanging, elbow extended, palm against the thigh. Gravity then runs
//!    down the forearm, which gives the forearm's distal direction in the
//!    board's frame — the sense of the axis, without which pronation and
//!    supination could not be told apart.
//! 2. The zero: the first still second of each recording with the forearm
//!    horizontal (the elbow bent, thumb up). Angles are relative to it, as
//!    a goniometer's are to the thumb-up position.
//! 3. The axis: the principal axis of the forearm's rotation since the
//!    zero (relative to the upper arm, in the board's frame) wherever it is
//!    turned by 15° or more — a pronation test is mostly that one rotation —
//!    refitted every half second of it, its sense taken from the distal
//!    direction. Until it is stable the
//!    distal direction itself stands in, untrusted.
//! 4. The angle: the twist of the rotation since the zero about the axis
//!    (swing–twist). The twist is insensitive to an axis error to first
//!    order (10° off costs 1° at 80°), and a relative-heading drift turns
//!    the forearm about the vertical, perpendicular to its axis in the test
//!    pose, so it costs little. What leaks in is flexion about an elbow
//!    axis not quite perpendicular to the forearm (the carrying angle):
//!    the uncertainty counts it from the rotation that is not a twist.

use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::total::STILL_GYRO_RAD_S;
use super::{joint_flags, twist_about, BoardSample, JointMethod, JointSample, Q, V};
use crate::vocabulary::Side;

/// A value is trusted from this uncertainty down (one standard deviation,
/// degrees), until it exceeds [`LOSE_TRUST_DEG`].
pub const MAX_TRUSTED_DEG: f64 = 5.0;
pub const LOSE_TRUST_DEG: f64 = 6.0;
/// The zero pose: held this long, s, within [`HELD_DEG`], the forearm
/// turning relative to the upper arm slower than [`HELD_RAD_S`].
pub const ZERO_STILL_S: f64 = 1.0;
const HELD_DEG: f64 = 4.0;
const HELD_RAD_S: f64 = 0.25;
/// The forearm counts as horizontal when its distal direction is within
/// this angle of the horizontal, degrees.
const HORIZONTAL_DEG: f64 = 30.0;
/// A relative rotation faster than this, rad/s, is movement (for the
/// status' `movement_s`).
const MOVING_RAD_S: f64 = 0.3;
/// The rotation since the zero counts towards the axis fit from this large,
/// degrees (a smaller one is mostly tremor and soft tissue).
const FIT_FROM_DEG: f64 = 15.0;
/// Refit after this much time spent turned by [`FIT_FROM_DEG`] or more, s.
const REFIT_S: f64 = 0.5;
/// A refit moving the axis by less than this is stable, degrees.
const STABLE_DEG: f64 = 3.0;
/// Range of rotation the fit must have seen, degrees.
pub const MIN_RANGE_DEG: f64 = 30.0;
/// The fitted axis may lie this far from the distal direction at the
/// reference (the carrying angle, the hand's and the board's set on it);
/// further, the movement was not a forearm rotation.
const MAX_OFF_DISTAL_DEG: f64 = 45.0;
/// A rotation since the zero counts towards the fit only if its axis lies
/// this close to the distal direction, degrees: wider than
/// [`MAX_OFF_DISTAL_DEG`], as a turn's axis wobbles with the elbow; the arm
/// lowered after a test (90° across the forearm) stays out. Chosen on
/// `joints pronation-tune 40` (45°, 60° and a horizontal-forearm gate
/// tried; 60° the best there).
const TURN_OFF_DISTAL_DEG: f64 = 60.0;
/// The second rotation axis' share (√(λ₂/λ₁)) above which the movement is
/// not one rotation: no fit is taken from it.
const MAX_SECOND_AXIS: f64 = 0.6;
/// Uncertainty terms: a floor (sensor noise, the zero pose held by hand),
/// degrees; a share of the angle (the strap slipping on the hand as it
/// turns); a share of the rotation that is not a twist (flexion about an
/// axis tilted by a carrying angle of up to ~25°: sin 15° ≈ 0.25).
const FLOOR_DEG: f64 = 1.0;
const SLIP: f64 = 0.03;
const LEAK: f64 = 0.25;

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Reference {
    /// Relative orientation (forearm board → upper board).
    rel: Q,
    /// The forearm's distal direction in the forearm board's frame.
    distal: V,
}

/// A still run being measured as the zero pose: its start and the sum of
/// its relative orientations (on one hemisphere).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct StillRun {
    from_t: Option<f64>,
    first: Option<Q>,
    sum: [f64; 4],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Pronation {
    reference: Option<Reference>,
    side: Option<Side>,
    zero: Option<Q>,
    zero_t: Option<f64>,
    run: StillRun,
    /// Σ r rᵀ dt of the rotation vector since the zero, where it is large.
    sums: Matrix3<f64>,
    fitted_s: f64,
    moving_s: f64,
    next_refit_s: f64,
    axis: Option<V>,
    stable: u32,
    /// The smallest and largest angle since the zero, degrees.
    range: Option<(f64, f64)>,
    trusted: bool,
    last_t: Option<f64>,
    converged_after_s: Option<f64>,
}

impl Pronation {
    /// Pronation positive: about the distal direction a right forearm
    /// pronates clockwise seen from the hand (negative, right-handed), a
    /// left one the other way.
    fn sign(&self) -> f64 {
        match self.side {
            Some(Side::Left) => 1.0,
            _ => -1.0,
        }
    }

    fn converged(&self, r: &Reference) -> bool {
        let Some(a) = self.axis else { return false };
        let range = self.range.map_or(0.0, |(lo, hi)| hi - lo);
        self.stable >= 2 && range >= MIN_RANGE_DEG && a.angle(&r.distal).to_degrees() <= MAX_OFF_DISTAL_DEG
    }

    /// The zero pose: the first second held with the forearm horizontal —
    /// held meaning the forearm stays within [`HELD_DEG`] of where the
    /// second began relative to the upper arm (an arm held up unsupported
    /// sways by a degree or two, too fast for the boards' still test).
    fn seek_zero(&mut self, u: &BoardSample, f: &BoardSample, rel: &Q, r: &Reference) {
        let g = f.accel.try_normalize(1e-6).unwrap_or_else(V::z);
        let horizontal = g.dot(&r.distal).abs() <= HORIZONTAL_DEG.to_radians().sin();
        let slow = (f.gyro - rel.inverse() * u.gyro).norm() < HELD_RAD_S;
        let near = self.run.first.is_none_or(|q| q.angle_to(rel).to_degrees() <= HELD_DEG);
        if !(horizontal && slow && near) {
            self.run = StillRun::default();
            if !(horizontal && slow) {
                return;
            }
        }
        self.run.first.get_or_insert(*rel);
        let mut c = rel.coords;
        let first = self.run.sum;
        if first != [0.0; 4] && c.dot(&nalgebra::Vector4::from(first)) < 0.0 {
            c = -c;
        }
        for k in 0..4 {
            self.run.sum[k] += c[k];
        }
        let from = *self.run.from_t.get_or_insert(f.t);
        if f.t - from >= ZERO_STILL_S {
            self.zero = Some(Q::new_normalize(nalgebra::Quaternion::from(nalgebra::Vector4::from(self.run.sum))));
            self.zero_t = Some(f.t);
            self.run = StillRun::default();
        }
    }

    fn refit(&mut self, r: &Reference) {
        let eig = SymmetricEigen::new(self.sums);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let (l1, l2) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
        if l1 <= 0.0 || (l2.max(0.0) / l1).sqrt() > MAX_SECOND_AXIS {
            self.stable = 0;
            return;
        }
        let mut a: V = eig.eigenvectors.column(order[0]).into_owned();
        if a.dot(&r.distal) < 0.0 {
            a = -a;
        }
        let moved = self.axis.map_or(f64::INFINITY, |b| a.angle(&b).to_degrees());
        self.stable = if moved < STABLE_DEG { self.stable + 1 } else { 0 };
        self.axis = Some(a);
    }
}

impl JointMethod for Pronation {
    fn name(&self) -> &'static str {
        "pronation"
    }

    fn set_reference(&mut self, pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String> {
        let pairs = super::reference::still_part(pairs)?;
        let rel = super::mean_q(pairs.iter().map(|(u, f)| u.q.inverse() * f.q)).ok_or("no samples from both boards")?;
        let g: V = pairs.iter().map(|p| p.1.accel).sum::<V>() / pairs.len() as f64;
        // Hanging, the accelerometer reads +1 g up the forearm: distal is
        // the other way.
        let distal = (-g).try_normalize(1e-6).ok_or("the forearm board reads no gravity")?;
        *self = Pronation { reference: Some(Reference { rel, distal }), side: self.side, ..Default::default() };
        Ok(0.0)
    }

    fn update(&mut self, u: &BoardSample, f: &BoardSample) -> JointSample {
        let dt = self.last_t.map_or(0.0, |t| (f.t - t).clamp(0.0, 0.1));
        self.last_t = Some(f.t);
        let rel = u.q.inverse() * f.q;
        let euler = {
            let (r, p, y) = rel.euler_angles();
            [y.to_degrees(), p.to_degrees(), r.to_degrees()]
        };
        let limit = STILL_GYRO_RAD_S * 2.0;
        let still = u.gyro.norm() < limit && f.gyro.norm() < limit;
        let mut flags = if still { joint_flags::STILL } else { 0 };
        let Some(r) = self.reference else {
            self.trusted = false;
            return JointSample {
                t: f.t,
                angle_deg: 0.0,
                euler_deg: euler,
                uncertainty_deg: None,
                flags: flags | joint_flags::UNTRUSTED,
            };
        };
        flags |= joint_flags::REFERENCED;
        if self.zero.is_none() {
            self.seek_zero(u, f, &rel, &r);
        }
        let Some(zero) = self.zero else {
            // Before the zero pose: the rotation since the hanging pose,
            // for the display only.
            self.trusted = false;
            let a = self.sign() * twist_about(&(r.rel.inverse() * rel), &r.distal).to_degrees();
            return JointSample {
                t: f.t,
                angle_deg: super::flexion::wrap_deg(a),
                euler_deg: euler,
                uncertainty_deg: None,
                flags: flags | joint_flags::UNTRUSTED,
            };
        };
        // The forearm's rotation since the zero, in the forearm board's
        // frame: its rotation vector lies along the axis, whatever the
        // speed. (The relative angular velocity would too, but soft tissue
        // shakes the boards by a few degrees at several hertz, which in
        // angular velocity is as much as the turn itself.)
        let delta = zero.inverse() * rel;
        let turned = delta.scaled_axis();
        let w = f.gyro - rel.inverse() * u.gyro;
        if w.norm() > MOVING_RAD_S {
            self.moving_s += dt;
        }
        // Only a turn about (nearly) the forearm's length is a forearm
        // rotation. With the arm lowered after a test the rotation since
        // the zero is the elbow's extension — 90° about an axis across the
        // forearm, held for the whole rest — and summed in, it would be the
        // principal axis and keep every later test from converging.
        let large = turned.norm() >= FIT_FROM_DEG.to_radians();
        if large && turned.normalize().dot(&r.distal).abs() >= TURN_OFF_DISTAL_DEG.to_radians().cos() {
            self.sums += turned * turned.transpose() * dt;
            self.fitted_s += dt;
            if self.fitted_s >= self.next_refit_s {
                self.next_refit_s = self.fitted_s + REFIT_S;
                self.refit(&r);
            }
        }
        let axis = self.axis.unwrap_or(r.distal);
        let twist = twist_about(&delta, &axis);
        let angle = super::flexion::wrap_deg(self.sign() * twist.to_degrees());
        self.range = Some(self.range.map_or((angle, angle), |(lo, hi)| (lo.min(angle), hi.max(angle))));
        let swing = delta * Q::from_scaled_axis(axis * twist).inverse();
        let swing_deg = swing.angle().to_degrees();
        let u_deg = FLOOR_DEG.hypot(SLIP * angle).hypot(LEAK * swing_deg);
        let converged = self.converged(&r);
        if converged && self.converged_after_s.is_none() {
            self.converged_after_s = Some(self.moving_s);
        }
        self.trusted = converged && (u_deg <= MAX_TRUSTED_DEG || (self.trusted && u_deg <= LOSE_TRUST_DEG));
        if !self.trusted {
            flags |= joint_flags::UNTRUSTED;
        }
        JointSample { t: f.t, angle_deg: angle, euler_deg: euler, uncertainty_deg: Some(u_deg), flags }
    }

    fn reference_deg(&self) -> Option<f64> {
        self.reference.map(|_| 0.0)
    }

    /// Each recording is zeroed at its own thumb-up pose; what the axis fit
    /// learned of the forearm is kept.
    fn begin_recording(&mut self) {
        self.zero = None;
        self.zero_t = None;
        self.run = StillRun::default();
        self.range = None;
        self.trusted = false;
        self.last_t = None;
    }

    fn set_side(&mut self, side: Side) {
        self.side = Some(side);
    }

    fn status(&self) -> serde_json::Value {
        serde_json::json!({
            "zero_set": self.zero.is_some(),
            "zero_at_s": self.zero_t,
            "axis": self.axis.map(|a| [a.x, a.y, a.z]),
            "axis_from_distal_deg": match (self.axis, self.reference) {
                (Some(a), Some(r)) => Some(a.angle(&r.distal).to_degrees()),
                _ => None,
            },
            "movement_s": self.moving_s,
            "converged_after_s": self.converged_after_s,
            "side": self.side.unwrap_or(Side::Right),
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

    fn sample(t: f64, q: Q, gyro: V, accel: V) -> BoardSample {
        BoardSample { t, q, gyro, accel }
    }

    /// A synthetic right arm: upper board fixed, forearm board (on the
    /// hand, mounted at `mount`) turned by `flex` about an elbow axis tilted
    /// by a carrying angle, then by the pronation `psi` about the forearm's
    /// long axis; gravity and gyroscopes consistent with the motion.
    struct Arm {
        mount: Q,
        carrying: f64,
    }

    impl Arm {
        /// Forearm segment → earth. Hanging: distal = −z; the elbow axis −y
        /// (flexion moves the hand forward), pronation about the proximal
        /// axis +z positive for a right arm (ISB).
        fn segment(&self, flex_deg: f64, psi_deg: f64) -> Q {
            let elbow = Q::from_scaled_axis(-V::y() * flex_deg.to_radians())
                * Q::from_scaled_axis(V::x() * self.carrying.to_radians());
            elbow * Q::from_scaled_axis(V::z() * psi_deg.to_radians())
        }

        fn pairs(&self, script: &[(f64, f64, f64)], rate: f64) -> Vec<(BoardSample, BoardSample)> {
            let mut out = Vec::new();
            let n = (script.last().unwrap().0 * rate) as usize;
            let at = |t: f64| -> (f64, f64) {
                let i = script.partition_point(|s| s.0 <= t).clamp(1, script.len() - 1);
                let (a, b) = (script[i - 1], script[i]);
                let s = ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
                let s = s * s * (3.0 - 2.0 * s);
                (a.1 + (b.1 - a.1) * s, a.2 + (b.2 - a.2) * s)
            };
            let q_of = |t: f64| {
                let (fl, ps) = at(t);
                self.segment(fl, ps) * self.mount
            };
            for k in 0..n {
                let t = k as f64 / rate;
                let q = q_of(t);
                let (q0, q1) = (q_of(t - 1e-4), q_of(t + 1e-4));
                let gyro = (q0.inverse() * q1).scaled_axis() / 2e-4;
                let accel = q.inverse() * V::new(0.0, 0.0, 9.81);
                let up = sample(t, Q::identity(), V::zeros(), V::new(0.0, 0.0, 9.81));
                out.push((up, sample(t, q, gyro, accel)));
            }
            out
        }
    }

    fn run(arm: &Arm, side: Side, script: &[(f64, f64, f64)]) -> (Pronation, Vec<JointSample>) {
        let pairs = arm.pairs(script, 100.0);
        let mut m = Pronation::default();
        m.set_reference(&pairs[..200]).unwrap();
        m.set_side(side);
        m.begin_recording();
        let out = pairs[200..].iter().map(|(u, f)| m.update(u, f)).collect();
        (m, out)
    }

    /// Hanging 2 s, bend to 90° thumb up, hold, then pronate 80°, back,
    /// supinate 85°, back, twice.
    fn script(wobble: f64) -> Vec<(f64, f64, f64)> {
        vec![
            (0.0, 0.0, 0.0),
            (2.0, 0.0, 0.0),
            (3.5, 90.0, 0.0),
            (5.5, 90.0, 0.0),
            (7.0, 90.0 + wobble, 80.0),
            (8.5, 90.0, 0.0),
            (10.0, 90.0 - wobble, -85.0),
            (11.5, 90.0, 0.0),
            (13.0, 90.0 + wobble, 80.0),
            (14.5, 90.0, 0.0),
            (16.0, 90.0 - wobble, -85.0),
            (17.5, 90.0, 0.0),
        ]
    }

    #[test]
    fn the_angle_is_pronation_positive_from_thumb_up_on_any_mounting() {
        for (i, mount) in [Q::identity(), Q::from_euler_angles(0.7, -1.2, 2.5), Q::from_euler_angles(-2.0, 0.4, 1.0)]
            .into_iter()
            .enumerate()
        {
            let arm = Arm { mount, carrying: 12.0 };
            let (m, out) = run(&arm, Side::Right, &script(0.0));
            assert!(m.zero.is_some(), "mount {i}: zero taken");
            let trusted: Vec<_> = out.iter().filter(|j| j.trusted()).collect();
            assert!(trusted.len() > out.len() / 3, "mount {i}: {} of {} trusted", trusted.len(), out.len());
            let max = trusted.iter().map(|j| j.angle_deg).fold(f64::MIN, f64::max);
            let min = trusted.iter().map(|j| j.angle_deg).fold(f64::MAX, f64::min);
            assert!((max - 80.0).abs() < 1.0, "mount {i}: pronation {max}");
            assert!((min + 85.0).abs() < 1.0, "mount {i}: supination {min}");
        }
    }

    #[test]
    fn a_left_arm_pronates_positive_too() {
        // The mirror image of the right arm's motion: pronation turns the
        // other way about the distal axis.
        let arm = Arm { mount: Q::from_euler_angles(0.3, 0.2, -0.4), carrying: 0.0 };
        let mirrored: Vec<_> = script(0.0).into_iter().map(|(t, f, p)| (t, f, -p)).collect();
        let (_, out) = run(&arm, Side::Left, &mirrored);
        let max = out.iter().filter(|j| j.trusted()).map(|j| j.angle_deg).fold(f64::MIN, f64::max);
        assert!((max - 80.0).abs() < 1.0, "pronation {max}");
    }

    #[test]
    fn elbow_wobble_about_a_tilted_axis_is_counted_in_the_uncertainty() {
        let arm = Arm { mount: Q::from_euler_angles(0.5, 0.5, 0.5), carrying: 20.0 };
        let (_, out) = run(&arm, Side::Right, &script(10.0));
        let truth = |t: f64| {
            let s = script(10.0);
            let i = s.partition_point(|x| x.0 <= t).clamp(1, s.len() - 1);
            let (a, b) = (s[i - 1], s[i]);
            let x = ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            let x = x * x * (3.0 - 2.0 * x);
            a.2 + (b.2 - a.2) * x
        };
        let mut worst: f64 = 0.0;
        for j in out.iter().filter(|j| j.trusted()) {
            let e = (j.angle_deg - truth(j.t)).abs();
            worst = worst.max(e);
            assert!(e <= 2.0 * j.uncertainty_deg.unwrap(), "t {:.2}: error {e:.2} u {:?}", j.t, j.uncertainty_deg);
        }
        eprintln!("worst trusted error with 10° of wobble: {worst:.2}°");
        assert!(worst > 1.0, "the wobble leaks in ({worst:.2}°): the test sees what it means to");
    }

    #[test]
    fn nothing_is_trusted_before_the_zero_pose_or_without_a_reference() {
        let arm = Arm { mount: Q::identity(), carrying: 10.0 };
        let pairs = arm.pairs(&script(0.0), 100.0);
        let mut m = Pronation::default();
        assert!(pairs.iter().take(300).all(|(u, f)| !m.update(u, f).trusted()));
        m.set_reference(&pairs[..200]).unwrap();
        m.begin_recording();
        // Hanging, then bending: no zero yet.
        assert!(pairs[200..450].iter().all(|(u, f)| !m.update(u, f).trusted()));
    }

    #[test]
    fn flexion_is_not_taken_for_a_forearm_rotation() {
        // After the zero pose the elbow flexes and extends: the fitted axis
        // is the elbow's, far from the distal direction — never trusted.
        let arm = Arm { mount: Q::from_euler_angles(0.2, 0.1, 0.3), carrying: 10.0 };
        let s = vec![
            (0.0, 0.0, 0.0),
            (2.0, 0.0, 0.0),
            (3.5, 90.0, 0.0),
            (5.5, 90.0, 0.0),
            (7.0, 30.0, 0.0),
            (8.5, 130.0, 0.0),
            (10.0, 30.0, 0.0),
            (11.5, 130.0, 0.0),
            (13.0, 90.0, 0.0),
        ];
        let (_, out) = run(&arm, Side::Right, &s);
        assert!(out.iter().all(|j| !j.trusted()));
    }

    /// `n` tests in a row, each its own recording, with the arm lowered
    /// and resting 40 s hanging between them (the last test's zero still
    /// the last one through the rest): each test's samples, its rest left
    /// out.
    fn tests_with_rests(arm: &Arm, n: usize) -> Vec<Vec<JointSample>> {
        let first = script(0.0);
        let end = first.last().unwrap().0;
        let (mut s, mut starts) = (first.clone(), Vec::new());
        for k in 1..n {
            let rest_end = end + (k - 1) as f64 * (end + 39.5) + 41.5;
            s.push((rest_end - 40.0, 0.0, 0.0));
            s.push((rest_end, 0.0, 0.0));
            let again = rest_end - 2.0;
            starts.push(((again + 2.0) * 100.0) as usize);
            s.extend(first.iter().skip(2).map(|&(t, f, p)| (t + again, f, p)));
        }
        let pairs = arm.pairs(&s, 100.0);
        let mut m = Pronation::default();
        m.set_reference(&pairs[..200]).unwrap();
        m.set_side(Side::Right);
        m.begin_recording();
        let mut out = vec![Vec::new()];
        for (k, (u, f)) in pairs.iter().enumerate().skip(200) {
            if starts.contains(&k) {
                m.begin_recording();
                out.push(Vec::new());
            }
            out.last_mut().unwrap().push(m.update(u, f));
        }
        // Each recording's test, without the rest that follows it.
        let test_len = ((end - 2.0) * 100.0) as usize;
        out.iter_mut().for_each(|t| t.truncate(test_len));
        out
    }

    /// A test's trusted share, and its trusted extremes.
    fn assert_test_trusted(what: &str, test: &[JointSample]) {
        let trusted: Vec<_> = test.iter().filter(|j| j.trusted()).collect();
        assert!(trusted.len() > test.len() / 3, "{what}: {} of {} trusted", trusted.len(), test.len());
        let max = trusted.iter().map(|j| j.angle_deg).fold(f64::MIN, f64::max);
        let min = trusted.iter().map(|j| j.angle_deg).fold(f64::MAX, f64::min);
        assert!((max - 80.0).abs() < 1.0 && (min + 85.0).abs() < 1.0, "{what}: pronation {max}, supination {min}");
    }

    #[test]
    fn a_second_test_after_the_arm_rested_hanging_is_trusted_too() {
        // The rest is a 90° rotation across the forearm since the zero: it
        // is no forearm rotation, and the second test converges as the
        // first did.
        let arm = Arm { mount: Q::from_euler_angles(0.4, -0.3, 1.1), carrying: 15.0 };
        let tests = tests_with_rests(&arm, 2);
        assert_test_trusted("second test", &tests[1]);
    }

    #[test]
    fn a_clinic_s_morning_of_tests_and_rests_stays_trusted() {
        // Soak: twelve tests with 40 s rests (about 12 minutes of one
        // connection); the fit's sums keep growing and must keep serving.
        let arm = Arm { mount: Q::from_euler_angles(-0.9, 0.6, 2.2), carrying: 20.0 };
        let tests = tests_with_rests(&arm, 12);
        assert_eq!(tests.len(), 12);
        for (k, test) in tests.iter().enumerate() {
            assert_test_trusted(&format!("test {}", k + 1), test);
        }
    }

    #[test]
    fn state_round_trips() {
        let arm = Arm { mount: Q::identity(), carrying: 10.0 };
        let (m, _) = run(&arm, Side::Left, &script(0.0));
        let mut n = Pronation::default();
        n.restore(&m.state()).unwrap();
        assert_eq!(n.state(), m.state());
    }
}
