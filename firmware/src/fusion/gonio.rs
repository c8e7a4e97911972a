//! Gonio's own 6-axis filter, built on the ideas of VQF (D. Laidig, T. Seel,
//! "VQF: Highly accurate IMU orientation estimation with bias estimation and
//! magnetic disturbance rejection", Information Fusion 91, 2023), written
//! from the paper:
//!
//! * strapdown integration of the bias-corrected gyroscope into q_gyr;
//! * the accelerometer rotated into that almost-inertial frame and low-pass
//!   filtered there (2nd-order Butterworth, time constant τ_acc): body
//!   accelerations average out in an inertial frame, gravity does not;
//! * an inclination correction q_inc that makes the filtered acceleration
//!   vertical, applied in full each step (the low-pass sets the pace);
//! * gyroscope bias: at rest, from the low-passed gyroscope; in motion, from
//!   the horizontal correction rate, which a bias makes systematic (heading
//!   bias only shows once the sensor tilts it into the horizontal);
//! * orientation q = q_inc ⊗ q_gyr.
//!
//! Unlike the reference implementation there is no bias Kalman filter: a
//! first-order estimate at rest and an integral feedback in motion keep it
//! small enough for the board (see the BROAD table in the README).

use super::{accel_direction, from_gravity, status, usable_dt, OrientationFilter};
use crate::math::{dot, norm, sub, Quat, Vec3};

/// τ_acc 3 s, motion-bias time constant 80 s, rest thresholds 2 dps and
/// 0.5 m/s² (tuned on the BROAD trials: `cargo run -p gonio-bench --bin tune`).
pub const DEFAULT_PARAMS: [f32; 4] = [3.0, 80.0, 2.0, 0.5];
/// Rest must last this long before the bias follows the gyroscope.
const REST_MIN_S: f32 = 1.5;
/// Low-pass of the rest detector's signals.
const REST_TAU_S: f32 = 0.5;
/// The bias at rest is a one-state Kalman filter per axis (as VQF's is),
/// not a fixed time constant: what a rest shows is the bias *plus* any
/// rotation too slow for the rest detector to see (a shoulder easing back
/// at 1 °/s about the vertical passes every threshold), so the first rest
/// of a session, when nothing is known, teaches fast, and later ones
/// only nudge. Uncertainty of the bias at power-on, rad/s (0.7 °/s: the
/// part's zero-rate level with no calibration; the first rest's gate
/// is then the rest threshold's 2 °/s).
const BIAS_SIGMA_INIT: f32 = 0.7 * core::f32::consts::PI / 180.0;
/// How fast the true bias may wander, rad/s per √s (0.005 °/s per √s:
/// temperature; the datasheet's random walk is smaller).
const BIAS_WALK: f32 = 0.005 * core::f32::consts::PI / 180.0;
/// What one second of rest says about the bias, rad/s (0.2 °/s): the slow
/// rotations a rest can hide.
const REST_SIGMA: f32 = 0.2 * core::f32::consts::PI / 180.0;
/// A rest's accelerometer direction may turn by this much from where the
/// rest began, rad (0.5°: a few times the direction's noise). A slow real
/// rotation — a shoulder easing back as the elbow flexes, 1–2 °/s, smooth
/// enough to pass the gyroscope's deviation threshold — tilts the board
/// by more within the rest's first seconds; taken for bias, it would turn
/// the heading by as much for as long as it lasts.
const REST_TILT_RAD: f32 = 0.5 * core::f32::consts::PI / 180.0;
/// Low-pass of the accelerometer for that test, s: short, for it lags a
/// tilt by this much, long enough to average a noisy part's direction
/// (0.4° per sample on the BROAD trials' IMU) down to a few hundredths.
const TILT_TAU_S: f32 = 0.1;
/// A bias beyond this is not believed (datasheet zero-rate level ±1 dps).
const MAX_BIAS_RAD_S: f32 = 0.2;

/// Second-order Butterworth low-pass (ζ = 1/√2, ω₀ = √2/τ so the step
/// response has time constant ≈ τ) of a 3-vector, in state-variable form
/// integrated semi-implicitly: y' = v, v' = ω₀²(x − y) − 2ζω₀v. At these
/// rates (ω₀·dt ≈ 0.005) it matches the bilinear design, handles any dt
/// without new coefficients, and stays exact in f32: the states take small
/// increments of differences, where a direct-form IIR with poles this close
/// to 1 would settle mrad away from the input's direction.
#[derive(Clone, Debug)]
struct Lowpass2 {
    w0: f32,
    tau: f32,
    y: Vec3,
    v: Vec3,
    /// While the filter warms up (its first τ): the inputs' sum, their
    /// count and the time they span (count 0: warm).
    sum: Vec3,
    count: f32,
    warm_s: f32,
}

