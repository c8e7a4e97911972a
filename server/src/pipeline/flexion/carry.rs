//! The flexion angle carried by the gyroscopes and anchored to the
//! orientations: a one-state Kalman filter in degrees.
//!
//! * Prediction: the hinge's rate θ̇ = ω_f·j2 − ω_u·j1 (bias learned at
//!   rest) is exact for a hinge whatever the boards' headings, and drifts
//!   only with the residual bias, the gyroscopes' scale errors and the axes'
//!   errors: its variance grows by a random walk and with the rate.
//! * Measurement: the angle from the two orientations (ISB decomposition on
//!   the fitted axes) is free of drift as far as the axis is horizontal;
//!   with the axis vertical the filters' heading drift turns straight into
//!   flexion, so its variance grows as the axis' horizontal part shrinks,
//!   and the gyroscopes carry the angle alone.
//!
//! The reported uncertainty is the filter's standard deviation plus the
//! disagreement the filter actually sees between its two sources (the
//! innovations' mean square, low-passed): soft tissue, a slipped strap or a
//! wrong heading show up there even where the model's variances do not
//! foresee them; plus the skin's wobble ([`super::wobble`]), which both
//! sources share and so never disagree on. It is what trust is decided on.

use super::wrap_deg;
use crate::pipeline::V;

/// Random walk of the carried angle, °²/s (0.14 °/√s: the bias left after
/// the rest periods' estimate, and the gyroscopes' own drift).
const WALK_DEG2_PER_S: f64 = 0.02;
/// Relative error of the gyroscopes' rate about the axis (scale factors,
/// the axes' error, and on real boards the sampling's timing): 2 % of the
/// rate. Where the orientations can pull (the axis horizontal) it is
/// modelled as a walk, which lets them pull harder in fast movement (on
/// the real hinge recordings a bound error in proportion to the angle
/// instead left 3.9° where this leaves 1.6°). Where they cannot (the axis
/// vertical) it is what it physically is, an error in proportion to the
/// angle turned since the carried angle was last known: 2.6° at 130° from
/// it, back to nothing on return — a walk would have grown by 2.4 °²
/// every second of a 77 °/s exercise and untrusted a session whose angle
/// stayed within 1.5°.
const RATE_ERROR: f64 = 0.02;
/// Variance of the orientation-based angle with the axis horizontal, °²,
/// and how long its errors last, s: the fusion filters' errors in movement
/// are correlated over about that long, so one sample says as much as
/// `dt / ORIENTATION_CORRELATION_S` independent ones — which also makes the
/// pull the same at 50 and at 200 Hz.
const ORIENTATION_DEG2: f64 = 4.0;
const ORIENTATION_CORRELATION_S: f64 = 0.3;
/// Time constant of the innovations' mean square, s.
const DISAGREEMENT_S: f64 = 2.0;
/// What no filter can do better than, degrees (soft tissue, fusion).
pub const FLOOR_DEG: f64 = 0.5;

/// The gyroscopes' biases walking since they were last measured at rest,
/// as one sample of the carry sees them.
#[derive(Clone, Copy, Debug)]
pub struct BiasWalk {
    /// Seconds since the biases were measured (≥ 0).
    pub since_s: f64,
    /// How fast the hinge's tracking of the boards' relative heading takes
    /// out a heading error, 1/s, ≥ 0 (0 with the axis vertical: nothing can).
    pub track_per_s: f64,
}

/// The relative bias about the axis walks by 2·w² per second
/// ([`super::bias::GYRO_WALK_DPS_PER_RT_S`], measured on real boards, for
/// each of two boards), (°/s)²/s.
fn bias_walk_var_per_s() -> f64 {
    2.0 * super::bias::GYRO_WALK_DPS_PER_RT_S.powi(2)
}

/// The hinge's turn about the fitted axes `(j1, j2)` (upper and forearm
/// sensor frames), degrees, from the two boards' gyroscope vectors less
/// their `bias`: ω_f·j2 − ω_u·j1. Readings in rad/s give the rate (°/s);
/// readings summed over time, with the biases times that time, the angle.
pub fn about_axes_deg((j1, j2): (V, V), upper: &V, forearm: &V, bias: &[V; 2]) -> f64 {
    ((forearm - bias[1]).dot(&j2) - (upper - bias[0]).dot(&j1)).to_degrees()
}

