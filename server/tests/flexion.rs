//! The `flexion` method on synthetic hinges with known axes: the boards
//! strapped on at arbitrary rotations, their headings apart and drifting,
//! the axis horizontal or vertical, with and without pronation and a
//! carrying angle. Truth is the hinge angle of the generator.

use gonio::pipeline::flexion::Flexion;
use gonio::pipeline::{joint_flags, BoardSample, JointMethod, Q, V};

fn rot(axis: V, deg: f64) -> Q {
    Q::from_scaled_axis(axis.normalize() * deg.to_radians())
}

struct Hinge {
    /// Flexion axis in the earth frame (upper arm at rest).
    axis: V,
    /// Board mountings, sensor → segment.
    mount_upper: Q,
    mount_forearm: Q,
    carrying_deg: f64,
    /// Pronation of the forearm board's skin per degree of flexion.
    pronation_per_deg: f64,
    /// Relative heading of the forearm board's filter: offset and drift.
    heading_offset_deg: f64,
    heading_drift_dps: f64,
    /// Residual gyroscope bias of the forearm board, °/s (sensor frame).
    gyro_bias_dps: V,
    /// Amplitude of the upper arm's own rotation, degrees: it is what
    /// makes the boards' relative heading observable.
    shoulder_deg: f64,
    /// At this time the forearm board restarts after a gap: its heading
    /// jumps by this much, and the method is told the heading is uncertain.
    restart: Option<(f64, f64)>,
}

impl Hinge {
    fn flexion(t: f64) -> f64 {
        // 10 s still, then flexion cycles of 5 s up to 110°, 3 s rests every 4.
        if t < 10.0 {
            return 0.0;
        }
        let s = t - 10.0;
        let cycle = s % 23.0;
        if cycle > 20.0 {
            return 0.0;
        }
        55.0 * (1.0 - (cycle * std::f64::consts::TAU / 5.0).cos())
    }

    /// (true orientations, filter orientations) at t.
    fn pose(&self, t: f64) -> (Q, Q, Q, Q) {
        let theta = Self::flexion(t);
        // The upper arm moves a little once the movements start.
        let wobble = rot(V::new(1.0, 0.4, 0.2), self.shoulder_deg * (t - 10.0).clamp(0.0, 2.0) / 2.0 * (t * 0.7).sin());
        let upper_seg = wobble;
        // Carrying angle: the forearm's long axis is tilted off the
        // hinge's perpendicular; pronation turns the skin about it.
        let long = rot(self.axis.cross(&V::z()).try_normalize(1e-9).unwrap_or(V::x()), self.carrying_deg) * V::z();
        let forearm_seg = upper_seg * rot(self.axis, theta) * rot(long, self.pronation_per_deg * theta);
        let qu = upper_seg * self.mount_upper;
        let qf = forearm_seg * self.mount_forearm;
        let jump = self.restart.filter(|r| t >= r.0).map_or(0.0, |r| r.1);
        let heading = rot(V::z(), self.heading_offset_deg + self.heading_drift_dps * t + jump);
        (qu, qf, qu, heading * qf)
    }

    /// What the two boards report at t: their filters' orientations, the
    /// gyroscopes (with the forearm's bias), gravity.
    fn samples(&self, t: f64) -> (BoardSample, BoardSample) {
        let (qu0, qf0, qu, qf) = self.pose(t);
        let (qu1, qf1, _, _) = self.pose(t + 1e-4);
        let wu = (qu0.inverse() * qu1).scaled_axis() / 1e-4;
        let wf = (qf0.inverse() * qf1).scaled_axis() / 1e-4 + self.gyro_bias_dps.map(f64::to_radians);
        let g = V::new(0.0, 0.0, 9.81);
        (
            BoardSample { t, q: qu, gyro: wu, accel: qu0.inverse() * g },
            BoardSample { t, q: qf, gyro: wf, accel: qf0.inverse() * g },
        )
    }

