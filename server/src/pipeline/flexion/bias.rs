//! The boards' residual gyroscope biases, for the angle the gyroscopes
//! carry: what each board reads over the still periods.
//!
//! A still period cannot tell a bias from a real turn too slow to pass
//! for movement (an arm settling at 0.5 °/s; a shoulder easing back): one
//! such period taken as the bias turned a simulated session's carried
//! angle by 0.5 °/s for the rest of it. So, as the boards' own filter does
//! (`gonio_firmware::fusion::gonio`), each period is one measurement of a
//! bias that is near zero on calibrated boards, weighed by its length, and
//! a period in which a board's accelerometer turned (a slow turn about a
//! horizontal axis, which it can see) is not a rest at all.

use super::super::{BoardSample, V};
use super::heading::MIN_STILL_S;
/// The bias before any still period, rad/s (0.3 °/s: the boards calibrate
/// at start; uncalibrated data's first still period — the reference —
/// still teaches it at once).
const PRIOR: f64 = 0.3 * std::f64::consts::PI / 180.0;
/// What one second of stillness says about the bias, rad/s (0.2 °/s).
const PER_SECOND: f64 = 0.2 * std::f64::consts::PI / 180.0;
/// How fast a calibrated board's bias walks, °/s per √s (each axis): its
/// estimate loses certainty between still periods, so that a bias that has
/// moved since is learned again rather than averaged with the old one.
/// Measured on real boards: the largest change of the mean gyroscope
/// reading between two rests of one BROAD trial is 0.010 °/s in 31 s
/// (trial 14), 0.0018 °/s/√s (`cargo run --release -p gonio-bench --bin
/// broad -- rest-bias DIR`). Without it, a simulated session whose biases
/// walk at 0.005 °/s/√s (2.5 times this) for 245 s with the axis vertical
/// (holdout H `1200007`) kept its first rests' bias and drifted 12° by the
/// end.
pub const GYRO_WALK_DPS_PER_RT_S: f64 = 0.002;

/// [`GYRO_WALK_DPS_PER_RT_S`]'s variance per second, (rad/s)²/s.
pub fn walk_var_per_s() -> f64 {
    GYRO_WALK_DPS_PER_RT_S.to_radians().powi(2)
}

