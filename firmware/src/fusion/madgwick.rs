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
        // Written as 4-lane array operations so the compiler can keep q,
        // q̇ and the gradient in SIMD registers: the step is latency-bound.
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
            let j1 = [-2.0 * q2, 2.0 * q3, -2.0 * q0, 2.0 * q1];
            let j2 = [2.0 * q1, 2.0 * q0, 2.0 * q3, 2.0 * q2];
            let j3 = [0.0, -4.0 * q1, -4.0 * q2, 0.0];
            let mut g = [0.0f32; 4];
            for i in 0..4 {
                g[i] = j1[i] * f1 + j2[i] * f2 + j3[i] * f3;
            }
            let n2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3];
            if n2 > 0.0 {
                let k = self.beta / crate::math::sqrt(n2);
                // q̇ = q̇_ω − β ∇f/‖∇f‖  (eq. 43).
                for i in 0..4 {
                    dq[i] -= k * g[i];
                }
            }
        } else {
            flags |= status::ACCEL_REJECTED;
        }
        // q_t = q_{t−1} + q̇ Δt, renormalised (eq. 42).
        let q = [q0, q1, q2, q3];
        let mut next = [0.0f32; 4];
        for i in 0..4 {
            next[i] = q[i] + dq[i] * dt;
        }
        self.q = Quat::from_array(next).renormalized();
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
