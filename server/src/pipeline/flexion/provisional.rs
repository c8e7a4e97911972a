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

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provisional {
    /// The first rotation's axis (upper sensor frame): the positive sense.
    first: Option<V>,
    /// Σ of the signed axes, weighted by their angle.
    sum: V,
}

/// (angle, uncertainty), degrees.
pub type Estimate = (f64, f64);

impl Provisional {
    /// The rotation `d` from the reference to now (upper sensor frame).
    pub fn update(&mut self, d: &Q, moving: bool) -> Estimate {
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
        let w = d.scalar();
        let along = v.dot(&axis);
        let theta = 2.0 * along.atan2(w);
        let off = (v - axis * along).norm().min(1.0).asin() * 2.0;
        (super::wrap_deg(theta.to_degrees()), (9.0 + off.to_degrees().powi(2)).sqrt())
    }

    /// The signed axis so far (upper sensor frame).
    pub fn axis(&self) -> Option<V> {
        self.sum.try_normalize(1e-9).or(self.first)
    }

    /// Starts again (a new reference pose), keeping `sense` as the positive
    /// direction if one is known (the fitted axis, already signed).
    pub fn restart(&mut self, sense: Option<V>) {
        *self = Provisional { first: sense, sum: V::zeros() };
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
            out.push((deg, p.update(&d, true).0));
        }
        for (truth, got) in out.iter().skip(40) {
            assert!((truth - got).abs() < 1e-6, "{truth} vs {got}");
        }
    }
}
