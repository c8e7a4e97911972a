//! What a session stores about how it was recorded, written by the station
//! at Start and read back by re-processing and the exports: one serde type
//! each, so the writer and the readers cannot drift apart.
//! * [`SessionSetup`] — each device of the station, by role: its status
//!   and, for a board, the configuration it reported (range, rate trim,
//!   calibration, filter) — what turns its counts into units again;
//! * [`ReplayStart`] — where the live pipeline started, so re-processing
//!   starts there too.

use std::collections::BTreeMap;

use gonio_firmware::calibration::Calibration;
use gonio_firmware::fusion::Algorithm;
use gonio_firmware::processing::ProcessingSetup;
use gonio_firmware::protocol::ConfigReport;
use serde::{Deserialize, Serialize};

use crate::device::{role_name, DeviceStatus};
use crate::records::store::Stream;

/// An IMU board's configuration as it reported it (its Config report).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoardConfig {
    pub odr: u8,
    pub accel_range: u8,
    pub gyro_range: u8,
    pub watermark: u16,
    pub freq_fine: i8,
    pub algorithm: String,
    pub params: [f32; 4],
    pub gyro_bias: [f32; 3],
    pub accel_matrix: [[f32; 3]; 3],
    pub accel_offset: [f32; 3],
}

impl BoardConfig {
    pub fn from_report(c: &ConfigReport) -> Self {
        BoardConfig {
            odr: c.odr,
            accel_range: c.accel_range,
            gyro_range: c.gyro_range,
            watermark: c.watermark,
            freq_fine: c.freq_fine,
            algorithm: c.algorithm.name().into(),
            params: c.params,
            gyro_bias: c.calibration.gyro_bias,
            accel_matrix: c.calibration.accel_matrix,
            accel_offset: c.calibration.accel_offset,
        }
    }

    /// What the board's own processing ran with; `None` for a set-up the
    /// firmware does not know (an unknown algorithm or register value).
    pub fn processing(&self) -> Option<ProcessingSetup> {
        let report = ConfigReport {
            seq: 0,
            odr: self.odr,
            accel_range: self.accel_range,
            gyro_range: self.gyro_range,
            watermark: self.watermark,
            freq_fine: self.freq_fine,
            algorithm: Algorithm::from_name(&self.algorithm)?,
            params: self.params,
            calibration: Calibration {
                gyro_bias: self.gyro_bias,
                accel_matrix: self.accel_matrix,
                accel_offset: self.accel_offset,
            },
        };
        ProcessingSetup::from_report(&report)
    }
}

/// One device of the station when the recording began.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DeviceSetup {
    pub status: DeviceStatus,
    /// A board's reported configuration (`None` for the encoder, or a board
    /// that had not reported one).
    pub config: Option<BoardConfig>,
}

/// The station's devices by role (`upper_arm`, `forearm`, `encoder`), as
/// the session's `devices` column holds them.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SessionSetup(pub BTreeMap<String, DeviceSetup>);

impl SessionSetup {
    /// The stored text; an empty or unreadable one is a set-up with no
    /// device (a session created through the API, or before set-ups were
    /// stored), which the readers say when they need one.
    pub fn parse(text: &str) -> Result<SessionSetup, String> {
        if text.trim().is_empty() {
            return Ok(SessionSetup::default());
        }
        serde_json::from_str(text).map_err(|e| format!("the stored device set-up is unreadable: {e}"))
    }

    pub fn to_text(&self) -> String {
        serde_json::to_string(self).expect("a set-up always serializes")
    }

    /// The processing set-up of the board that recorded `stream`.
    pub fn board(&self, stream: Stream) -> Option<ProcessingSetup> {
        self.0.get(role_name(stream.board_role()?))?.config.as_ref()?.processing()
    }
}

/// One figure per board stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PerBoard<T> {
    pub upper: T,
    pub forearm: T,
}

impl<T: Copy> PerBoard<T> {
    pub fn of(&self, stream: Stream) -> Option<T> {
        match stream {
            Stream::Upper => Some(self.upper),
            Stream::Forearm => Some(self.forearm),
            Stream::Encoder | Stream::Joint => None,
        }
    }
}

/// Where the live pipeline started when the recording's joint angles began:
/// the method's state, each board's heading offset, and how many of each
/// board's recorded samples came before (the board that restarted first
/// has a few; its filter ran on them, the joint pipeline did not).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplayStart {
    pub method: serde_json::Value,
    #[serde(default)]
    pub heading_offset_rad: PerBoard<f64>,
    #[serde(default)]
    pub skip_samples: PerBoard<u64>,
}

