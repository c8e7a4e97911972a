//! Serial devices: the port tasks ([`link`]) and what the server knows of
//! each device ([`DeviceStatus`]).

pub mod link;

use serde::Serialize;

/// Live status of one device, as the API and the dashboard show it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct DeviceStatus {
    pub port: String,
    /// "connecting", "connected", "streaming", "not answering",
    /// "unplugged", "fault".
    pub state: String,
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
