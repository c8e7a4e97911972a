//! Where a joint angle's zero comes from when the arm did not hold still
//! as asked: the first still moment after it, or a functional pose, the
//! moment the arm moved least. One set of rules for the live relative
//! calibration (`station::calibration`) and for re-processing a recording
//! (`analysis::validation::joint_angles`), so both find the same pose in
//! the same data.

use super::{check_still, BoardSample};

/// How long a still moment must last to serve as a later reference, s.
pub const LATER_REFERENCE_S: f64 = 1.0;

/// How long a functional reference is, s: short, as its pose is moving.
pub const FUNCTIONAL_REFERENCE_S: f64 = 0.25;

/// The pose the angles are measured from.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReferencePose {
    /// Still throughout the period asked for.
    Start,
    /// The first still moment later on, `at_s` after the period began.
    LaterStill { at_s: f64 },
    /// No still moment: the moment the arm moved least, `at_s` after the
    /// period began, `turning_deg_s` the joint's rate plus the faster
    /// board's there, on average. The zero is that pose, not an anatomical
    /// one.
    Functional { at_s: f64, turning_deg_s: f64 },
}

impl ReferencePose {
    /// When it was taken, s from the period's beginning.
    pub fn at_s(&self) -> f64 {
        match *self {
            ReferencePose::Start => 0.0,
            ReferencePose::LaterStill { at_s } | ReferencePose::Functional { at_s, .. } => at_s,
        }
    }
}

/// What a live relative calibration does when the arm moved during the
/// period asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum IfMoving {
    /// Refuse, saying so: the therapist repeats it (the thesis' protocol).
    #[default]
    Refuse,
    /// Wait for the first still [`LATER_REFERENCE_S`] (at most
    /// [`WAIT_FOR_STILL_S`]) and take that pose: a patient who settles
    /// after a moment needs no second try.
    Wait,
    /// Take the moment the arm moved least as a functional zero: for an arm
    /// that is never still (a tremor, spasticity).
    Functional,
}

/// How long a live relative calibration waits for a still moment, s.
pub const WAIT_FOR_STILL_S: f64 = 60.0;

/// The first stretch of `seconds` in which both boards are still enough
/// for a reference pose (see [`check_still`]), ending before the last pair.
pub fn first_still(pairs: &[(BoardSample, BoardSample)], seconds: f64) -> Option<&[(BoardSample, BoardSample)]> {
    let mut start = 0;
    while start < pairs.len() {
        let t_start = pairs[start].1.t;
        let end = start + pairs[start..].partition_point(|p| p.1.t < t_start + seconds);
        if end >= pairs.len() {
            return None;
        }
        let window = &pairs[start..end];
        if window.len() >= 2 && check_still(window).is_ok() {
            return Some(window);
        }
        // Step a quarter of the window.
        start += pairs[start..].partition_point(|p| p.1.t < t_start + seconds / 4.0).max(1);
    }
    None
}

/// The last [`LATER_REFERENCE_S`] of `pairs`, if both boards were still
/// enough throughout it for a reference pose.
pub fn still_at_end(pairs: &[(BoardSample, BoardSample)]) -> Option<&[(BoardSample, BoardSample)]> {
    let last = pairs.last()?.1.t;
    if last - pairs.first()?.1.t < LATER_REFERENCE_S * 0.95 {
        return None;
    }
    let window = &pairs[pairs.partition_point(|p| p.1.t <= last - LATER_REFERENCE_S)..];
    (window.len() >= 2 && check_still(window).is_ok()).then_some(window)
}

/// The still part of a reference period that [`check_still`] accepts:
/// its first stretch without a movement in it. The tenth of the samples
/// allowed to move is for a tremor's spikes; a movement that fits in it
/// (a quick one begun before the period ended, a pose changed within it)
/// would otherwise be averaged into the zero: a simulated session that
/// moved 30° 0.6 s before the 8 s asked for ended had its zero 5.6° off,
/// trusted. A sample is in a movement where at least half the samples
/// in the 0.1 s around it move; the first stretch lasting
/// [`LATER_REFERENCE_S`] (or half the period, if shorter) is the pose,
/// else the longest one.
pub fn still_part(pairs: &[(BoardSample, BoardSample)]) -> Result<&[(BoardSample, BoardSample)], String> {
    check_still(pairs)?;
    // Running counts of the samples moving, for the share around each.
    let mut sum = vec![0usize; pairs.len() + 1];
    for (i, p) in pairs.iter().enumerate() {
        sum[i + 1] = sum[i] + usize::from(super::moves(p));
    }
    let t = |i: usize| pairs[i].1.t;
    let in_movement = |i: usize| {
        let a = pairs.partition_point(|p| p.1.t < t(i) - MOVEMENT_S / 2.0);
        let b = pairs.partition_point(|p| p.1.t <= t(i) + MOVEMENT_S / 2.0);
        2 * (sum[b] - sum[a]) >= b - a
    };
    let span = t(pairs.len() - 1) - t(0);
    let enough = LATER_REFERENCE_S.min(span / 2.0);
    let (mut best, mut start) = ((0, 0), None::<usize>);
    for i in 0..=pairs.len() {
        let still = i < pairs.len() && !in_movement(i);
        match (still, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if t(i - 1) - t(s) >= enough {
                    return Ok(&pairs[s..i]);
                }
                if i - s > best.1 - best.0 {
                    best = (s, i);
                }
                start = None;
            }
            _ => {}
        }
    }
    // At most a tenth moves, so some stretch is left.
    Ok(&pairs[best.0..best.1.max(best.0 + 1)])
}

