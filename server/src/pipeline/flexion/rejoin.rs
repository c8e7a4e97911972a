//! After a board's restart: may the new fit take over from the angle the
//! gyroscopes carried through it?
//!
//! A restart loses the board's heading, so the axis and the boards'
//! relative heading are fitted afresh from the movement after it. Such a
//! fit can pass the usual convergence tests (stable axes, the sign agreeing)
//! with its heading still tens of degrees off — a browser test met its
//! angle 180° off, trusted, and a sweep over restart phases and headings
//! (`tests/flexion.rs`) found 30 of 96 cases trusted 4–25° off. But here,
//! unlike at the first convergence, there is something to check it
//! against: the angle the gyroscopes carried meanwhile, whose sense and
//! shape are right (the axes in the boards' own frames do not change with
//! a filter's restart); only an offset is unknown — whatever the joint did
//! while the board was away.
//!
//! So the last [`WINDOW_S`] of orientations and carried angles are kept,
//! and a candidate fit is accepted only when its angles over them differ
//! from the carried ones by a constant — the difference's spread at most
//! [`MAX_SPREAD_DEG`] over at least [`MIN_RANGE_DEG`] of movement —
//! no larger than what the data's gaps since the restart could have hidden
//! (a wrong heading often shifts flexion by a near-constant amount, so the
//! spread alone does not tell; with no gap the carried angle is right, and
//! any offset is the fit's error). The offset is then the gaps' movement,
//! and the carried angle takes it.

use super::Q;

/// How much recent movement a candidate is checked on, s.
pub const WINDOW_S: f64 = 4.0;
/// The carried angle's range over the window a candidate must be checked
/// on, degrees: a constant offset over less says little about the heading.
/// (The first convergence's range, [`super::MIN_RANGE_DEG`], is smaller
/// since session 27; this check was measured with 20° and kept at it.)
pub const MIN_RANGE_DEG: f64 = 20.0;
/// One kept sample per this long, s.
const STEP_S: f64 = 0.02;
/// The spread (standard deviation) of fit − carried that is still "a
/// constant", degrees: soft tissue and the carried angle's scale error.
pub const MAX_SPREAD_DEG: f64 = 4.0;
/// The offset a candidate may have where no data was missed, degrees (the
/// carried angle is right then: it is the fit's own error).
pub const MAX_OFFSET_NO_GAP_DEG: f64 = 2.0;

#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Kept {
    pub t: f64,
    pub qu: Q,
    pub qf: Q,
    /// The heading correction the angles were computed with then.
    pub correction: f64,
    pub carried: f64,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Rejoin {
    kept: Vec<Kept>,
}

/// What a candidate fit says against the carried angles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// Mean of fit − carried, degrees: the carried angle's offset.
    pub offset_deg: f64,
    pub spread_deg: f64,
    /// Range of the carried angle over the window, degrees.
    pub range_deg: f64,
}

impl Verdict {
    /// Whether the candidate may take over, its offset at most `max_offset_deg`
    /// (what the gaps since the restart could have hidden).
    pub fn accepts(&self, max_offset_deg: f64) -> bool {
        self.spread_deg <= MAX_SPREAD_DEG && self.range_deg >= MIN_RANGE_DEG && self.offset_deg.abs() <= max_offset_deg
    }
}

impl Rejoin {
    /// Keeps one sample (decimated to one per [`STEP_S`], the last
    /// [`WINDOW_S`]).
    pub fn keep(&mut self, k: Kept) {
        if self.kept.last().is_some_and(|l| k.t - l.t < STEP_S) {
            return;
        }
        self.kept.push(k);
        let from = self.kept.iter().position(|x| k.t - x.t <= WINDOW_S).unwrap_or(0);
        self.kept.drain(..from);
    }

    pub fn clear(&mut self) {
        self.kept.clear();
    }

    /// The candidate's flexion (`angle(qu, qf, correction)`, degrees)
    /// against the carried one; `None` with fewer than a second of samples.
    pub fn judge(&self, angle: impl Fn(&Q, &Q, f64) -> Option<f64>) -> Option<Verdict> {
        let d: Vec<(f64, f64)> = self
            .kept
            .iter()
            .filter_map(|k| angle(&k.qu, &k.qf, k.correction).map(|a| (super::wrap_deg(a - k.carried), k.carried)))
            .collect();
        if (d.len() as f64) < 1.0 / STEP_S {
            return None;
        }
        // The differences about the first one, so that a mean near ±180°
        // does not average to 0.
        let first = d[0].0;
        let rel: Vec<f64> = d.iter().map(|x| super::wrap_deg(x.0 - first)).collect();
        let n = rel.len() as f64;
        let mean = rel.iter().sum::<f64>() / n;
        let spread = (rel.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
        let (lo, hi) = d.iter().fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x.1), hi.max(x.1)));
        Some(Verdict { offset_deg: super::wrap_deg(first + mean), spread_deg: spread, range_deg: hi - lo })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(carried: impl Fn(f64) -> f64) -> Rejoin {
        let mut r = Rejoin::default();
        for i in 0..500 {
            let t = f64::from(i) * 0.01;
            r.keep(Kept { t, qu: Q::identity(), qf: Q::identity(), correction: t, carried: carried(t) });
        }
        r
    }

    #[test]
    fn an_offset_is_taken_and_a_mirror_is_refused() {
        let carried = |t: f64| 60.0 - 50.0 * (t * 1.5).cos();
        let r = window(carried);
        // The fit's angle (read back from the kept correction, which holds
        // t here): the carried one 35° higher.
        let v = r.judge(|_, _, t| Some(carried(t) + 35.0)).unwrap();
        assert!(v.accepts(40.0) && (v.offset_deg - 35.0).abs() < 1e-9 && v.spread_deg < 1e-9, "{v:?}");
        // More than the gaps could have hidden: refused.
        assert!(!v.accepts(20.0));
        // 180° off: a constant too, across ±180° (wrapped, not averaged).
        let v = r.judge(|_, _, t| Some(super::super::wrap_deg(carried(t) + 180.0))).unwrap();
        assert!(v.accepts(180.0) && (v.offset_deg.abs() - 180.0).abs() < 1e-6, "{v:?}");
        // Mirrored (a wrong heading's typical angle): refused.
        let v = r.judge(|_, _, t| Some(120.0 - carried(t))).unwrap();
        assert!(!v.accepts(180.0), "{v:?}");
        // Only the last WINDOW_S are kept, one per STEP_S.
        assert!(r.kept.len() <= (WINDOW_S / STEP_S) as usize + 1);
        // No movement: nothing to judge a fit on.
        assert!(!window(|_| 30.0).judge(|_, _, _| Some(30.0)).unwrap().accepts(180.0));
    }
}
