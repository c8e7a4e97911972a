//! Clinical figures of a range-of-motion assessment: the repetitions a
//! session holds (found by themselves, [`repetitions`]), the maximum
//! flexion, the extension reached (a deficit or hyperextension), the arc,
//! each beside published norms ([`normative`]); and the asymmetry between
//! the two sides.
//!
//! The same code serves a stored session (`GET /api/sessions/{id}/
//! assessment`) and any series of joint angles (the simulator's tests):
//! only trusted samples count.

pub mod exercise;
pub mod normative;
pub mod repetitions;

use serde::Serialize;

use self::normative::Comparison;
pub use self::repetitions::{Finder, Hysteresis, Repetition};

/// Flexion–extension figures of one session (one side).
#[derive(Debug, Serialize)]
pub struct FlexionAssessment {
    pub repetitions: Vec<Repetition>,
    /// The highest peak, degrees.
    pub max_flexion_deg: f64,
    /// The lowest end of any repetition, degrees: 0 is full extension.
    pub extension_deg: f64,
    /// Degrees short of full extension (0 when it was reached or passed).
    pub extension_deficit_deg: f64,
    /// Degrees beyond full extension (0 when not reached).
    pub hyperextension_deg: f64,
    /// Maximum flexion less the extension, degrees.
    pub arc_deg: f64,
    /// Normal extension (0°, full) and its source.
    pub extension_norm: normative::Norm,
    pub flexion_vs_normal: Vec<Comparison>,
    /// The arc against the normal arc (full extension to normal flexion).
    pub arc_vs_normal: Vec<Comparison>,
    /// Share of the session's samples that were not trusted (they count
    /// for nothing).
    pub untrusted_share: f64,
}

/// Why a session cannot be assessed.
#[derive(Debug, PartialEq)]
pub enum AssessmentError {
    NothingTrusted,
    /// Pronation–supination: the method's third angle is not a clinical
    /// figure yet (2.6–10.4° RMSE on the simulator's truth, its sign not
    /// fixed; docs/accuracy.md), so no figure is given rather than a wrong one.
    PronationNotMeasured,
    /// The smallest arc that would have counted, degrees.
    NoRepetition(f64),
}

impl std::fmt::Display for AssessmentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AssessmentError::NothingTrusted => write!(f, "no trusted joint angle in the session"),
            AssessmentError::PronationNotMeasured => write!(
                f,
                "pronation–supination is not assessed yet: Gonio's forearm-rotation angle is not accurate enough \
                 to report (2.6–10.4° off on simulated sessions); measure it with a goniometer"
            ),
            AssessmentError::NoRepetition(arc) => {
                write!(
                    f,
                    "no complete repetition (a movement of at least {arc:.0}° there and back) in the trusted angles"
                )
            }
        }
    }
}

impl std::error::Error for AssessmentError {}

/// Assesses `samples` (`(t, degrees, trusted)`, flexion positive).
pub fn flexion(samples: &[(f64, f64, bool)], h: Hysteresis) -> Result<FlexionAssessment, AssessmentError> {
    let trusted = samples.iter().filter(|s| s.2).count();
    if trusted == 0 {
        return Err(AssessmentError::NothingTrusted);
    }
    let repetitions = repetitions::find(samples, h, true);
    let max_flexion_deg =
        repetitions.iter().map(|r| r.peak_deg).reduce(f64::max).ok_or(AssessmentError::NoRepetition(h.min_arc_deg))?;
    let extension_deg = repetitions.iter().map(Repetition::extension_deg).fold(f64::INFINITY, f64::min);
    let arc_deg = max_flexion_deg - extension_deg;
    let normal_arcs: Vec<_> = normative::FLEXION
        .iter()
        .map(|n| normative::Norm { degrees: n.degrees - normative::EXTENSION.degrees, source: n.source })
        .collect();
    Ok(FlexionAssessment {
        max_flexion_deg,
        extension_deg,
        extension_deficit_deg: extension_deg.max(0.0),
        hyperextension_deg: (-extension_deg).max(0.0),
        arc_deg,
        extension_norm: normative::EXTENSION,
        flexion_vs_normal: normative::compare(max_flexion_deg, &normative::FLEXION),
        arc_vs_normal: normative::compare(arc_deg, &normal_arcs),
        untrusted_share: 1.0 - trusted as f64 / samples.len() as f64,
        repetitions,
    })
}

/// A stored session's assessment, for the movement it recorded; the outer
/// error is the store's, the inner why there is nothing to assess.
pub async fn session(
    store: &crate::records::store::Store,
    session: &crate::records::store::Session,
) -> crate::records::store::StoreResult<Result<FlexionAssessment, AssessmentError>> {
    if pronation(session) {
        return Ok(Err(AssessmentError::PronationNotMeasured));
    }
    Ok(of_session(session, &crate::records::summary::joint_angles(store, session.id).await?))
}

/// The same from the session's angles already read (`summary::joint_angles`).
pub fn of_session(
    session: &crate::records::store::Session,
    joint: &[(f64, f64, bool)],
) -> Result<FlexionAssessment, AssessmentError> {
    if pronation(session) {
        return Err(AssessmentError::PronationNotMeasured);
    }
    flexion(joint, Hysteresis::default())
}

fn pronation(session: &crate::records::store::Session) -> bool {
    use crate::records::store::clinical::Movement;
    Movement::parse(&session.movement) == Some(Movement::PronationSupination)
}

/// The difference between two sides' figures as a share of the larger,
/// percent (0: symmetric). `None` when both are zero.
pub fn asymmetry_percent(left: f64, right: f64) -> Option<f64> {
    let larger = left.abs().max(right.abs());
    (larger > 0.0).then(|| 100.0 * (left - right).abs() / larger)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_of_a_stiff_elbow() {
        // Three repetitions from 12° (short of full extension) to 110–118°.
        let mut s = Vec::new();
        let mut t = 0.0;
        for peak in [110.0, 118.0, 114.0] {
            for k in 0..=200 {
                let x = k as f64 / 200.0;
                s.push((t, 12.0 + (peak - 12.0) * (x * std::f64::consts::PI).sin(), true));
                t += 0.02;
            }
        }
        let a = flexion(&s, Hysteresis::default()).unwrap();
        assert_eq!(a.repetitions.len(), 3);
        assert!((a.max_flexion_deg - 118.0).abs() < 0.01);
        assert!((a.extension_deficit_deg - 12.0).abs() < 0.01 && a.hyperextension_deg == 0.0);
        assert!((a.arc_deg - 106.0).abs() < 0.01);
        assert!((a.flexion_vs_normal[0].percent_of_normal - 100.0 * 118.0 / 150.0).abs() < 1e-9);
        assert_eq!(a.untrusted_share, 0.0);
    }

    #[test]
    fn nothing_to_assess_is_said_so() {
        assert_eq!(flexion(&[(0.0, 10.0, false)], Hysteresis::default()).unwrap_err(), AssessmentError::NothingTrusted);
        let still: Vec<_> = (0..100).map(|k| (k as f64 * 0.01, 3.0, true)).collect();
        assert!(matches!(flexion(&still, Hysteresis::default()), Err(AssessmentError::NoRepetition(_))));
    }

    #[test]
    fn asymmetry_is_relative_to_the_better_side() {
        assert_eq!(asymmetry_percent(150.0, 120.0), Some(20.0));
        assert_eq!(asymmetry_percent(120.0, 150.0), Some(20.0));
        assert_eq!(asymmetry_percent(0.0, 0.0), None);
    }
}
