//! What the hinge cannot explain, sample by sample: the two boards' flexion
//! axes, brought into one frame, should coincide; where they wobble apart
//! faster than a fit or a heading can change, the boards move on the skin
//! (soft tissue), and the same motion about the axis itself (which no
//! measurement can see) is as large, on average, as about each axis across
//! it.
//!
//! Why a wobble and not the fit's residual: the residual is one figure for
//! the whole fit, so a session with one burst of fast repetitions would be
//! untrusted at rest too (tried in session 7: it untrusted more good
//! sessions than bad ones). The wobble follows the movement: it is there
//! while the muscles work and gone when they rest.

use super::V;

/// Changes slower than this (s) are the fit's or the heading's, not the
/// skin's: they leave the wobble (a high-pass at about 0.3 Hz).
const SLOW_S: f64 = 0.5;
/// Time constant of the wobble's mean square, s: about one fast
/// repetition, so it rises within it and falls within a rest.
const MEAN_S: f64 = 1.0;

#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Wobble {
    /// The axes' misalignment, low-passed (degrees, a rotation vector).
    slow: Option<[f64; 3]>,
    /// The fast part's mean square, °² (both directions across the axis).
    mean_square: f64,
}

impl Wobble {
    /// One sample: the upper arm's axis `a` and the forearm's `b` in one
    /// frame (unit vectors). Returns the variance this says the flexion
    /// angle has, °² (one of the three directions of the skin's motion).
    pub fn update(&mut self, a: &V, b: &V, dt: f64) -> f64 {
        let m = a.cross(b).map(f64::to_degrees);
        let slow = V::from(*self.slow.get_or_insert([m.x, m.y, m.z]));
        let slow = slow + (m - slow) * (dt / SLOW_S).min(1.0);
        self.slow = Some([slow.x, slow.y, slow.z]);
        let fast = (m - slow).norm_squared();
        self.mean_square += (dt / MEAN_S).min(1.0) * (fast - self.mean_square);
        self.variance()
    }

    /// The flexion angle's variance from the wobble, °².
    pub fn variance(&self) -> f64 {
        0.5 * self.mean_square
    }

    /// The axes were refitted: the step from the old axes to the new ones is
    /// the fit's, not the skin's, so the slow part starts again from the
    /// next sample (the wobble seen so far stays).
    pub fn refitted(&mut self) {
        self.slow = None;
    }

    /// Forgets everything (a board's restart).
    pub fn reset(&mut self) {
        *self = Wobble::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tilted(deg: f64, about: V) -> V {
        nalgebra::UnitQuaternion::from_scaled_axis(about * deg.to_radians()) * V::z()
    }

    #[test]
    fn a_still_misalignment_is_no_wobble() {
        // A fit's axes 5° apart (a heading not yet tracked) do not wobble.
        let mut w = Wobble::default();
        let mut v = 0.0;
        for _ in 0..1000 {
            v = w.update(&V::z(), &tilted(5.0, V::x()), 0.01);
        }
        assert!(v < 0.01, "{v}");
    }

    #[test]
    fn a_skin_wobble_of_3_degrees_says_about_2_degrees_about_the_axis() {
        // 3° amplitude at 4 Hz across the axis, in one direction: RMS 2.1°
        // across, so 1.5° expected about the axis (the mean square over
        // two directions halved).
        let mut w = Wobble::default();
        let mut v = 0.0;
        for i in 0..1000 {
            let t = i as f64 * 0.01;
            let wobble = 3.0 * (2.0 * std::f64::consts::PI * 4.0 * t).sin();
            v = w.update(&V::z(), &tilted(wobble, V::x()), 0.01);
        }
        assert!((1.2..1.8).contains(&v.sqrt()), "{}", v.sqrt());
        // And it fades at rest: to under a tenth of that within 5 s.
        for _ in 0..500 {
            v = w.update(&V::z(), &V::z(), 0.01);
        }
        assert!(v.sqrt() < 0.15, "{}", v.sqrt());
    }
}
