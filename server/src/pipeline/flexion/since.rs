//! The gyroscopes integrated since a still reference: the angle about axes
//! that are fitted only later, as the gyroscopes alone would have carried
//! it from the reference's 0°.
//!
//! With the flexion axis vertical, gravity sees no flexion and the
//! orientations cannot pull the carried angle: it keeps the error it starts
//! with. It starts, when the fit converges, from the angle shown so far —
//! the relative orientation projected on its own mean axis
//! ([`super::provisional`]), whose uncertainty is the rotation off that axis
//! at that moment. That is a bound, not the error: most of the off-axis
//! rotation (pronation, the skin's give at the peak of a repetition) turns
//! the axis, not the projected angle, and what the skin adds to both the
//! projection and the gyroscopes passes with the movement. A therapist's
//! protocol with the arm abducted 90° (the simulated cohort's `90f` cells,
//! P2 or free placement) was untrusted for 14–19 % of its movement, some
//! sessions for 60–70 % with a trusted RMSE of 0.3–1.1° in their slowest
//! block, for an uncertainty of 4° that nothing afterwards could shrink.
//!
//! The integral needs no axis until it is read: the axes are fixed in the
//! boards' frames, so the rate's integral about them is each board's summed
//! gyroscope dotted with its axis. Its distance from the shown angle is
//! what a carry started there keeps for good.

use super::super::{BoardSample, V};
use super::carry;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SinceReference {
    /// Each board's gyroscope summed over time (sensor frames), rad.
    upper: V,
    forearm: V,
    /// The time summed, s.
    seconds: f64,
}

impl SinceReference {
    /// From a still reference window whose middle (the reference's instant)
    /// is `middle`, the stream having reached `last_t`: what the stream has
    /// already passed of the window after its middle is in the sum (it
    /// will not be seen again). None where the stream is already past the
    /// window's end: what the joint did since is not in the window.
    pub fn from_window(pairs: &[(BoardSample, BoardSample)], middle: f64, last_t: Option<f64>) -> Option<Self> {
        let mut s = SinceReference::default();
        let Some(last) = last_t.filter(|&l| l > middle) else { return Some(s) };
        if pairs.last().is_none_or(|(_, f)| last > f.t + 0.1) {
            return None;
        }
        for w in pairs.windows(2) {
            let (u, f) = &w[1];
            if f.t > middle && f.t <= last {
                s.add(&u.gyro, &f.gyro, (f.t - w[0].1.t).clamp(0.0, 0.1));
            }
        }
        Some(s)
    }

    /// One pair of gyroscope readings, rad/s, held for `dt` seconds.
    pub fn add(&mut self, upper: &V, forearm: &V, dt: f64) {
        self.upper += upper * dt;
        self.forearm += forearm * dt;
        self.seconds += dt;
    }

    /// The angle turned since the reference about the axes `(j1, j2)`
    /// (upper and forearm sensor frames) with each board's `bias` taken off,
    /// degrees, and its uncertainty: what the carried angle itself counts
    /// for the gyroscopes alone ([`carry::gyro_only_variance`]: the bias
    /// left after the still periods, their walk and the scale error), so
    /// that the start is judged as the carry after it is. (The biases' own
    /// variance, counted as well, untrusted the cohort's subject whose
    /// reference rest is dropped as tilted — its gyroscopes and the angle
    /// shown agreeing to 0.03° — for a quarter of its movement while
    /// nothing else changed.)
    pub fn angle_deg(&self, axes: (V, V), bias: &[V; 2]) -> (f64, f64) {
        let t = self.seconds;
        let angle = carry::about_axes_deg(axes, &self.upper, &self.forearm, &bias.map(|b| b * t));
        (angle, carry::gyro_only_variance(angle, t).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Q;

    fn sample(t: f64, gyro: V) -> BoardSample {
        BoardSample { t, q: Q::identity(), gyro, accel: V::new(0.0, 0.0, 9.81) }
    }

    #[test]
    fn the_angle_about_axes_read_later_is_the_rate_integrated_with_the_biases_off() {
        // The forearm turns 60° about its y axis in 2 s while the upper arm
        // turns 5° about its x axis; both read a bias.
        let (bu, bf) = (V::new(0.01, 0.0, 0.0), V::new(0.0, -0.02, 0.0));
        let mut s = SinceReference::default();
        let dt = 0.005;
        for _ in 0..400 {
            let wf = V::y() * 30f64.to_radians() + bf;
            let wu = V::x() * 2.5f64.to_radians() + bu;
            s.add(&wu, &wf, dt);
        }
        let (angle, u) = s.angle_deg((V::x(), V::y()), &[bu, bf]);
        assert!((angle - 55.0).abs() < 1e-6, "{angle}");
        // Without the biases taken off it is what they turned in 2 s.
        let (raw, _) = s.angle_deg((V::x(), V::y()), &[V::zeros(); 2]);
        assert!((raw - angle - (-0.02f64 - 0.01).to_degrees() * 2.0).abs() < 1e-6, "{raw}");
        // 2 % of 55° and 2 s of walk.
        assert!((u - carry::gyro_only_variance(55.0, 2.0).sqrt()).abs() < 1e-6 && u > 1.1 && u < 1.3, "{u}");
    }

    #[test]
    fn a_window_the_stream_has_passed_counts_from_its_middle() {
        // Still at a 0.1 rad/s bias on the forearm, 2 s at 100 Hz; the
        // stream is 1.5 s in, the middle at 1 s: half a second is summed.
        let pairs: Vec<_> = (0..=200)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                (sample(t, V::zeros()), sample(t, V::y() * 0.1))
            })
            .collect();
        let s = SinceReference::from_window(&pairs, 1.0, Some(1.5)).unwrap();
        assert!((s.seconds - 0.5).abs() < 1e-9, "{}", s.seconds);
        assert!((s.forearm.y - 0.05).abs() < 1e-9, "{}", s.forearm.y);
        // Before the stream reaches the middle, nothing is.
        assert_eq!(SinceReference::from_window(&pairs, 1.0, Some(0.5)), Some(SinceReference::default()));
        assert_eq!(SinceReference::from_window(&pairs, 1.0, None), Some(SinceReference::default()));
        // Long past the window's end, the sum cannot start at the reference.
        assert_eq!(SinceReference::from_window(&pairs, 1.0, Some(5.0)), None);
    }
}
