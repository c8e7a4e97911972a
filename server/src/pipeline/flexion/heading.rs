//! The boards' relative heading drift, measured where the hinge cannot see
//! it: while both boards are still, neither turns, so any change of their
//! headings is the fusion filters' drift (residual gyroscope bias about the
//! vertical). The slope over each still period is the drift rate, and it is
//! taken off continuously until the next still period measures it again.
//! Filters that estimate their bias at rest drift little and measure ~0.
//!
//! A still period cannot tell drift from a real turn too slow to see (an
//! elbow settling by a fraction of a degree a second about a near-vertical
//! axis, a shoulder easing back): taken as drift, 0.3 °/s of it turned a
//! simulated session's angle by 20° in 100 s. So each still period is one
//! measurement of a rate that is near zero on calibrated boards
//! ([`PRIOR_DPS`]), weighed as what it is ([`PERIOD_DPS`]): a real drift,
//! seen in every still period, is learned over a few; a slow turn in one
//! moves the rate by a fraction.
//!
//! The rate itself changes, as the gyroscopes' biases walk
//! ([`super::bias::GYRO_WALK_DPS_PER_RT_S`]): what a still period measured
//! becomes less certain with the time since, so a later one teaches more.

/// How large the relative drift rate is before any still period, °/s (one
/// standard deviation): the boards calibrate their gyroscopes at start.
pub const PRIOR_DPS: f64 = 0.1;
/// What a still period of [`MIN_STILL_S`] says about the drift rate, °/s:
/// the slow real turns that pass for stillness. A longer one says more (a
/// patient asked to hold still for the reference does hold still): the
/// variance shrinks with the period's length.
pub const PERIOD_DPS: f64 = 0.15;
use crate::pipeline::{twist_z, Q};

/// A still period shorter than this gives no rate (too noisy).
pub const MIN_STILL_S: f64 = 1.5;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct StillPeriod {
    t0: f64,
    qu0: Q,
    qf0: Q,
    /// Time since t0 of the newest sample.
    span: f64,
    n: f64,
    st: f64,
    sy: f64,
    stt: f64,
    sty: f64,
}

impl StillPeriod {
    fn slope(&self) -> Option<f64> {
        let d = self.n * self.stt - self.st * self.st;
        (self.n >= 20.0 && d > 1e-12).then(|| (self.n * self.sty - self.st * self.sy) / d)
    }
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct HeadingDrift {
    /// Drift rate of the forearm's heading relative to the upper arm's,
    /// rad/s, from the last still period long enough to tell.
    pub rate: Option<f64>,
    /// The rate's variance, (rad/s)² (`None`: the prior's).
    #[serde(default)]
    rate_var: Option<f64>,
    /// When the rate was last measured (its variance grows from there).
    #[serde(default)]
    measured_t: Option<f64>,
    /// The correction to turn the forearm by now, rad (−∫ rate dt).
    pub correction: f64,
    still: Option<StillPeriod>,
    last_t: Option<f64>,
}

impl HeadingDrift {
    /// One sample: time, the two orientations, whether both boards are still.
    pub fn update(&mut self, t: f64, qu: &Q, qf: &Q, still: bool) -> f64 {
        if let (Some(last), Some(rate)) = (self.last_t, self.rate) {
            // A long gap (a board dropped out) still drifts, but by no more
            // than a second's worth per sample: the rate is an estimate.
            self.correction -= rate * (t - last).clamp(0.0, 1.0);
        }
        self.last_t = Some(t);
        if still {
            let p = self.still.get_or_insert_with(|| StillPeriod { t0: t, qu0: *qu, qf0: *qf, ..Default::default() });
            let d = wrap(twist_z(&(qf * p.qf0.inverse())) - twist_z(&(qu * p.qu0.inverse())));
            let x = t - p.t0;
            p.span = x;
            p.n += 1.0;
            p.st += x;
            p.sy += d;
            p.stt += x * x;
            p.sty += x * d;
        } else if let Some(p) = self.still.take() {
            if p.span >= MIN_STILL_S {
                if let Some(s) = p.slope() {
                    let r0 = self.rate.unwrap_or(0.0);
                    // Two boards' biases walk apart (about the vertical).
                    let walk = 2.0 * super::bias::walk_var_per_s();
                    let v0 = super::bias::variance_at(
                        self.rate_var,
                        self.measured_t,
                        t,
                        walk,
                        PRIOR_DPS.to_radians().powi(2),
                    );
                    self.measured_t = Some(t);
                    let k = v0 / (v0 + PERIOD_DPS.to_radians().powi(2) * MIN_STILL_S / p.span);
                    self.rate = Some(r0 + k * (s - r0));
                    self.rate_var = Some((1.0 - k) * v0);
                }
            }
        }
        self.correction
    }

