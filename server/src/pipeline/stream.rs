//! One device's stream, from what it sent to what the joint pipeline takes:
//! the live hub and the re-processing of a stored session run every board
//! sample through this one stage, so they cannot drift apart.
//!
//! * [`DeviceClock`]: a device's timestamps (32-bit, wrapping) onto the
//!   host's time base ([`super::sync`]). Live only: it needs arrival times,
//!   and what it gives is what the recorder stores, so re-processing reads
//!   its result instead of running it again.
//! * [`BoardStream`]: a new filter run told by its sequence numbers, the
//!   heading carried across it ([`HeadingContinuity`]), lost samples
//!   counted, and the sample in physical units with its orientation: the
//!   board's own (live) or the board's code run again on the stored counts
//!   (re-processing, restarted exactly where the board restarted).

use gonio_firmware::processing::{ProcessingSetup, SampleProcessor};
use gonio_firmware::protocol::sample_flags as sf;
use gonio_firmware::time::TickUnwrapper;

use super::sync::{ClockSync, SyncStatus};
use super::{quantize_time, BoardSample, Q};

/// A device clock on the host's time base.
#[derive(Clone, Debug, Default)]
pub struct DeviceClock {
    unwrap: TickUnwrapper,
    sync: ClockSync,
}

impl DeviceClock {
    /// An IMU board's sample, from its timestamp ticks (FREQ_FINE-corrected):
    /// `(device seconds, host time)`.
    pub fn imu_time(&mut self, ticks: u32, freq_fine: i8, host_s: f64) -> (f64, f64) {
        let device_s = gonio_firmware::time::seconds(self.unwrap.unwrap(ticks), freq_fine);
        (device_s, quantize_time(self.sync.observe(device_s, host_s)))
    }

    /// The encoder bridge's sample, from its microsecond clock:
    /// `(device seconds, host time)`.
    pub fn encoder_time(&mut self, time_us: u32, host_s: f64) -> (f64, f64) {
        let device_s = self.unwrap.unwrap(time_us) as f64 * 1e-6;
        (device_s, quantize_time(self.sync.observe(device_s, host_s)))
    }

    /// The device's clock starts again (a new acquisition, a reset board).
    pub fn restart(&mut self) {
        self.unwrap = TickUnwrapper::new();
        self.sync.restart();
    }

    pub fn status(&self) -> SyncStatus {
        self.sync.status()
    }
}

/// A restart after a longer gap than this carries the heading only
/// approximately (a limb turns by degrees in that time).
pub const MAX_CONTINUITY_GAP_S: f64 = 0.3;

/// A board's filter starts its heading from nothing at every (re)start:
/// at Start, after a replug, on a new algorithm. Without a magnetometer the
/// new heading is arbitrary, and every orientation-based estimate across
/// the restart would jump. The restarted board's orientations are turned
/// about the vertical so that its first new one continues its last old one
/// (exact when the board is still across the restart, as at Start from
/// rest; approximate when it moved during the gap).
#[derive(Clone, Copy, Debug, Default)]
pub struct HeadingContinuity {
    offset_rad: f64,
    last: Option<Q>,
    last_t: f64,
    /// The next sample is the first of a new filter run.
    restarted: bool,
}

impl HeadingContinuity {
    /// The next orientation is the first of a new filter run.
    pub fn restart(&mut self) {
        self.restarted = true;
    }

    /// The sample's orientation, turned; and whether a restart just now
    /// came after a gap long enough for the arm to have moved.
    pub fn apply(&mut self, t: f64, q: Q) -> (Q, bool) {
        let turn = |o: f64| Q::from_axis_angle(&nalgebra::Vector3::z_axis(), o);
        let mut uncertain = false;
        if std::mem::take(&mut self.restarted) {
            if let Some(last) = self.last {
                let d = last * (turn(self.offset_rad) * q).inverse();
                self.offset_rad += super::twist_z(&d);
                uncertain = t - self.last_t > MAX_CONTINUITY_GAP_S;
            }
        }
        let q = turn(self.offset_rad) * q;
        self.last = Some(q);
        self.last_t = t;
        (q, uncertain)
    }
}

/// What one sample did to its stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The first sample of a new filter run (its sequence number went back,
    /// or the stream's first sample).
    pub restarted: bool,
    /// Samples lost on the line before this one (from the sequence numbers).
    pub lost: u32,
    /// The sample for the joint pipeline, if it has a gyroscope and an
    /// accelerometer reading.
    pub sample: Option<BoardSample>,
    /// A restart after a gap in which the arm may have moved: its heading
    /// was carried across only approximately.
    pub heading_uncertain: bool,
}

/// A device's sequence numbers: a new run (they went back) and the
/// samples lost on the line in between.
#[derive(Clone, Copy, Debug, Default)]
pub struct SeqTracker {
    last: Option<u32>,
}

impl SeqTracker {
    /// `(restarted, lost)` for the next sample's number. The stream's first
    /// sample starts a run.
    pub fn next(&mut self, seq: u32) -> (bool, u32) {
        let restarted = self.last.is_none_or(|last| seq <= last);
        let lost = match self.last {
            // A huge "gap" is a restarted board, not a loss.
            Some(last) if !restarted => seq.wrapping_sub(last).wrapping_sub(1).min(999_999),
            _ => 0,
        };
        self.last = Some(seq);
        (restarted, lost)
    }
}

