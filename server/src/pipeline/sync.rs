//! Device clocks onto the host's time base.
//!
//! # Model
//! A device stamps each sample with its own clock `d` (an IMU board's
//! timestamp ticks after the FREQ_FINE correction, the encoder bridge's
//! microseconds). The true host time of that sample is affine in `d`:
//!
//! ```text
//! h = d + c + r·d        (offset c, rate error r, |r| ≤ 3 %)
//! a = h + δ,  δ ≥ δmin   (arrival on the host: FIFO wait, USB, scheduler)
//! ```
//!
//! Arrivals are never early, only late, by an amount that is often close to
//! the smallest possible one (`δmin`, the same for every device on the same
//! kind of link) and sometimes seconds more (a FIFO watermark, a busy host,
//! a burst after a stall). So `y = a − d` lies on or above the line
//! `c + δmin + r·d`, touching it whenever a sample goes through quickly.
//!
//! # Estimator
//! The samples are grouped into bins of [`BIN_S`] of device time; each bin
//! keeps its lowest `y` (its quickest sample). Over the last [`WINDOW_S`]
//! of bins the estimate is the line below every bin minimum that is closest
//! to them on average: the supporting line of their lower convex hull at
//! the bins' mean time (the linear program of Moon, Skelly & Towsley,
//! "Estimation and removal of clock skew from network delay measurements",
//! INFOCOM 1999). It estimates the rate as well as the offset, so a clock
//! that is 2 % off is followed exactly; late arrivals (upward outliers,
//! however many) do not move it at all, since only the lower hull counts.
//!
//! A device clock that starts again (a board's reset, a replug, a new
//! acquisition: the caller says so with [`ClockSync::restart`], and a clock
//! that goes backwards is taken as one) keeps the rate it had (the same
//! oscillator) and finds its new offset from its first bin. Until the bins
//! span [`FIT_SPAN_S`], the rate is the one known before (none at first
//! connection: 0). A bin minimum further below the line than [`STEP_S`]
//! cannot happen under the model: the host clock stepped (a suspend, which
//! the monotonic clock does not count) and the window restarts from it,
//! keeping the rate; so does one that stays above it by as much for
//! [`STEP_UP_S`] (a device clock that lost time without restarting).
//!
//! Estimates are causal (they use arrivals up to now only), never later
//! than the sample's own arrival, and strictly increasing.
//!
//! # Error bound
//! With `ε` the spread of the bins' quickest latencies (≈ 1 ms on USB at
//! its 1 ms frames, < 1 ms on a pseudo-terminal):
//! `|t̂ − (h + δmin)| ≤ ε + |r̂ − r|·(BIN_S + distance past the window)`,
//! and the line fitted over `T` seconds has `|r̂ − r| ≲ 2ε/T` (≤ 35 ppm over
//! 60 s). Between two devices on like links the constant `δmin` cancels, so
//! their streams agree to within `2ε` once each window spans [`FIT_SPAN_S`]:
//! well inside half a sample period at 104 Hz (4.8 ms). During the first
//! [`FIT_SPAN_S`] after a first connection (rate unknown) the error grows
//! by at most `|r|` per second past the latest bin (≤ 5 ms with `|r|` = 2 %
//! and [`BIN_S`]); after a restart with the rate known, it is `ε` again from
//! the first bin on.

use std::collections::VecDeque;

/// Device time per bin: one minimum per bin enters the fit.
pub const BIN_S: f64 = 0.25;
/// Bins older than this (device time) leave the fit.
pub const WINDOW_S: f64 = 60.0;
/// The fitted rate replaces the known one once the bins span this long.
pub const FIT_SPAN_S: f64 = 5.0;
/// A bin minimum this far below the line is a clock step, not latency.
pub const STEP_S: f64 = 0.05;
/// Bin minima all this far above the line for this long are a step too.
pub const STEP_UP_S: f64 = 10.0;
/// No real oscillator is this far off; a fit beyond it is noise.
const MAX_RATE: f64 = 0.03;
/// Output times step by at least this much (the recorder's grid).
const MIN_STEP_S: f64 = 1e-6;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    d: f64,
    y: f64,
}

/// The offset line `y = c + r·(d − d0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    d0: f64,
    c: f64,
    r: f64,
}

impl Line {
    fn at(&self, d: f64) -> f64 {
        self.c + self.r * (d - self.d0)
    }
}

