//! From true motion to what an LSM6DSO32 reports: its errors on top of the
//! arm's kinematics. Quantisation and saturation happen in the emulated
//! part itself (`gonio_firmware::emulator`), which this feeds.

use std::sync::Arc;

use gonio_firmware::emulator::{MotionSource, Reading};

use super::arm::{Arm, Segment, V};
use super::rng::Rng;

/// LSM6DSO32 datasheet: gyro rate noise density 3.8 mdps/√Hz, accelerometer
/// 70 µg/√Hz (high-performance mode); bandwidth ≈ ODR/2.
pub const GYRO_NOISE_DPS_PER_RT_HZ: f64 = 3.8e-3;
pub const ACCEL_NOISE_G_PER_RT_HZ: f64 = 70e-6;

/// One board's sensor errors, drawn per board.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SensorErrors {
    /// Zero-rate level, dps (datasheet ±1 dps typical; the board's gyro
    /// calibration removes it).
    pub gyro_bias_dps: [f64; 3],
    /// Bias random walk, dps/√s (slow drift after calibration).
    pub gyro_drift_dps_per_rt_s: f64,
    /// Scale and cross-axis matrix (identity ± ~0.5 %).
    pub gyro_matrix: [[f64; 3]; 3],
    /// Zero-g level, g (datasheet ±20 mg typical).
    pub accel_bias_g: [f64; 3],
    pub accel_matrix: [[f64; 3]; 3],
    /// INTERNAL_FREQ_FINE of the part: its ODR/timestamp error (±1.5 %).
    pub freq_fine: i8,
    /// What FREQ_FINE does not capture, ppm.
    pub clock_residual_ppm: f64,
}

impl SensorErrors {
    pub fn generate(rng: &mut Rng) -> SensorErrors {
        let matrix = |scale: f64, cross: f64, r: &mut Rng| {
            let mut m = [[0.0; 3]; 3];
            for (i, row) in m.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = if i == j { 1.0 + scale * r.normal() } else { cross * r.normal() };
                }
            }
            m
        };
        SensorErrors {
            gyro_bias_dps: [rng.normal() * 0.5, rng.normal() * 0.5, rng.normal() * 0.5],
            gyro_drift_dps_per_rt_s: 0.002,
            gyro_matrix: matrix(0.004, 0.003, rng),
            accel_bias_g: [rng.normal() * 0.01, rng.normal() * 0.01, rng.normal() * 0.01],
            accel_matrix: matrix(0.005, 0.003, rng),
            freq_fine: rng.range(-10.0, 10.99).floor() as i8,
            clock_residual_ppm: 30.0 * rng.normal(),
        }
    }

    /// A perfect sensor (for kinematics tests).
    pub fn ideal() -> SensorErrors {
        let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        SensorErrors {
            gyro_bias_dps: [0.0; 3],
            gyro_drift_dps_per_rt_s: 0.0,
            gyro_matrix: i,
            accel_bias_g: [0.0; 3],
            accel_matrix: i,
            freq_fine: 0,
            clock_residual_ppm: 0.0,
        }
    }
}

fn apply(m: &[[f64; 3]; 3], v: V) -> V {
    V::new(
        m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
        m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
        m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
    )
}

/// A board's sensor on the simulated arm. `reading(t)` is called once per
/// output sample by the emulated part, in true time; the recording starts
/// `lead_s` seconds into the arm's timeline's preparation (see `Session`).
pub struct ImuModel {
    arm: Arc<Arm>,
    segment: Segment,
    errors: SensorErrors,
    noise: Rng,
    drift: V,
    last_t: f64,
    odr_hz: f64,
    /// True time of arm time 0.
    t0: f64,
    /// Repeat the protocol forever (live demonstration) instead of once.
    pub looping: bool,
    pub noise_on: bool,
}

impl ImuModel {
    pub fn new(arm: Arc<Arm>, segment: Segment, errors: SensorErrors, noise: Rng, t0: f64) -> Self {
        ImuModel {
            arm,
            segment,
            errors,
            noise,
            drift: V::zeros(),
            last_t: 0.0,
            odr_hz: 104.0,
            t0,
            looping: false,
            noise_on: true,
        }
    }

    pub fn errors(&self) -> &SensorErrors {
        &self.errors
    }
}

impl MotionSource for ImuModel {
    fn reading(&mut self, t: f64) -> Reading {
        let ta = t - self.t0;
        let shift = if self.looping && ta > 0.0 { ta - ta.rem_euclid(self.arm.duration_s) } else { 0.0 };
        let (omega, force) = self.arm.kinematics_on(self.segment, ta, shift);
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        let (gn, an) = if self.noise_on {
            let bw = (self.odr_hz / 2.0).sqrt();
            (GYRO_NOISE_DPS_PER_RT_HZ * bw, ACCEL_NOISE_G_PER_RT_HZ * bw)
        } else {
            (0.0, 0.0)
        };
        let walk = self.errors.gyro_drift_dps_per_rt_s * dt.sqrt();
        let n = &mut self.noise;
        self.drift += V::new(n.normal(), n.normal(), n.normal()) * walk;
        let e = &self.errors;
        let gyro = apply(&e.gyro_matrix, omega.map(f64::to_degrees))
            + V::from(e.gyro_bias_dps)
            + self.drift
            + V::new(n.normal(), n.normal(), n.normal()) * gn;
        let accel = apply(&e.accel_matrix, force / 9.806_65)
            + V::from(e.accel_bias_g)
            + V::new(n.normal(), n.normal(), n.normal()) * an;
        Reading { gyro_dps: [gyro.x, gyro.y, gyro.z], accel_g: [accel.x, accel.y, accel.z] }
    }
}
