//! Normative elbow ranges of motion, each with its source, for "% of
//! normal" beside a patient's figures. Values are as published; nothing is
//! interpolated or adjusted here.

use serde::Serialize;

/// A published reference value, degrees.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Norm {
    pub degrees: f64,
    pub source: &'static str,
}

const AAOS: &str = "American Academy of Orthopaedic Surgeons, Joint Motion: Method of Measuring and Recording (1965); \
                    Greene & Heckman, The Clinical Measurement of Joint Motion, AAOS (1994)";
const ZWERUS: &str = "Zwerus et al., Normative values and affecting factors for the elbow range of motion, \
                      Shoulder & Elbow 11(3):215-224 (2019), active ROM, dominant arm, 352 healthy adults";

/// Elbow flexion (from full extension), degrees.
pub const FLEXION: [Norm; 2] = [Norm { degrees: 150.0, source: AAOS }, Norm { degrees: 146.0, source: ZWERUS }];
/// Forearm pronation and supination from the thumb-up position, degrees.
pub const PRONATION: [Norm; 2] = [Norm { degrees: 80.0, source: AAOS }, Norm { degrees: 80.0, source: ZWERUS }];
pub const SUPINATION: [Norm; 2] = [Norm { degrees: 80.0, source: AAOS }, Norm { degrees: 87.0, source: ZWERUS }];
/// Full extension is 0° (AAOS); less is a deficit, more hyperextension.
pub const EXTENSION: Norm = Norm { degrees: 0.0, source: AAOS };

/// A measured figure beside a norm.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Comparison {
    pub normal_deg: f64,
    /// The figure as a percentage of the norm.
    pub percent_of_normal: f64,
    pub source: &'static str,
}

pub fn compare(value_deg: f64, norms: &[Norm]) -> Vec<Comparison> {
    norms
        .iter()
        .map(|n| Comparison {
            normal_deg: n.degrees,
            percent_of_normal: 100.0 * value_deg / n.degrees,
            source: n.source,
        })
        .collect()
}
