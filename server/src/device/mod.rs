//! Serial devices: the port tasks ([`link`]) and what the server knows of
//! each device ([`DeviceStatus`]).

pub mod link;

use gonio_firmware::protocol::Role;
use serde::{Deserialize, Serialize};

/// A role as the API, the status and the stored set-ups name it.
pub fn role_name(r: Role) -> &'static str {
    match r {
        Role::UpperArm => "upper_arm",
        Role::Forearm => "forearm",
        Role::Encoder => "encoder",
        Role::Unassigned => "unassigned",
    }
}

/// Where a device is, as the API and the dashboard name it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceState {
    /// Its port is being opened (and retried while it is missing).
    #[default]
    Connecting,
    /// Open and identified (or being identified), not streaming.
    Connected,
    Streaming,
    /// A gyroscope calibration runs on it.
    Calibrating,
    /// The port is open but the device stopped answering.
    #[serde(rename = "not answering")]
    NotAnswering,
    /// The port went away.
    Unplugged,
    /// The board reported a sensor fault.
    Fault,
    /// A state this version does not know (read from a stored set-up).
    #[serde(other)]
    Unknown,
}

/// Live status of one device, as the API and the dashboard show it (and as
/// a session's stored set-up keeps it: every field has a default, so an
/// older one still reads).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct DeviceStatus {
    pub port: String,
    pub state: DeviceState,
    /// "imu" or "encoder", once identified.
    pub kind: Option<String>,
    pub device_id: Option<u32>,
    pub firmware: Option<String>,
    /// "upper_arm", "forearm" or "encoder".
    pub role: Option<String>,
    pub rate_hz: f64,
    pub frames: u64,
    pub crc_errors: u64,
    pub frame_errors: u64,
    /// Samples lost on the line (gaps in the sample sequence).
    pub dropped_samples: u64,
    pub fifo_overruns: u64,
    pub last_error: Option<String>,
    /// The last gyroscope calibration's result.
    pub gyro_calibration: Option<serde_json::Value>,
    pub algorithm: Option<String>,
}