impl Lowpass2 {
    fn new(tau: f32) -> Self {
        Lowpass2 {
            w0: core::f32::consts::SQRT_2 / tau,
            tau,
            y: [0.0; 3],
            v: [0.0; 3],
            sum: [0.0; 3],
            count: 0.0,
            warm_s: 0.0,
        }
    }

    /// Starts the filter from `x`: for its first τ it puts out the mean of
    /// what it has seen, then starts there with no transient (as VQF's
    /// filters do). Started from the first sample alone, a board switched
    /// on while it moves took that sample's body acceleration for gravity
    /// and needed twice τ to forget it: on the real hinge recordings cut
    /// to start in motion the forearm board leaned 15° at first and was
    /// still 2° off 6 s later, long after the joint angle was trusted.
    fn reset_to(&mut self, x: Vec3) {
        self.y = x;
        self.v = [0.0; 3];
        self.sum = x;
        self.count = 1.0;
        self.warm_s = 0.0;
    }

    fn step(&mut self, x: Vec3, dt: f32) -> Vec3 {
        if self.count > 0.0 {
            self.count += 1.0;
            self.warm_s += dt;
            for i in 0..3 {
                self.sum[i] += x[i];
                self.y[i] = self.sum[i] / self.count;
            }
            if self.warm_s >= self.tau {
                self.count = 0.0;
            }
            return self.y;
        }
        let k = self.w0 * self.w0 * dt;
        // 2ζω₀ with ζ = 1/√2.
        let d = (core::f32::consts::SQRT_2 * self.w0 * dt).min(1.0);
        for i in 0..3 {
            self.v[i] += k * (x[i] - self.y[i]) - d * self.v[i];
            self.y[i] += dt * self.v[i];
        }
        self.y
    }
}

#[derive(Clone, Debug)]
pub struct Gonio {
    params: [f32; 4],
    q_gyr: Quat,
    q_inc: Quat,
    acc_lp: Lowpass2,
    bias: Vec3,
    rest_gyr: Vec3,
    rest_acc: Vec3,
    rest_for: f32,
    /// Variance of the bias estimate, (rad/s)².
    bias_p: f32,
    /// The accelerometer's direction where the current rest began.
    rest_start: Vec3,
    /// The accelerometer, low-passed just enough for its direction to be
    /// steady to a few hundredths of a degree at rest.
    tilt_acc: Vec3,
    initialised: bool,
}

impl Gonio {
    pub fn new(params: [f32; 4]) -> Self {
        Gonio {
            params,
            q_gyr: Quat::IDENTITY,
            q_inc: Quat::IDENTITY,
            acc_lp: Lowpass2::new(params[0]),
            bias: [0.0; 3],
            rest_gyr: [0.0; 3],
            rest_acc: [0.0; 3],
            rest_for: 0.0,
            bias_p: BIAS_SIGMA_INIT * BIAS_SIGMA_INIT,
            rest_start: [0.0; 3],
            tilt_acc: [0.0; 3],
            initialised: false,
        }
    }

    /// Current gyroscope bias estimate, rad/s.
    pub fn bias(&self) -> Vec3 {
        self.bias
    }

    /// Whether the rest detector currently sees the sensor still.
    pub fn at_rest(&self) -> bool {
        self.rest_for >= REST_MIN_S
    }

