//! The extended complementary filter, 6-axis form.
//! S. O. H. Madgwick, S. Wilson, R. Turk, J. Burridge, C. Kapatos,
//! R. Vaidyanathan, "An Extended Complementary Filter for Full-Body MARG
//! Orientation Estimation", IEEE/ASME Trans. Mechatronics 25(4), 2020.
//!
//! A Mahony-type feedback of the accelerometer error into the gyroscope
//! rate, with the paper's initialisation (a gain ramped down from a high
//! value), acceleration rejection and recovery, and the gyroscope offset
//! correction at rest of the authors' own implementation (x-io Fusion).

use super::{accel_direction, from_gravity, status, usable_dt, OrientationFilter};
use crate::math::{cross, dot, norm, Quat, Vec3};

/// gain 0.1, rejection 10°, ramp 3 s, recovery timeout 5 s: the authors'
/// example settings with the gain tuned on the BROAD trials (their 0.5
/// gives 3.4° / 4.7° there, 0.1 gives 2.6° / 3.8°).
pub const DEFAULT_PARAMS: [f32; 4] = [0.1, 10.0, 3.0, 5.0];
/// Gain at the start of the initialisation ramp.
const INITIAL_GAIN: f32 = 10.0;

/// Gyroscope offset correction of the authors' implementation (x-io
/// Fusion's `FusionOffset`): below this rate on every axis for the timeout,
/// the board is taken as still and the offset follows the gyroscope through
/// a first-order low-pass at the cut-off.
const OFFSET_THRESHOLD_RAD_S: f32 = 3.0 * core::f32::consts::PI / 180.0;
const OFFSET_TIMEOUT_S: f32 = 5.0;
const OFFSET_CUTOFF_HZ: f32 = 0.02;

#[derive(Clone, Debug)]
pub struct Complementary {
    gain: f32,
    rejection_deg: f32,
    cos_rejection: f32,
    ramp_s: f32,
    timeout_s: f32,
    q: Quat,
    started: bool,
    /// Current gain: INITIAL_GAIN → gain over `ramp_s`.
    ramped_gain: f32,
    initialising: bool,
    /// Acceleration recovery: rises with rejected time, falls 9× as fast
    /// with accepted time; past the timeout the accelerometer is used
    /// again even if it disagrees (the estimate is the likelier culprit).
    recovery_trigger: f32,
    recovery_timeout: f32,
    offset: Vec3,
    still_for: f32,
}

impl Complementary {
    pub fn new(gain: f32, rejection_deg: f32, ramp_s: f32, timeout_s: f32) -> Self {
        Complementary {
            gain,
            rejection_deg,
            cos_rejection: crate::math::sin_cos(rejection_deg.to_radians()).1,
            ramp_s,
            timeout_s,
            q: Quat::IDENTITY,
            started: false,
            ramped_gain: INITIAL_GAIN.max(gain),
            initialising: true,
            recovery_trigger: 0.0,
            recovery_timeout: timeout_s,
            offset: [0.0; 3],
            still_for: 0.0,
        }
    }

    pub fn initialising(&self) -> bool {
        self.initialising
    }

    /// Gyroscope offset estimated at rest, rad/s.
    pub fn gyro_offset(&self) -> Vec3 {
        self.offset
    }

    fn correct_offset(&mut self, gyro: Vec3, dt: f32) -> Vec3 {
        let g = [gyro[0] - self.offset[0], gyro[1] - self.offset[1], gyro[2] - self.offset[2]];
        if g.iter().any(|v| libm::fabsf(*v) > OFFSET_THRESHOLD_RAD_S) {
            self.still_for = 0.0;
        } else if self.still_for < OFFSET_TIMEOUT_S {
            self.still_for += dt;
        } else {
            let k = (2.0 * core::f32::consts::PI * OFFSET_CUTOFF_HZ * dt).min(1.0);
            for i in 0..3 {
                self.offset[i] += g[i] * k;
            }
        }
        g
    }
}

