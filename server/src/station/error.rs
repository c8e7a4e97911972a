//! What a station's commands refuse, as one type: the API maps each case to
//! its status (`api::station`), not a message's words to one.

use std::fmt;

use tokio::sync::oneshot;

use crate::records::store::StoreError;

/// A command's answer channel.
pub type Reply<T> = oneshot::Sender<Result<T, HubError>>;

#[derive(Debug)]
pub enum HubError {
    /// The station's task has ended (the server is shutting down).
    Stopped,
    NotConnected {
        port: String,
    },
    AlreadyConnected {
        port: String,
    },
    TooManyDevices {
        max: usize,
    },
    NotAnImu {
        port: String,
    },
    UnknownRole {
        role: String,
    },
    UnknownMethod {
        method: String,
        known: String,
    },
    /// A measurement of the kind asked for is running already.
    AlreadyRunning {
        what: &'static str,
    },
    /// A calibration (`what`) runs: what was asked must wait for its end.
    CalibrationRunning {
        what: &'static str,
        then: &'static str,
    },
    /// A session is being recorded (or created for recording).
    Recording {
        session_id: Option<i64>,
    },
    AlreadyRecording {
        session_id: Option<i64>,
    },
    NotRecording,
    /// The reference pose was refused (the arm moved, no data).
    Reference(String),
    /// A device refused a command or did not answer.
    Device(String),
    /// The session could not be created.
    Store(StoreError),
}

impl fmt::Display for HubError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use HubError::*;
        match self {
            Stopped => write!(f, "the acquisition hub has stopped"),
            NotConnected { port } => write!(f, "{port} is not connected"),
            AlreadyConnected { port } => write!(f, "{port} is already connected"),
            TooManyDevices { max } => write!(f, "{max} devices are connected already; disconnect one first"),
            NotAnImu { port } => write!(f, "{port} is not an IMU board"),
            UnknownRole { role } => write!(f, "unknown role `{role}` (upper_arm, forearm, encoder)"),
            UnknownMethod { method, known } => write!(f, "unknown method `{method}` ({known})"),
            AlreadyRunning { what } => write!(f, "a {what} is already running"),
            CalibrationRunning { what, then } => write!(f, "a {what} is running: {then}"),
            Recording { session_id: Some(id) } => write!(f, "session {id} is recording: stop it first"),
            Recording { session_id: None } => write!(f, "a recording is starting: wait until it has"),
            AlreadyRecording { session_id: Some(id) } => write!(f, "session {id} is already recording"),
            AlreadyRecording { session_id: None } => write!(f, "a recording is already starting"),
            NotRecording => write!(f, "not recording"),
            Reference(m) | Device(m) => f.write_str(m),
            Store(e) => write!(f, "the session could not be created: {e}"),
        }
    }
}

impl std::error::Error for HubError {}