impl ReplayStart {
    /// The stored text. Sessions recorded before the offsets were stored
    /// hold the method's state alone; an empty one starts the method afresh.
    pub fn parse(text: &str) -> ReplayStart {
        if let Ok(r) = serde_json::from_str::<ReplayStart>(text) {
            return r;
        }
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
        // With its offsets unreadable the method's state is still its own.
        let method = match v.get_mut("method") {
            Some(m) => m.take(),
            None => v,
        };
        ReplayStart { method, ..Default::default() }
    }

    pub fn to_text(&self) -> String {
        serde_json::to_string(self).expect("a start always serializes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A set-up as the hand-written JSON of earlier versions stored it:
    /// sessions recorded then must re-process and export as before.
    const EARLIER: &str = r#"{"encoder":{"status":{"port":"/dev/pts/9","state":"streaming","kind":"encoder","device_id":7,"firmware":"1.0.0","role":"encoder","rate_hz":100.0,"frames":10,"crc_errors":0,"frame_errors":0,"dropped_samples":0,"fifo_overruns":0,"last_error":null,"gyro_calibration":null,"algorithm":null},"config":null},"upper_arm":{"status":{"port":"/dev/pts/7","state":"streaming","kind":"imu","device_id":1,"firmware":"1.0.0","role":"upper_arm","rate_hz":104.1,"frames":300,"crc_errors":0,"frame_errors":0,"dropped_samples":0,"fifo_overruns":0,"last_error":null,"gyro_calibration":{"status":"ok"},"algorithm":"gonio"},"config":{"odr":4,"accel_range":0,"gyro_range":3,"watermark":2,"freq_fine":-3,"algorithm":"gonio","params":[0.1,0.0,0.0,0.0],"gyro_bias":[0.001,-0.002,0.0005],"accel_matrix":[[1.0,0.0,0.0],[0.0,1.0,0.0],[0.0,0.0,1.0]],"accel_offset":[0.0,0.01,0.0]}}}"#;

    #[test]
    fn an_earlier_sessions_set_up_still_reads() {
        let s = SessionSetup::parse(EARLIER).unwrap();
        let up = s.board(Stream::Upper).expect("the upper arm's board set-up");
        assert_eq!(up.freq_fine, -3);
        assert_eq!(up.calibration.gyro_bias, [0.001, -0.002, 0.0005]);
        assert!(s.board(Stream::Forearm).is_none(), "no forearm board was stored");
        assert!(s.board(Stream::Encoder).is_none());
        assert_eq!(s.0["encoder"].status.device_id, Some(7));
    }

    #[test]
    fn a_set_up_reads_back_as_written() {
        let s = SessionSetup::parse(EARLIER).unwrap();
        let again = SessionSetup::parse(&s.to_text()).unwrap();
        assert_eq!(again.board(Stream::Upper), s.board(Stream::Upper));
        assert_eq!(again.0["upper_arm"].config, s.0["upper_arm"].config);
    }

    #[test]
    fn an_unreadable_set_up_is_an_error_and_an_empty_one_has_no_device() {
        assert!(SessionSetup::parse("{\"upper_arm\": 3}").unwrap_err().contains("unreadable"));
        assert!(SessionSetup::parse("").unwrap().0.is_empty());
    }

    #[test]
    fn a_replay_start_reads_both_shapes() {
        let r = ReplayStart::parse(
            r#"{"method":{"k":1},"heading_offset_rad":{"upper":0.5,"forearm":-0.25},"skip_samples":{"upper":3,"forearm":0}}"#,
        );
        assert_eq!(r.method["k"], 1);
        assert_eq!(r.heading_offset_rad.of(Stream::Forearm), Some(-0.25));
        assert_eq!(r.skip_samples.of(Stream::Upper), Some(3));
        // Before the offsets were stored: the method's state alone.
        let old = ReplayStart::parse(r#"{"axis":[0,0,1]}"#);
        assert_eq!(old.method["axis"][2], 1);
        assert_eq!(old.skip_samples, PerBoard::default());
        assert!(ReplayStart::parse("").method.is_null());
        // Offsets that do not read leave the method's own state, not the
        // whole record taken for it.
        let bad = ReplayStart::parse(r#"{"method":{"k":2},"heading_offset_rad":"?"}"#);
        assert_eq!(bad.method, serde_json::json!({ "k": 2 }));
    }
}