/// One board's stream (see the module's documentation).
#[derive(Clone, Debug)]
pub struct BoardStream {
    seq: SeqTracker,
    heading: HeadingContinuity,
    /// Re-processing: the board's code, run again on the stored counts.
    replay: Option<SampleProcessor>,
}

/// One sample as the board sent it, on the host's time base (the recorder
/// stores it as it is: `store::chunk::ImuRecord`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawSample {
    pub t: f64,
    pub seq: u32,
    pub ticks: u32,
    pub flags: u8,
    pub gyro: [i16; 3],
    pub accel: [i16; 3],
}

impl BoardStream {
    /// A live board: its orientation comes with each sample.
    pub fn live() -> Self {
        BoardStream { seq: SeqTracker::default(), heading: HeadingContinuity::default(), replay: None }
    }

    /// A stored board stream, its orientation computed again with `setup`,
    /// starting from the heading offset the live stream had then.
    pub fn replay(setup: ProcessingSetup, heading_offset_rad: f64) -> Self {
        let heading = HeadingContinuity { offset_rad: heading_offset_rad, ..Default::default() };
        BoardStream { seq: SeqTracker::default(), heading, replay: Some(SampleProcessor::new(setup)) }
    }

    /// The heading offset now (stored with a recording for its replay).
    pub fn heading_offset_rad(&self) -> f64 {
        self.heading.offset_rad
    }

    /// A sample that cannot be placed in time (no valid timestamp): it
    /// still says whether a new filter run began, and what was lost.
    pub fn note(&mut self, seq: u32) -> (bool, u32) {
        // The first sample of a new acquisition (its numbers start again):
        // the filter restarted at an arbitrary heading.
        let (restarted, lost) = self.seq.next(seq);
        if restarted {
            self.heading.restarted = true;
        }
        (restarted, lost)
    }

    /// The next sample; `quat` is the board's orientation (live; ignored in
    /// a replay, which computes its own).
    pub fn push(&mut self, s: &RawSample, quat: [f32; 4], setup: &ProcessingSetup) -> Step {
        let (restarted, lost) = self.note(s.seq);
        let valid = |bit: u8| s.flags & bit != 0;
        let quat = match &mut self.replay {
            Some(p) => {
                if restarted {
                    p.restart();
                }
                p.process(
                    valid(sf::TICKS_VALID).then_some(s.ticks),
                    valid(sf::GYRO_VALID).then_some(s.gyro),
                    valid(sf::ACCEL_VALID).then_some(s.accel),
                )
                .quat
                .to_array()
            }
            None => quat,
        };
        let mut step = Step { restarted, lost, sample: None, heading_uncertain: false };
        if !(valid(sf::TICKS_VALID) && valid(sf::GYRO_VALID) && valid(sf::ACCEL_VALID)) {
            return step;
        }
        let (g, a) = setup.physical(s.gyro, s.accel);
        let mut b = BoardSample::new(s.t, quat, g, a);
        let (q, uncertain) = self.heading.apply(s.t, b.q);
        b.q = q;
        step.sample = Some(b);
        step.heading_uncertain = uncertain;
        step
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::V;

    #[test]
    fn a_restarted_filter_continues_the_heading_it_had() {
        let mut h = HeadingContinuity::default();
        let pose =
            |deg: f64| Q::from_axis_angle(&V::z_axis(), deg.to_radians()) * Q::from_scaled_axis(V::new(0.4, -0.2, 0.0));
        // The old filter run: heading 30° and turning.
        for k in 0..10 {
            let q = pose(30.0 + f64::from(k));
            assert!(h.apply(f64::from(k) * 0.01, q).0.angle_to(&q) < 1e-12, "no restart, no change");
        }
        // Restart: the new filter starts at an arbitrary heading (−80°)
        // for the same physical pose (the board was still).
        h.restarted = true;
        let (out, uncertain) = h.apply(0.1, pose(-80.0 + 9.0));
        assert!(out.angle_to(&pose(39.0)) < 1e-9, "{}", out.angle_to(&pose(39.0)));
        assert!(!uncertain, "a 10 ms gap");
        // And the next samples follow, turned the same way.
        let next = h.apply(0.11, pose(-80.0 + 12.0)).0;
        assert!(next.angle_to(&pose(42.0)) < 1e-9);
        // A restart after a second's gap (a replug) is flagged.
        h.restarted = true;
        assert!(h.apply(1.2, pose(0.0)).1);
    }

    #[test]
    fn sequence_numbers_tell_restarts_and_losses() {
        let mut s = SeqTracker::default();
        assert_eq!(s.next(5), (true, 0), "the first sample starts a run");
        assert_eq!(s.next(6), (false, 0));
        assert_eq!(s.next(9), (false, 2));
        assert_eq!(s.next(0), (true, 0), "numbers that go back: a new run, nothing lost");
        assert_eq!(s.next(0), (true, 0), "the same number again is a new run too");
        assert_eq!(s.next(3_000_000), (false, 999_999), "a huge gap is capped");
    }
}
