//! 6-axis orientation filters (gyroscope + accelerometer, no magnetometer),
//! `f32`, no allocation, shared by the board and the host.
//!
//! Conventions: the quaternion is Hamilton, scalar first, and rotates
//! sensor-frame vectors into an earth frame whose z axis points up (heading
//! arbitrary). Gyroscope in rad/s, accelerometer in m/s² (any consistent unit
//! works for the direction; thresholds are in m/s²), dt in seconds.

pub mod complementary;
pub mod ekf;
pub mod gonio;
pub mod madgwick;
pub mod reference;

use crate::calibration::STANDARD_GRAVITY;
use crate::math::{dot, Quat, Vec3};

pub use complementary::Complementary;
pub use ekf::Ekf;
pub use gonio::Gonio;
pub use madgwick::Madgwick;

/// Outcome flags of one update.
pub mod status {
    /// Nothing was updated (zero, negative or non-finite dt, or a
    /// non-finite gyroscope): the previous estimate is held.
    pub const HELD: u8 = 1 << 0;
    /// The accelerometer was not used (zero, non-finite or rejected as
    /// external acceleration): gyroscope integration only.
    pub const ACCEL_REJECTED: u8 = 1 << 1;
    /// Still initialising (e.g. the complementary filter's gain ramp).
    pub const INITIALISING: u8 = 1 << 2;
}

/// Longest dt integrated in one step; longer gaps (a dropped burst) are
/// integrated as this, which bounds the damage of one bad timestamp.
pub const MAX_DT: f32 = 1.0;

/// What every orientation filter offers.
pub trait OrientationFilter {
    /// One gyroscope + accelerometer sample `dt` seconds after the previous.
    /// The first usable accelerometer reading initialises the inclination.
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8;
    fn quaternion(&self) -> Quat;
    /// Back to "not initialised" with the same parameters.
    fn reset(&mut self);
    /// The parameters, in the order of [`Algorithm::param_names`].
    fn params(&self) -> [f32; 4];
}

/// Algorithm ids on the wire and by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Algorithm {
    /// Thesis `madgwick`.
    Madgwick = 1,
    /// Thesis `complementary_filter`: the extended complementary filter.
    Complementary = 2,
    /// Thesis `kalman_filter`: the quaternion EKF.
    Ekf = 3,
    /// Ours: inertial-frame accelerometer low-pass with bias estimation.
    Gonio = 4,
}

impl Algorithm {
    pub const ALL: [Algorithm; 4] = [Algorithm::Madgwick, Algorithm::Complementary, Algorithm::Ekf, Algorithm::Gonio];

    pub fn from_u8(v: u8) -> Option<Algorithm> {
        Algorithm::ALL.into_iter().find(|a| *a as u8 == v)
    }

    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Madgwick => "madgwick",
            Algorithm::Complementary => "complementary",
            Algorithm::Ekf => "ekf",
            Algorithm::Gonio => "gonio",
        }
    }

    pub fn from_name(name: &str) -> Option<Algorithm> {
        match name {
            "madgwick" => Some(Algorithm::Madgwick),
            "complementary" | "complementary_filter" => Some(Algorithm::Complementary),
            "ekf" | "kalman" | "kalman_filter" => Some(Algorithm::Ekf),
            "gonio" => Some(Algorithm::Gonio),
            _ => None,
        }
    }

    /// Parameter names, in wire order; unused slots are "".
    pub fn param_names(self) -> [&'static str; 4] {
        match self {
            Algorithm::Madgwick => ["beta", "", "", ""],
            Algorithm::Complementary => ["gain", "rejection_deg", "ramp_s", "timeout_s"],
            Algorithm::Ekf => ["gyro_noise", "accel_noise", "rejection", ""],
            Algorithm::Gonio => ["tau_acc", "tau_bias", "rest_gyro_dps", "rest_acc"],
        }
    }

    pub fn default_params(self) -> [f32; 4] {
        match self {
            Algorithm::Madgwick => madgwick::DEFAULT_PARAMS,
            Algorithm::Complementary => complementary::DEFAULT_PARAMS,
            Algorithm::Ekf => ekf::DEFAULT_PARAMS,
            Algorithm::Gonio => gonio::DEFAULT_PARAMS,
        }
    }

    /// Replaces zeros (and non-finite values) by the defaults.
    pub fn resolve_params(self, params: [f32; 4]) -> [f32; 4] {
        let d = self.default_params();
        core::array::from_fn(|i| if params[i] != 0.0 && params[i].is_finite() { params[i] } else { d[i] })
    }
}

/// Any of the filters, chosen at run time without allocation.
#[derive(Clone, Debug)]
pub enum AnyFilter {
    Madgwick(Madgwick),
    Complementary(Complementary),
    Ekf(Ekf),
    Gonio(Gonio),
}

