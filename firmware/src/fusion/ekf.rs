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
        // Φ = cos(θ) I + sin(θ)/‖ω‖ Ω, θ = ‖ω‖Δt/2.
        let wn = crate::math::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        let th = 0.5 * wn * dt;
        let (sin_th, c) = crate::math::sin_cos(th);
        let s = if wn > 1e-9 { sin_th / wn } else { 0.5 * dt };
        let (a, b, d) = (s * g[0], s * g[1], s * g[2]);
        let phi: M4 = [[c, -a, -b, -d], [a, c, d, -b], [b, -d, c, a], [d, b, -a, c]];
        let q = normalize4(mat4_vec(&phi, self.q));
        // Q = k Ξ(q) Ξ(q)ᵀ with q ⊗ (0, n) = Ξ(q) n. For a unit q the
        // columns of Ξ(q) and q itself are orthonormal, so Ξ Ξᵀ = I − q qᵀ:
        // the same matrix for 10 products instead of 48.
        let k = 0.25 * dt * dt * self.gyro_var;
        let phi_p = mul4(&phi, &self.p);
        // P⁻ = Φ P Φᵀ + Q, symmetric: the upper triangle, mirrored.
        for i in 0..4 {
            for j in i..4 {
                let fpf = phi_p[i][0] * phi[j][0]
                    + phi_p[i][1] * phi[j][1]
                    + phi_p[i][2] * phi[j][2]
                    + phi_p[i][3] * phi[j][3];
                let eye = if i == j { 1.0 } else { 0.0 };
                let v = fpf + k * (eye - q[i] * q[j]);
                self.p[i][j] = v;
                self.p[j][i] = v;
            }
        }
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
        // PHᵀ (4×3) and S = H P Hᵀ + R (3×3, symmetric).
        let mut pht = [[0.0f32; 3]; 4];
        for i in 0..4 {
            for j in 0..3 {
                pht[i][j] = (0..4).map(|k| self.p[i][k] * hm[j][k]).sum();
            }
        }
        let mut s = [[0.0f32; 3]; 3];
        for i in 0..3 {
            for j in i..3 {
                let v = (0..4).map(|k| hm[i][k] * pht[k][j]).sum::<f32>() + if i == j { self.accel_var } else { 0.0 };
                s[i][j] = v;
                s[j][i] = v;
            }
        }
        let Some(si) = crate::math::inverse(&s) else { return };
        // K = PHᵀ S⁻¹; q = q + K (z − h); P = (I − K H) P, computed as
        // P − K (PHᵀ)ᵀ (H P = (P Hᵀ)ᵀ for a symmetric P), which is
        // symmetric: the upper triangle, mirrored.
        let mut kg = [[0.0f32; 3]; 4];
        for i in 0..4 {
            for j in 0..3 {
                kg[i][j] = (0..3).map(|k| pht[i][k] * si[k][j]).sum();
            }
        }
        let r = [a[0] - h[0], a[1] - h[1], a[2] - h[2]];
        let mut q = self.q;
        for i in 0..4 {
            q[i] += kg[i][0] * r[0] + kg[i][1] * r[1] + kg[i][2] * r[2];
        }
        for i in 0..4 {
            for j in i..4 {
                let v = self.p[i][j] - (kg[i][0] * pht[j][0] + kg[i][1] * pht[j][1] + kg[i][2] * pht[j][2]);
                self.p[i][j] = v;
                self.p[j][i] = v;
            }
        }
        self.q = normalize4(q);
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

fn mul4(a: &M4, b: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] + a[i][3] * b[3][j];
        }
    }
    m
}

fn mat4_vec(a: &M4, v: [f32; 4]) -> [f32; 4] {
    core::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2] + a[i][3] * v[3])
}

fn normalize4(q: [f32; 4]) -> [f32; 4] {
    Quat::from_array(q).normalized().to_array()
}
