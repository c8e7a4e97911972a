//! Madgwick's gradient-descent orientation filter, IMU (6-axis) form.
//! S. O. H. Madgwick, A. J. L. Harrison, R. Vaidyanathan, "Estimation of IMU
//! and MARG orientation using a gradient descent algorithm", ICORR 2011
//! (and the 2010 report, eq. numbers below refer to it).

use super::{accel_direction, from_gravity, status, usable_dt, OrientationFilter};
use crate::math::{Quat, Vec3};

/// β = 0.041, the value Madgwick's report derives for a 5°/s-class gyro
/// error, and near the best on the BROAD trials (β = 0.1, the `ahrs`
/// crate's default, gives 2.9° / 7.1° there; 0.041 gives 2.2° / 6.8°).
pub const DEFAULT_PARAMS: [f32; 4] = [0.041, 0.0, 0.0, 0.0];

#[derive(Clone, Debug)]
pub struct Madgwick {
    beta: f32,
    q: Quat,
    initialised: bool,
}

impl Madgwick {
    pub fn new(beta: f32) -> Self {
        Madgwick { beta, q: Quat::IDENTITY, initialised: false }
    }
}

impl OrientationFilter for Madgwick {
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8 {
        let Some(dt) = usable_dt(gyro, dt) else { return status::HELD };
        let acc = accel_direction(accel);
        let mut flags = 0;
        if !self.initialised {
            match acc {
                // Start at the measured inclination, not at the identity.
                Some((a, _)) => {
                    self.q = from_gravity(a);
                    self.initialised = true;
                    return flags;
                }
                None => flags |= status::INITIALISING,
            }
        }
        let Quat { w: q0, x: q1, y: q2, z: q3 } = self.q;
        let [gx, gy, gz] = gyro;
        // Rate of change from the gyroscope: ½ q ⊗ (0, ω)  (eq. 11).
        let mut dq = [
            0.5 * (-q1 * gx - q2 * gy - q3 * gz),
            0.5 * (q0 * gx + q2 * gz - q3 * gy),
            0.5 * (q0 * gy - q1 * gz + q3 * gx),
            0.5 * (q0 * gz + q1 * gy - q2 * gx),
        ];
        if let Some(([ax, ay, az], _)) = acc {
            // Objective f_g (eq. 25) and its Jacobian J_g (eq. 26); the
            // gradient ∇f = J_gᵀ f_g (eq. 20), normalised (eq. 44).
            let f1 = 2.0 * (q1 * q3 - q0 * q2) - ax;
            let f2 = 2.0 * (q0 * q1 + q2 * q3) - ay;
            let f3 = 2.0 * (0.5 - q1 * q1 - q2 * q2) - az;
            let s0 = -2.0 * q2 * f1 + 2.0 * q1 * f2;
            let s1 = 2.0 * q3 * f1 + 2.0 * q0 * f2 - 4.0 * q1 * f3;
            let s2 = -2.0 * q0 * f1 + 2.0 * q3 * f2 - 4.0 * q2 * f3;
            let s3 = 2.0 * q1 * f1 + 2.0 * q2 * f2;
            let n = crate::math::sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3);
            if n > 0.0 {
                let k = self.beta / n;
                // q̇ = q̇_ω − β ∇f/‖∇f‖  (eq. 43).
                dq[0] -= k * s0;
                dq[1] -= k * s1;
                dq[2] -= k * s2;
                dq[3] -= k * s3;
            }
        } else {
            flags |= status::ACCEL_REJECTED;
        }
        // q_t = q_{t−1} + q̇ Δt, renormalised (eq. 42).
        self.q = Quat::new(q0 + dq[0] * dt, q1 + dq[1] * dt, q2 + dq[2] * dt, q3 + dq[3] * dt).renormalized();
        flags
    }

    fn quaternion(&self) -> Quat {
        self.q
    }

    fn reset(&mut self) {
        *self = Madgwick::new(self.beta);
    }

    fn params(&self) -> [f32; 4] {
        [self.beta, 0.0, 0.0, 0.0]
    }
}
