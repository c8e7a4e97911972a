//! The angle before any axis has been fitted, and the sign convention.
//!
//! For a hinge the boards' relative orientation since the reference pose,
//! d = rel·rel_ref⁻¹ (rel = upper sensor ← forearm sensor), is a rotation
//! by the flexion angle about one axis; its magnitude is right even with
//! the boards' relative heading unknown (an unknown heading turns the axis,
//! not the angle, as long as the upper arm does not turn much). The first
//! rotation of more than [`SIGN_DEG`] from the reference fixes the sign:
//! the direction the joint first moves in is positive (from extension,
//! flexion). The axis of the later rotations, each turned to agree with the
//! first, averages into the axis the angle is measured about, signed.
//!
//! The off-axis part of d (pronation, soft tissue, the heading's leak)
//! says how far the projection can be off: it is the value's uncertainty.

use super::super::{Q, V};

/// A rotation from the reference this large fixes the sign, degrees: large
/// enough that soft tissue and a board's wobble on the skin do not reach it
/// first (at 10° they did, on loose free-mounted boards).
pub const SIGN_DEG: f64 = 25.0;

/// With an axis fitted before any rotation reached [`SIGN_DEG`], a turn
/// this large about it fixes the sign instead, degrees: the projection on
/// the fitted axis leaves the boards' wobble across it out.
pub const SENSE_DEG: f64 = 8.0;

/// What the projection cannot do better than, degrees.
const FLOOR_DEG: f64 = 1.0;
/// How much of the upper arm's own turn since the reference can leak into
/// the angle through the boards' unknown relative heading.
const UPPER_LEAK: f64 = 0.5;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provisional {
    /// The first rotation's axis (upper sensor frame): the positive sense.
    first: Option<V>,
    /// Σ of the signed axes, weighted by their angle.
    sum: V,
    /// The range of angles shown in movement since the restart, degrees.
    #[serde(default)]
    range: Option<(f64, f64)>,
}

/// (angle, uncertainty), degrees.
pub type Estimate = (f64, f64);

impl Provisional {
    /// The rotation `d` from the reference to now (upper sensor frame).
    pub fn update(&mut self, d: &Q, moving: bool, upper_turn_deg: f64) -> Estimate {
        let v = d.imag();
        let angle = d.angle().to_degrees();
        if moving && angle > SIGN_DEG && angle < 170.0 {
            let axis = v.normalize();
            let first = *self.first.get_or_insert(axis);
            let signed = if axis.dot(&first) < 0.0 { -axis } else { axis };
            self.sum += signed * angle;
        }
        let Some(axis) = self.axis() else {
            // No direction yet: a small rotation, of unknown sign.
            return (angle, angle.max(SIGN_DEG));
        };
        let along = v.dot(&axis);
        let theta = crate::pipeline::twist_about(d, &axis).to_degrees();
        let off = (v - axis * along).norm().min(1.0).asin() * 2.0;
        if moving {
            let (lo, hi) = self.range.unwrap_or((theta, theta));
            self.range = Some((lo.min(theta), hi.max(theta)));
        }
        let leak = UPPER_LEAK * upper_turn_deg;
        (theta, (FLOOR_DEG.powi(2) + off.to_degrees().powi(2) + leak * leak).sqrt())
    }

    /// The range of angles seen in movement, degrees.
    pub fn range_deg(&self) -> f64 {
        self.range.map_or(0.0, |(lo, hi)| hi - lo)
    }

    /// The signed axis so far (upper sensor frame).
    pub fn axis(&self) -> Option<V> {
        self.sum.try_normalize(1e-9).or(self.first)
    }

    /// The axes turned by `e` (the frame the rotations since the reference
    /// are measured in turned so; see `Flexion::turn_shown_heading`).
    pub fn turn(&mut self, e: &Q) {
        self.first = self.first.map(|a| e * a);
        self.sum = e * self.sum;
    }

    /// Starts again (a new reference pose), keeping `sense` as the positive
    /// direction if one is known (the fitted axis, already signed).
    pub fn restart(&mut self, sense: Option<V>) {
        *self = Provisional { first: sense, sum: V::zeros(), range: None };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_movement_is_positive_and_the_sign_never_flips() {
        let axis = V::new(0.2, -0.9, 0.3).normalize();
        let mut p = Provisional::default();
        let mut out = Vec::new();
        // +60°, back through 0 to −40° (hyperextension of a hinge), back.
        for k in 0..400 {
            let t = k as f64 / 100.0;
            let deg = 60.0 * (t * std::f64::consts::PI / 2.0).sin() - 10.0 * t;
            let d = Q::from_scaled_axis(axis * deg.to_radians());
            out.push((deg, p.update(&d, true, 0.0).0));
        }
        for (truth, got) in out.iter().skip(40) {
            assert!((truth - got).abs() < 1e-6, "{truth} vs {got}");
        }
    }

    #[test]
    fn off_axis_rotation_and_the_upper_arms_turn_are_its_uncertainty() {
        let axis = V::new(0.2, -0.9, 0.3).normalize();
        let side = axis.cross(&V::x()).normalize();
        let mut p = Provisional::default();
        let at = |p: &mut Provisional, deg: f64, off: f64, upper: f64| {
            p.update(
                &(Q::from_scaled_axis(side * off.to_radians()) * Q::from_scaled_axis(axis * deg.to_radians())),
                true,
                upper,
            )
        };
        at(&mut p, 40.0, 0.0, 0.0);
        // A clean hinge, the upper arm still: within the 3° trust needs.
        assert!(at(&mut p, 60.0, 0.0, 0.0).1 < 1.5);
        // 5° off the axis, or the upper arm turned 10°: not.
        assert!(at(&mut p, 60.0, 5.0, 0.0).1 > 3.0);
        assert!(at(&mut p, 60.0, 0.0, 10.0).1 > 3.0);
        assert!(p.range_deg() >= 20.0);
    }
}
