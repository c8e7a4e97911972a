//! The boards' filters against their gyroscopes: how far the relative
//! orientation moved over the last second beyond what the gyroscopes
//! turned.
//!
//! A board's filter that starts while the arm moves takes the first
//! samples' body acceleration for gravity and settles over its first
//! seconds (`joints walking-trace 3`, the filter started mid-swing: the
//! relative orientation 18° off at 0.3 s, 4.5° at 1.4 s); a filter leaning
//! on an accelerometer that reads a long push does the same later on. The
//! gyroscopes turn with the arm alone, so what the orientations add to them
//! over a second is the filters' own motion, the part of their error that
//! is changing now: an angle measured from orientations is at least as
//! uncertain as that.

use super::super::{BoardSample, Q, V};

/// The window the orientations are compared over, s: the filters' settling
/// shows within it, a calibrated gyroscope's bias (≤ 0.3 °/s) does not.
pub const WINDOW_S: f64 = 1.0;

/// What settled filters do against their gyroscopes over a window,
/// degrees: their accelerometer corrections and the gyroscopes' noise. On
/// the real hinge recordings (`joints hinge`) the figure [`Settle::update`]
/// gave is under it at 98.5 % of the 9407 pairs (and under 2° at all;
/// measured before [`UNKNOWN_DEG`] held the first window's);
/// only what exceeds it counts.
pub const SETTLED_DEG: f64 = 1.0;

/// What the figure is before a whole window has been compared, degrees: as
/// far as a filter started in motion can be off (18° at 0.3 s in `joints
/// walking-trace 3`). Before, it read 0° at the first sample — which no
/// live fit ever converged at, but a run in hindsight did: its carried
/// angle started at the real hinge cut's first sample (`joints
/// --hindsight hinge-moving`, `hinge_1D_03` from 8 s) 22° off, as certain
/// as 2°, and took 8 s to be pulled back. As uncertain as this, the pull
/// takes the orientations' angle as soon as they have settled (that split,
/// the second run taken whole: RMSE over all samples 2.24 → 1.94°, worst
/// 5.23 → 4.59°; live, every split's angles and flags are unchanged).
pub const UNKNOWN_DEG: f64 = 20.0;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settle {
    /// The relative orientation (upper sensor ← forearm sensor) at the
    /// window's start, carried on by the gyroscopes.
    carried: Option<Q>,
    since_s: f64,
    /// The largest disagreement in the current window so far, degrees: a
    /// filter's transient swings back and forth, and the net disagreement
    /// at the window's end can be small where the path was not.
    window_deg: f64,
    /// The last whole window's, degrees.
    last_deg: f64,
    /// Whether a whole window has been compared yet: before that, the
    /// figure has not seen a filter's first settling through.
    #[serde(default)]
    known: bool,
}

impl Settle {
    /// One pair of samples `dt` s after the last (with each board's gyroscope
    /// `bias` taken off); returns the disagreement in degrees beyond
    /// [`SETTLED_DEG`] (in quadrature): the larger of the last whole
    /// window's and the current one's so far.
    pub fn update(&mut self, u: &BoardSample, f: &BoardSample, bias: &[V; 2], dt: f64) -> f64 {
        let rel = u.q.inverse() * f.q;
        let unknown = if self.known { 0.0 } else { UNKNOWN_DEG };
        let Some(carried) = self.carried.as_mut() else {
            self.carried = Some(rel);
            return beyond_settled(self.last_deg.max(unknown));
        };
        // rel = qu⁻¹·qf with each q turning by its body rate.
        *carried =
            Q::from_scaled_axis(-(u.gyro - bias[0]) * dt) * *carried * Q::from_scaled_axis((f.gyro - bias[1]) * dt);
        self.since_s += dt;
        self.window_deg = self.window_deg.max(carried.angle_to(&rel).to_degrees());
        let out = self.last_deg.max(self.window_deg).max(unknown);
        if self.since_s >= WINDOW_S {
            self.known = true;
            self.last_deg = self.window_deg;
            self.window_deg = 0.0;
            self.carried = Some(rel);
            self.since_s = 0.0;
        }
        beyond_settled(out)
    }

    /// Whether a whole window has been compared since the first sample.
    pub fn known(&self) -> bool {
        self.known
    }

