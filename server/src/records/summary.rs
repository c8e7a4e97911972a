//! What the dashboard shows of a recorded session: its angles over time,
//! thinned to what a plot can show (keeping every peak), and the range of
//! motion the patient reached — the figure a therapist follows from one
//! session to the next.

use serde::{Deserialize, Serialize};

use crate::pipeline::joint_flags;
use crate::records::store::{Record, Session, Store, StoreResult, Stream};

/// A time series thinned to about `points` samples.
#[derive(Debug, Default, Serialize)]
pub struct Series {
    pub t: Vec<f64>,
    pub deg: Vec<f64>,
}

impl Series {
    /// Min and max of every bucket, in time order: a thinned curve that
    /// still reaches every peak (a plain stride would cut them off).
    fn thinned(samples: &[(f64, f64)], points: usize) -> Series {
        let buckets = (points / 2).max(1);
        let size = samples.len().div_ceil(buckets).max(1);
        let mut out = Series::default();
        for chunk in samples.chunks(size) {
            let lo = chunk.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1));
            let hi = chunk.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
            let (Some(lo), Some(hi)) = (lo, hi) else { continue };
            let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            for p in [first, second] {
                if out.t.last() != Some(&p.0) {
                    out.t.push(p.0);
                    out.deg.push(p.1);
                }
            }
        }
        out
    }
}

#[derive(Debug, Serialize, Deserialize)]
pub struct RangeOfMotion {
    pub min_deg: f64,
    pub max_deg: f64,
    pub rom_deg: f64,
}

impl RangeOfMotion {
    /// Widened to take in one more angle.
    pub fn take(this: Option<RangeOfMotion>, deg: f64) -> RangeOfMotion {
        let (lo, hi) = this.map_or((deg, deg), |r| (r.min_deg.min(deg), r.max_deg.max(deg)));
        RangeOfMotion { min_deg: lo, max_deg: hi, rom_deg: hi - lo }
    }
}

/// Range of motion over the trusted joint angles (none trusted: none).
pub fn range_of_motion(joint: &[(f64, f64, bool)]) -> Option<RangeOfMotion> {
    joint.iter().filter(|j| j.2).fold(None, |r, j| Some(RangeOfMotion::take(r, j.1)))
}

#[derive(Debug, Serialize)]
pub struct SessionSummary {
    pub session_id: i64,
    pub joint: Series,
    /// The trusted joint angles alone (a gap where they were not): what a
    /// plot draws as fact, the rest shown apart.
    pub trusted: Series,
    pub encoder: Series,
    pub range_of_motion: Option<RangeOfMotion>,
    pub joint_samples: usize,
    pub untrusted_samples: usize,
}

/// A stored session's joint angles, `(t, degrees, trusted)`.
pub async fn joint_angles(store: &Store, id: i64) -> StoreResult<Vec<(f64, f64, bool)>> {
    Ok(store
        .read_stream(id, Stream::Joint)
        .await?
        .iter()
        .filter_map(|r| {
            let Record::Joint(j) = r else { return None };
            Some((j.t, f64::from(j.angle_deg), j.flags & joint_flags::UNTRUSTED == 0))
        })
        .collect())
}

/// A stored session's encoder angles, `(t, degrees)`.
pub async fn encoder_angles(store: &Store, id: i64) -> StoreResult<Vec<(f64, f64)>> {
    Ok(store
        .read_stream(id, Stream::Encoder)
        .await?
        .iter()
        .filter_map(|r| {
            let Record::Encoder(e) = r else { return None };
            Some((e.t, gonio_firmware::encoder::position_degrees(e.position)))
        })
        .collect())
}

pub async fn session_summary(store: &Store, id: i64, points: usize) -> StoreResult<SessionSummary> {
    let joint = joint_angles(store, id).await?;
    let encoder = encoder_angles(store, id).await?;
    let angles: Vec<(f64, f64)> = joint.iter().map(|j| (j.0, j.1)).collect();
    let trusted: Vec<(f64, f64)> = joint.iter().filter(|j| j.2).map(|j| (j.0, j.1)).collect();
    Ok(SessionSummary {
        session_id: id,
        joint: Series::thinned(&angles, points),
        trusted: Series::thinned(&trusted, points),
        encoder: Series::thinned(&encoder, points),
        range_of_motion: range_of_motion(&joint),
        joint_samples: joint.len(),
        untrusted_samples: joint.iter().filter(|j| !j.2).count(),
    })
}

/// The range of motion of one session: the one kept with it if known, else
/// computed from its stored angles (and kept, once it is finished).
pub async fn session_rom(store: &Store, session: &Session) -> StoreResult<Option<RangeOfMotion>> {
    if let Some(kept) = kept_rom(session) {
        return Ok(Some(kept));
    }
    session_rom_of(store, session, &joint_angles(store, session.id).await?).await
}

/// The same from the session's angles already read (`joint_angles`): a
/// caller that needs them anyway does not read them twice.
pub async fn session_rom_of(
    store: &Store,
    session: &Session,
    joint: &[(f64, f64, bool)],
) -> StoreResult<Option<RangeOfMotion>> {
    if let Some(kept) = kept_rom(session) {
        return Ok(Some(kept));
    }
    let rom = range_of_motion(joint);
    if let (Some(r), false) = (&rom, session.status == "recording") {
        store.set_range_of_motion(session.id, &serde_json::to_string(r).unwrap_or_default()).await?;
    }
    Ok(rom)
}

fn kept_rom(session: &Session) -> Option<RangeOfMotion> {
    session.range_of_motion.as_deref().and_then(|j| serde_json::from_str(j).ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_every_peak() {
        let samples: Vec<(f64, f64)> =
            (0..10_000).map(|i| (i as f64 * 0.01, 60.0 * (1.0 - (i as f64 * 0.013).cos()))).collect();
        let s = Series::thinned(&samples, 400);
        assert!(s.t.len() <= 402, "{}", s.t.len());
        assert!(s.t.windows(2).all(|w| w[0] < w[1]));
        let max = s.deg.iter().copied().fold(f64::MIN, f64::max);
        let true_max = samples.iter().map(|s| s.1).fold(f64::MIN, f64::max);
        assert_eq!(max, true_max);
    }

    #[test]
    fn range_of_motion_counts_trusted_samples_only() {
        let j = [(0.0, 200.0, false), (1.0, 5.0, true), (2.0, 120.0, true), (3.0, -3.0, true)];
        let r = range_of_motion(&j).unwrap();
        assert_eq!((r.min_deg, r.max_deg, r.rom_deg), (-3.0, 120.0, 123.0));
        assert!(range_of_motion(&[(0.0, 1.0, false)]).is_none());
    }
}
