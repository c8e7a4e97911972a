//! The clinical fields' closed vocabularies: what a patient's sex and
//! affected side, and a session's side and movement, may be. Stored as
//! their lower-case names (`as_str`), read and written by the API as the
//! same names, so a wrong value is refused where it enters (422) instead of
//! being stored as free text.

macro_rules! vocabulary {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
        pub enum $name {
            $($(#[$vm])* #[serde(rename = $text)] $variant),+
        }

        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            pub fn as_str(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }

            /// The stored name back; `None` for anything else.
            pub fn parse(s: &str) -> Option<Self> {
                match s { $($text => Some($name::$variant),)+ _ => None }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

vocabulary! {
    /// Left or right arm.
    Side { Left = "left", Right = "right" }
}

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
        }
        assert_eq!(Side::parse("Left"), None);
        assert!(serde_json::from_str::<Side>("\"up\"").is_err());
    }
}