/// The span around a sample whose share moving says whether it is in a
/// movement ([`still_part`]), s: a tremor's spike is shorter, a movement
/// longer.
const MOVEMENT_S: f64 = 0.1;

/// The stretch of `seconds` in which the arm moves least, the first
/// `settle_s` left out (a recording's start: each board's filter settles
/// there from whatever pose it began in). Least is the joint's own rate (a
/// pose taken while the joint turns is blurred by as much) plus the faster
/// board's (a board's filter tilts while it accelerates). On the real
/// hinge recordings cut to be never still (`joints hinge-moving`, 48 cuts)
/// the joint's rate alone, the sum, and the sum with the boards' rate
/// twice gave trusted RMSE 1.69 / 1.61 / 1.64° (worst 3.5 / 3.3 / 3.3°):
/// the sum, for the reason above, not for the figure. Returns the window
/// and that rate, rad/s.
pub fn quietest(
    pairs: &[(BoardSample, BoardSample)],
    seconds: f64,
    settle_s: f64,
) -> Option<(&[(BoardSample, BoardSample)], f64)> {
    let t0 = pairs.first()?.1.t;
    let skip = pairs.partition_point(|p| p.1.t < t0 + settle_s);
    let rest = &pairs[skip..];
    let pairs = if rest.last().is_some_and(|l| l.1.t - rest[0].1.t >= seconds) { rest } else { pairs };
    // The joint's rate (the forearm's less the upper arm's, in the
    // forearm's frame) plus the faster board's.
    let rate = |(u, f): &(BoardSample, BoardSample)| {
        (f.gyro - (f.q.inverse() * u.q) * u.gyro).norm() + u.gyro.norm().max(f.gyro.norm())
    };
    let mut best: Option<(usize, usize, f64)> = None;
    let (mut sum, mut end) = (0.0, 0);
    for start in 0..pairs.len() {
        // A sliding window: add what enters, below subtract what leaves.
        while end < pairs.len() && pairs[end].1.t < pairs[start].1.t + seconds {
            sum += rate(&pairs[end]);
            end += 1;
        }
        if end >= pairs.len() && pairs[end - 1].1.t - pairs[start].1.t < seconds * 0.9 {
            break;
        }
        let turning = sum / (end - start) as f64;
        if best.is_none_or(|b| turning < b.2) {
            best = Some((start, end, turning));
        }
        sum -= rate(&pairs[start]);
    }
    best.filter(|b| b.1 - b.0 >= 2).map(|(a, b, turning)| (&pairs[a..b], turning))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{Q, V};

    fn pair(t: f64, rate: f64) -> (BoardSample, BoardSample) {
        let s = |gyro: V| BoardSample { t, q: Q::identity(), gyro, accel: V::new(0.0, 0.0, 9.81) };
        (s(V::zeros()), s(V::new(0.0, 0.0, rate)))
    }

    /// 100 Hz pairs, the forearm turning at `rate(t)` rad/s.
    fn pairs(seconds: f64, rate: impl Fn(f64) -> f64) -> Vec<(BoardSample, BoardSample)> {
        (0..(seconds * 100.0) as usize).map(|k| k as f64 / 100.0).map(|t| pair(t, rate(t))).collect()
    }

    #[test]
    fn a_still_end_is_found_only_once_it_has_lasted() {
        // Moving for 3 s, then still.
        let moving_then_still = |t: f64| if t < 3.0 { 1.0 } else { 0.0 };
        assert!(still_at_end(&pairs(3.5, moving_then_still)).is_none(), "half a second of stillness");
        let p = pairs(4.2, moving_then_still);
        let w = still_at_end(&p).expect("1.2 s of stillness");
        assert!(w[0].1.t >= 3.0 && (w.last().unwrap().1.t - w[0].1.t - LATER_REFERENCE_S).abs() < 0.02);
        assert!(still_at_end(&pairs(10.0, |_| 1.0)).is_none(), "never still");
        assert!(still_at_end(&[]).is_none());
    }

    /// 100 Hz pairs, the forearm turning about z at `rate(t)` rad/s from
    /// 0 (its orientation integrated), the upper arm still.
    fn turning(seconds: f64, rate: impl Fn(f64) -> f64) -> Vec<(BoardSample, BoardSample)> {
        let mut angle = 0.0;
        (0..(seconds * 100.0) as usize)
            .map(|k| {
                let t = k as f64 / 100.0;
                let mut p = pair(t, rate(t));
                p.1.q = Q::from_axis_angle(&V::z_axis(), angle);
                angle += p.1.gyro.z / 100.0;
                p
            })
            .collect()
    }

    #[test]
    fn the_reference_pose_is_the_still_part_of_the_period() {
        let span = |w: &[(BoardSample, BoardSample)]| (w[0].1.t, w.last().unwrap().1.t);
        // Still, then a movement in the last 0.6 s of 8 (7.5 % of the
        // samples: the period passes), then still in the new pose.
        let p = pairs(8.0, |t| if (7.2..7.7).contains(&t) { 1.2 } else { 0.0 });
        assert!(check_still(&p).is_ok());
        let (from, to) = span(still_part(&p).unwrap());
        assert!(from == 0.0 && (7.1..7.2).contains(&to), "{from}–{to}");
        // A movement at the start: the stretch after it.
        let p = pairs(8.0, |t| if t < 0.5 { 1.0 } else { 0.0 });
        let (from, to) = span(still_part(&p).unwrap());
        assert!((0.5..0.6).contains(&from) && to > 7.9, "{from}–{to}");
        // A short first stretch, a long second one: the first if it lasts a
        // second, else the longest.
        let p = pairs(8.0, |t| if (0.7..1.2).contains(&t) { 1.0 } else { 0.0 });
        let (from, _) = span(still_part(&p).unwrap());
        assert!((1.2..1.3).contains(&from), "{from}");
        let p = pairs(8.0, |t| if (1.5..2.0).contains(&t) { 1.0 } else { 0.0 });
        let (from, to) = span(still_part(&p).unwrap());
        assert!(from == 0.0 && (1.4..1.5).contains(&to), "{from}–{to}");
        // A tremor's spikes (one sample in 20 moving) are not a movement.
        let p = pairs(8.0, |t| if (t * 100.0).round() as i64 % 20 == 0 { 1.0 } else { 0.0 });
        assert_eq!(still_part(&p).unwrap().len(), p.len());
        // More than a tenth moving is refused, as before.
        assert!(still_part(&pairs(8.0, |t| if t > 7.0 { 1.0 } else { 0.0 })).is_err());
    }

    #[test]
    fn a_movement_within_the_period_is_not_averaged_into_the_zero() {
        use crate::pipeline::JointMethod;
        // Still at 0° for 7.2 s, 34° in 0.5 s, still there for 0.3 s: the
        // mean pose of all 8 s is 2.3° from the pose held.
        let p = turning(8.0, |t| if (7.2..7.7).contains(&t) { 1.2 } else { 0.0 });
        let mut m = crate::pipeline::flexion::Flexion::default();
        m.set_reference(&p).unwrap();
        let (u, mut f) = p[0];
        for k in 0..50 {
            let t = 8.0 + k as f64 / 100.0;
            f.q = Q::identity();
            let j = m.update(&BoardSample { t, ..u }, &BoardSample { t, ..f });
            assert!(j.angle_deg.abs() < 0.3, "at the pose held the angle is {:.2}°", j.angle_deg);
        }
    }

    #[test]
    fn the_quietest_moment_is_where_the_joint_turns_least() {
        // Fast, then slow around 2 s, then fast again.
        let p = pairs(4.0, |t: f64| 0.2 + (t - 2.0).abs());
        let (w, turning) = quietest(&p, FUNCTIONAL_REFERENCE_S, 0.0).unwrap();
        let mid = (w[0].1.t + w.last().unwrap().1.t) / 2.0;
        assert!((mid - 2.0).abs() < 0.05, "{mid}");
        // The joint's rate plus the faster board's: twice the forearm's,
        // 0.2 + 1/16 rad/s on average over the window.
        assert!(turning > 0.45 && turning < 0.6, "{turning}");
        // Left out while the filters settle.
        let (w, _) = quietest(&p, FUNCTIONAL_REFERENCE_S, 2.5).unwrap();
        assert!(w[0].1.t >= 2.5, "{}", w[0].1.t);
    }
}
