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
        // The step is a chain of dependent operations (q → gradient → its
        // norm → q), so it is written to keep that chain short: what does
        // not depend on the gradient is computed beside it, constant factors
        // are folded in once, and sums are paired rather than chained.
        // Gyroscope part of eq. 42 with q̇_ω = ½ q ⊗ (0, ω) (eq. 11):
        // p = q + ½ Δt q ⊗ (0, ω).
        let h = 0.5 * dt;
        let [wx, wy, wz] = [gyro[0] * h, gyro[1] * h, gyro[2] * h];
        let p = [
            (q0 - q1 * wx) - (q2 * wy + q3 * wz),
            (q1 + q0 * wx) + (q2 * wz - q3 * wy),
            (q2 + q0 * wy) + (q3 * wx - q1 * wz),
            (q3 + q0 * wz) + (q1 * wy - q2 * wx),
        ];
        let p2 = (p[0] * p[0] + p[1] * p[1]) + (p[2] * p[2] + p[3] * p[3]);
        let (next, n2, newton) = match acc {
            Some(([ax, ay, az], _)) => {
                // Objective f_g (eq. 25), Jacobian J_g (eq. 26), gradient
                // ∇f = J_gᵀ f_g (eq. 20). Only its direction is used (eq. 44),
                // so f and J are taken at half scale: g = ∇f / 4.
                let f1 = (q1 * q3 - q0 * q2) - 0.5 * ax;
                let f2 = (q0 * q1 + q2 * q3) - 0.5 * ay;
                let f3 = (0.5 - 0.5 * az) - (q1 * q1 + q2 * q2);
                let g = [
                    q1 * f2 - q2 * f1,
                    (q3 * f1 + q0 * f2) - (2.0 * q1) * f3,
                    (q3 * f2 - q0 * f1) - (2.0 * q2) * f3,
                    q1 * f1 + q2 * f2,
                ];
                let g2 = (g[0] * g[0] + g[1] * g[1]) + (g[2] * g[2] + g[3] * g[3]);
                // Below g2 = 1e-30 (‖g‖ < 1e-15) there is no direction to
                // follow, and βΔt/g2 below could overflow.
                if g2 > 1e-30 {
                    // q_t = p − β Δt ∇f/‖∇f‖ (eqs. 42–44) = p − k g with
                    // k = βΔt/‖g‖, taken as √g2 · (βΔt/g2): the root and the
                    // division run side by side instead of one after the other.
                    let bdt = self.beta * dt;
                    let k = crate::math::sqrt(g2) * (bdt / g2);
                    let next = [p[0] - k * g[0], p[1] - k * g[1], p[2] - k * g[2], p[3] - k * g[3]];
                    // |q_t|² = |p|² − 2k (p·g) + k²|g|², and k²|g|² = (βΔt)²:
                    // known without summing the squares of q_t, so the
                    // renormalisation waits on k only.
                    let pg = (p[0] * g[0] + p[1] * g[1]) + (p[2] * g[2] + p[3] * g[3]);
                    let c = p2 + bdt * bdt;
                    (next, c - 2.0 * k * pg, (1.5 - 0.5 * c) + k * pg)
                } else {
                    (p, p2, 1.5 - 0.5 * p2)
                }
            }
            None => {
                flags |= status::ACCEL_REJECTED;
                (p, p2, 1.5 - 0.5 * p2)
            }
        };
        self.q = Quat::from_array(next).renormalized_with(n2, newton);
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