    /// A gap in the data: what the gyroscopes turned meanwhile is unknown,
    /// so the window starts again (keeping the last whole one's figure).
    pub fn restart(&mut self) {
        self.carried = None;
        self.since_s = 0.0;
        self.last_deg = self.last_deg.max(self.window_deg);
        self.window_deg = 0.0;
    }
}

fn beyond_settled(deg: f64) -> f64 {
    (deg * deg - SETTLED_DEG * SETTLED_DEG).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(t: f64, qf: Q, gyro_f: V) -> (BoardSample, BoardSample) {
        let g = V::new(0.0, 0.0, 9.81);
        (
            BoardSample { t, q: Q::identity(), gyro: V::zeros(), accel: g },
            BoardSample { t, q: qf, gyro: gyro_f, accel: g },
        )
    }

    #[test]
    fn orientations_that_move_beyond_the_gyroscopes_are_a_filter_settling() {
        let axis = V::new(0.3, 0.9, -0.2).normalize();
        let dt = 0.01;
        let run = |lean_deg: &dyn Fn(f64) -> f64| {
            let mut s = Settle::default();
            (0..400)
                .map(|k| {
                    let t = k as f64 * dt;
                    let truth = 30.0 * (3.0 * t).sin();
                    // The rate held over the step since the last sample.
                    let rate = 90.0 * (3.0 * (t - dt / 2.0)).cos();
                    let q = Q::from_scaled_axis(axis * (truth + lean_deg(t)).to_radians());
                    let (u, f) = pair(t, q, axis * rate.to_radians());
                    (t, s.update(&u, &f, &[V::zeros(); 2], dt))
                })
                .collect::<Vec<_>>()
        };
        // Before a whole window, nothing is known: as unsettled as a
        // filter started in motion can be.
        let plain = run(&|_| 0.0);
        let first = |d: &[(f64, f64)]| d.iter().filter(|&&(t, _)| t < WINDOW_S - 0.02).map(|x| x.1).collect::<Vec<_>>();
        assert!(first(&plain).iter().all(|&d| d > 0.9 * UNKNOWN_DEG), "{:?}", first(&plain));
        // Orientations the gyroscopes explain: nothing, however fast the
        // joint turns, from the first whole window on.
        let known = |d: &[(f64, f64)]| d.iter().filter(|&&(t, _)| t > WINDOW_S + 0.02).map(|x| x.1).collect::<Vec<_>>();
        assert!(known(&plain).iter().all(|&d| d < 1e-6));
        // A lean of 8° that comes and goes within the first 1.5 s (its
        // net change over a window small): seen while it lasts, gone a
        // whole window after it.
        let lean = |t: f64| if t < 1.5 { 8.0 * (std::f64::consts::TAU * t / 1.5).sin().powi(2) } else { 0.0 };
        let d = run(&lean);
        let at = |t0: f64| d.iter().find(|&&(t, _)| t >= t0).map_or(f64::NAN, |x| x.1);
        assert!(at(0.8) > 6.0, "{}", at(0.8));
        assert!(at(1.4) > 6.0, "the path, not the net change: {}", at(1.4));
        assert!(at(3.5) < 1e-6, "{}", at(3.5));
        // A settled filter's small corrections (0.5° and back) do not count.
        assert!(known(&run(&|t| 0.5 * (2.0 * t).sin())).iter().all(|&d| d == 0.0));
    }

    #[test]
    fn a_gap_starts_the_window_again() {
        let mut s = Settle::default();
        for k in 0..=100 {
            let (u, f) = pair(k as f64 * 0.01, Q::identity(), V::zeros());
            s.update(&u, &f, &[V::zeros(); 2], 0.01);
        }
        assert!(s.known());
        s.restart();
        // After the gap the forearm is elsewhere, its gyroscope still: no
        // disagreement is made of what the gap hid.
        let (u, f) = pair(1.5, Q::from_scaled_axis(V::x() * 0.5), V::zeros());
        assert_eq!(s.update(&u, &f, &[V::zeros(); 2], 0.01), 0.0);
        let (u, f) = pair(1.51, Q::from_scaled_axis(V::x() * 0.5), V::zeros());
        assert_eq!(s.update(&u, &f, &[V::zeros(); 2], 0.01), 0.0);
    }
}