    fn run(&self, seconds: f64) -> (Vec<(f64, f64, u8)>, Flexion) {
        let dt = 1.0 / 104.0;
        let mut m = Flexion::default();
        let mut out = Vec::new();
        let mut reference = Vec::new();
        let mut t = 0.0;
        while t < seconds {
            let (u, f) = self.samples(t);
            if t < 8.0 {
                reference.push((u, f));
            } else if reference.len() > 1 {
                m.set_reference(&reference).unwrap();
                reference.clear();
            }
            if self.restart.is_some_and(|r| t >= r.0 && t - dt < r.0) {
                m.heading_uncertain();
            }
            let j = m.update(&u, &f);
            out.push((t, j.angle_deg - Self::flexion(t), j.flags));
            t += dt;
        }
        (out, m)
    }
}

impl Hinge {
    /// As offline re-processing does with a reference found later on: the
    /// reference pose is the pairs of `window` (s), set before the stream
    /// begins (a functional one: the upper arm never rests), and then every
    /// sample from the start.
    fn run_referenced_at(&self, seconds: f64, window: std::ops::Range<f64>) -> Vec<(f64, f64, u8)> {
        let dt = 1.0 / 104.0;
        let mut pairs = Vec::new();
        let mut t = 0.0;
        while t < seconds {
            pairs.push(self.samples(t));
            t += dt;
        }
        let mut m = Flexion::default();
        let reference: Vec<_> = pairs.iter().copied().filter(|p| window.contains(&p.0.t)).collect();
        // The upper arm wobbles all along: a moving reference, the joint
        // itself at rest in it.
        m.set_moving_reference(&reference).unwrap();
        pairs.iter().map(|(u, f)| (u.t, m.update(u, f).angle_deg - Self::flexion(u.t), 0)).collect()
    }
}

fn default_hinge() -> Hinge {
    Hinge {
        axis: V::new(0.0, -1.0, 0.0),
        mount_upper: rot(V::new(0.3, -1.0, 0.5), 130.0),
        mount_forearm: rot(V::new(-0.7, 0.2, 1.0), 75.0),
        carrying_deg: 0.0,
        pronation_per_deg: 0.0,
        heading_offset_deg: 70.0,
        heading_drift_dps: 0.0,
        gyro_bias_dps: V::zeros(),
        shoulder_deg: 10.0,
        restart: None,
    }
}

/// RMS and worst error over trusted samples after `after_s`; the share of
/// samples after that still untrusted.
fn errors(out: &[(f64, f64, u8)], after_s: f64) -> (f64, f64, f64) {
    let late: Vec<_> = out.iter().filter(|s| s.0 >= after_s).collect();
    let trusted: Vec<f64> = late.iter().filter(|s| s.2 & joint_flags::UNTRUSTED == 0).map(|s| s.1).collect();
    let rms = (trusted.iter().map(|e| e * e).sum::<f64>() / trusted.len().max(1) as f64).sqrt();
    let worst = trusted.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    (rms, worst, 1.0 - trusted.len() as f64 / late.len() as f64)
}

#[test]
fn pure_flexion_from_arbitrary_mountings_and_headings() {
    let (out, m) = default_hinge().run(90.0);
    let (rms, worst, untrusted) = errors(&out, 40.0);
    assert!(rms < 0.3 && worst < 1.0, "rms {rms:.3}° worst {worst:.3}°");
    assert_eq!(untrusted, 0.0);
    // Converges within the first few cycles of movement.
    let converged = m.converged_after_s.expect("converged");
    assert!(converged < 15.0, "{converged} s of movement");
    // Before that, the values are flagged, not passed off as good.
    assert!(out.iter().take_while(|s| s.0 < 10.5).all(|s| s.2 & joint_flags::UNTRUSTED != 0));
}

#[test]
fn trusted_within_a_second_of_movement_with_pronation() {
    // The upper arm still, the skin turning 1° per 10° of flexion.
    let (out, _) = Hinge { shoulder_deg: 0.0, pronation_per_deg: 0.1, ..default_hinge() }.run(40.0);
    let first = out.iter().find(|s| s.2 & joint_flags::UNTRUSTED == 0).expect("trusted at some point");
    assert!(first.0 < 11.2, "first trusted at {:.2} s (movement from 10 s)", first.0);
    let (rms, worst, _) = errors(&out, 0.0);
    assert!(rms < 1.0 && worst < 2.5, "rms {rms:.3}° worst {worst:.3}° from the first trusted value");
}

