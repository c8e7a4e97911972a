//! The simulator's motion model against its own kinematics, and the
//! cohort's determinism.

use gonio::sim::arm::{Arm, Mounting, Placement, Plane, Scenario, Segment, Subject, Q, V};
use gonio::sim::record::{record, HostSetup};

fn arm(scenario: Scenario, seed: u64) -> Arm {
    Arm::new(scenario, Subject::generate(seed))
}

/// Integrating the model's gyroscope gives back its orientation, and
/// integrating its specific force twice gives back its position.
#[test]
fn gyro_and_accelerometer_agree_with_the_kinematics() {
    for (placement, incl, plane, mounting) in [
        (Placement::P1, 0.0, Plane::Sagittal, Mounting::Protocol),
        (Placement::P2, 90.0, Plane::Frontal, Mounting::Free),
    ] {
        let a = arm(Scenario { placement, inclination_deg: incl, plane, mounting, ..Scenario::default() }, 3);
        // A window with the fast block's movement in it.
        let (t0, t1) = (a.blocks[2].start_s - 0.5, a.blocks[2].start_s + 4.0);
        for seg in [Segment::Upper, Segment::Forearm] {
            let pick = |t: f64| {
                let p = a.pose(t);
                match seg {
                    Segment::Upper => (p.upper_sensor, p.upper_pos),
                    Segment::Forearm => (p.forearm_sensor, p.forearm_pos),
                }
            };
            let dt = 1e-3;
            let (mut q, mut p) = pick(t0);
            let h = 1e-3;
            let mut v = (pick(t0 + h).1 - pick(t0 - h).1) / (2.0 * h);
            let mut t = t0;
            let (mut worst_q, mut worst_p) = (0.0f64, 0.0f64);
            while t < t1 {
                // Midpoint rule for both.
                let (w, f) = a.kinematics(seg, t + dt / 2.0);
                let q_mid = q * Q::from_scaled_axis(w * dt / 2.0);
                q *= Q::from_scaled_axis(w * dt);
                let acc = q_mid * f - V::new(0.0, 0.0, 9.806_65);
                p += v * dt + acc * (dt * dt / 2.0);
                v += acc * dt;
                t += dt;
                let (q_true, p_true) = pick(t);
                worst_q = worst_q.max(q.angle_to(&q_true).to_degrees());
                worst_p = worst_p.max((p - p_true).norm());
            }
            assert!(worst_q < 0.01, "{placement:?} {seg:?}: orientation off by {worst_q}°");
            assert!(worst_p < 1e-4, "{placement:?} {seg:?}: position off by {worst_p} m");
        }
    }
}

#[test]
fn the_protocol_timeline() {
    let a = arm(Scenario::default(), 1);
    assert_eq!(a.reps.len(), 30);
    assert_eq!(a.blocks.len(), 3);
    assert!((a.blocks[0].start_s - 10.0).abs() < 1e-9, "10 s rest first");
    for w in a.blocks.windows(2) {
        assert!((w[1].start_s - w[0].end_s - 5.0).abs() < 1e-9, "5 s rest after a block");
    }
    // Mean |θ̇| per block matches the requested speed (±5 %: subject speed
    // factor and per-repetition jitter).
    for b in &a.blocks {
        let n = 20_000;
        let dt = (b.end_s - b.start_s) / n as f64;
        let mut sum = 0.0;
        for i in 0..n {
            let t = b.start_s + i as f64 * dt;
            sum += (a.flexion(t + dt).0 - a.flexion(t).0).abs();
        }
        let mean = sum / (b.end_s - b.start_s);
        assert!((mean / b.velocity_dps - 1.0).abs() < 0.06, "{mean} vs {}", b.velocity_dps);
    }
}

#[test]
fn a_seven_subject_cohort_is_deterministic() {
    let cohort = |base: u64| (0..7).map(|k| Subject::generate(base + k)).collect::<Vec<_>>();
    assert_eq!(cohort(100), cohort(100));
    let c = cohort(100);
    for i in 0..7 {
        for j in i + 1..7 {
            assert_ne!(c[i], c[j], "subjects {i} and {j} are the same person");
        }
    }
    for s in &c {
        assert!((5.0..=15.0).contains(&s.carrying_deg));
    }
    // Whole recordings too, down to the last sample.
    let setup = HostSetup::default;
    let short = Scenario { reps: 2, velocities_dps: vec![104.0], ..Scenario::default() };
    let a = record(7, short.clone(), setup()).unwrap();
    let b = record(7, short.clone(), setup()).unwrap();
    assert_eq!(a.upper, b.upper);
    assert_eq!(a.forearm, b.forearm);
    assert_eq!(a.encoder, b.encoder);
    let c = record(8, short, setup()).unwrap();
    assert_ne!(a.forearm, c.forearm);
}

#[test]
fn a_recording_has_the_figures_it_claims() {
    let rec = record(2, Scenario { reps: 3, ..Scenario::default() }, HostSetup::default()).unwrap();
    let m = &rec.meta;
    // Each board at 104 Hz off by its own FREQ_FINE (≤ 1.5 %).
    for b in [&m.upper, &m.forearm] {
        let expect = 104.0 * (1.0 + 0.0015 * f64::from(b.errors.freq_fine));
        assert!((b.rate_hz / expect - 1.0).abs() < 1e-3, "{} vs {expect}", b.rate_hz);
        assert_eq!(b.incomplete_samples, 0);
        // The calibration removed the zero-rate level.
        for i in 0..3 {
            assert!((f64::from(b.gyro_bias_rad_s[i]).to_degrees() - b.errors.gyro_bias_dps[i]).abs() < 0.05);
        }
    }
    assert!((m.encoder_rate_hz - 200.0).abs() < 0.1);
    // One host time base: both boards' timelines end together.
    let end = |r: &[gonio::sim::record::ImuRow]| r.last().unwrap().t;
    assert!((end(&rec.upper) - end(&rec.forearm)).abs() < 0.05);
    // The encoder follows the true flexion (relative to Start) within its
    // 12-bit resolution, strap gain and clock offset.
    let mut worst = 0.0f64;
    for &(t, a) in rec.encoder.iter().step_by(50) {
        let i = rec.truth.partition_point(|r| r.t < t).min(rec.truth.len() - 1);
        worst = worst.max((a - rec.truth[i].flexion_rel_deg).abs());
    }
    assert!(worst < 3.0, "encoder off by {worst}°");
    for b in &m.blocks {
        assert!((b.forearm_gyro_norm_mean_dps / b.velocity_target_dps - 1.0).abs() < 0.1, "{b:?}");
    }
}
