//! Repetitions found in a joint-angle series by themselves: the turning
//! points of the movement, with hysteresis.
//!
//! A turn (a peak or a valley) is confirmed only once the angle has come
//! back from it by [`Hysteresis::turn_deg`]: jitter near a peak, near a
//! valley or near any fixed threshold turns by a few degrees and never
//! counts, however often it crosses. A repetition is a valley, the peak
//! after it and the valley after that, the peak at least
//! [`Hysteresis::min_arc_deg`] above both — so a patient who pauses half
//! way (a small dip) does not count twice. Only trusted samples are used;
//! a gap in them (untrusted, or no data) longer than
//! [`Hysteresis::max_gap_s`] ends the repetition in progress unfinished.

use serde::Serialize;

/// The thresholds, degrees and seconds.
#[derive(Clone, Copy, Debug)]
pub struct Hysteresis {
    /// How far the angle must come back from an extreme for it to count as
    /// a turn.
    pub turn_deg: f64,
    /// The smallest movement that is a repetition.
    pub min_arc_deg: f64,
    pub max_gap_s: f64,
}

impl Default for Hysteresis {
    fn default() -> Self {
        // 10°: above soft tissue's and a hand's tremor (2–5°), below any
        // movement a therapist asks for; 20° of arc: the smallest range the
        // flexion method trusts an axis from, too.
        Hysteresis { turn_deg: 10.0, min_arc_deg: 20.0, max_gap_s: 2.0 }
    }
}

/// One repetition: where it started, peaked and returned (s, degrees).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Repetition {
    pub start_t: f64,
    pub start_deg: f64,
    pub peak_t: f64,
    pub peak_deg: f64,
    pub end_t: f64,
    pub end_deg: f64,
}

impl Repetition {
    /// The lowest of its two ends, degrees: the extension it reached.
    pub fn extension_deg(&self) -> f64 {
        self.start_deg.min(self.end_deg)
    }

    /// Peak less the lower end, degrees.
    pub fn arc_deg(&self) -> f64 {
        self.peak_deg - self.extension_deg()
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Peak,
    Valley,
}

#[derive(Clone, Copy, Debug)]
struct Turn {
    kind: Kind,
    t: f64,
    deg: f64,
    /// Where the trusted data began or ended, not a turn the joint made:
    /// it ends a repetition only if it is as low as the repetition's other
    /// end (a recording that starts or stops half way up holds half a
    /// repetition, which is not one).
    edge: bool,
}

/// The repetitions of `samples` (`(t, degrees, trusted)`, in time order);
/// `flexion_up`: whether the movement goes up from its rest (flexion from
/// extension; pass `false` for a series whose repetitions go down, e.g.
/// pronation taken as negative).
pub fn find(samples: &[(f64, f64, bool)], h: Hysteresis, flexion_up: bool) -> Vec<Repetition> {
    let mut f = Finder::new(h, flexion_up);
    let mut reps: Vec<Repetition> = samples.iter().filter_map(|&(t, deg, trusted)| f.update(t, deg, trusted)).collect();
    reps.extend(f.finish());
    reps
}

/// The same, sample by sample: what the live view runs on each recorded
/// angle (a stored session's [`find`] is this over its angles, so the two
/// find the same repetitions).
#[derive(Clone, Debug)]
pub struct Finder {
    h: Hysteresis,
    sign: f64,
    /// The turns confirmed since the last gap, and the extreme in progress.
    turns: Vec<Turn>,
    candidate: Option<Turn>,
    last_t: Option<f64>,
}

impl Finder {
    pub fn new(h: Hysteresis, flexion_up: bool) -> Self {
        Finder { h, sign: if flexion_up { 1.0 } else { -1.0 }, turns: Vec::new(), candidate: None, last_t: None }
    }

    fn signed(&self, mut r: Repetition) -> Repetition {
        r.start_deg *= self.sign;
        r.peak_deg *= self.sign;
        r.end_deg *= self.sign;
        r
    }