/// The variance of an estimate from still periods when the next one is
/// measured at `now`: `prior` before any, and what the last left
/// (`var`, measured at `measured_t`) grown by `walk_per_s` per second since
/// (none where the time is not known: state saved before it was kept).
pub fn variance_at(var: Option<f64>, measured_t: Option<f64>, now: f64, walk_per_s: f64, prior: f64) -> f64 {
    match (var, measured_t) {
        (Some(v), Some(at)) => v + walk_per_s * (now - at).max(0.0),
        (Some(v), None) => v,
        (None, _) => prior,
    }
}
/// How far a board's accelerometer may turn in a still period, rad (0.5°).
const TILT: f64 = 0.5 * std::f64::consts::PI / 180.0;

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Period {
    t0: f64,
    t: f64,
    sum: [V; 2],
    n: f64,
    /// Each board's accelerometer direction at the start.
    start: [V; 2],
    tilted: bool,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct RestBias {
    /// The biases (sensor frames), rad/s.
    pub bias: [V; 2],
    /// Their variance, (rad/s)² (`None`: the prior's).
    var: Option<f64>,
    /// When the biases were last measured (the end of that period).
    #[serde(default)]
    measured_t: Option<f64>,
    period: Option<Period>,
    /// The first sample's time (before any rest, the biases are as old).
    #[serde(default)]
    first_t: Option<f64>,
}

impl RestBias {
    /// Seconds at `t` since the biases were last measured (since the first
    /// sample before any rest).
    pub fn since_measured(&self, t: f64) -> f64 {
        self.measured_t.or(self.first_t).map_or(0.0, |m| (t - m).max(0.0))
    }

    /// One pair of samples, and whether both boards are still.
    pub fn update(&mut self, u: &BoardSample, f: &BoardSample, still: bool) {
        self.first_t.get_or_insert(u.t);
        let dirs = [u.accel.try_normalize(1e-9), f.accel.try_normalize(1e-9)];
        if still {
            let p = self.period.get_or_insert_with(|| Period {
                t0: u.t,
                start: dirs.map(|d| d.unwrap_or_else(V::z)),
                ..Period::default()
            });
            p.t = u.t;
            p.sum[0] += u.gyro;
            p.sum[1] += f.gyro;
            p.n += 1.0;
            for (d, s) in dirs.iter().zip(&p.start) {
                if d.is_some_and(|d| d.cross(s).norm() > TILT) {
                    p.tilted = true;
                }
            }
        } else if let Some(p) = self.period.take() {
            let span = p.t - p.t0;
            if span >= MIN_STILL_S && p.n > 0.0 && !p.tilted {
                let v0 = variance_at(self.var, self.measured_t, p.t, walk_var_per_s(), PRIOR * PRIOR);
                self.measured_t = Some(p.t);
                let k = v0 / (v0 + PER_SECOND * PER_SECOND / span);
                for i in 0..2 {
                    self.bias[i] += (p.sum[i] / p.n - self.bias[i]) * k;
                }
                self.var = Some((1.0 - k) * v0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Q;

    fn sample(t: f64, gyro: V, accel: V) -> BoardSample {
        BoardSample { t, q: Q::identity(), gyro, accel }
    }

    /// `seconds` still at `gyro` on the forearm (upper: zero), then a moving
    /// sample to close the period; the accelerometer turning at `tilt_rate`.
    fn period(b: &mut RestBias, t0: f64, seconds: f64, gyro: V, tilt_rate: f64) -> f64 {
        let mut t = t0;
        while t < t0 + seconds {
            let a = Q::from_scaled_axis(V::x() * tilt_rate * (t - t0)) * V::new(0.0, 0.0, 9.81);
            b.update(&sample(t, V::zeros(), V::new(0.0, 0.0, 9.81)), &sample(t, gyro, a), true);
            t += 0.01;
        }
        b.update(&sample(t, V::zeros(), V::z()), &sample(t, V::zeros(), V::z()), false);
        t
    }

    #[test]
    fn a_bias_that_walked_since_the_last_rests_is_learned_again() {
        // Twenty rests of 5 s make the estimate sure of the bias...
        let mut b = RestBias::default();
        let old = V::new(0.0, 0.0, 0.002);
        let mut t = 0.0;
        for _ in 0..20 {
            t = period(&mut b, t + 1.0, 5.0, old, 0.0);
        }
        // ...which, ten minutes later, has moved by 0.1 °/s about z.
        let new = old + V::new(0.0, 0.0, 0.1f64.to_radians());
        let before = b.bias[1];
        period(&mut b, t + 600.0, 5.0, new, 0.0);
        let learned = (b.bias[1] - before).norm() / (new - old).norm();
        // The walk over ten minutes (0.05 °/s at 0.002 °/s/√s) makes the
        // estimate as unsure as that: the rest teaches 0.27 of the
        // change, where without it, averaged with a hundred seconds of
        // old rests, it taught 5 %.
        assert!(learned > 0.2, "{:.3} of the change learned", learned);
        // The same rest a second after the last: the old bias still holds.
        let mut soon = RestBias::default();
        let mut t = 0.0;
        for _ in 0..20 {
            t = period(&mut soon, t + 1.0, 5.0, old, 0.0);
        }
        let before = soon.bias[1];
        period(&mut soon, t + 1.0, 5.0, new, 0.0);
        assert!((soon.bias[1] - before).norm() / (new - old).norm() < 0.1);
    }

    #[test]
    fn the_first_long_rest_teaches_the_bias_and_a_short_slow_turn_does_not() {
        let mut b = RestBias::default();
        let bias = V::new(0.004, -0.002, 0.003); // ~0.3 °/s
        let t = period(&mut b, 0.0, 5.0, bias, 0.0);
        assert!((b.bias[1] - bias).norm() < 0.2 * bias.norm(), "{:?}", b.bias[1]);
        // Later, 2 s of a 0.5 °/s turn about the vertical (the accelerometer
        // cannot see it): the estimate moves by a fraction of it.
        let before = b.bias[1];
        let turn = V::new(0.0, 0.0, 0.5f64.to_radians());
        period(&mut b, t + 1.0, 2.0, bias + turn, 0.0);
        let moved = (b.bias[1] - before).norm();
        assert!(moved < 0.3 * turn.norm(), "moved {:.3} °/s", moved.to_degrees());
        // About a horizontal axis, which tilts the accelerometer: no rest.
        let before = b.bias[1];
        period(&mut b, t + 10.0, 3.0, bias + V::x() * 1f64.to_radians(), 1f64.to_radians());
        assert_eq!(b.bias[1], before);
    }
}