#[test]
fn a_still_upper_arm_needs_no_heading() {
    // With the upper arm still the relative heading is unobservable, and
    // it does not matter: every heading gives the same flexion.
    let (out, _) = Hinge { shoulder_deg: 0.0, ..default_hinge() }.run(90.0);
    let (rms, worst, _) = errors(&out, 40.0);
    assert!(rms < 0.3 && worst < 1.0, "rms {rms:.3}° worst {worst:.3}°");
}

/// What the method cannot do: with the upper arm almost still, the
/// relative heading is barely observable; the heading error ε it is left
/// with turns the upper arm's small rotations φ into flexion error ~ε·φ.
#[test]
fn a_barely_moving_upper_arm_leaks_its_rotation_by_the_heading_error() {
    let (out, m) = Hinge { shoulder_deg: 2.0, ..default_hinge() }.run(90.0);
    let (rms, _, _) = errors(&out, 40.0);
    let heading = m.status()["heading_deg"].as_f64().unwrap();
    let eps = (heading + 70.0).to_radians().abs();
    // φ = 2° at most: the error stays below ε·φ.
    assert!(rms < eps * 2.0 + 0.3, "rms {rms:.3}° with a heading error of {:.1}°", eps.to_degrees());
}

#[test]
fn flexion_with_pronation_and_a_carrying_angle() {
    // 15° of skin pronation over the 110° flexion, 10° carrying angle: the
    // pronation leaks into flexion by about sin(10°)·15° at worst.
    let h = Hinge { carrying_deg: 10.0, pronation_per_deg: 15.0 / 110.0, ..default_hinge() };
    let (out, _) = h.run(90.0);
    let (rms, worst, untrusted) = errors(&out, 40.0);
    assert!(rms < 1.5 && worst < 3.0, "rms {rms:.3}° worst {worst:.3}°");
    assert_eq!(untrusted, 0.0);
}

#[test]
fn vertical_axis_with_heading_drift_and_gyro_bias() {
    // Arm abducted 90°: the flexion axis is vertical, heading is
    // unobservable from the hinge, and the forearm filter drifts 0.05 °/s.
    // The gyroscope path (bias learned at rest) carries the angle. (The
    // drift is learned over several still periods, not from the first: one
    // period can be a slow real turn — so 0.65° here where taking the first
    // at its word gave 0.5°, and 12° on a simulated session where it was a
    // turn.)
    let h =
        Hinge { axis: V::z(), heading_drift_dps: 0.05, gyro_bias_dps: V::new(0.02, -0.03, 0.01), ..default_hinge() };
    let (out, _) = h.run(120.0);
    let (rms, worst, _) = errors(&out, 40.0);
    assert!(rms < 0.75 && worst < 1.5, "rms {rms:.3}° worst {worst:.3}°");
}

/// A reference pose from later in a recording (offline: a later still
/// moment, or a functional one as here), the axis vertical and the forearm
/// filter's heading drifting: the pose is measured with the heading
/// correction as it stands when the stream reaches it, not as it stood at
/// the start (mean error after it 0.86°, RMS 0.99° as measured; with the
/// start's correction −2.45° and 2.50°).
#[test]
fn a_reference_from_later_on_takes_the_heading_of_its_own_time() {
    let h = Hinge { axis: V::z(), heading_drift_dps: 0.1, ..default_hinge() };
    // The rest after the second set of four cycles: 53–56 s.
    let out = h.run_referenced_at(120.0, 53.5..55.5);
    let late: Vec<f64> = out.iter().filter(|s| s.0 >= 60.0).map(|s| s.1).collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    let rms = (late.iter().map(|e| e * e).sum::<f64>() / late.len() as f64).sqrt();
    eprintln!("mean {mean:.2}°, rms {rms:.2}°");
    assert!(mean.abs() < 1.5 && rms < 1.5, "error after the reference: mean {mean:.2}°, rms {rms:.2}°");
}