/// What the gyroscopes alone leave uncertain of an angle they carried
/// `turned_deg` (net: a scale error undoes itself on return) over
/// `seconds`, °²: the walk and the rate error, as the carry counts them
/// where the orientations cannot pull.
pub fn gyro_only_variance(turned_deg: f64, seconds: f64) -> f64 {
    WALK_DEG2_PER_S * seconds + (RATE_ERROR * turned_deg).powi(2)
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Carry {
    /// The angle, degrees, in (−180°, 180°].
    pub theta: f64,
    /// Its variance, °².
    pub p: f64,
    /// Low-passed mean square of the innovations, °².
    pub disagreement: f64,
    /// Where the angle was known when the carry started, degrees: the
    /// gyroscopes' scale error grows with the angle turned from there.
    #[serde(default)]
    pub anchor: f64,
    /// The squared horizontal part of the axis at the last correction
    /// (how far the orientations can pull), 0–1.
    #[serde(default = "one")]
    pub horizontal: f64,
    /// A persistent error of the orientation-based angle, degrees: after a
    /// board's restart that hid movement, the new fit's heading error
    /// times the axis' vertical part. Pulling towards such a measurement
    /// cannot make the angle surer than this (it is the same error every
    /// sample, not noise that averages out).
    #[serde(default)]
    pub bias_deg: f64,
    /// What the boards' wobble on the skin says about the angle now, °²
    /// (see [`super::wobble`]): no filter removes it, so it only widens the
    /// uncertainty.
    #[serde(default)]
    pub wobble: f64,
    /// How far the boards' filters moved beyond their gyroscopes over the
    /// last second, degrees (see [`super::settle`]): an orientation-based
    /// angle measured while a filter settles weighs as little as that.
    #[serde(default)]
    pub settle_deg: f64,
    /// How far the angle moves between the headings the data cannot tell
    /// apart, degrees: the most, over the ends of the headings allowed
    /// (see [`super::axes::HingeSums::heading_ends`]). Counted as half
    /// that, one standard deviation: the heading is anywhere among them,
    /// most often nearer the fit's than the farthest end (spread evenly,
    /// its standard deviation would be 1/√3 of the farthest end's effect).
    #[serde(default)]
    pub heading_spread_deg: f64,
    /// What the biases' walk since they were measured has turned the
    /// headings by, °² — the orientations' and, with the axis vertical,
    /// the carried angle's alike (see [`Carry::predict`]) — and its
    /// covariance with the bias error, °²/s.
    #[serde(default)]
    pub walked: f64,
    #[serde(default)]
    walked_bias: f64,
    #[serde(default)]
    walk_since_s: f64,
}

fn one() -> f64 {
    1.0
}

impl Carry {
    /// Starts at `theta` with standard deviation `sigma_deg`.
    pub fn new(theta: f64, sigma_deg: f64) -> Self {
        let theta = wrap_deg(theta);
        Carry {
            theta,
            p: sigma_deg * sigma_deg,
            disagreement: 0.0,
            anchor: theta,
            horizontal: 1.0,
            bias_deg: 0.0,
            wobble: 0.0,
            settle_deg: 0.0,
            heading_spread_deg: 0.0,
            walked: 0.0,
            walked_bias: 0.0,
            walk_since_s: 0.0,
        }
    }

    /// Starts at `theta`, as sure as `sigma_deg`, its orientation-based
    /// measurements off by up to `bias_deg` for good (see [`Carry::bias_deg`]).
    pub fn with_bias(theta: f64, sigma_deg: f64, bias_deg: f64) -> Self {
        Carry { bias_deg, ..Carry::new(theta, sigma_deg.hypot(bias_deg)) }
    }

    /// Moves the angle by the gyroscopes' rate (°/s) over `dt` seconds.
    ///
    /// The biases walk from the value the last rest measured, and the
    /// angle integrates that error e: e' = b − e/τ, where 1/τ is the
    /// hinge's heading tracking (`walk.track_per_s`), the bias error's
    /// variance growing as 2·w²·s since the rest. With the axis vertical
    /// (no tracking) e's variance grows as 2·w²·s³/3: over the thesis'
    /// 40 s blocks 0.2 °², over the 190 s between two rests of a simulated
    /// session (holdout I `1400027`, the axis within 15° of vertical)
    /// 18 °², where the carry alone, pulled towards orientations that
    /// drift with it, counted 1.5 °² while 12° off. With the axis
    /// horizontal the tracking holds it near τ²·2·w²·s.
    pub fn predict(&mut self, rate_dps: f64, dt: f64, walk: BiasWalk) {
        self.theta = wrap_deg(self.theta + rate_dps * dt);
        self.p += (WALK_DEG2_PER_S + (RATE_ERROR * rate_dps).powi(2) * self.horizontal) * dt;
        if walk.since_s < self.walk_since_s {
            // Measured again: the new bias error is not the old one.
            self.walked_bias = 0.0;
        }
        self.walk_since_s = walk.since_s;
        let k = walk.track_per_s;
        let bias_var = bias_walk_var_per_s() * walk.since_s;
        self.walked += 2.0 * (self.walked_bias - k * self.walked) * dt;
        self.walked_bias += (bias_var - k * self.walked_bias) * dt;
    }

    /// Pulls the angle towards the orientation-based one, `horizontal`
    /// being the squared horizontal part of the flexion axis (0–1).
    pub fn correct(&mut self, measured: f64, horizontal: f64, dt: f64) {
        let innovation = wrap_deg(measured - self.theta);
        self.horizontal = horizontal.clamp(0.0, 1.0);
        let a = (dt / DISAGREEMENT_S).min(1.0);
        // Weighted by what the measurement is worth: with the axis near
        // vertical the orientation angle is expected to wander (the
        // filters' heading), and that says nothing against the carried one.
        self.disagreement += a * (innovation * innovation * horizontal.clamp(0.0, 1.0) - self.disagreement);
        if horizontal < 1e-3 || dt <= 0.0 {
            return;
        }
        // A measurement the disagreement says is off weighs less.
        let bias2 = self.bias_deg * self.bias_deg;
        if self.p <= bias2 {
            return;
        }
        let settle2 = self.settle_deg * self.settle_deg;
        let r =
            (ORIENTATION_DEG2 + self.disagreement + settle2) * (ORIENTATION_CORRELATION_S / dt) / horizontal + bias2;
        let k = self.p / (self.p + r);
        self.theta = wrap_deg(self.theta + k * innovation);
        self.p = (self.p * (1.0 - k)).max(bias2);
    }

    /// The angle's uncertainty, degrees (one standard deviation).
    pub fn uncertainty_deg(&self) -> f64 {
        let vertical = 1.0 - self.horizontal;
        let scale = RATE_ERROR * vertical * wrap_deg(self.theta - self.anchor);
        // The biases' walk is counted apart from `p`, which the pulls
        // shrink: the orientations' headings are integrated from the same
        // gyroscopes and drift with the same walk, so pulling towards them
        // leaves it (with the axis vertical; with it horizontal, the
        // accelerometers see it).
        let walked = vertical * self.walked;
        let heading = 0.5 * self.heading_spread_deg;
        (self.p + walked + scale * scale + self.disagreement + self.wobble + heading * heading + FLOOR_DEG * FLOOR_DEG)
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NO_WALK: BiasWalk = BiasWalk { since_s: 0.0, track_per_s: 0.0 };

    #[test]
    fn the_gyroscopes_carry_a_vertical_axis_and_its_uncertainty_grows() {
        let mut c = Carry::new(0.0, 0.5);
        for _ in 0..60000 {
            c.predict(0.0, 0.01, NO_WALK);
            c.correct(30.0, 0.0, 0.01); // an orientation drifted away
        }
        assert_eq!(c.theta, 0.0, "a vertical axis' orientation angle has no weight");
        // 10 min of random walk: ~3.5°; the orientation's wandering, where
        // it is expected, adds nothing.
        let u = c.uncertainty_deg();
        assert!(u > 3.0 && u < 4.0, "{u}");
    }

    #[test]
    fn a_persistent_measurement_error_is_never_averaged_away() {
        // After a restart that hid movement: the orientation angle 20° off
        // for good (the new heading's error), the carried angle unsure by
        // its 12° bound. A minute of pulling must not make it sure.
        let mut c = Carry::with_bias(0.0, 2.0, 12.0);
        for _ in 0..6000 {
            c.predict(0.0, 0.01, NO_WALK);
            c.correct(20.0, 0.5, 0.01);
        }
        assert!(c.uncertainty_deg() >= 12.0, "{}", c.uncertainty_deg());
        // Without the bias the same pulls would have made it "sure".
        let mut plain = Carry::new(0.0, 2.0f64.hypot(12.0));
        for _ in 0..6000 {
            plain.predict(0.0, 0.01, NO_WALK);
            plain.correct(20.0, 0.5, 0.01);
        }
        assert!(plain.uncertainty_deg() < 4.0, "{}", plain.uncertainty_deg());
    }

    /// `seconds` of an axis with squared horizontal part `h`, the
    /// orientations agreeing with the carried angle at every sample, the
    /// biases measured at rest every `rest_every` seconds; the uncertainty.
    fn agreeing(h: f64, seconds: f64, rest_every: f64) -> f64 {
        let mut c = Carry::new(0.0, 0.5);
        let dt = 0.01;
        for k in 0..(seconds / dt) as usize {
            let t = k as f64 * dt;
            c.predict(0.0, dt, BiasWalk { since_s: t % rest_every, track_per_s: super::super::tracking_per_s(h) });
            c.correct(0.0, h, dt);
        }
        c.uncertainty_deg()
    }

    #[test]
    fn the_biases_walk_is_not_pulled_away_where_the_orientations_drift_with_it() {
        // The axis within 12° of vertical, 190 s with no rest: the walk of
        // two real boards' biases (0.002 °/s/√s each) integrates to 18 °²,
        // which orientations drifting with the same gyroscopes cannot
        // take away, however well they agree.
        let long = agreeing(0.04, 190.0, 1e9);
        assert!(long > 4.0, "{long}");
        // With a rest every 30 s the biases are measured again: the walk
        // then leaves under 0.1 °² per stretch.
        let rested = agreeing(0.04, 190.0, 30.0);
        assert!(rested < 2.0, "{rested}");
        // With the axis horizontal the hinge tracks the heading: as sure
        // as the pulls make it.
        let horizontal = agreeing(1.0, 190.0, 1e9);
        assert!(horizontal < 1.5, "{horizontal}");
    }

    #[test]
    fn disagreement_where_the_orientation_should_agree_raises_the_uncertainty() {
        let mut c = Carry::new(0.0, 0.5);
        for _ in 0..1000 {
            c.predict(0.0, 0.01, NO_WALK);
            c.correct(8.0, 1.0, 0.01); // a horizontal axis, 8° apart
        }
        assert!(c.uncertainty_deg() > 3.0, "{}", c.uncertainty_deg());
    }

    #[test]
    fn a_horizontal_axis_anchors_the_angle() {
        let mut c = Carry::new(0.0, 0.5);
        for _ in 0..3000 {
            c.predict(0.1, 0.01, NO_WALK); // a residual bias of 0.1 °/s
            c.correct(0.0, 1.0, 0.01);
        }
        // A constant bias leaves a lag behind the anchor (the
        // model's walk is random): bounded, and within the uncertainty.
        assert!(c.theta.abs() < 2.0, "{}", c.theta);
        assert!(c.uncertainty_deg() < 2.0, "{}", c.uncertainty_deg());
        assert!(c.theta.abs() <= 2.0 * c.uncertainty_deg(), "the error is within its uncertainty");
    }

    #[test]
    fn the_angle_wraps_at_180_degrees() {
        let mut c = Carry::new(179.0, 0.5);
        c.predict(200.0, 0.01, NO_WALK);
        assert!((c.theta - -179.0).abs() < 1e-9, "{}", c.theta);
        c.correct(179.5, 1.0, 0.01);
        assert!(c.theta > 179.0 || c.theta < -178.0, "pulled across ±180°, not the long way: {}", c.theta);
    }
}
