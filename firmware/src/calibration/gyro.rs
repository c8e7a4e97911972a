//! Gyroscope bias from a static acquisition (thesis §4.1.4: 4000 samples,
//! every time the board is switched on). The board must stay still: a
//! calibration taken while it moved is rejected, not applied.

use super::{CountStats, Scales};
use crate::math::Vec3;

/// Samples the thesis averaged.
pub const DEFAULT_SAMPLES: u16 = 4000;
/// Above this standard deviation (any axis) the board was not still. The
/// LSM6DSO32's rate noise at 104 Hz is ≈ 0.04 dps RMS; a hand touching the
/// board gives several tenths.
pub const MAX_GYRO_STD_DPS: f32 = 0.3;
/// Above this standard deviation of the accelerometer it was moved too.
pub const MAX_ACCEL_STD_G: f32 = 0.01;
/// A zero-rate level beyond this is not a bias but a turn (datasheet: ±1 dps
/// typical, far below this).
pub const MAX_BIAS_DPS: f32 = 10.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum GyroCalStatus {
    Ok = 0,
    Moved = 1,
    BiasOutOfRange = 2,
    /// Stopped before enough samples came in.
    Aborted = 3,
}

impl GyroCalStatus {
    pub fn from_u8(v: u8) -> Option<Self> {
        [Self::Ok, Self::Moved, Self::BiasOutOfRange, Self::Aborted].into_iter().find(|s| *s as u8 == v)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroCalResult {
    pub status: GyroCalStatus,
    /// Mean rate over the window, rad/s: the new bias when `status` is Ok.
    pub bias: Vec3,
    /// Standard deviation per axis, dps: how still the board was.
    pub std_dps: Vec3,
    pub samples: u16,
}

#[derive(Clone, Copy, Debug)]
pub struct GyroCalibrator {
    target: u16,
    gyro: CountStats,
    accel: CountStats,
}

impl GyroCalibrator {
    pub fn new(samples: u16) -> Self {
        GyroCalibrator { target: samples.max(1), gyro: CountStats::default(), accel: CountStats::default() }
    }

    pub fn progress(&self) -> (u32, u16) {
        (self.gyro.count(), self.target)
    }

    /// Adds one static sample; returns the result once `samples` are in.
    pub fn push(&mut self, gyro: [i16; 3], accel: [i16; 3], scales: &Scales) -> Option<GyroCalResult> {
        self.gyro.push(gyro);
        self.accel.push(accel);
        (self.gyro.count() >= u32::from(self.target)).then(|| self.result(scales, false))
    }

    /// The verdict on what came in so far (`aborted` when cut short).
    pub fn result(&self, scales: &Scales, aborted: bool) -> GyroCalResult {
        let to_dps = scales.gyro_rad_s_per_lsb.to_degrees();
        let std_dps = self.gyro.std().map(|s| s * to_dps);
        let accel_std_g = self.accel.std().map(|s| s * scales.accel_g_per_lsb);
        let bias = self.gyro.mean().map(|m| m * scales.gyro_rad_s_per_lsb);
        let status = if aborted {
            GyroCalStatus::Aborted
        } else if std_dps.iter().any(|s| *s > MAX_GYRO_STD_DPS) || accel_std_g.iter().any(|s| *s > MAX_ACCEL_STD_G) {
            GyroCalStatus::Moved
        } else if bias.iter().any(|b| libm::fabsf(b.to_degrees()) > MAX_BIAS_DPS) {
            GyroCalStatus::BiasOutOfRange
        } else {
            GyroCalStatus::Ok
        };
        GyroCalResult { status, bias, std_dps, samples: self.gyro.count().min(u32::from(u16::MAX)) as u16 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lsm6dso32::Config;

    #[test]
    fn still_board_gives_its_bias() {
        let scales = Scales::of(&Config::default());
        let mut cal = GyroCalibrator::new(99);
        let mut out = None;
        for i in 0..99 {
            // Bias of (+57, −23, +5) counts with ±1 count of zero-mean noise.
            let n = (i % 3) as i16 - 1;
            out = cal.push([57 + n, -23 - n, 5], [0, 0, 8196 + n], &scales);
        }
        let r = out.expect("done after 99");
        assert_eq!(r.status, GyroCalStatus::Ok);
        let expect = [57.0, -23.0, 5.0].map(|c: f32| c * scales.gyro_rad_s_per_lsb);
        for i in 0..3 {
            assert!((r.bias[i] - expect[i]).abs() < 1e-6);
        }
    }

    #[test]
    fn moving_board_is_rejected() {
        let scales = Scales::of(&Config::default());
        let mut cal = GyroCalibrator::new(50);
        let mut out = None;
        for i in 0..50 {
            // A 2 dps wobble: ~230 counts peak.
            let w = if i % 2 == 0 { 230 } else { -230 };
            out = cal.push([w, 0, 0], [0, 0, 8196], &scales);
        }
        assert_eq!(out.unwrap().status, GyroCalStatus::Moved);
    }
}
