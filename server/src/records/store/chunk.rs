//! The packed records inside a `chunks.data` blob. One chunk holds about a
//! second of one stream. Times are on a microsecond grid (the hub puts them
//! there, see `pipeline::quantize_time`): `dt` is the offset in µs from the
//! chunk's `t_first`, so a record's time decodes to exactly the value the
//! live pipeline used, and an hour of a two-board session with its encoder
//! and angles stays near 35 MB.
//!
//! ```text
//! chunk  = version:u8 kind:u8 record*
//! imu    = dt_us:u32 seq:u32 ticks:u32 flags:u8 gyro:[i16;3] accel:[i16;3]   (25 B)
//! encoder= dt_us:u32 time_us:u32 position:u16                               (10 B)
//! joint  = dt_us:u32 angle_deg:f32 euler_deg:[f32;3] flags:u8               (21 B)
//! joint2 = joint uncertainty_deg:f32 (NaN: the method cannot tell)          (25 B)
//! ```
//!
//! Joint rows are written as `joint2` (kind 4); `joint` (kind 3) chunks,
//! from before the uncertainty was stored, still read, without one.

pub const VERSION: u8 = 2;

/// A session's recorded streams, as the chunks table, the exports and the
/// API name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stream {
    /// The upper-arm board's raw samples.
    Upper,
    /// The forearm board's raw samples.
    Forearm,
    /// The encoder bridge's positions.
    Encoder,
    /// The joint angles computed live.
    Joint,
}

impl Stream {
    /// In the order the exports list them.
    pub const ALL: [Stream; 4] = [Stream::Upper, Stream::Forearm, Stream::Encoder, Stream::Joint];
    /// The two boards' raw streams.
    pub const BOARDS: [Stream; 2] = [Stream::Upper, Stream::Forearm];

    pub fn name(self) -> &'static str {
        match self {
            Stream::Upper => "upper",
            Stream::Forearm => "forearm",
            Stream::Encoder => "encoder",
            Stream::Joint => "joint",
        }
    }

    /// Every stream's name, for a message: "upper, forearm, encoder, joint".
    pub fn names() -> String {
        Stream::ALL.map(Stream::name).join(", ")
    }

    /// The stream of `name`, or what the names are.
    pub fn parse(name: &str) -> Result<Stream, String> {
        Stream::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| format!("unknown stream `{name}` ({})", Stream::names()))
    }

    /// The raw stream a board in `role` records, if it records one.
    pub fn of_board(role: gonio_firmware::protocol::Role) -> Option<Stream> {
        use gonio_firmware::protocol::Role;
        match role {
            Role::UpperArm => Some(Stream::Upper),
            Role::Forearm => Some(Stream::Forearm),
            Role::Encoder | Role::Unassigned => None,
        }
    }

    /// The role of the board that records this stream (none for the
    /// encoder's and the joint angles').
    pub fn board_role(self) -> Option<gonio_firmware::protocol::Role> {
        use gonio_firmware::protocol::Role;
        match self {
            Stream::Upper => Some(Role::UpperArm),
            Stream::Forearm => Some(Role::Forearm),
            Stream::Encoder | Stream::Joint => None,
        }
    }
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    Imu = 1,
    Encoder = 2,
    /// Joint rows without an uncertainty (read only).
    Joint = 3,
    JointWithUncertainty = 4,
}

/// An IMU board's sample as stored: what the board sent, on the host's
/// time base, exactly what the per-board stage takes (live and replayed).
pub type ImuRecord = crate::pipeline::stream::RawSample;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderRecord {
    pub t: f64,
    pub time_us: u32,
    pub position: u16,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointRecord {
    pub t: f64,
    pub angle_deg: f32,
    pub euler_deg: [f32; 3],
    /// One standard deviation of `angle_deg`, degrees, if the method gave one.
    pub uncertainty_deg: Option<f32>,
    pub flags: u8,
}

/// One row of any stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Record {
    Imu(ImuRecord),
    Encoder(EncoderRecord),
    Joint(JointRecord),
}

impl Record {
    pub fn t(&self) -> f64 {
        match self {
            Record::Imu(r) => r.t,
            Record::Encoder(r) => r.t,
            Record::Joint(r) => r.t,
        }
    }

    fn kind(&self) -> Kind {
        match self {
            Record::Imu(_) => Kind::Imu,
            Record::Encoder(_) => Kind::Encoder,
            Record::Joint(_) => Kind::JointWithUncertainty,
        }
    }
}

