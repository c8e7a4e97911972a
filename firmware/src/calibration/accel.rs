//! Accelerometer six-position calibration (Stančin & Tomažič 2014; thesis
//! eq. 4.1–4.4). The board rests on a level surface with each axis in turn
//! pointing up (+) and down (−); from the six mean readings (in g):
//!
//! * `A+`, `A−`: 3×3, column k = mean reading with axis k up / down;
//! * `C_s = 2 (A+ − A−)⁻¹`                         (eq. 4.1)
//! * `A_0 = (A+ + A−) / 2`                          (eq. 4.2)
//! * `a_0 = A_0 · i / 3`, i = (1, 1, 1)ᵀ             (eq. 4.3)
//! * calibrated `a = C_s (a_s − a_0)`               (eq. 4.4)

use super::{CountStats, Scales};
use crate::math::{inverse, norm, Mat3, Vec3};

/// Capture order: +X, +Y, +Z, −X, −Y, −Z (the axis that points up).
pub const POSITIONS: usize = 6;
/// Samples averaged per position when the host does not say.
pub const DEFAULT_SAMPLES: u16 = 500;
/// A position whose reading is not ≈ 1 g along the expected axis was taken
/// in the wrong orientation (or moving).
const MIN_DOMINANT_G: f32 = 0.8;
const MAX_NORM_G: f32 = 1.2;
const MAX_STD_G: f32 = 0.02;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum AccelCalError {
    /// A position has not been captured yet.
    MissingPosition = 1,
    /// A position's mean does not point along its axis (wrong orientation).
    WrongOrientation = 2,
    /// The board moved during a capture.
    Moved = 3,
    /// A+ − A− is singular: the captures are not six distinct orientations.
    Singular = 4,
}

/// One position's capture, ready to be reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionMean {
    pub position: u8,
    pub mean_g: Vec3,
    pub std_g: Vec3,
}

/// Averages one position's samples.
#[derive(Clone, Copy, Debug)]
pub struct PositionCapture {
    pub position: u8,
    target: u16,
    stats: CountStats,
}

impl PositionCapture {
    pub fn new(position: u8, samples: u16) -> Self {
        PositionCapture { position, target: samples.max(1), stats: CountStats::default() }
    }

    pub fn push(&mut self, accel: [i16; 3], scales: &Scales) -> Option<PositionMean> {
        self.stats.push(accel);
        (self.stats.count() >= u32::from(self.target)).then(|| PositionMean {
            position: self.position,
            mean_g: self.stats.mean().map(|m| m * scales.accel_g_per_lsb),
            std_g: self.stats.std().map(|s| s * scales.accel_g_per_lsb),
        })
    }
}

/// Collects the six positions and computes (C_s, a_0).
#[derive(Clone, Copy, Debug, Default)]
pub struct SixPosition {
    means: [Option<PositionMean>; POSITIONS],
}

impl SixPosition {
    pub fn set(&mut self, p: PositionMean) {
        if let Some(slot) = self.means.get_mut(usize::from(p.position)) {
            *slot = Some(p);
        }
    }

    pub fn captured(&self) -> u8 {
        self.means.iter().enumerate().filter(|(_, m)| m.is_some()).fold(0, |acc, (i, _)| acc | 1 << i)
    }

    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// `(C_s, a_0)` from the six means.
    pub fn compute(&self) -> Result<(Mat3, Vec3), AccelCalError> {
        let mut plus: Mat3 = [[0.0; 3]; 3];
        let mut minus: Mat3 = [[0.0; 3]; 3];
        for (k, m) in self.means.iter().enumerate() {
            let m = m.ok_or(AccelCalError::MissingPosition)?;
            if m.std_g.iter().any(|s| *s > MAX_STD_G) {
                return Err(AccelCalError::Moved);
            }
            let axis = k % 3;
            let sign = if k < 3 { 1.0 } else { -1.0 };
            if m.mean_g[axis] * sign < MIN_DOMINANT_G || norm(m.mean_g) > MAX_NORM_G {
                return Err(AccelCalError::WrongOrientation);
            }
            let target = if k < 3 { &mut plus } else { &mut minus };
            for (row, v) in target.iter_mut().zip(m.mean_g) {
                row[axis] = v;
            }
        }
        let mut diff: Mat3 = [[0.0; 3]; 3];
        let mut offset = [0.0f32; 3];
        for r in 0..3 {
            for c in 0..3 {
                diff[r][c] = plus[r][c] - minus[r][c];
                // a_0 = (A_0 · i) / 3 with A_0 = (A+ + A−) / 2.
                offset[r] += (plus[r][c] + minus[r][c]) / 2.0 / 3.0;
            }
        }
        let inv = inverse(&diff).ok_or(AccelCalError::Singular)?;
        let cs = inv.map(|row| row.map(|v| 2.0 * v));
        Ok((cs, offset))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{mat_vec, sub};

    /// A sensor with scale errors, cross-axis coupling and offsets.
    fn distorted(true_g: Vec3) -> Vec3 {
        let k: Mat3 = [[1.03, 0.01, -0.02], [0.015, 0.97, 0.01], [0.0, -0.012, 1.05]];
        let off = [0.04, -0.03, 0.06];
        let m = mat_vec(&k, true_g);
        [m[0] + off[0], m[1] + off[1], m[2] + off[2]]
    }

    #[test]
    fn recovers_known_distortion() {
        let mut six = SixPosition::default();
        let ups = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for k in 0..6 {
            let s = if k < 3 { 1.0 } else { -1.0 };
            let g = ups[k % 3].map(|v| v * s);
            six.set(PositionMean { position: k as u8, mean_g: distorted(g), std_g: [0.001; 3] });
        }
        assert_eq!(six.captured(), 0b11_1111);
        let (cs, a0) = six.compute().unwrap();
        // Applied to a reading, the calibration gives back the true vector
        // for every capture orientation (the method is exact there) …
        for k in 0..6 {
            let s = if k < 3 { 1.0 } else { -1.0 };
            let g = ups[k % 3].map(|v| v * s);
            let a = mat_vec(&cs, sub(distorted(g), a0));
            for i in 0..3 {
                assert!((a[i] - g[i]).abs() < 0.02, "pos {k}: {a:?}");
            }
        }
        // … and much better than raw data elsewhere.
        let tilt = [0.6, 0.0, 0.8];
        let raw_err = norm(sub(distorted(tilt), tilt));
        let cal_err = norm(sub(mat_vec(&cs, sub(distorted(tilt), a0)), tilt));
        assert!(cal_err < raw_err / 3.0, "{cal_err} vs {raw_err}");
    }

    #[test]
    fn rejects_incomplete_and_wrong_captures() {
        let mut six = SixPosition::default();
        assert_eq!(six.compute(), Err(AccelCalError::MissingPosition));
        for k in 0..6 {
            // Every capture taken flat (Z up): wrong orientation.
            six.set(PositionMean { position: k, mean_g: [0.0, 0.0, 1.0], std_g: [0.0; 3] });
        }
        assert_eq!(six.compute(), Err(AccelCalError::WrongOrientation));
    }
}
