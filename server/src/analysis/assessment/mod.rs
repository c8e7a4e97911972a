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

/// Pronation–supination figures of one session (one side), from the
/// `pronation` method's angle: 0° thumb up, pronation positive.
#[derive(Debug, Serialize)]
pub struct PronationAssessment {
    /// Always `pronation_supination` (the flexion figures have no such
    /// field): what a reader of either tells them apart by.
    pub movement: crate::records::store::clinical::Movement,
    /// Each turn into pronation and back (peaks positive, degrees of
    /// pronation).
    pub pronations: Vec<Repetition>,
    /// Each turn into supination and back, in degrees of supination (its
    /// peaks positive too).
    pub supinations: Vec<Repetition>,
    pub max_pronation_deg: f64,
    pub max_supination_deg: f64,
    /// Maximum pronation plus maximum supination, degrees.
    pub arc_deg: f64,
    pub pronation_vs_normal: Vec<Comparison>,
    pub supination_vs_normal: Vec<Comparison>,
    pub arc_vs_normal: Vec<Comparison>,
    pub untrusted_share: f64,
}

/// A session's figures, for the movement it recorded (serialised as the
/// figures themselves).
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum Assessment {
    Flexion(FlexionAssessment),
    Pronation(PronationAssessment),
}

impl Assessment {
    /// The flexion figures, if these are.
    pub fn flexion(&self) -> Option<&FlexionAssessment> {
        match self {
            Assessment::Flexion(f) => Some(f),
            Assessment::Pronation(_) => None,
        }
    }

    pub fn pronation(&self) -> Option<&PronationAssessment> {
        match self {
            Assessment::Pronation(p) => Some(p),
            Assessment::Flexion(_) => None,
        }
    }
}

/// Why a session cannot be assessed.
#[derive(Debug, PartialEq)]
pub enum AssessmentError {
    NothingTrusted,
    /// Pronation–supination recorded with another joint angle than
    /// `pronation` (whose figure it is not): its name.
    PronationNeedsItsAngle(String),
    /// Flexion–extension recorded with the `pronation` angle.
    FlexionNeedsItsAngle,
    /// The smallest arc that would have counted, degrees.
    NoRepetition(f64),
}

impl std::fmt::Display for AssessmentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AssessmentError::NothingTrusted => write!(f, "no trusted joint angle in the session"),
            AssessmentError::PronationNeedsItsAngle(method) => write!(
                f,
                "pronation–supination is assessed from the joint angle `pronation` (Calibration: Joint angle \
                 \"Pronation–supination\", the forearm board on the back of the hand); this session recorded `{method}`"
            ),
            AssessmentError::FlexionNeedsItsAngle => write!(
                f,
                "this session recorded forearm rotation (the joint angle `pronation`), not flexion–extension: \
                 set its movement to pronation–supination"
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

/// Assesses `samples` (`(t, degrees, trusted)`, pronation positive, 0°
/// thumb up): the turns each way are found as flexion's repetitions are,
/// each on its own side of the thumb-up pose (the angle, or its negative,
/// with the other side's excursions read as 0°) — a turn into supination
/// starts and ends at the thumb-up pose, whatever pronation came before.
pub fn pronation(samples: &[(f64, f64, bool)], h: Hysteresis) -> Result<PronationAssessment, AssessmentError> {
    let trusted = samples.iter().filter(|s| s.2).count();
    if trusted == 0 {
        return Err(AssessmentError::NothingTrusted);
    }
    let side = |sign: f64| -> Vec<(f64, f64, bool)> {
        samples.iter().map(|&(t, deg, ok)| (t, (sign * deg).max(0.0), ok)).collect()
    };
    let pronations = repetitions::find(&side(1.0), h, true);
    let supinations = repetitions::find(&side(-1.0), h, true);
    let max = |reps: &[Repetition]| reps.iter().map(|r| r.peak_deg).reduce(f64::max);
    let (Some(max_pronation_deg), Some(max_supination_deg)) = (max(&pronations), max(&supinations)) else {
        return Err(AssessmentError::NoRepetition(h.min_arc_deg));
    };
    let arc_deg = max_pronation_deg + max_supination_deg;
    let normal_arcs: Vec<_> = normative::PRONATION
        .iter()
        .zip(normative::SUPINATION.iter())
        .map(|(p, s)| normative::Norm { degrees: p.degrees + s.degrees, source: p.source })
        .collect();
    Ok(PronationAssessment {
        movement: crate::records::store::clinical::Movement::PronationSupination,
        max_pronation_deg,
        max_supination_deg,
        arc_deg,
        pronation_vs_normal: normative::compare(max_pronation_deg, &normative::PRONATION),
        supination_vs_normal: normative::compare(max_supination_deg, &normative::SUPINATION),
        arc_vs_normal: normative::compare(arc_deg, &normal_arcs),
        untrusted_share: 1.0 - trusted as f64 / samples.len() as f64,
        pronations,
        supinations,
    })
}

/// Which way a repetition turned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    /// Flexion from extension and back.
    Flexion,
    /// From thumb up into pronation and back.
    Pronation,
    /// From thumb up into supination and back.
    Supination,
}

/// A recording's repetitions as they happen, found as its assessment will
/// find them afterwards (the same finders on the same angles).
#[derive(Clone, Debug)]
pub enum SessionFinder {
    Flexion(Finder),
    Pronation { pronation: Finder, supination: Finder },
}

