//! Turning raw counts into calibrated physical units, and the two
//! calibrations that produce the parameters: gyroscope bias (static) and the
//! accelerometer six-position calibration (Stančin & Tomažič 2014).
//!
//! The conversion lives here once, so the board, the live server and the
//! offline re-processing all compute the same `f32` numbers from the same
//! counts.

pub mod accel;
pub mod gyro;

use crate::lsm6dso32::Config;
use crate::math::{mat_vec, sub, Mat3, Vec3, IDENTITY3};

/// Standard gravity, m/s² per g.
pub const STANDARD_GRAVITY: f32 = 9.806_65;
const DEG_TO_RAD: f32 = core::f32::consts::PI / 180.0;

/// Sensitivities of the configured ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scales {
    pub gyro_rad_s_per_lsb: f32,
    pub accel_g_per_lsb: f32,
}

impl Scales {
    pub fn of(config: &Config) -> Scales {
        Scales {
            gyro_rad_s_per_lsb: config.gyro_range.mdps_per_lsb() * 1e-3 * DEG_TO_RAD,
            accel_g_per_lsb: config.accel_range.mg_per_lsb() * 1e-3,
        }
    }

    pub fn gyro(&self, counts: [i16; 3]) -> Vec3 {
        counts.map(|c| c as f32 * self.gyro_rad_s_per_lsb)
    }

    pub fn accel_g(&self, counts: [i16; 3]) -> Vec3 {
        counts.map(|c| c as f32 * self.accel_g_per_lsb)
    }
}

/// Calibration parameters of one board, as reported over the protocol and
/// stored with every session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Gyroscope zero-rate offset, rad/s, subtracted from every reading.
    pub gyro_bias: Vec3,
    /// Accelerometer calibration matrix C_s (eq. 4.1), dimensionless.
    pub accel_matrix: Mat3,
    /// Accelerometer zero-level offset a_0 (eq. 4.3), g.
    pub accel_offset: Vec3,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration { gyro_bias: [0.0; 3], accel_matrix: IDENTITY3, accel_offset: [0.0; 3] }
    }
}

impl Calibration {
    /// Calibrated gyroscope in rad/s.
    pub fn gyro(&self, scales: &Scales, counts: [i16; 3]) -> Vec3 {
        sub(scales.gyro(counts), self.gyro_bias)
    }

    /// Calibrated accelerometer in m/s² (eq. 4.4, then g → m/s²).
    pub fn accel(&self, scales: &Scales, counts: [i16; 3]) -> Vec3 {
        let a_g = mat_vec(&self.accel_matrix, sub(scales.accel_g(counts), self.accel_offset));
        a_g.map(|v| v * STANDARD_GRAVITY)
    }
}

/// Mean and standard deviation of 3-axis counts, accumulated exactly in
/// integers (no float error however many samples, cheap on the M4).
#[derive(Clone, Copy, Debug, Default)]
pub struct CountStats {
    n: u32,
    sum: [i64; 3],
    sum_sq: [i64; 3],
}

impl CountStats {
    pub fn push(&mut self, v: [i16; 3]) {
        self.n += 1;
        for (i, &c) in v.iter().enumerate() {
            let c = i64::from(c);
            self.sum[i] += c;
            self.sum_sq[i] += c * c;
        }
    }

    pub fn count(&self) -> u32 {
        self.n
    }

    /// Mean in counts.
    pub fn mean(&self) -> Vec3 {
        let n = self.n.max(1) as f32;
        self.sum.map(|s| s as f32 / n)
    }

    /// Population standard deviation in counts.
    pub fn std(&self) -> Vec3 {
        let n = i64::from(self.n.max(1));
        let mut out = [0.0f32; 3];
        for i in 0..3 {
            // n·Σx² − (Σx)² is exact: with n ≤ 65535 samples of 16 bits both
            // terms stay below 2⁶³, and the difference is never negative.
            let num = n * self.sum_sq[i] - self.sum[i] * self.sum[i];
            out[i] = crate::math::sqrt(num.max(0) as f32) / n as f32;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_exact() {
        let mut s = CountStats::default();
        for v in [[1, 2, -3], [3, 2, -5], [5, 2, -7]] {
            s.push(v);
        }
        assert_eq!(s.mean(), [3.0, 2.0, -5.0]);
        let sd = s.std();
        assert!((sd[0] - (8.0f32 / 3.0).sqrt()).abs() < 1e-6);
        assert_eq!(sd[1], 0.0);
    }

    #[test]
    fn default_calibration_is_plain_unit_conversion() {
        let scales = Scales::of(&Config::default());
        let cal = Calibration::default();
        // 8196 LSB at 0.122 mg/LSB ≈ 1 g.
        let a = cal.accel(&scales, [0, 0, 8196]);
        assert!((a[2] - 0.999_912 * STANDARD_GRAVITY).abs() < 1e-3);
        // 1000 LSB at 8.75 mdps/LSB = 8.75 dps.
        let g = cal.gyro(&scales, [1000, 0, 0]);
        assert!((g[0] - 8.75f32.to_radians()).abs() < 1e-6);
    }
}