/// Packs records of one kind, times relative to the first.
pub fn encode(records: &[Record]) -> Vec<u8> {
    let Some(first) = records.first() else { return vec![VERSION, 0] };
    let t0 = micros(first.t());
    let mut out = Vec::with_capacity(2 + records.len() * 25);
    out.push(VERSION);
    out.push(first.kind() as u8);
    for r in records {
        debug_assert_eq!(r.kind(), first.kind());
        out.extend_from_slice(&((micros(r.t()) - t0).clamp(0, i64::from(u32::MAX)) as u32).to_le_bytes());
        match r {
            Record::Imu(r) => {
                out.extend_from_slice(&r.seq.to_le_bytes());
                out.extend_from_slice(&r.ticks.to_le_bytes());
                out.push(r.flags);
                for v in r.gyro.iter().chain(r.accel.iter()) {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            Record::Encoder(r) => {
                out.extend_from_slice(&r.time_us.to_le_bytes());
                out.extend_from_slice(&r.position.to_le_bytes());
            }
            Record::Joint(r) => {
                out.extend_from_slice(&r.angle_deg.to_le_bytes());
                for v in r.euler_deg {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                out.push(r.flags);
                out.extend_from_slice(&r.uncertainty_deg.unwrap_or(f32::NAN).to_le_bytes());
            }
        }
    }
    out
}

fn micros(t: f64) -> i64 {
    (t * 1e6).round() as i64
}

/// Unpacks a chunk whose first record is at `t_first`.
pub fn decode(data: &[u8], t_first: f64) -> Result<Vec<Record>, String> {
    let [version, kind, body @ ..] = data else { return Err("chunk shorter than its header".into()) };
    if *version != VERSION {
        return Err(format!("chunk version {version}, this build reads {VERSION}"));
    }
    let size = match *kind {
        0 => return Ok(Vec::new()),
        1 => 25,
        2 => 10,
        3 => 21,
        4 => 25,
        k => return Err(format!("unknown chunk kind {k}")),
    };
    if body.len() % size != 0 {
        return Err(format!("chunk body of {} bytes is not a whole number of {size}-byte records", body.len()));
    }
    let f32_at = |b: &[u8], i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let t0 = micros(t_first);
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let i16_at = |b: &[u8], i: usize| i16::from_le_bytes([b[i], b[i + 1]]);
    Ok(body
        .chunks_exact(size)
        .map(|b| {
            // The same arithmetic as `pipeline::quantize_time`: same bits.
            let t = (t0 + i64::from(u32_at(b, 0))) as f64 / 1e6;
            match *kind {
                1 => Record::Imu(ImuRecord {
                    t,
                    seq: u32_at(b, 4),
                    ticks: u32_at(b, 8),
                    flags: b[12],
                    gyro: [i16_at(b, 13), i16_at(b, 15), i16_at(b, 17)],
                    accel: [i16_at(b, 19), i16_at(b, 21), i16_at(b, 23)],
                }),
                2 => Record::Encoder(EncoderRecord {
                    t,
                    time_us: u32_at(b, 4),
                    position: u16::from_le_bytes([b[8], b[9]]),
                }),
                _ => Record::Joint(JointRecord {
                    t,
                    angle_deg: f32_at(b, 4),
                    euler_deg: [f32_at(b, 8), f32_at(b, 12), f32_at(b, 16)],
                    uncertainty_deg: if *kind == 4 { Some(f32_at(b, 21)).filter(|u| !u.is_nan()) } else { None },
                    flags: b[20],
                }),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption() {
        let recs = vec![
            Record::Imu(ImuRecord { t: 100.0, seq: 1, ticks: 7, flags: 7, gyro: [1, -2, 3], accel: [-4, 5, -32768] }),
            Record::Imu(ImuRecord { t: 100.009615, seq: 2, ticks: 392, flags: 7, gyro: [0; 3], accel: [32767; 3] }),
        ];
        let blob = encode(&recs);
        assert_eq!(blob.len(), 2 + 2 * 25);
        let back = decode(&blob, 100.0).unwrap();
        assert_eq!(back[0], recs[0]);
        let Record::Imu(b) = back[1] else { panic!() };
        assert!((b.t - 100.009615).abs() < 1e-5);
        assert!(decode(&blob[..blob.len() - 1], 100.0).is_err());
        assert!(decode(&[9, 1], 0.0).is_err());
        // Times on the µs grid come back bit for bit.
        let t = crate::pipeline::quantize_time(1_234.567_891_234);
        let r =
            Record::Joint(JointRecord { t, angle_deg: 1.0, euler_deg: [0.0; 3], uncertainty_deg: Some(1.5), flags: 0 });
        let r2 = Record::Joint(JointRecord {
            t: crate::pipeline::quantize_time(t + 0.009_615_3),
            angle_deg: 1.0,
            euler_deg: [0.0; 3],
            uncertainty_deg: None,
            flags: 0,
        });
        let blob = encode(&[r, r2]);
        let back = decode(&blob, t).unwrap();
        assert_eq!(back[0].t().to_bits(), r.t().to_bits());
        assert_eq!(back[1].t().to_bits(), r2.t().to_bits());
        assert_eq!(back, vec![r, r2], "the uncertainty, and its absence, come back");
    }

    #[test]
    fn joint_chunks_from_before_the_uncertainty_still_read() {
        // kind 3: dt, angle, euler ×3, flags (21 B).
        let mut blob = vec![VERSION, 3];
        blob.extend_from_slice(&0u32.to_le_bytes());
        for v in [42.5f32, 42.5, 1.0, -2.0] {
            blob.extend_from_slice(&v.to_le_bytes());
        }
        blob.push(1);
        let back = decode(&blob, 10.0).unwrap();
        assert_eq!(
            back,
            vec![Record::Joint(JointRecord {
                t: 10.0,
                angle_deg: 42.5,
                euler_deg: [42.5, 1.0, -2.0],
                uncertainty_deg: None,
                flags: 1
            })]
        );
    }
}