impl SessionFinder {
    /// For a recording of `movement` with the joint angle `method` (one
    /// that is not assessed is counted as flexion's, as before).
    pub fn new(movement: crate::records::store::clinical::Movement, method: &str) -> Self {
        use crate::records::store::clinical::Movement;
        let h = Hysteresis::default();
        match movement {
            Movement::PronationSupination if method == "pronation" => {
                SessionFinder::Pronation { pronation: Finder::new(h, true), supination: Finder::new(h, true) }
            }
            _ => SessionFinder::Flexion(Finder::new(h, true)),
        }
    }

    /// One angle; the repetition it completes, if any (a turn into
    /// supination in degrees of supination, as [`pronation`] gives it).
    pub fn update(&mut self, t: f64, deg: f64, trusted: bool) -> Option<(Turn, Repetition)> {
        match self {
            SessionFinder::Flexion(f) => f.update(t, deg, trusted).map(|r| (Turn::Flexion, r)),
            SessionFinder::Pronation { pronation, supination } => {
                let p = pronation.update(t, deg.max(0.0), trusted).map(|r| (Turn::Pronation, r));
                let s = supination.update(t, (-deg).max(0.0), trusted).map(|r| (Turn::Supination, r));
                p.or(s)
            }
        }
    }
}

/// A stored session's assessment, for the movement it recorded; the outer
/// error is the store's, the inner why there is nothing to assess.
pub async fn session(
    store: &crate::records::store::Store,
    session: &crate::records::store::Session,
) -> crate::records::store::StoreResult<Result<Assessment, AssessmentError>> {
    Ok(of_session(session, &crate::records::summary::joint_angles(store, session.id).await?))
}

/// The same from the session's angles already read (`summary::joint_angles`).
pub fn of_session(
    session: &crate::records::store::Session,
    joint: &[(f64, f64, bool)],
) -> Result<Assessment, AssessmentError> {
    use crate::records::store::clinical::Movement;
    let rotation = session.method == "pronation";
    match Movement::parse(&session.movement).unwrap_or_default() {
        Movement::PronationSupination if rotation => pronation(joint, Hysteresis::default()).map(Assessment::Pronation),
        Movement::PronationSupination => Err(AssessmentError::PronationNeedsItsAngle(session.method.clone())),
        Movement::FlexionExtension if rotation => Err(AssessmentError::FlexionNeedsItsAngle),
        Movement::FlexionExtension => flexion(joint, Hysteresis::default()).map(Assessment::Flexion),
    }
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

    /// Thumb up, then palm down to each of `pron` and up to each of `sup`
    /// and back, with ±4° of jitter everywhere (at 0°, where the two sides
    /// meet, too).
    fn rotation_script(pron: &[f64], sup: &[f64]) -> Vec<(f64, f64, bool)> {
        let mut s = Vec::new();
        let mut t = 0.0;
        let mut k = 0u32;
        let mut jitter = || {
            k += 1;
            4.0 * ((k as f64) * 2.39996).sin()
        };
        for (&p, &q) in pron.iter().zip(sup) {
            for peak in [p, -q] {
                for i in 0..=150 {
                    let x = i as f64 / 150.0;
                    s.push((t, peak * (x * std::f64::consts::PI).sin() + jitter(), true));
                    t += 0.02;
                }
            }
        }
        s
    }

    #[test]
    fn pronation_and_supination_each_turn_once_whatever_the_jitter() {
        let s = rotation_script(&[70.0, 78.0, 74.0], &[85.0, 80.0, 88.0]);
        let a = pronation(&s, Hysteresis::default()).unwrap();
        let peaks = |r: &[Repetition]| r.iter().map(|x| x.peak_deg.round()).collect::<Vec<_>>();
        eprintln!(
            "scripted 70/78/74° pronation, 85/80/88° supination, ±4° jitter: found {:?} and {:?}",
            peaks(&a.pronations),
            peaks(&a.supinations)
        );
        assert_eq!(a.pronations.len(), 3, "{:?}", peaks(&a.pronations));
        assert_eq!(a.supinations.len(), 3, "{:?}", peaks(&a.supinations));
        assert!((a.max_pronation_deg - 78.0).abs() <= 4.0 && (a.max_supination_deg - 88.0).abs() <= 4.0);
        assert!((a.arc_deg - a.max_pronation_deg - a.max_supination_deg).abs() < 1e-12);
        assert!((a.supination_vs_normal[1].percent_of_normal - 100.0 * a.max_supination_deg / 87.0).abs() < 1e-9);
        assert_eq!(a.movement, crate::records::store::clinical::Movement::PronationSupination);
        // Live, sample by sample, the same turns in the same order.
        let mut live = SessionFinder::new(crate::records::store::clinical::Movement::PronationSupination, "pronation");
        let found: Vec<_> = s.iter().filter_map(|&(t, d, ok)| live.update(t, d, ok)).collect();
        let kinds: Vec<_> = found.iter().map(|f| f.0).collect();
        assert_eq!(kinds, [Turn::Pronation, Turn::Supination].repeat(3)[..kinds.len()].to_vec());
        // The last turn of each kind completes only once the data end (`finish`).
        assert!(found.len() >= 4, "{found:?}");
        for (turn, rep) in &found {
            let same = if *turn == Turn::Pronation { &a.pronations } else { &a.supinations };
            assert!(same.contains(rep), "{turn:?} {rep:?}");
        }
        // Pronation alone (no supination): nothing complete to report.
        let only: Vec<_> = s.iter().map(|&(t, d, ok)| (t, d.max(0.0), ok)).collect();
        assert!(matches!(pronation(&only, Hysteresis::default()), Err(AssessmentError::NoRepetition(_))));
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
