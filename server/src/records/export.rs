//! A session's recorded streams as CSV (one file per stream, units in the
//! headers) or JSON, page by page so memory stays bounded whatever the
//! session's length. Used by `GET /api/sessions/{id}/export` and
//! `gonio export`.

use gonio_firmware::processing::ProcessingSetup;

use crate::records::setup::SessionSetup;
use crate::records::store::{Record, Store, StoreResult, Stream};

/// Chunks read per page (≈ 1 s each).
const PAGE: i64 = 32;

pub fn header(stream: Stream) -> &'static str {
    match stream {
        Stream::Upper | Stream::Forearm => {
            "t_s,seq,ticks,flags,gx_counts,gy_counts,gz_counts,ax_counts,ay_counts,az_counts,gx_rad_s,gy_rad_s,gz_rad_s,ax_m_s2,ay_m_s2,az_m_s2\n"
        }
        Stream::Encoder => "t_s,device_time_us,position_counts,angle_deg\n",
        Stream::Joint => "t_s,angle_deg,euler_z_deg,euler_y_deg,euler_x_deg,flags,uncertainty_deg\n",
    }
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
    stream: Stream,
    setup: Option<ProcessingSetup>,
    after: i64,
    started: bool,
    pub rows: u64,
}

impl CsvPages {
    /// A board's counts are also given in units when the session stored
    /// the board's set-up (`setup`); without one those columns are empty.
    pub fn new(store: Store, session_id: i64, stream: Stream, setup: &SessionSetup) -> Self {
        CsvPages { store, session_id, stream, setup: setup.board(stream), after: 0, started: false, rows: 0 }
    }

    pub async fn next_text(&mut self) -> StoreResult<Option<String>> {
        if !self.started {
            self.started = true;
            return Ok(Some(header(self.stream).to_string()));
        }
        let page = self.store.stream_page(self.session_id, self.stream, self.after, PAGE).await?;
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
