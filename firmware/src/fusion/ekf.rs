//! Quaternion extended Kalman filter, gyroscope + accelerometer form.
//! A. M. Sabatini, "Estimating three-dimensional orientation of human body
//! parts by inertial/magnetic sensing", Sensors 11(2):1489–1525, 2011.
//!
//! State: the orientation quaternion q (4), covariance P (4×4).
//! * Prediction: q⁻ = Φ q with Φ = exp(½ Ω(ω) Δt) in closed form,
//!   P⁻ = Φ P Φᵀ + Q, Q = (Δt/2)² σ_g² Ξ(q) Ξ(q)ᵀ (gyroscope white noise
//!   entering through q̇ = ½ Ξ(q) ω).
//! * Correction with the normalised accelerometer z = â against
//!   h(q) = gravity direction in the sensor frame, R = σ_a² I₃; skipped
//!   when ‖a‖ departs from g by more than the rejection threshold (the
//!   paper's adaptive handling of body acceleration).

use super::{accel_direction, from_gravity, status, usable_dt, OrientationFilter};
use crate::calibration::STANDARD_GRAVITY;
use crate::math::{Quat, Vec3};

/// σ_g = 0.1 rad/s, σ_a = 0.5 (normalised), rejection off (100 g): tuned on
/// the BROAD trials, where every finite rejection threshold tried (0.1 to
/// 1 g) made the result worse (fast rotations make ‖a‖ depart from g while
/// the direction is still useful).
pub const DEFAULT_PARAMS: [f32; 4] = [0.1, 0.5, 100.0, 0.0];

type M4 = [[f32; 4]; 4];

#[derive(Clone, Debug)]
pub struct Ekf {
    gyro_var: f32,
    accel_var: f32,
    rejection_g: f32,
    q: [f32; 4],
    p: M4,
    initialised: bool,
}

const P0: f32 = 0.01;

impl Ekf {
    pub fn new(gyro_noise: f32, accel_noise: f32, rejection_g: f32) -> Self {
        Ekf {
            gyro_var: gyro_noise * gyro_noise,
            accel_var: accel_noise * accel_noise,
            rejection_g,
            q: [1.0, 0.0, 0.0, 0.0],
            p: diag4(P0),
            initialised: false,
        }
    }

    fn predict(&mut self, g: Vec3, dt: f32) {
        // Φ = cos(θ) I + sin(θ)/‖ω‖ Ω(ω), θ = ‖ω‖Δt/2. A step turns by well
        // under θ = 0.05, where the series are exact to f32 (next terms
        // θ⁶/720 and θ⁶/5040) and need no root, division or trigonometry.
        let w2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        let th2 = 0.25 * w2 * dt * dt;
        let (c, s) = if th2 < 0.0025 {
            (
                1.0 - 0.5 * th2 + th2 * th2 * (1.0 / 24.0),
                0.5 * dt * (1.0 - th2 * (1.0 / 6.0) + th2 * th2 * (1.0 / 120.0)),
            )
        } else {
            let wn = crate::math::sqrt(w2);
            let (sin_th, c) = crate::math::sin_cos(0.5 * wn * dt);
            (c, sin_th / wn)
        };
        let (a, b, d) = (s * g[0], s * g[1], s * g[2]);
        // Φ = c I + S with S = s Ω(ω) skew-symmetric; each row of S as its
        // three (column, value) entries.
        let sr = [
            [(1, -a), (2, -b), (3, -d)],
            [(0, a), (2, d), (3, -b)],
            [(0, b), (1, -d), (3, a)],
            [(0, d), (1, b), (2, -a)],
        ];
        let [q0, q1, q2, q3] = self.q;
        let q = Quat::new(
            c * q0 - a * q1 - b * q2 - d * q3,
            a * q0 + c * q1 + d * q2 - b * q3,
            b * q0 - d * q1 + c * q2 + a * q3,
            d * q0 + b * q1 - a * q2 + c * q3,
        )
        .renormalized()
        .to_array();
        // P⁻ = Φ P Φᵀ + Q. With Φᵀ = c I − S and P symmetric, and M = S P:
        // Φ P Φᵀ = c² P + c (M + Mᵀ) + M Sᵀ — the sparsity of S spares half
        // the products of two dense 4×4 multiplications.
        // Q = k Ξ(q) Ξ(q)ᵀ with q ⊗ (0, n) = Ξ(q) n. For a unit q the
        // columns of Ξ(q) and q itself are orthonormal, so Ξ Ξᵀ = I − q qᵀ.
        let p = &self.p;
        let m: M4 = core::array::from_fn(|i| {
            let [(k0, s0), (k1, s1), (k2, s2)] = sr[i];
            core::array::from_fn(|j| s0 * p[k0][j] + s1 * p[k1][j] + s2 * p[k2][j])
        });
        let k = 0.25 * dt * dt * self.gyro_var;
        let c2 = c * c;
        let mut next = [[0.0f32; 4]; 4];
        for i in 0..4 {
            for j in i..4 {
                let [(k0, s0), (k1, s1), (k2, s2)] = sr[j];
                let mst = m[i][k0] * s0 + m[i][k1] * s1 + m[i][k2] * s2;
                let eye = if i == j { 1.0 } else { 0.0 };
                let v = (c2 * p[i][j] + c * (m[i][j] + m[j][i])) + mst + k * (eye - q[i] * q[j]);
                next[i][j] = v;
                next[j][i] = v;
            }
        }
        self.p = next;
        self.q = q;
    }

