//! An exercise with a target: reach the target band (e.g. 110°, within 5°
//! below it), hold it for a while (e.g. 2 s), come back; each hold held to
//! the end is a repetition. The counter runs sample by sample, so the live
//! view (the hub feeds it every recorded angle and sends its state with
//! each) and a stored session (re-run over its angles) count the same way.
//!
//! Hysteresis, twice: a hold is broken only by the angle falling
//! [`LEAVE_DEG`] below the band (jitter at its edge does not break it), and
//! after a repetition, or a hold broken early, the angle must come back
//! below the band by [`REARM_DEG`] before the next one can begin — however
//! often jitter crosses the edge, a reach counts at most once. Untrusted samples count for nothing: an
//! untrusted stretch pauses the hold (it neither completes nor breaks it)
//! unless it lasts longer than [`MAX_GAP_S`], which breaks it.

use serde::{Deserialize, Serialize};

pub use crate::records::store::clinical::Target;

/// How far below the band the angle must return to arm the next
/// repetition, degrees (as the assessment's turn: above tremor and soft
/// tissue, below any movement asked for).
pub const REARM_DEG: f64 = 10.0;
/// How far below the band a hold may dip without being broken, degrees:
/// soft tissue and a hand's tremor, ±2–2.5° (5° from trough to crest).
pub const LEAVE_DEG: f64 = 5.0;
/// An untrusted stretch longer than this breaks a hold, s.
pub const MAX_GAP_S: f64 = 1.0;

/// Where the angle is with respect to the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Below the band, armed: the next reach starts a repetition.
    Ready,
    /// In the band, holding.
    Holding,
    /// Held to the end (the repetition counted), or left early: waiting for
    /// the angle to come back down before the next one.
    Returning,
}

/// Something the page gives feedback on (one cue each).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Event {
    Reached,
    /// The hold completed: one more repetition.
    Repetition,
    /// Left the band before the hold was over.
    LeftEarly,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Counter {
    pub target: Target,
    pub phase: Phase,
    pub repetitions: u32,
    /// Reaches that were not held to the end.
    pub attempts_not_held: u32,
    /// The highest trusted angle, degrees.
    pub best_deg: Option<f64>,
    /// Seconds held so far in this reach.
    pub held_s: f64,
    /// The last angle's time (the counter's own, not reported).
    #[serde(skip)]
    last_t: Option<f64>,
}

/// What is stored with the session at Stop, and reported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub target: Target,
    pub repetitions: u32,
    pub attempts_not_held: u32,
    pub best_deg: Option<f64>,
}

impl Counter {
    pub fn outcome(&self) -> Outcome {
        Outcome {
            target: self.target,
            repetitions: self.repetitions,
            attempts_not_held: self.attempts_not_held,
            best_deg: self.best_deg,
        }
    }

    pub fn new(target: Target) -> Self {
        Counter {
            target,
            phase: Phase::Ready,
            repetitions: 0,
            attempts_not_held: 0,
            best_deg: None,
            held_s: 0.0,
            last_t: None,
        }
    }

    /// One sample; the event it causes, if any.
    pub fn update(&mut self, t: f64, deg: f64, trusted: bool) -> Option<Event> {
        if !trusted || !deg.is_finite() {
            return None;
        }
        let gap = self.last_t.map_or(0.0, |l| t - l);
        self.last_t = Some(t);
        self.best_deg = Some(self.best_deg.map_or(deg, |b| b.max(deg)));
        let lower = self.target.lower();
        match self.phase {
            Phase::Ready if deg >= lower => {
                self.phase = Phase::Holding;
                self.held_s = 0.0;
                if self.target.hold_s <= 0.0 {
                    return Some(self.complete());
                }
                Some(Event::Reached)
            }
            Phase::Holding if gap > MAX_GAP_S || deg < lower - LEAVE_DEG => {
                self.phase = Phase::Returning;
                self.attempts_not_held += 1;
                Some(Event::LeftEarly)
            }
            Phase::Holding => {
                self.held_s += gap.max(0.0);
                (self.held_s >= self.target.hold_s).then(|| self.complete())
            }
            Phase::Returning if deg < lower - REARM_DEG => {
                self.phase = Phase::Ready;
                None
            }
            _ => None,
        }
    }

    fn complete(&mut self) -> Event {
        self.repetitions += 1;
        self.phase = Phase::Returning;
        Event::Repetition
    }