#[test]
fn heading_drift_with_the_axis_horizontal_does_not_reach_flexion() {
    let h = Hinge { heading_drift_dps: 0.1, ..default_hinge() };
    let (out, _) = h.run(120.0);
    let (rms, _, _) = errors(&out, 40.0);
    assert!(rms < 0.5, "rms {rms:.3}°");
}

#[test]
fn the_state_restores_exactly() {
    let h = default_hinge();
    let (_, m) = h.run(50.0);
    let state = m.state();
    let mut again = Flexion::default();
    again.restore(&state).unwrap();
    assert_eq!(again.state(), state);
}

#[test]
fn a_board_restart_with_an_unknown_heading_is_relearned() {
    // At 60 s the forearm board restarts mid-movement and its heading
    // jumps by 40°: the method says so, and is right again afterwards.
    let (out, m) = Hinge { restart: Some((60.0, 40.0)), ..default_hinge() }.run(150.0);
    assert!(
        out.iter().any(|s| s.0 > 60.0 && s.0 < 62.0 && s.2 & joint_flags::UNTRUSTED != 0),
        "flagged after the restart"
    );
    let (rms, worst, untrusted) = errors(&out, 110.0);
    assert!(rms < 1.0 && worst < 3.0, "rms {rms:.3}° worst {worst:.3}° after re-learning");
    assert_eq!(untrusted, 0.0, "trusted again");
    assert!(m.converged_after_s.is_some());
}

#[test]
fn after_a_restart_no_trusted_value_is_far_off_whatever_the_phase_and_heading() {
    // A restart at any phase of the movement, with headings lost by any
    // amount: what is trusted after it is within a few degrees, or not
    // trusted (a browser test met a re-converged angle 180° off, trusted).
    let mut worst_seen: (f64, f64, f64) = (0.0, 0.0, 0.0);
    // Every 2 s over a whole 23 s cycle of the movement (a debug build runs
    // these 48 minutes of simulated movement in about two minutes).
    for k in 0..12 {
        for jump in [40.0, 120.0, 180.0, -150.0] {
            let at = 56.0 + 2.0 * f64::from(k);
            let (out, _) = Hinge { restart: Some((at, jump)), ..default_hinge() }.run(at + 60.0);
            let worst = out
                .iter()
                .filter(|s| s.0 > at && s.2 & joint_flags::UNTRUSTED == 0)
                .fold(0.0f64, |a, s| a.max(super_wrap(s.1).abs()));
            // Trusted again: the last 10 s of the minute after it.
            let late: Vec<_> = out.iter().filter(|s| s.0 > at + 50.0).collect();
            let untrusted =
                late.iter().filter(|s| s.2 & joint_flags::UNTRUSTED != 0).count() as f64 / late.len() as f64;
            let first =
                out.iter().find(|s| s.0 > at && s.2 & joint_flags::UNTRUSTED == 0).map_or(f64::NAN, |s| s.0 - at);
            if std::env::var("SHOW").is_ok() {
                eprintln!(
                    "restart at {at} s, heading {jump}°: trusted again after {first:.1} s, worst trusted {worst:.1}°"
                );
            }
            assert!(
                untrusted < 0.05,
                "still {:.0} % untrusted 50–60 s after a restart at {at} s, heading {jump}°",
                100.0 * untrusted
            );
            if worst > worst_seen.0 {
                worst_seen = (worst, at, jump);
            }
        }
    }
    // Before the check of a restart's fit against the carried angle
    // (`flexion::rejoin`): 30 of 96 such cases (every second) were trusted
    // 4–25° off.
    assert!(
        worst_seen.0 < 3.0,
        "trusted {:.1}° off after a restart at {} s with the heading {}° off",
        worst_seen.0,
        worst_seen.1,
        worst_seen.2
    );
}

fn super_wrap(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}