    /// One sample; the repetition it completes, if any.
    pub fn update(&mut self, t: f64, raw: f64, trusted: bool) -> Option<Repetition> {
        if !trusted || !raw.is_finite() {
            return None;
        }
        let h = self.h;
        let deg = self.sign * raw;
        if self.last_t.is_some_and(|l| t - l > h.max_gap_s) {
            // A gap: what was in progress is unknown; start afresh.
            self.turns.clear();
            self.candidate = None;
        }
        self.last_t = Some(t);
        let Some(c) = self.candidate.as_mut() else {
            // The first sample: a valley so far (a movement starts at rest).
            self.candidate = Some(Turn { kind: Kind::Valley, t, deg, edge: true });
            return None;
        };
        let done = match c.kind {
            Kind::Valley if deg < c.deg => {
                (c.t, c.deg, c.edge) = (t, deg, false);
                None
            }
            Kind::Peak if deg > c.deg => {
                (c.t, c.deg) = (t, deg);
                None
            }
            Kind::Valley if deg >= c.deg + h.turn_deg => {
                push(&mut self.turns, *c);
                *c = Turn { kind: Kind::Peak, t, deg, edge: false };
                repetition(&mut self.turns, h)
            }
            Kind::Peak if deg <= c.deg - h.turn_deg => {
                push(&mut self.turns, *c);
                *c = Turn { kind: Kind::Valley, t, deg, edge: false };
                None
            }
            _ => None,
        };
        done.map(|r| self.signed(r))
    }