    /// Takes what another estimate (over the reference period) learned.
    pub fn adopt(&mut self, other: &HeadingDrift) {
        self.rate = other.rate;
        self.rate_var = other.rate_var;
        self.measured_t = other.measured_t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::V;

    /// `periods` cycles of `still_s` still and 7 s "moving", the forearm's
    /// heading turning at `rate` throughout; the correction's error over
    /// the last moving part, rad, and the estimate.
    fn run(rate: f64, periods: usize, still_s: f64) -> (f64, HeadingDrift) {
        let mut h = HeadingDrift::default();
        let qu = Q::from_scaled_axis(V::new(0.3, 0.0, 0.0));
        let forearm = |t: f64| Q::from_axis_angle(&V::z_axis(), rate * t) * Q::from_scaled_axis(V::new(0.0, 1.0, 0.0));
        let cycle = still_s + 7.0;
        let (mut t, mut worst) = (0.0, 0.0f64);
        let end = cycle * periods as f64;
        let mut from: Option<(f64, f64)> = None;
        while t < end {
            let c = h.update(t, &qu, &forearm(t), t % cycle < still_s);
            if t > end - 7.0 {
                // The correction undoes the drift since the last still period.
                let (t0, c0) = *from.get_or_insert((t, c));
                worst = worst.max((c - c0 + rate * (t - t0)).abs());
            }
            t += 0.01;
        }
        (worst, h)
    }

    #[test]
    fn learns_a_drift_seen_in_every_still_period_and_removes_it_in_motion() {
        let rate = 0.2f64.to_radians(); // 0.2 °/s of relative drift
        let (worst, many) = run(rate, 16, 3.0);
        assert!((many.rate.unwrap() - rate).abs() < 0.1 * rate, "{}", many.rate.unwrap().to_degrees());
        // The last 7 s of movement at most 10 % off: within 0.14°.
        assert!(worst < 0.14f64.to_radians(), "{}", worst.to_degrees());
    }

    #[test]
    fn one_short_still_period_is_not_taken_at_its_word() {
        // 1.6 s in which the joint settled at 0.3 °/s: it could be drift,
        // but it is as likely a slow real turn (see the module's comment).
        let rate = 0.3f64.to_radians();
        let (_, once) = run(rate, 1, 1.6);
        let learned = once.rate.unwrap();
        assert!(learned > 0.0 && learned < 0.5 * rate, "{}", learned.to_degrees());
    }

    /// Still periods of `still_s` from `t0`, one per `every` seconds, the
    /// forearm's heading turning at `rate` in each; the time after.
    fn still_periods(h: &mut HeadingDrift, t0: f64, n: usize, still_s: f64, every: f64, rate: f64) -> f64 {
        let qu = Q::identity();
        let mut t = t0;
        for k in 0..n {
            let start = t0 + k as f64 * every;
            t = start;
            while t < start + still_s {
                h.update(t, &qu, &Q::from_axis_angle(&V::z_axis(), rate * (t - start)), true);
                t += 0.01;
            }
            h.update(t, &qu, &qu, false);
        }
        t
    }

    #[test]
    fn a_drift_rate_that_changed_since_the_last_still_periods_is_learned_again() {
        let (old, new) = (0.0, 0.1f64.to_radians());
        let learned_after = |gap: f64| {
            let mut h = HeadingDrift::default();
            let t = still_periods(&mut h, 0.0, 20, 5.0, 10.0, old);
            let before = h.rate.unwrap();
            still_periods(&mut h, t + gap, 1, 5.0, 10.0, new);
            (h.rate.unwrap() - before) / (new - old)
        };
        // Ten minutes on, the biases have walked (two boards at 0.002
        // °/s/√s: 0.07 °/s apart): the period teaches much of the change
        // (0.45; 0.05 without the walk)...
        let late = learned_after(600.0);
        assert!(late > 0.3, "{late:.3}");
        // ...and a second on, little: the rate measured just before holds.
        let soon = learned_after(1.0);
        assert!(soon < 0.15 && soon < late / 3.0, "{soon:.3}");
    }

    #[test]
    fn a_short_still_period_gives_no_rate() {
        let mut h = HeadingDrift::default();
        let q = Q::identity();
        for k in 0..100 {
            h.update(k as f64 * 0.01, &q, &q, k < 50);
        }
        assert!(h.rate.is_none());
        assert_eq!(h.correction, 0.0);
    }
}