/// What the synchroniser knows about one device clock (for status displays
/// and tests).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SyncStatus {
    /// Estimated rate error of the device clock, parts per million
    /// (positive: the device clock is slow against the host).
    pub rate_ppm: f64,
    /// Whether the rate comes from a fit over at least [`FIT_SPAN_S`].
    pub rate_fitted: bool,
    /// Device time the window spans, s.
    pub span_s: f64,
    /// Clock restarts and steps seen.
    pub restarts: u64,
    pub steps: u64,
}

#[derive(Clone, Debug, Default)]
pub struct ClockSync {
    bins: VecDeque<Point>,
    /// The bin being filled: its start (device time) and its lowest point.
    current: Option<(f64, Point)>,
    line: Option<Line>,
    /// The rate carried across restarts (the oscillator stays the same).
    rate: Option<f64>,
    last_device: Option<f64>,
    last_out: Option<f64>,
    /// Since when every bin minimum has been above the line by `STEP_S`.
    above_since: Option<f64>,
    status: SyncStatus,
}

impl ClockSync {
    pub fn new() -> Self {
        Self::default()
    }

    /// The device clock starts again from an arbitrary value (a new
    /// acquisition, a reset board): its offset is found anew, its rate kept.
    pub fn restart(&mut self) {
        if let Some(l) = self.line {
            if self.status.rate_fitted {
                self.rate = Some(l.r);
            }
        }
        self.bins.clear();
        self.current = None;
        self.line = None;
        self.last_device = None;
        self.above_since = None;
        self.status.restarts += 1;
        self.status.span_s = 0.0;
    }

    pub fn status(&self) -> SyncStatus {
        self.status
    }

    /// A sample taken at `device_s` (device clock) that arrived at `host_s`;
    /// returns its time on the host base.
    pub fn observe(&mut self, device_s: f64, host_s: f64) -> f64 {
        if self.last_device.is_some_and(|last| device_s < last) {
            self.restart();
        }
        self.last_device = Some(device_s);
        let p = Point { d: device_s, y: host_s - device_s };
        match &mut self.current {
            Some((start, low)) if device_s - *start < BIN_S => {
                if p.y < low.y {
                    *low = p;
                }
            }
            _ => {
                if let Some((_, low)) = self.current.take() {
                    self.close_bin(low);
                }
                self.current = Some((device_s, p));
            }
        }
        // The line from the closed bins; before there is one, the lowest
        // point of the bin being filled, at the known rate.
        let line = self.line.unwrap_or_else(|| {
            let low = self.current.expect("just set").1;
            Line { d0: low.d, c: low.y, r: self.rate.unwrap_or(0.0) }
        });
        let mut t = device_s + line.at(device_s);
        // Never later than its own arrival: an estimate that says so is
        // behind by at least the difference.
        t = t.min(host_s);
        if let Some(prev) = self.last_out {
            t = t.max(prev + MIN_STEP_S);
        }
        self.last_out = Some(t);
        t
    }

    fn close_bin(&mut self, low: Point) {
        if let Some(line) = self.line {
            let residual = low.y - line.at(low.d);
            if residual < -STEP_S {
                // Earlier than the quickest possible arrival: the host clock
                // stepped (or the rate was far off). Start over from here.
                self.step_restart(low);
                return;
            }
            if residual > STEP_S {
                let since = *self.above_since.get_or_insert(low.d);
                if low.d - since >= STEP_UP_S {
                    self.step_restart(low);
                    return;
                }
            } else {
                self.above_since = None;
            }
        }
        self.bins.push_back(low);
        while self.bins.front().is_some_and(|b| low.d - b.d > WINDOW_S) {
            self.bins.pop_front();
        }
        self.refit();
    }

    fn step_restart(&mut self, low: Point) {
        let steps = self.status.steps + 1;
        let restarts = self.status.restarts;
        self.restart();
        self.status.restarts = restarts;
        self.status.steps = steps;
        self.bins.push_back(low);
        self.refit();
    }

    fn refit(&mut self) {
        let (first, last) = match (self.bins.front(), self.bins.back()) {
            (Some(f), Some(l)) => (*f, *l),
            _ => return,
        };
        let span = last.d - first.d;
        self.status.span_s = span;
        let fitted = if span > 0.0 { lower_hull_fit(&self.bins) } else { None };
        let fitted = fitted.filter(|l| l.r.abs() <= MAX_RATE);
        let line = match (fitted, self.rate) {
            (Some(l), _) if span >= FIT_SPAN_S => {
                self.status.rate_fitted = true;
                l
            }
            (_, Some(r)) => lowest_line(&self.bins, r),
            (Some(l), None) => l,
            (None, None) => lowest_line(&self.bins, 0.0),
        };
        if span < FIT_SPAN_S {
            self.status.rate_fitted = false;
        }
        self.status.rate_ppm = line.r * 1e6;
        self.line = Some(line);
    }
}

