//! A session's recorded streams as CSV (one file per stream, units in the
//! headers) or JSON, page by page so memory stays bounded whatever the
//! session's length. Used by `GET /api/sessions/{id}/export` and
//! `gonio export`.

use gonio_firmware::calibration::Calibration;
use gonio_firmware::fusion::Algorithm;
use gonio_firmware::processing::ProcessingSetup;
use gonio_firmware::protocol::ConfigReport;
use serde_json::Value;

use crate::store::{Record, Store, StoreResult};

pub const STREAMS: [&str; 4] = ["upper", "forearm", "encoder", "joint"];
/// Chunks read per page (≈ 1 s each).
const PAGE: i64 = 32;

pub fn header(stream: &str) -> &'static str {
    match stream {
        "upper" | "forearm" => {
            "t_s,seq,ticks,flags,gx_counts,gy_counts,gz_counts,ax_counts,ay_counts,az_counts,gx_rad_s,gy_rad_s,gz_rad_s,ax_m_s2,ay_m_s2,az_m_s2\n"
        }
        "encoder" => "t_s,device_time_us,position_counts,angle_deg\n",
        _ => "t_s,angle_deg,euler_z_deg,euler_y_deg,euler_x_deg,flags,uncertainty_deg\n",
    }
}

/// The board set-up a session stored for `role`, to turn counts into units.
pub fn setup_for(devices_json: &str, stream: &str) -> Option<ProcessingSetup> {
    let role = match stream {
        "upper" => "upper_arm",
        "forearm" => "forearm",
        _ => return None,
    };
    let v: Value = serde_json::from_str(devices_json).ok()?;
    let c = &v[role]["config"];
    let arr3 = |k: &str| -> Option<[f32; 3]> {
        let a = c[k].as_array()?;
        Some([a.first()?.as_f64()? as f32, a.get(1)?.as_f64()? as f32, a.get(2)?.as_f64()? as f32])
    };
    let m = c["accel_matrix"].as_array()?;
    let row = |i: usize| -> Option<[f32; 3]> {
        let r = m.get(i)?.as_array()?;
        Some([r.first()?.as_f64()? as f32, r.get(1)?.as_f64()? as f32, r.get(2)?.as_f64()? as f32])
    };
    let params = c["params"].as_array()?;
    let report = ConfigReport {
        seq: 0,
        odr: c["odr"].as_u64()? as u8,
        accel_range: c["accel_range"].as_u64()? as u8,
        gyro_range: c["gyro_range"].as_u64()? as u8,
        watermark: c["watermark"].as_u64()? as u16,
        freq_fine: c["freq_fine"].as_i64()? as i8,
        algorithm: Algorithm::from_name(c["algorithm"].as_str()?)?,
        params: core::array::from_fn(|i| params.get(i).and_then(Value::as_f64).unwrap_or(0.0) as f32),
        calibration: Calibration {
            gyro_bias: arr3("gyro_bias")?,
            accel_matrix: [row(0)?, row(1)?, row(2)?],
            accel_offset: arr3("accel_offset")?,
        },
    };
    ProcessingSetup::from_report(&report)
}

/// CSV lines for some records.
pub fn csv_rows(records: &[Record], setup: Option<&ProcessingSetup>, out: &mut String) {
    use std::fmt::Write;
    for r in records {
        let _ = match r {
            Record::Imu(x) => {
                let phys = setup.map(|s| s.physical(x.gyro, x.accel));
                let _ = write!(
                    out,
                    "{:.6},{},{},{},{},{},{},{},{},{}",
                    x.t, x.seq, x.ticks, x.flags, x.gyro[0], x.gyro[1], x.gyro[2], x.accel[0], x.accel[1], x.accel[2]
                );
                match phys {
                    Some((g, a)) => writeln!(out, ",{},{},{},{},{},{}", g[0], g[1], g[2], a[0], a[1], a[2]),
                    None => writeln!(out, ",,,,,,"),
                }
            }
            Record::Encoder(e) => {
                let deg = gonio_firmware::encoder::position_degrees(e.position);
                writeln!(out, "{:.6},{},{},{deg:.4}", e.t, e.time_us, e.position)
            }
            // The uncertainty last, empty where the method gave none: the
            // columns before it are where they always were.
            Record::Joint(j) => writeln!(
                out,
                "{:.6},{},{},{},{},{},{}",
                j.t,
                j.angle_deg,
                j.euler_deg[0],
                j.euler_deg[1],
                j.euler_deg[2],
                j.flags,
                j.uncertainty_deg.map_or(String::new(), |u| u.to_string())
            ),
        };
    }
}

/// One stream's CSV text, produced a page at a time: the header first,
/// then about 32 s of rows per call, `None` at the end.
pub struct CsvPages {
    store: Store,
    session_id: i64,
    stream: String,
    setup: Option<ProcessingSetup>,
    after: i64,
    started: bool,
    pub rows: u64,
}

impl CsvPages {
    pub fn new(store: Store, session_id: i64, stream: &str, devices_json: &str) -> Self {
        CsvPages {
            store,
            session_id,
            stream: stream.to_string(),
            setup: setup_for(devices_json, stream),
            after: 0,
            started: false,
            rows: 0,
        }
    }

    pub async fn next_text(&mut self) -> StoreResult<Option<String>> {
        if !self.started {
            self.started = true;
            return Ok(Some(header(&self.stream).to_string()));
        }
        let page = self.store.stream_page(self.session_id, &self.stream, self.after, PAGE).await?;
        let Some(last) = page.last() else { return Ok(None) };
        self.after = last.0;
        let mut text = String::with_capacity(page.len() * 104 * 120);
        for (_, recs) in &page {
            self.rows += recs.len() as u64;
            csv_rows(recs, self.setup.as_ref(), &mut text);
        }
        Ok(Some(text))
    }
}
