//! The live feed's messages: what a station's WebSocket sends, one JSON
//! text each, told apart by `type` (the dashboard's `app.js` dispatches on
//! it). Written once here, so the hub and the API cannot send a shape the
//! other does not.

use serde::Serialize;
use serde_json::Value;

use super::Snapshot;
use crate::analysis::assessment::exercise::{Counter, Event};
use crate::analysis::assessment::{Repetition, Turn};

#[derive(Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Live<'a> {
    /// One joint angle.
    Joint {
        t: f64,
        angle_deg: f64,
        euler_deg: [f64; 3],
        uncertainty_deg: Option<f64>,
        flags: u8,
        method: &'a str,
        /// True exactly for the angles that go into the recording.
        recording: bool,
        /// During an exercise's recording: its counter after this angle.
        exercise: Option<ExerciseNow<'a>>,
    },
    /// The encoder's angle.
    Encoder { t: f64, angle_deg: f64 },
    /// The station's status (every 0.5 s, and first on connecting).
    Status { status: &'a Snapshot },
    /// A recording started or stopped.
    Recording { state: RecordingState, session_id: i64 },
    /// A device's fault (also kept on the session being recorded).
    DeviceFault { port: &'a str, fault: &'a str },
    /// A reference pose was accepted.
    Reference { result: &'a Value },
    ReferenceProgress {
        remaining_s: f64,
        pairs: usize,
        /// The arm moved during the period asked for, and the calibration
        /// waits for a still moment: for this much longer at most, s.
        #[serde(skip_serializing_if = "Option::is_none")]
        waiting_s: Option<f64>,
    },
    /// A whole repetition found in the recording, as the session's
    /// assessment will find it.
    Repetition {
        session_id: i64,
        /// Counting every turn of the recording (pronation and supination
        /// each count).
        number: u32,
        turn: Turn,
        repetition: &'a Repetition,
    },
    /// This client fell behind and `missed` messages were skipped for it.
    Lagged { missed: u64 },
    /// The client's login ended.
    LoggedOut,
}

#[derive(Clone, Copy, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingState {
    Started,
    Stopped,
}

/// An exercise's counter after an angle, and what that angle did.
#[derive(Clone, Copy, Serialize)]
pub struct ExerciseNow<'a> {
    #[serde(flatten)]
    pub counter: &'a Counter,
    pub event: Option<Event>,
}

impl Live<'_> {
    pub fn text(&self) -> String {
        serde_json::to_string(self).expect("live messages always serialize")
    }
}