    fn correct(&mut self, a: Vec3) {
        let [w, x, y, z] = self.q;
        let h = [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z];
        let hm = [
            [-2.0 * y, 2.0 * z, -2.0 * w, 2.0 * x],
            [2.0 * x, 2.0 * w, 2.0 * z, 2.0 * y],
            [2.0 * w, -2.0 * x, -2.0 * y, 2.0 * z],
        ];
        // K = P Hᵀ (H P Hᵀ + R)⁻¹, q += K (z − h(q)), P = (I − K H) P. With
        // R = σ_a² I diagonal this equals three scalar updates, one per axis,
        // each against the same linearisation (H and h at the prior q, so
        // each axis' innovation discounts the correction already applied):
        // no 3×3 inverse, and a third fewer operations.
        let mut p = self.p;
        let mut dq = [0.0f32; 4];
        for j in 0..3 {
            let hj = hm[j];
            let ph: [f32; 4] =
                core::array::from_fn(|i| (p[i][0] * hj[0] + p[i][1] * hj[1]) + (p[i][2] * hj[2] + p[i][3] * hj[3]));
            let sj = (hj[0] * ph[0] + hj[1] * ph[1]) + (hj[2] * ph[2] + hj[3] * ph[3]) + self.accel_var;
            // σ_a² > 0 and P positive semi-definite make sj ≥ σ_a²; anything
            // else is a broken covariance, and the step is not taken.
            if !(sj > 0.0 && sj <= f32::MAX) {
                return;
            }
            let inv = 1.0 / sj;
            let innovation = (a[j] - h[j]) - ((hj[0] * dq[0] + hj[1] * dq[1]) + (hj[2] * dq[2] + hj[3] * dq[3]));
            let kg: [f32; 4] = core::array::from_fn(|i| ph[i] * inv);
            for i in 0..4 {
                dq[i] += kg[i] * innovation;
                // P − K (P hᵀ)ᵀ, symmetric: the upper triangle, mirrored.
                for l in i..4 {
                    let v = p[i][l] - kg[i] * ph[l];
                    p[i][l] = v;
                    p[l][i] = v;
                }
            }
        }
        self.p = p;
        let [q0, q1, q2, q3] = self.q;
        self.q = Quat::new(q0 + dq[0], q1 + dq[1], q2 + dq[2], q3 + dq[3]).renormalized().to_array();
    }
}

impl OrientationFilter for Ekf {
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8 {
        let Some(dt) = usable_dt(gyro, dt) else { return status::HELD };
        let acc = accel_direction(accel);
        if !self.initialised {
            let Some((a, _)) = acc else { return status::HELD | status::INITIALISING };
            self.q = from_gravity(a).to_array();
            self.initialised = true;
            return 0;
        }
        self.predict(gyro, dt);
        match acc {
            Some((a, n)) if libm::fabsf(n / STANDARD_GRAVITY - 1.0) <= self.rejection_g => {
                self.correct(a);
                0
            }
            _ => status::ACCEL_REJECTED,
        }
    }

    fn quaternion(&self) -> Quat {
        Quat::from_array(self.q)
    }

    fn reset(&mut self) {
        *self = Ekf::new(crate::math::sqrt(self.gyro_var), crate::math::sqrt(self.accel_var), self.rejection_g);
    }

    fn params(&self) -> [f32; 4] {
        [crate::math::sqrt(self.gyro_var), crate::math::sqrt(self.accel_var), self.rejection_g, 0.0]
    }
}

fn diag4(v: f32) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = v;
    }
    m
}