    fn detect_rest(&mut self, gyro: Vec3, accel: Vec3, dt: f32) {
        let k = (dt / REST_TAU_S).min(1.0);
        let kt = (dt / TILT_TAU_S).min(1.0);
        for i in 0..3 {
            self.tilt_acc[i] += kt * (accel[i] - self.tilt_acc[i]);
            self.rest_gyr[i] += k * (gyro[i] - self.rest_gyr[i]);
            self.rest_acc[i] += k * (accel[i] - self.rest_acc[i]);
        }
        // Squared norms against squared thresholds: no roots.
        let th_g = self.params[2].to_radians();
        let th_g2 = th_g * th_g;
        let th_a2 = self.params[3] * self.params[3];
        let norm2 = |v: Vec3| dot(v, v);
        // A rest reads the bias to within what the estimate already knows
        // of it (three standard deviations, at least REST_SIGMA, at most the
        // rest threshold): a reading further off is a slow turn, not a
        // bias, once one rest has taught the bias.
        let gate2 = (9.0 * self.bias_p).clamp(REST_SIGMA * REST_SIGMA, th_g2);
        let mut still = norm2(sub(gyro, self.rest_gyr)) < th_g2
            && norm2(sub(accel, self.rest_acc)) < th_a2
            && norm2(sub(self.rest_gyr, self.bias)) < gate2;
        if still {
            let n = norm(self.tilt_acc);
            if n > 0.0 {
                let a = [self.tilt_acc[0] / n, self.tilt_acc[1] / n, self.tilt_acc[2] / n];
                if self.rest_for == 0.0 {
                    self.rest_start = a;
                }
                // |a × a₀| = sin of the tilt since the rest began.
                let c = crate::math::cross(a, self.rest_start);
                still = dot(c, c) < REST_TILT_RAD * REST_TILT_RAD;
            }
        }
        self.rest_for = if still { self.rest_for + dt } else { 0.0 };
        self.bias_p = (self.bias_p + BIAS_WALK * BIAS_WALK * dt).min(BIAS_SIGMA_INIT * BIAS_SIGMA_INIT);
        if self.at_rest() {
            // One sample's worth of rest: noise REST_SIGMA² per second.
            let kb = self.bias_p * dt / (self.bias_p * dt + REST_SIGMA * REST_SIGMA);
            for i in 0..3 {
                self.bias[i] += kb * (self.rest_gyr[i] - self.bias[i]);
            }
            self.bias_p *= 1.0 - kb;
        }
    }
}

impl OrientationFilter for Gonio {
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8 {
        let Some(dt) = usable_dt(gyro, dt) else { return status::HELD };
        let acc = accel_direction(accel);
        if !self.initialised {
            let Some((a, _)) = acc else { return status::HELD | status::INITIALISING };
            self.q_inc = from_gravity(a);
            self.acc_lp.reset_to(accel);
            self.rest_acc = accel;
            self.tilt_acc = accel;
            self.rest_gyr = gyro;
            self.initialised = true;
            return 0;
        }
        let mut flags = 0;
        if acc.is_some() {
            self.detect_rest(gyro, accel, dt);
        }
        let g = sub(gyro, self.bias);
        self.q_gyr = super::integrate(self.q_gyr, g, dt);
        if acc.is_none() {
            return status::ACCEL_REJECTED;
        }
        // Gravity (plus what is left of body acceleration) in the gyro frame.
        let a_lp = self.acc_lp.step(self.q_gyr.rotate(accel), dt);
        let a_e = self.q_inc.rotate(a_lp);
        let n = norm(a_e);
        if n > 0.0 {
            // The shortest rotation taking a_e/n onto the vertical:
            // (1 + âz, ây, −âx, 0) normalised, ∝ (n + az, ay, −ax, 0) whose
            // squared norm is 2n(n + az) — one root and one division. Near
            // upside down (n + az → 0) that loses precision: the general way.
            let w = n + a_e[2];
            let c = if w > 1e-3 * n {
                let k = 1.0 / crate::math::sqrt(2.0 * n * w);
                Quat::new(w * k, a_e[1] * k, -a_e[0] * k, 0.0)
            } else {
                let k = 1.0 / n;
                Quat::between([a_e[0] * k, a_e[1] * k, a_e[2] * k], [0.0, 0.0, 1.0])
            };
            self.q_inc = c.mul(self.q_inc).renormalized();
            if !self.at_rest() {
                // The correction rate (earth frame, horizontal) a bias
                // would cause, 2 (c.x, c.y, 0)/Δt, brought back into the
                // sensor frame, integrated with gain Δt/τ: Δt cancels.
                let q = self.q_inc.mul(self.q_gyr);
                let r_s = q.rotate_inv([c.x, c.y, 0.0]);
                let k = 2.0 / self.params[1];
                for i in 0..3 {
                    self.bias[i] = (self.bias[i] - k * r_s[i]).clamp(-MAX_BIAS_RAD_S, MAX_BIAS_RAD_S);
                }
            }
        } else {
            flags |= status::ACCEL_REJECTED;
        }
        flags
    }

    fn quaternion(&self) -> Quat {
        self.q_inc.mul(self.q_gyr).renormalized()
    }

    fn reset(&mut self) {
        *self = Gonio::new(self.params);
    }

    fn params(&self) -> [f32; 4] {
        self.params
    }
}
