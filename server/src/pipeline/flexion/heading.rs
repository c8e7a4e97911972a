//! The boards' relative heading drift, measured where the hinge cannot see
//! it: while both boards are still, neither turns, so any change of their
//! headings is the fusion filters' drift (residual gyroscope bias about the
//! vertical). The slope over each still period is the drift rate, and it is
//! taken off continuously until the next still period measures it again.
//! Filters that estimate their bias at rest drift little and measure ~0.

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
                    self.rate = Some(s);
                }
            }
        }
        self.correction
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::V;

    #[test]
    fn measures_the_drift_at_rest_and_removes_it_in_motion() {
        let mut h = HeadingDrift::default();
        let rate = 0.2f64.to_radians(); // 0.2 °/s of relative drift
        let qu = Q::from_scaled_axis(V::new(0.3, 0.0, 0.0));
        let mut t = 0.0;
        let forearm = |t: f64| Q::from_axis_angle(&V::z_axis(), rate * t) * Q::from_scaled_axis(V::new(0.0, 1.0, 0.0));
        // 3 s still, then 10 s "moving".
        while t < 13.0 {
            let c = h.update(t, &qu, &forearm(t), t < 3.0);
            if t > 4.0 {
                // The correction undoes the drift since the still period.
                let expected = -rate * (t - 3.0);
                assert!((c - expected).abs() < 0.02f64.to_radians(), "t {t}: {c} vs {expected}");
            }
            t += 0.01;
        }
        assert!((h.rate.unwrap() - rate).abs() < 1e-4);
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
