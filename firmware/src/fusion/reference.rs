//! A reference run of the filters that any target computes the same way:
//! a synthetic motion and its noise made with integer arithmetic and this
//! crate's own trigonometry, and a hash of every output bit. The host and
//! the emulated Cortex-M4 (`scripts/qemu-check.sh`) print these digests; if
//! the filters are the same IEEE operations on both, the digests are equal.

use super::{Algorithm, AnyFilter, OrientationFilter};
use crate::math::{Quat, Vec3};

/// Sample period of the reference motion (the board's 104 Hz).
pub const DT: f32 = 1.0 / 104.0;

/// The reference motion: a body turning about all three axes at up to
/// 0.6 rad/s, with gyroscope and accelerometer noise, sampled at 104 Hz.
pub struct Motion {
    k: u32,
    q: Quat,
    rng: u32,
}

impl Default for Motion {
    fn default() -> Self {
        Motion { k: 0, q: Quat::IDENTITY, rng: 0x2545_f491 }
    }
}

impl Motion {
    /// Uniform in [−a/2, a/2), from a 32-bit LCG (Numerical Recipes).
    fn noise(&mut self, a: f32) -> f32 {
        self.rng = self.rng.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        ((self.rng >> 8) as f32 * (1.0 / 16_777_216.0) - 0.5) * a
    }
}

impl Iterator for Motion {
    type Item = (Vec3, Vec3);

    fn next(&mut self) -> Option<(Vec3, Vec3)> {
        let t = self.k as f32 * DT;
        self.k += 1;
        let (s7, c7) = crate::math::sin_cos(0.7 * t);
        let (s5, _) = crate::math::sin_cos(0.5 * t);
        let (_, c3) = crate::math::sin_cos(0.3 * t);
        let w = [0.6 * c7 + 0.2 * s5, 0.4 * s5, 0.3 * c3 + 0.1 * s7];
        self.q = self.q.mul(Quat::from_rotation_vector([w[0] * DT, w[1] * DT, w[2] * DT])).normalized();
        let g = self.q.rotate_inv([0.0, 0.0, 9.806_65]);
        let gyro = [w[0] + self.noise(0.01), w[1] + self.noise(0.01), w[2] + self.noise(0.01)];
        let accel = [g[0] + self.noise(0.2), g[1] + self.noise(0.2), g[2] + self.noise(0.2)];
        Some((gyro, accel))
    }
}

/// Updates in the reference run the host and the emulated board compare.
pub const UPDATES: usize = 2000;

/// What a reference run leaves: the hash and the last orientation.
pub struct Digest {
    pub algorithm: Algorithm,
    pub hash: u64,
    pub q: Quat,
}

/// The line both sides print: `digest NAME HASH W X Y Z` (f32 bits in hex).
impl core::fmt::Display for Digest {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let [w, x, y, z] = self.q.to_array().map(f32::to_bits);
        write!(f, "digest {} {:016x} {w:08x} {x:08x} {y:08x} {z:08x}", self.algorithm.name(), self.hash)
    }
}

/// FNV-1a (64-bit) over every quaternion component's bits and the status
/// flags of `n` updates of `algorithm` with its defaults on [`Motion`].
pub fn digest(algorithm: Algorithm, n: usize) -> Digest {
    let mut filter = AnyFilter::new(algorithm, algorithm.default_params());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: u32| {
        for b in v.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for (gyro, accel) in Motion::default().take(n) {
        let flags = filter.update(gyro, accel, DT);
        let q = filter.quaternion();
        eat(u32::from(flags));
        for c in q.to_array() {
            eat(c.to_bits());
        }
    }
    Digest { algorithm, hash: h, q: filter.quaternion() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_filter_follows_the_reference_motion() {
        // The digest is only worth comparing if the run is a real one: each
        // filter ends near the motion's true inclination.
        let mut m = Motion::default();
        for _ in 0..UPDATES {
            m.next();
        }
        let up = m.q.rotate_inv([0.0, 0.0, 1.0]);
        for a in Algorithm::ALL {
            let d = digest(a, UPDATES);
            let est = d.q.rotate_inv([0.0, 0.0, 1.0]);
            let err = crate::math::dot(up, est).clamp(-1.0, 1.0);
            let deg = libm::acosf(err).to_degrees();
            assert!(deg < 3.0, "{a:?}: {deg:.2}° from the true inclination");
            assert_ne!(d.hash, digest(a, UPDATES - 1).hash, "the digest covers every update");
        }
    }
}