/// The line of slope `r` that lies below every point and touches one.
fn lowest_line(points: &VecDeque<Point>, r: f64) -> Line {
    let d0 = points[0].d;
    let c = points.iter().map(|p| p.y - r * (p.d - d0)).fold(f64::INFINITY, f64::min);
    Line { d0, c, r }
}

/// The line below every point whose mean distance to them is least: the
/// edge of their lower convex hull above their mean abscissa.
fn lower_hull_fit(points: &VecDeque<Point>) -> Option<Line> {
    let d0 = points[0].d;
    // Monotone chain over points in increasing d (bins are in order).
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for p in points {
        let q = (p.d - d0, p.y);
        while hull.len() >= 2 {
            let (a, b) = (hull[hull.len() - 2], hull[hull.len() - 1]);
            // Drop b unless a → b → q turns left (b below the chord a–q).
            if (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0) <= 0.0 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(q);
    }
    if hull.len() < 2 {
        return None;
    }
    let mean = points.iter().map(|p| p.d - d0).sum::<f64>() / points.len() as f64;
    let k = hull.windows(2).position(|w| w[1].0 >= mean).unwrap_or(hull.len() - 2);
    let (a, b) = (hull[k], hull[k + 1]);
    if b.0 <= a.0 {
        return None;
    }
    let r = (b.1 - a.1) / (b.0 - a.0);
    Some(Line { d0, c: a.1 - r * a.0, r })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device at 104 Hz whose clock runs `rate_err` fast (device seconds
    /// per true second − 1), read in bursts of `burst` samples, arriving 1–3
    /// ms after the burst's last sample plus `extra(true_t)`.
    fn run(
        rate_err: f64,
        burst: u64,
        seconds: f64,
        extra: impl Fn(f64) -> f64,
        mut visit: impl FnMut(f64, f64, &mut ClockSync),
    ) {
        let mut s = ClockSync::new();
        let n = (seconds * 104.0) as u64;
        for i in 0..n {
            let true_t = i as f64 / 104.0;
            let device = true_t * (1.0 + rate_err) - 12.3;
            let burst_end = ((i / burst) * burst + burst - 1) as f64 / 104.0;
            let late = 0.001 + ((i * 7919) % 13) as f64 * 0.000_15 + extra(true_t);
            let host = burst_end.max(true_t) + late + 100.0;
            let est = s.observe(device, host);
            visit(true_t + 100.0, est, &mut s);
        }
    }

    #[test]
    fn follows_clocks_two_percent_off_either_way_for_hours() {
        for rate in [-0.02, -0.005, -50e-6, 0.0, 0.005, 0.02] {
            let mut worst: f64 = 0.0;
            // Three hours; the quickest arrival is 1 ms after the burst.
            run(
                rate,
                4,
                3.0 * 3600.0,
                |_| 0.0,
                |true_t, est, _| {
                    if true_t > 100.0 + FIT_SPAN_S + 1.0 {
                        // The line sits at the quickest latency (1 ms, the last
                        // sample of a burst that went through at once).
                        worst = worst.max((est - true_t - 0.001).abs());
                    }
                },
            );
            assert!(worst < 0.0025, "rate {rate}: worst {worst} s");
        }
    }

    #[test]
    fn two_devices_agree_within_a_millisecond_whatever_their_clocks() {
        // The same true instants through two clocks 4 % apart, one-sample
        // bursts: the estimates agree, at any time.
        let mut a = Vec::new();
        let mut b = Vec::new();
        run(-0.02, 1, 7200.0, |_| 0.0, |_, est, _| a.push(est));
        run(0.02, 1, 7200.0, |_| 0.0, |_, est, _| b.push(est));
        let worst = a.iter().zip(&b).skip(104 * 10).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 0.001, "worst {worst}");
    }

    #[test]
    fn a_busy_host_does_not_move_the_estimate() {
        // 8 s during which every arrival is 0.5–3 s late (a busy or
        // swapping host), twice.
        let busy = |t: f64| {
            if (600.0..608.0).contains(&t) || (1800.0..1808.0).contains(&t) {
                0.5 + (t * 37.0).sin().abs() * 2.5
            } else {
                0.0
            }
        };
        let mut worst: f64 = 0.0;
        run(0.015, 1, 2400.0, busy, |true_t, est, _| {
            if true_t > 110.0 {
                worst = worst.max((est - true_t).abs());
            }
        });
        assert!(worst < 0.003, "worst {worst}");
    }

    #[test]
    fn a_restart_keeps_the_rate_and_finds_the_new_offset_at_once() {
        let mut s = ClockSync::new();
        let rate = -0.02;
        let mut worst_after: f64 = 0.0;
        for i in 0..(104 * 300) {
            let true_t = f64::from(i) / 104.0;
            // The clock restarts from 0 at 200 s (a replug or a Start).
            let device = if true_t < 200.0 { true_t * (1.0 + rate) + 50.0 } else { (true_t - 200.0) * (1.0 + rate) };
            if i == 104 * 200 {
                s.restart();
            }
            let host = true_t + 0.001 + f64::from(i % 5) * 0.0004;
            let est = s.observe(device, host);
            if true_t >= 200.0 + BIN_S * 2.0 {
                worst_after = worst_after.max((est - true_t).abs());
            }
        }
        assert!(worst_after < 0.003, "worst after the restart {worst_after}");
        assert_eq!(s.status().restarts, 1);
        assert!((s.status().rate_ppm - 20_000.0 / 0.98).abs() < 300.0, "{:?}", s.status());
    }

    #[test]
    fn a_clock_that_goes_back_is_a_restart() {
        let mut s = ClockSync::new();
        for i in 0..2000 {
            s.observe(f64::from(i) * 0.01, 5.0 + f64::from(i) * 0.01);
        }
        let t = s.observe(0.0, 30.0);
        assert!((t - 30.0).abs() < 1e-9, "{t}");
        assert_eq!(s.status().restarts, 1);
    }

    #[test]
    fn a_host_clock_step_restarts_the_window() {
        // The host's monotonic clock does not count a 20 s suspend (the
        // device's samples of that time are lost): after it, arrivals are
        // 20 s "earlier" against the device clock.
        let mut s = ClockSync::new();
        let mut worst: f64 = 0.0;
        for i in 0..(104 * 400) {
            let true_t = f64::from(i) / 104.0;
            if (200.0..220.0).contains(&true_t) {
                continue;
            }
            let device = true_t * 1.01;
            let host = if true_t < 200.0 { true_t } else { true_t - 20.0 } + 0.001;
            let est = s.observe(device, host);
            let truth = if true_t < 200.0 { true_t } else { true_t - 20.0 };
            if true_t > 220.0 + BIN_S * 2.0 {
                worst = worst.max((est - truth - 0.001).abs());
            }
        }
        assert_eq!(s.status().steps, 1);
        assert!(worst < 0.002, "{worst}");
    }

    #[test]
    fn estimates_increase_and_never_follow_their_arrival() {
        let mut s = ClockSync::new();
        let mut prev = f64::NEG_INFINITY;
        for i in 0..50_000u64 {
            let d = i as f64 / 104.0 * 0.985;
            let host = i as f64 / 104.0 + ((i * 7919) % 97) as f64 * 1e-4;
            let t = s.observe(d, host);
            assert!(t > prev && t <= host, "sample {i}: {t} after {prev}, arrived {host}");
            prev = t;
        }
    }

    #[test]
    fn the_old_lower_envelope_falls_behind_a_slow_clock() {
        // What the creeping envelope (200 ppm) did with a clock 1.5 % slow:
        // the same data, the old rule, an hour: tens of seconds behind.
        let (mut offset, mut last_d, mut worst) = (None::<f64>, 0.0, 0.0f64);
        let mut s = ClockSync::new();
        let mut worst_new = 0.0f64;
        for i in 0..(104 * 3600) {
            let true_t = f64::from(i) / 104.0;
            let d = true_t * (1.0 - 0.015);
            let host = true_t + 0.001;
            let seen = host - d;
            let o = offset.map_or(seen, |o: f64| (o + 200e-6 * (d - last_d)).min(seen));
            offset = Some(o);
            last_d = d;
            worst = worst.max((d + o - true_t).abs());
            let est = s.observe(d, host);
            if true_t > 10.0 {
                worst_new = worst_new.max((est - true_t).abs());
            }
        }
        assert!(worst > 50.0, "old rule: {worst} s");
        assert!(worst_new < 0.002, "new: {worst_new} s");
    }
}
