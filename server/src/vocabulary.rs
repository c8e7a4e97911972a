//! Closed vocabularies: enums stored and sent as their lower-case names
//! (`as_str`, `parse`), so a wrong value is refused where it enters. The
//! anatomical side lives here, below everything, because the joint-angle
//! methods need it (a left arm's pronation turns the other way about its
//! axis) and the records' own vocabularies (`records::store::clinical`)
//! are built with the same macro.

macro_rules! vocabulary_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $text:literal),+ $(,)? }) => {
        $(#[$m])*
        // The variants' snake_case names are the stored ones (`as_str`; a
        // test checks they agree): a literal `rename_all` here, because a
        // per-variant rename from the macro's fragment is lost on utoipa's
        // derive, which then documented `Right` for `right`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
        #[serde(rename_all = "snake_case")]
        pub enum $name {
            $($(#[$vm])* $variant),+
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
pub(crate) use vocabulary_enum as vocabulary;

vocabulary_enum! {
    /// Left or right arm.
    Side { Left = "left", Right = "right" }
}
