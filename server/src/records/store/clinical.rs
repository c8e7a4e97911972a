//! The clinical fields' closed vocabularies: what a patient's sex and
//! affected side, and a session's side and movement, may be. Stored as
//! their lower-case names (`as_str`), read and written by the API as the
//! same names, so a wrong value is refused where it enters (422) instead of
//! being stored as free text.

use crate::vocabulary::vocabulary;
pub use crate::vocabulary::Side;

vocabulary! {
    /// As recorded by the clinic; `unspecified` where it was not.
    Sex { Female = "female", Male = "male", Other = "other", Unspecified = "unspecified" }
}

vocabulary! {
    /// What a session measures.
    Movement {
        /// Elbow flexion–extension (the joint angle's first ISB angle).
        FlexionExtension = "flexion_extension",
        /// Forearm pronation–supination (its third).
        PronationSupination = "pronation_supination",
    }
}

// Written out: the variants come from the macro, which cannot mark one.
#[allow(clippy::derivable_impls)]
impl Default for Movement {
    fn default() -> Self {
        Movement::FlexionExtension
    }
}

/// An exercise's target, set with the session (see
/// `gonio::analysis::assessment::exercise` for how it is counted).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// The angle to reach, degrees (flexion positive).
    #[schema(minimum = -30.0, maximum = 180.0)]
    pub target_deg: f64,
    /// How far below the target still counts as reached, degrees.
    #[serde(default = "default_band")]
    #[schema(minimum = 1.0, maximum = 30.0)]
    pub band_deg: f64,
    /// How long to hold, seconds (0: touching the band is enough).
    #[serde(default = "default_hold")]
    #[schema(minimum = 0.0, maximum = 60.0)]
    pub hold_s: f64,
    /// Repetitions asked for.
    #[serde(default = "default_goal")]
    #[schema(minimum = 1, maximum = 1000)]
    pub goal_reps: u32,
}

fn default_band() -> f64 {
    5.0
}
fn default_hold() -> f64 {
    2.0
}
fn default_goal() -> u32 {
    10
}

impl Target {
    /// Refuses what cannot be exercised, with the reason.
    pub fn check(&self) -> Result<(), String> {
        let finite = [self.target_deg, self.band_deg, self.hold_s].iter().all(|v| v.is_finite());
        if !finite || !(-30.0..=180.0).contains(&self.target_deg) {
            return Err("the target must be between -30° and 180°".into());
        }
        if !(1.0..=30.0).contains(&self.band_deg) {
            return Err("the band must be 1° to 30° wide".into());
        }
        if !(0.0..=60.0).contains(&self.hold_s) {
            return Err("the hold must be 0 to 60 s".into());
        }
        if !(1..=1000).contains(&self.goal_reps) {
            return Err("the goal must be 1 to 1000 repetitions".into());
        }
        Ok(())
    }

    pub fn lower(&self) -> f64 {
        self.target_deg - self.band_deg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_others_are_refused() {
        for m in Movement::ALL {
            assert_eq!(Movement::parse(m.as_str()), Some(*m));
            assert_eq!(serde_json::to_value(m).unwrap(), serde_json::json!(m.as_str()));
        }
        for s in Sex::ALL {
            assert_eq!(Sex::parse(s.as_str()), Some(*s));
            assert_eq!(serde_json::to_value(s).unwrap(), serde_json::json!(s.as_str()));
        }
        for s in Side::ALL {
            assert_eq!(serde_json::to_value(s).unwrap(), serde_json::json!(s.as_str()));
        }
        // The API document names the same values.
        let doc = serde_json::to_value(<Side as utoipa::PartialSchema>::schema()).unwrap();
        assert_eq!(doc["enum"], serde_json::json!(["left", "right"]), "{doc}");
        assert_eq!(Side::parse("Left"), None);
        assert!(serde_json::from_str::<Side>("\"up\"").is_err());
    }
}