    /// At the end of the data: a last valley still in progress (the arm
    /// back at rest and still) completes the repetition before it.
    pub fn finish(&mut self) -> Option<Repetition> {
        let c = self.candidate.take().filter(|c| c.kind == Kind::Valley)?;
        push(&mut self.turns, Turn { edge: true, ..c });
        repetition(&mut self.turns, self.h).map(|r| self.signed(r))
    }
}

/// Appends a turn; after a dropped dip two of a kind meet, and the more
/// extreme stands for both.
fn push(turns: &mut Vec<Turn>, turn: Turn) {
    match turns.last_mut() {
        Some(last) if last.kind == turn.kind => {
            let further = match turn.kind {
                Kind::Peak => turn.deg > last.deg,
                Kind::Valley => turn.deg < last.deg,
            };
            if further {
                *last = turn;
            }
        }
        _ => turns.push(turn),
    }
}

/// A valley, a peak and a valley at the end of `turns` (just confirmed):
/// a repetition if the peak stands high enough above both.
fn repetition(turns: &mut Vec<Turn>, h: Hysteresis) -> Option<Repetition> {
    let n = turns.len();
    if n < 3 {
        return None;
    }
    let (a, p, b) = (turns[n - 3], turns[n - 2], turns[n - 1]);
    if a.kind != Kind::Valley || p.kind != Kind::Peak || b.kind != Kind::Valley {
        return None;
    }
    if a.edge && a.deg > b.deg + h.turn_deg {
        // The data began half way up: from the valley after it on.
        turns.truncate(n - 3);
        turns.push(b);
        return None;
    }
    if b.edge && b.deg > a.deg + h.turn_deg {
        return None;
    }
    if p.deg - a.deg < h.min_arc_deg {
        // Not a repetition from there: the rise was too small. Keep the
        // lower valley as the start of the next one.
        let low = if a.deg <= b.deg { a } else { b };
        turns.truncate(n - 3);
        turns.push(low);
        return None;
    }
    if p.deg - b.deg < h.min_arc_deg {
        // A pause on the way down: the repetition goes on; the dip is
        // dropped and the peak stays (a higher one after the pause replaces
        // it, see `push`).
        turns.truncate(n - 1);
        return None;
    }
    turns.drain(..n - 1);
    Some(Repetition { start_t: a.t, start_deg: a.deg, peak_t: p.t, peak_deg: p.deg, end_t: b.t, end_deg: b.deg })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `reps` cosine repetitions 0 → peak → 0 of 4 s with 1 s rests, at
    /// 100 Hz, plus a deterministic jitter of `jitter` degrees at 7 Hz.
    fn series(peaks: &[f64], jitter: f64) -> Vec<(f64, f64, bool)> {
        let mut out = Vec::new();
        let mut t = 0.0;
        out.push((t, 0.0, true));
        for &p in peaks {
            for k in 0..500 {
                let s = k as f64 / 100.0;
                let deg = if s < 4.0 { p * 0.5 * (1.0 - (s * std::f64::consts::TAU / 4.0).cos()) } else { 0.0 };
                t += 0.01;
                out.push((t, deg + jitter * (t * 7.0 * std::f64::consts::TAU).sin(), true));
            }
        }
        out
    }

    /// Straight lines through `path`, one second each, at 100 Hz.
    fn lines(path: &[f64]) -> Vec<(f64, f64, bool)> {
        let mut s = Vec::new();
        for (i, w) in path.windows(2).enumerate() {
            for k in 0..100 {
                s.push((i as f64 + k as f64 / 100.0, w[0] + (w[1] - w[0]) * k as f64 / 100.0, true));
            }
        }
        s.push((path.len() as f64 - 1.0, path[path.len() - 1], true));
        s
    }

    #[test]
    fn counts_each_repetition_once_with_its_peak() {
        let peaks = [120.0, 95.0, 130.0, 110.0];
        let reps = find(&series(&peaks, 0.0), Hysteresis::default(), true);
        assert_eq!(reps.len(), 4);
        for (r, p) in reps.iter().zip(peaks) {
            assert!((r.peak_deg - p).abs() < 0.01 && r.extension_deg().abs() < 0.01, "{r:?}");
        }
    }

    #[test]
    fn jitter_at_any_threshold_does_not_count_twice() {
        // 4° of jitter everywhere, also while resting at 0° and at the
        // peaks: still four.
        let peaks = [120.0, 95.0, 130.0, 110.0];
        let reps = find(&series(&peaks, 4.0), Hysteresis::default(), true);
        assert_eq!(reps.len(), 4, "{reps:#?}");
        for (r, p) in reps.iter().zip(peaks) {
            assert!((r.peak_deg - p).abs() <= 4.0 + 1e-9, "{r:?}");
        }
    }

    #[test]
    fn a_pause_half_way_down_is_one_repetition_and_a_small_movement_none() {
        // Up to 100°, down to 85° (a pause), up to 105°, back to 0; then a
        // 12° twitch.
        let reps = find(&lines(&[0.0, 100.0, 85.0, 105.0, 0.0, 12.0, 0.0]), Hysteresis::default(), true);
        assert_eq!(reps.len(), 1, "{reps:#?}");
        assert!((reps[0].peak_deg - 105.0).abs() < 1e-9);
    }

    #[test]
    fn untrusted_stretches_are_skipped_and_long_gaps_end_a_repetition() {
        let mut s = series(&[100.0, 100.0], 0.0);
        // The first repetition's top is untrusted for 3 s: it is cut.
        for p in s.iter_mut().filter(|p| p.0 > 1.0 && p.0 < 4.0) {
            p.2 = false;
        }
        let reps = find(&s, Hysteresis::default(), true);
        assert_eq!(reps.len(), 1);
        assert!(reps[0].start_t > 4.0);
    }

    #[test]
    fn half_repetitions_at_the_data_edges_do_not_count() {
        // Starts at 60° on the way up, ends at 50° on the way down.
        let reps = find(&lines(&[60.0, 100.0, 0.0, 100.0, 0.0, 100.0, 50.0]), Hysteresis::default(), true);
        assert_eq!(reps.len(), 1, "{reps:#?}");
        assert!(reps[0].start_deg.abs() < 1e-9 && reps[0].end_deg.abs() < 1e-9);
    }

    #[test]
    fn repetitions_that_go_down() {
        let s: Vec<_> = series(&[70.0, 80.0], 0.0).into_iter().map(|(t, d, ok)| (t, -d, ok)).collect();
        let reps = find(&s, Hysteresis::default(), false);
        assert_eq!(reps.len(), 2);
        assert!((reps[1].peak_deg + 80.0).abs() < 0.01);
    }
}
