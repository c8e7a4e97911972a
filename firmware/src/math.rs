//! The little linear algebra the board needs: 3-vectors, 3×3 matrices and
//! Hamilton quaternions in `f32`, with `libm` for every transcendental so the
//! board and the host compute bit-identical results.

pub type Vec3 = [f32; 3];
/// Row-major 3×3 matrix.
pub type Mat3 = [[f32; 3]; 3];

pub const IDENTITY3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// IEEE square root, the one place every filter takes it from. It is
/// libm's: the hardware instruction on x86; on the Cortex-M4F a software
/// routine, since stable Rust cannot reach VSQRT there without enabling
/// double-precision VFP (which the M4F lacks). Correctly rounded either
/// way, so board and host agree bit for bit.
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline]
pub fn norm(a: Vec3) -> f32 {
    sqrt(dot(a, a))
}

#[inline]
pub fn scale(a: Vec3, s: f32) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `(sin x, cos x)` for the angles a filter meets (|x| up to a few
/// thousand rad). Cody–Waite reduction by π/2 and the Cephes minimax
/// polynomials on [−π/4, π/4]: within 2 ulp there, and about a fifth of the
/// flash of `libm::sinf` + `cosf`, whose large-argument reduction and f64
/// kernels the board never needs.
pub fn sin_cos(x: f32) -> (f32, f32) {
    // π/2 in three parts, the first two with trailing zero bits so k·part
    // is exact (Cephes' DP1..DP3, doubled).
    const PIO2_A: f32 = 1.570_312_5;
    const PIO2_B: f32 = 4.837_513e-4;
    const PIO2_C: f32 = 7.549_79e-8;
    let q = x * core::f32::consts::FRAC_2_PI;
    let k = (q + if q < 0.0 { -0.5 } else { 0.5 }) as i32;
    let kf = k as f32;
    let r = ((x - kf * PIO2_A) - kf * PIO2_B) - kf * PIO2_C;
    let r2 = r * r;
    let s = r + r * r2 * (-1.666_665_5e-1 + r2 * (8.332_161e-3 + r2 * -1.951_529_6e-4));
    let c = 1.0 - 0.5 * r2 + r2 * r2 * (4.166_664_6e-2 + r2 * (-1.388_731_6e-3 + r2 * 2.443_315_7e-5));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

pub fn det(m: &Mat3) -> f32 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Inverse by the adjugate; `None` when the matrix is (numerically) singular.
pub fn inverse(m: &Mat3) -> Option<Mat3> {
    let d = det(m);
    let size = m.iter().flatten().fold(0.0f32, |acc, x| acc.max(libm::fabsf(*x)));
    if !d.is_finite() || libm::fabsf(d) <= 1e-6 * size * size * size {
        return None;
    }
    let inv_d = 1.0 / d;
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    Some([
        [c(1, 1, 2, 2) * inv_d, -c(0, 1, 2, 2) * inv_d, c(0, 1, 1, 2) * inv_d],
        [-c(1, 0, 2, 2) * inv_d, c(0, 0, 2, 2) * inv_d, -c(0, 0, 1, 2) * inv_d],
        [c(1, 0, 2, 1) * inv_d, -c(0, 0, 2, 1) * inv_d, c(0, 0, 1, 1) * inv_d],
    ])
}

/// Unit quaternion, Hamilton convention, scalar first. As an orientation it
/// rotates sensor-frame vectors into the earth frame: `v_E = q ⊗ v_S ⊗ q*`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    pub w: f32,
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

impl Default for Quat {
    fn default() -> Self {
        Quat::IDENTITY
    }
}

impl Quat {
    pub const IDENTITY: Quat = Quat { w: 1.0, x: 0.0, y: 0.0, z: 0.0 };

    pub const fn new(w: f32, x: f32, y: f32, z: f32) -> Self {
        Quat { w, x, y, z }
    }

    pub fn to_array(self) -> [f32; 4] {
        [self.w, self.x, self.y, self.z]
    }

    pub fn from_array(a: [f32; 4]) -> Self {
        Quat::new(a[0], a[1], a[2], a[3])
    }

    pub fn conj(self) -> Self {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    pub fn norm(self) -> f32 {
        sqrt(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z)
    }

    /// Normalised copy; the identity if the norm is zero or not finite, so a
    /// degenerate input never turns into NaN downstream.
    pub fn normalized(self) -> Self {
        let n = self.norm();
        if n > 0.0 && n.is_finite() {
            let k = 1.0 / n;
            Quat::new(self.w * k, self.x * k, self.y * k, self.z * k)
        } else {
            Quat::IDENTITY
        }
    }

    /// Hamilton product `self ⊗ r`.
    #[allow(clippy::should_implement_trait)]
    #[inline(always)]
    pub fn mul(self, r: Quat) -> Quat {
        let q = self;
        Quat::new(
            q.w * r.w - q.x * r.x - q.y * r.y - q.z * r.z,
            q.w * r.x + q.x * r.w + q.y * r.z - q.z * r.y,
            q.w * r.y - q.x * r.z + q.y * r.w + q.z * r.x,
            q.w * r.z + q.x * r.y - q.y * r.x + q.z * r.w,
        )
    }

    /// Rotation by `angle` (rad) about the unit `axis`.
    pub fn from_axis_angle(axis: Vec3, angle: f32) -> Quat {
        let (s, c) = sin_cos(0.5 * angle);
        Quat::new(c, axis[0] * s, axis[1] * s, axis[2] * s)
    }

    /// Exponential map of a rotation vector (rad): exact for any length.
    /// A filter step turns by well under 0.05 rad, where the series below
    /// is exact to f32 (next term θ⁶/46080) and needs no sqrt, division or
    /// trigonometry: this is most of a filter's speed.
    #[inline(always)]
    pub fn from_rotation_vector(v: Vec3) -> Quat {
        let t2 = dot(v, v);
        if t2 < 0.0025 {
            // Constant reciprocals: a division here would be the slowest
            // instruction of the whole step.
            let c = 1.0 - t2 * 0.125 + t2 * t2 * (1.0 / 384.0);
            let s = 0.5 - t2 * (1.0 / 48.0) + t2 * t2 * (1.0 / 3840.0);
            return Quat::new(c, v[0] * s, v[1] * s, v[2] * s);
        }
        let angle = sqrt(t2);
        Quat::from_axis_angle(scale(v, 1.0 / angle), angle)
    }

    /// Renormalisation after a small step: when |q|² = 1 + ε with ε tiny,
    /// one Newton step of 1/√x about 1, (3 − |q|²)/2, is exact to f32
    /// (error 3ε²/8) and costs two operations instead of a sqrt and a
    /// division. Larger drifts take the exact path.
    #[inline(always)]
    pub fn renormalized(self) -> Self {
        let n2 = (self.w * self.w + self.x * self.x) + (self.y * self.y + self.z * self.z);
        self.renormalized_with(n2, 1.5 - 0.5 * n2)
    }

    /// [`Quat::renormalized`] for a filter step that knows |self|² = `n2`
    /// and the Newton factor (3 − n2)/2 = `newton` from the quantities it
    /// made `self` of, computed beside `self` instead of after it: the sum
    /// of squares is then off the chain of dependent operations one update
    /// waits on. `newton` is used only when it is exact to f32 (as above).
    #[inline(always)]
    pub fn renormalized_with(self, n2: f32, newton: f32) -> Self {
        let e = n2 - 1.0;
        if e > -1e-3 && e < 1e-3 {
            Quat::new(self.w * newton, self.x * newton, self.y * newton, self.z * newton)
        } else {
            self.normalized()
        }
    }

    /// `q ⊗ v ⊗ q*` for a unit quaternion.
    pub fn rotate(self, v: Vec3) -> Vec3 {
        let u = [self.x, self.y, self.z];
        let t = scale(cross(u, v), 2.0);
        add(add(v, scale(t, self.w)), cross(u, t))
    }

    /// `q* ⊗ v ⊗ q`: earth-frame vector expressed in the sensor frame.
    pub fn rotate_inv(self, v: Vec3) -> Vec3 {
        self.conj().rotate(v)
    }

    /// Shortest rotation taking the unit vector `from` onto the unit vector `to`.
    pub fn between(from: Vec3, to: Vec3) -> Quat {
        let d = dot(from, to);
        if d < -0.999_999 {
            // Antiparallel: any axis orthogonal to `from` works.
            let mut axis = cross([1.0, 0.0, 0.0], from);
            if norm(axis) < 1e-3 {
                axis = cross([0.0, 1.0, 0.0], from);
            }
            let n = norm(axis);
            return Quat::from_axis_angle(scale(axis, 1.0 / n), core::f32::consts::PI);
        }
        let c = cross(from, to);
        Quat::new(1.0 + d, c[0], c[1], c[2]).normalized()
    }

    /// Rotation angle in radians, in [0, π].
    pub fn angle(self) -> f32 {
        2.0 * libm::acosf(libm::fabsf(self.w).min(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = [[2.0, 0.1, 0.0], [0.3, 1.5, -0.2], [0.0, 0.4, 0.9]];
        let inv = inverse(&m).unwrap();
        for (i, row) in IDENTITY3.iter().enumerate() {
            for (j, e) in row.iter().enumerate() {
                let v: f32 = (0..3).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((v - e).abs() < 1e-5);
            }
        }
        assert!(inverse(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }

    #[test]
    fn sin_cos_matches_std() {
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-3;
            let (s, c) = sin_cos(x);
            let xd = f64::from(x);
            worst = worst.max((f64::from(s) - xd.sin()).abs()).max((f64::from(c) - xd.cos()).abs());
        }
        // ≈ 1–2 ulp of values up to 1.
        assert!(worst < 2.5e-7, "{worst}");
    }

    #[test]
    fn rotation_of_x_about_z_gives_y() {
        let q = Quat::from_axis_angle([0.0, 0.0, 1.0], core::f32::consts::FRAC_PI_2);
        let v = q.rotate([1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-6 && (v[1] - 1.0).abs() < 1e-6);
        let back = q.rotate_inv(v);
        assert!((back[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn between_maps_vectors() {
        for (a, b) in [([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0])] {
            let q = Quat::between(a, b);
            let r = q.rotate(a);
            assert!(norm(sub(r, b)) < 1e-5, "{r:?}");
        }
    }
}