impl OrientationFilter for Complementary {
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8 {
        let Some(dt) = usable_dt(gyro, dt) else { return status::HELD };
        let acc = accel_direction(accel);
        let mut flags = 0;
        if !self.started {
            let Some((a, _)) = acc else { return status::HELD | status::INITIALISING };
            self.q = from_gravity(a);
            self.started = true;
        }
        let gyro = self.correct_offset(gyro, dt);
        if self.initialising {
            self.ramped_gain -= (INITIAL_GAIN - self.gain) / self.ramp_s.max(1e-3) * dt;
            if self.ramped_gain <= self.gain {
                self.ramped_gain = self.gain;
                self.initialising = false;
            }
            flags |= status::INITIALISING;
        }
        // ½ Δt ω', the rotation of this step at half angle, with ω' = ω + K e
        // the gyroscope corrected by the accelerometer error. The factors
        // ½ and Δt are folded into K and ω once, off the chain of operations
        // each update waits on (q → v → e → ω' → q).
        let h = 0.5 * dt;
        let mut u = [gyro[0] * h, gyro[1] * h, gyro[2] * h];
        match acc {
            Some((a, _)) => {
                // Half the estimated direction of gravity in the sensor frame
                // (third row of R(q), q* ⊗ e_z ⊗ q, halved; unit q).
                let Quat { w, x, y, z } = self.q;
                let v = [x * z - w * y, y * z + w * x, (w * w - 0.5) + z * z];
                // Error e = â × v̂; beyond 90° its direction at full strength.
                let mut e = cross(a, v);
                let d = dot(a, v);
                if d < 0.0 {
                    let n = norm(e);
                    if n > 0.0 {
                        let k = 0.5 / n;
                        e = [e[0] * k, e[1] * k, e[2] * k];
                    }
                }
                // Angle between â and v̂ within the threshold ⟺ cos ≥ cos θ
                // (d is half the cosine).
                let mut use_accel = self.initialising || d >= 0.5 * self.cos_rejection;
                if use_accel {
                    self.recovery_trigger -= 9.0 * dt;
                } else {
                    self.recovery_trigger += dt;
                }
                if self.recovery_trigger > self.recovery_timeout {
                    self.recovery_timeout = 0.0;
                    use_accel = true;
                } else {
                    self.recovery_timeout = self.timeout_s;
                }
                self.recovery_trigger = self.recovery_trigger.clamp(0.0, self.timeout_s);
                if use_accel {
                    // ½ Δt (ω + K e), with e here at half scale.
                    let k = self.ramped_gain * dt;
                    u = [u[0] + k * e[0], u[1] + k * e[1], u[2] + k * e[2]];
                } else {
                    flags |= status::ACCEL_REJECTED;
                }
            }
            None => flags |= status::ACCEL_REJECTED,
        }
        // q̇ = ½ q ⊗ (0, ω') integrated over Δt to first order, as the paper
        // and the authors' implementation do: q + q ⊗ (0, u). Since
        // q ⊗ (0, u) ⟂ q, its squared norm is |q|² (1 + |u|²) exactly, so
        // the renormalisation need not wait for the sum of its squares.
        let Quat { w, x, y, z } = self.q;
        let next = Quat::new(
            (w - x * u[0]) - (y * u[1] + z * u[2]),
            (x + w * u[0]) + (y * u[2] - z * u[1]),
            (y + w * u[1]) + (z * u[0] - x * u[2]),
            (z + w * u[2]) + (x * u[1] - y * u[0]),
        );
        let q2 = (w * w + x * x) + (y * y + z * z);
        let u2 = dot(u, u);
        self.q = next.renormalized_with(q2 + q2 * u2, (1.5 - 0.5 * q2) - (0.5 * q2) * u2);
        flags
    }

    fn quaternion(&self) -> Quat {
        self.q
    }

    fn reset(&mut self) {
        *self = Complementary::new(self.gain, self.rejection_deg, self.ramp_s, self.timeout_s);
    }

    fn params(&self) -> [f32; 4] {
        [self.gain, self.rejection_deg, self.ramp_s, self.timeout_s]
    }
}