impl AnyFilter {
    /// Zero parameters take the algorithm's defaults.
    pub fn new(algorithm: Algorithm, params: [f32; 4]) -> AnyFilter {
        let p = algorithm.resolve_params(params);
        match algorithm {
            Algorithm::Madgwick => AnyFilter::Madgwick(Madgwick::new(p[0])),
            Algorithm::Complementary => AnyFilter::Complementary(Complementary::new(p[0], p[1], p[2], p[3])),
            Algorithm::Ekf => AnyFilter::Ekf(Ekf::new(p[0], p[1], p[2])),
            Algorithm::Gonio => AnyFilter::Gonio(Gonio::new(p)),
        }
    }

    pub fn algorithm(&self) -> Algorithm {
        match self {
            AnyFilter::Madgwick(_) => Algorithm::Madgwick,
            AnyFilter::Complementary(_) => Algorithm::Complementary,
            AnyFilter::Ekf(_) => Algorithm::Ekf,
            AnyFilter::Gonio(_) => Algorithm::Gonio,
        }
    }

    fn inner(&mut self) -> &mut dyn OrientationFilter {
        match self {
            AnyFilter::Madgwick(f) => f,
            AnyFilter::Complementary(f) => f,
            AnyFilter::Ekf(f) => f,
            AnyFilter::Gonio(f) => f,
        }
    }
}

impl OrientationFilter for AnyFilter {
    #[inline]
    fn update(&mut self, gyro: Vec3, accel: Vec3, dt: f32) -> u8 {
        match self {
            AnyFilter::Madgwick(f) => f.update(gyro, accel, dt),
            AnyFilter::Complementary(f) => f.update(gyro, accel, dt),
            AnyFilter::Ekf(f) => f.update(gyro, accel, dt),
            AnyFilter::Gonio(f) => f.update(gyro, accel, dt),
        }
    }
    #[inline]
    fn quaternion(&self) -> Quat {
        match self {
            AnyFilter::Madgwick(f) => f.quaternion(),
            AnyFilter::Complementary(f) => f.quaternion(),
            AnyFilter::Ekf(f) => f.quaternion(),
            AnyFilter::Gonio(f) => f.quaternion(),
        }
    }
    fn reset(&mut self) {
        self.inner().reset()
    }
    fn params(&self) -> [f32; 4] {
        match self {
            AnyFilter::Madgwick(f) => f.params(),
            AnyFilter::Complementary(f) => f.params(),
            AnyFilter::Ekf(f) => f.params(),
            AnyFilter::Gonio(f) => f.params(),
        }
    }
}

/// Common input screening: `Some(dt)` if the step can run at all.
#[inline]
pub(crate) fn usable_dt(gyro: Vec3, dt: f32) -> Option<f32> {
    // Written as float comparisons, not `is_finite` (which compiles to bit
    // tests on every value): x − x is 0 for a finite x and NaN otherwise,
    // and NaN fails every comparison. A fifth of a Madgwick step was these
    // checks.
    #[allow(clippy::eq_op)]
    let finite_gyro = (gyro[0] - gyro[0]) + (gyro[1] - gyro[1]) + (gyro[2] - gyro[2]) == 0.0;
    if dt > 0.0 && dt <= f32::MAX && finite_gyro {
        Some(dt.min(MAX_DT))
    } else {
        None
    }
}

/// Unit accelerometer direction, if the reading can say anything.
#[inline]
pub(crate) fn accel_direction(accel: Vec3) -> Option<(Vec3, f32)> {
    let n2 = dot(accel, accel);
    // Below 0.05 g there is no direction to speak of (free fall, or zeros
    // passed for a saturated/missing reading). A non-finite component makes
    // n2 NaN or ∞, which both comparisons together reject.
    const MIN: f32 = 0.05 * STANDARD_GRAVITY;
    if n2 > MIN * MIN && n2 <= f32::MAX {
        let n = crate::math::sqrt(n2);
        let k = 1.0 / n;
        Some(([accel[0] * k, accel[1] * k, accel[2] * k], n))
    } else {
        None
    }
}

/// Inclination-only orientation from one accelerometer reading (heading 0).
#[inline]
pub(crate) fn from_gravity(dir: Vec3) -> Quat {
    Quat::between(dir, [0.0, 0.0, 1.0])
}

/// Strapdown step: q ⊗ exp(ω dt / 2).
#[inline(always)]
pub(crate) fn integrate(q: Quat, gyro: Vec3, dt: f32) -> Quat {
    q.mul(Quat::from_rotation_vector([gyro[0] * dt, gyro[1] * dt, gyro[2] * dt])).renormalized()
}