    /// The counter run over a whole series (`(t, degrees, trusted)`).
    pub fn over(target: Target, samples: &[(f64, f64, bool)]) -> Counter {
        let mut c = Counter::new(target);
        for s in samples {
            c.update(s.0, s.1, s.2);
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Target = Target { target_deg: 110.0, band_deg: 5.0, hold_s: 2.0, goal_reps: 10 };

    /// Repetitions from 10° up to `peak`, held there `hold` s, at 100 Hz,
    /// with `jitter` degrees of alternating noise on every sample.
    fn reps(peaks_holds: &[(f64, f64)], jitter: f64) -> Vec<(f64, f64, bool)> {
        let mut s = Vec::new();
        let mut t = 0.0;
        let mut k = 0usize;
        let mut push = |t: &mut f64, deg: f64| {
            k += 1;
            let j = if k % 2 == 0 { jitter } else { -jitter };
            s.push((*t, deg + j, true));
            *t += 0.01;
        };
        for &(peak, hold) in peaks_holds {
            for i in 0..150 {
                push(&mut t, 10.0 + (peak - 10.0) * f64::from(i) / 150.0);
            }
            for _ in 0..(hold * 100.0) as usize {
                push(&mut t, peak);
            }
            for i in 0..150 {
                push(&mut t, peak - (peak - 10.0) * f64::from(i) / 150.0);
            }
        }
        s
    }

    #[test]
    fn counts_holds_held_to_the_end_and_not_the_short_ones() {
        // Three held 2.5 s, one held 1 s, one that falls short of the band.
        let s = reps(&[(111.0, 2.5), (108.0, 2.5), (112.0, 1.0), (100.0, 3.0), (109.0, 2.2)], 0.0);
        let c = Counter::over(T, &s);
        assert_eq!(c.repetitions, 3, "{c:?}");
        assert_eq!(c.attempts_not_held, 1, "{c:?}");
        assert!((c.best_deg.unwrap() - 112.0).abs() < 0.01);
    }

    #[test]
    fn jitter_at_the_band_edge_counts_once_per_reach() {
        // Held right at the band's lower edge (105°) with ±2° of jitter:
        // the angle leaves and re-enters the band every other sample, and
        // on the way up too; each reach is one repetition.
        let c = Counter::over(T, &reps(&[(105.0, 3.0), (105.0, 3.0)], 2.0));
        assert_eq!((c.repetitions, c.attempts_not_held), (2, 0), "{c:?}");
        // ±4° at 103°: it dips more than the tolerated 5° below the band at
        // once; one broken attempt per reach, not one per crossing.
        let c = Counter::over(T, &reps(&[(103.0, 3.0), (103.0, 3.0)], 4.0));
        assert_eq!((c.repetitions, c.attempts_not_held), (0, 2), "{c:?}");
    }

    #[test]
    fn a_new_repetition_needs_the_angle_back_below_the_band() {
        // Held, dropped to 98° (inside the re-arm margin), held again:
        // one repetition, the second reach is the same one.
        let mut s = reps(&[(110.0, 2.5)], 0.0);
        s.truncate(150 + 250);
        let t0 = s.last().unwrap().0;
        for i in 0..100 {
            s.push((t0 + 0.01 * f64::from(i + 1), if i < 50 { 98.0 } else { 110.0 }, true));
        }
        for i in 0..300 {
            s.push((t0 + 1.0 + 0.01 * f64::from(i + 1), 110.0, true));
        }
        assert_eq!(Counter::over(T, &s).repetitions, 1);
    }

    #[test]
    fn untrusted_angles_count_for_nothing() {
        let s: Vec<_> = reps(&[(111.0, 2.5), (111.0, 2.5)], 0.0).into_iter().map(|(t, d, _)| (t, d, false)).collect();
        let c = Counter::over(T, &s);
        assert_eq!((c.repetitions, c.best_deg), (0, None));
    }

    #[test]
    fn targets_out_of_range_are_refused() {
        assert!(T.check().is_ok());
        assert!(Target { target_deg: 200.0, ..T }.check().is_err());
        assert!(Target { band_deg: 0.0, ..T }.check().is_err());
        assert!(Target { hold_s: f64::NAN, ..T }.check().is_err());
        assert!(Target { goal_reps: 0, ..T }.check().is_err());
        // No hold: reaching the band is the repetition.
        let c = Counter::over(Target { hold_s: 0.0, ..T }, &reps(&[(108.0, 0.0), (108.0, 0.0)], 0.0));
        assert_eq!(c.repetitions, 2);
    }
}
