//! The orientation filters: behaviour every one of them must have, and the
//! particular behaviour of each paper.

use gonio_firmware::fusion::{status, Algorithm, AnyFilter, Complementary, Gonio, Madgwick, OrientationFilter};
use gonio_firmware::math::{norm, sub, Quat, Vec3};

const G: f32 = 9.806_65;
const DT: f32 = 0.01;

fn filters() -> Vec<AnyFilter> {
    Algorithm::ALL.into_iter().map(|a| AnyFilter::new(a, [0.0; 4])).collect()
}

/// Angle between the estimated and the true gravity direction, degrees.
fn inclination_error_deg(q: Quat, accel_dir: Vec3) -> f32 {
    let up = q.rotate(accel_dir);
    up[2].clamp(-1.0, 1.0).acos().to_degrees()
}

/// Rotation angle between two orientations, ignoring heading, degrees.
fn angle_deg(a: Quat, b: Quat) -> f32 {
    a.conj().mul(b).angle().to_degrees()
}

#[test]
fn initialises_from_the_first_accelerometer_reading() {
    // Tilted 30° about x and 20° about y, still.
    let tilt = Quat::from_axis_angle([1.0, 0.0, 0.0], 30f32.to_radians())
        .mul(Quat::from_axis_angle([0.0, 1.0, 0.0], 20f32.to_radians()));
    let a = tilt.rotate_inv([0.0, 0.0, G]);
    for mut f in filters() {
        f.update([0.0; 3], a, DT);
        let e = inclination_error_deg(f.quaternion(), [a[0] / G, a[1] / G, a[2] / G]);
        assert!(e < 0.01, "{:?}: {e}° after one sample", f.algorithm());
        for _ in 0..1000 {
            f.update([0.0; 3], a, DT);
        }
        let e = inclination_error_deg(f.quaternion(), [a[0] / G, a[1] / G, a[2] / G]);
        assert!(e < 0.05, "{:?}: {e}° after 10 s still", f.algorithm());
    }
}

/// Spins at a constant rate about an axis, with the accelerometer
/// consistent with the true orientation; compares with the analytic
/// quaternion q(t) = q0 ⊗ exp(ω t / 2).
fn spin(axis: Vec3, rate: f32, seconds: f32) -> Vec<(Algorithm, f32)> {
    let q0 = Quat::from_axis_angle([1.0, 0.0, 0.0], 0.3);
    let omega = [axis[0] * rate, axis[1] * rate, axis[2] * rate];
    let mut out = Vec::new();
    for mut f in filters() {
        let mut worst = 0.0f32;
        let n = (seconds / DT) as usize;
        for k in 0..=n {
            let t = k as f32 * DT;
            let truth = q0.mul(Quat::from_rotation_vector([omega[0] * t, omega[1] * t, omega[2] * t]));
            f.update(omega, truth.rotate_inv([0.0, 0.0, G]), DT);
            if k > 0 {
                worst = worst.max(angle_deg(f.quaternion(), truth));
            }
        }
        out.push((f.algorithm(), worst));
    }
    out
}

#[test]
fn constant_rate_rotations_match_the_analytic_quaternion() {
    // About the sensor's z axis (tilted 0.3 rad from vertical, so mostly a
    // heading change the accelerometer cannot see: integration must be
    // right) …
    for (a, worst) in spin([0.0, 0.0, 1.0], 1.0, 5.0) {
        assert!(worst < 1.0, "{a:?}: {worst}°");
    }
    // … and about a horizontal axis at 90 °/s, where gravity turns in the
    // sensor frame and every filter must follow it.
    for (a, worst) in spin([0.0, 1.0, 0.0], 90f32.to_radians(), 4.0) {
        assert!(worst < 1.0, "{a:?}: {worst}°");
    }
}

#[test]
fn zero_or_missing_accelerometer_integrates_gyro_and_says_so() {
    for mut f in filters() {
        f.update([0.0; 3], [0.0, 0.0, G], DT);
        let before = f.quaternion();
        let st = f.update([0.0, 0.0, 1.0], [0.0; 3], DT);
        assert_ne!(st & status::ACCEL_REJECTED, 0, "{:?}", f.algorithm());
        let q = f.quaternion();
        assert!(q.w.is_finite() && q.x.is_finite() && q.y.is_finite() && q.z.is_finite());
        // Heading moved by 1 rad/s · 10 ms.
        let turned = angle_deg(before, q);
        assert!((turned - 0.573).abs() < 0.01, "{:?}: {turned}", f.algorithm());
    }
}

#[test]
fn zero_negative_or_nan_dt_and_nan_gyro_hold_the_estimate() {
    for mut f in filters() {
        f.update([0.0; 3], [0.0, 0.0, G], DT);
        f.update([0.1, 0.0, 0.0], [0.0, 0.0, G], DT);
        let q = f.quaternion();
        for (g, dt) in
            [([0.1, 0.0, 0.0], 0.0), ([0.1, 0.0, 0.0], -0.01), ([0.1, 0.0, 0.0], f32::NAN), ([f32::NAN, 0.0, 0.0], DT)]
        {
            let st = f.update(g, [0.0, 0.0, G], dt);
            assert_ne!(st & status::HELD, 0, "{:?}", f.algorithm());
            assert_eq!(f.quaternion(), q, "{:?}", f.algorithm());
        }
        // Saturated / absurd accelerometer: finite output.
        f.update([0.0; 3], [39.2, 39.2, 39.2], DT);
        f.update([0.0; 3], [f32::INFINITY, 0.0, 0.0], DT);
        let q = f.quaternion();
        assert!((q.norm() - 1.0).abs() < 1e-5, "{:?} {q:?}", f.algorithm());
    }
}

#[test]
fn dt_jitter_and_dropped_samples_do_not_matter_much() {
    // A 45°/s rotation about x, sampled with ±30 % jitter and every 7th
    // sample lost, against the same rotation sampled regularly.
    for a in Algorithm::ALL {
        let mut regular = AnyFilter::new(a, [0.0; 4]);
        let mut jittery = AnyFilter::new(a, [0.0; 4]);
        let w = 45f32.to_radians();
        let truth = |t: f32| Quat::from_axis_angle([1.0, 0.0, 0.0], w * t);
        let (mut t, mut k, mut last) = (0.0f32, 0u32, 0.0f32);
        while t < 4.0 {
            regular.update([w, 0.0, 0.0], truth(t).rotate_inv([0.0, 0.0, G]), DT);
            let step = DT * (1.0 + 0.3 * ((k * 7919 % 13) as f32 / 6.0 - 1.0));
            if k % 7 != 3 {
                jittery.update([w, 0.0, 0.0], truth(t).rotate_inv([0.0, 0.0, G]), t - last);
                last = t;
            }
            t += step;
            k += 1;
        }
        let e = angle_deg(jittery.quaternion(), truth(last));
        assert!(e < 1.5, "{a:?}: {e}°");
    }
}

#[test]
fn renormalisation_keeps_unit_norm_over_a_long_run() {
    for mut f in filters() {
        for k in 0..100_000 {
            let t = k as f32 * DT;
            f.update([0.5 * t.sin(), 0.3, -0.2 * (0.5 * t).cos()], [0.5, -0.3, G], DT);
        }
        assert!((f.quaternion().norm() - 1.0).abs() < 1e-6, "{:?}", f.algorithm());
    }
}

#[test]
fn madgwick_corrects_at_the_rate_beta_sets() {
    // The paper: the accelerometer step moves q at |q̇| = β, i.e. the
    // orientation at 2β rad/s, whatever the error's size.
    let beta = 0.1;
    let mut f = Madgwick::new(beta);
    f.update([0.0; 3], [0.0, 0.0, G], DT);
    // Gravity suddenly appears along y: a 90° inclination error.
    let a = [0.0, G, 0.0];
    let dir = [0.0, 1.0, 0.0];
    let e0 = inclination_error_deg(f.quaternion(), dir);
    for _ in 0..100 {
        f.update([0.0; 3], a, DT);
    }
    let corrected = e0 - inclination_error_deg(f.quaternion(), dir);
    let expected = (2.0 * beta).to_degrees(); // per second
    assert!((corrected - expected).abs() < 0.05 * expected, "{corrected}° vs {expected}°");
}

#[test]
fn complementary_ramps_rejects_and_recovers() {
    let mut f = Complementary::new(0.5, 10.0, 3.0, 5.0);
    f.update([0.0; 3], [0.0, 0.0, G], DT);
    assert!(f.initialising());
    for _ in 0..290 {
        f.update([0.0; 3], [0.0, 0.0, G], DT);
    }
    assert!(f.initialising(), "ramp takes 3 s");
    for _ in 0..20 {
        f.update([0.0; 3], [0.0, 0.0, G], DT);
    }
    assert!(!f.initialising());
    // A 30° "acceleration" is rejected …
    let a = [G * 0.5, 0.0, G * 0.866];
    let st = f.update([0.0; 3], a, DT);
    assert_ne!(st & status::ACCEL_REJECTED, 0);
    // … until it has lasted the timeout: then the filter believes it.
    let mut recovered_at = None;
    for k in 0..1000 {
        if f.update([0.0; 3], a, DT) & status::ACCEL_REJECTED == 0 {
            recovered_at = Some(k as f32 * DT);
            break;
        }
    }
    let t = recovered_at.expect("recovers");
    assert!((t - 5.0).abs() < 0.1, "recovered after {t} s");
}

#[test]
fn ekf_uncertainty_decides_the_gain() {
    use gonio_firmware::fusion::Ekf;
    // Trusting the gyroscope more (smaller σ_g) corrects a disturbance more
    // slowly: the gain follows the noise ratio, as a Kalman filter must.
    let err_after = |gyro_noise: f32| {
        let mut f = Ekf::new(gyro_noise, 0.5, 100.0);
        for _ in 0..500 {
            f.update([0.0; 3], [0.0, 0.0, G], DT);
        }
        for _ in 0..100 {
            f.update([0.0; 3], [0.0, G * 0.2588, G * 0.9659], DT);
        }
        inclination_error_deg(f.quaternion(), [0.0, 0.2588, 0.9659])
    };
    let (fast, slow) = (err_after(0.3), err_after(0.03));
    assert!(fast < slow, "{fast} vs {slow}");
    assert!(fast < 12.0 && slow > 12.0, "{fast} {slow}");
}

#[test]
fn gonio_estimates_gyroscope_bias_at_rest_and_in_motion() {
    let bias = [0.02, -0.015, 0.01];
    // At rest: the bias is learned within seconds.
    let mut f = Gonio::new(Algorithm::Gonio.default_params());
    for _ in 0..1000 {
        f.update(bias, [0.0, 0.0, G], DT);
    }
    assert!(norm(sub(f.bias(), bias)) < 1e-3, "{:?}", f.bias());
    // In motion: tilting back and forth about x, the horizontal bias
    // components become observable and the estimate moves towards them.
    let mut f = Gonio::new(Algorithm::Gonio.default_params());
    let mut q = Quat::IDENTITY;
    for k in 0..60_000 {
        let t = k as f32 * DT;
        let w = [0.6 * (0.7 * t).cos(), 0.4 * (0.5 * t).sin(), 0.3 * (0.3 * t).cos()];
        q = q.mul(Quat::from_rotation_vector([w[0] * DT, w[1] * DT, w[2] * DT])).normalized();
        f.update([w[0] + bias[0], w[1] + bias[1], w[2] + bias[2]], q.rotate_inv([0.0, 0.0, G]), DT);
    }
    let err = norm(sub(f.bias(), bias));
    assert!(err < 0.3 * norm(bias), "bias {:?} vs {:?}", f.bias(), bias);
}

#[test]
fn gonio_does_not_take_a_slow_turn_at_rest_for_bias() {
    // A calibrated board (bias ~0), still for 10 s, then turning at 1 °/s —
    // a shoulder easing back, smooth enough to pass the rest detector —
    // about the vertical (which the accelerometer cannot see) and then
    // about a horizontal axis. Taken for bias, the first turns the heading
    // by as much for as long as the bias is kept.
    for axis in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]] {
        let mut f = Gonio::new(Algorithm::Gonio.default_params());
        let mut q = Quat::IDENTITY;
        let rate = 1f32.to_radians();
        for k in 0..4000 {
            let w = if k < 1000 { [0.0; 3] } else { axis.map(|a| a * rate) };
            q = q.mul(Quat::from_rotation_vector(w.map(|x| x * DT))).normalized();
            f.update(w, q.rotate_inv([0.0, 0.0, G]), DT);
        }
        let b = norm(f.bias()).to_degrees();
        assert!(b < 0.1, "{axis:?}: bias {b:.3} °/s");
        // And the 30° turn is in the orientation, heading included.
        let err = f.quaternion().conj().mul(q).angle().to_degrees();
        assert!(err < 1.0, "{axis:?}: {err:.2}° off");
    }
}

/// A board switched on (or replugged) while the arm swings: its first
/// accelerometer reading is gravity plus the swing's acceleration, and the
/// filter must not take the one for the other for long. A pendulum 0.3 m
/// long swinging ±40° at 0.5 Hz, switched on at the end of a swing (the
/// tangential acceleration leans the reading 12°); the inclination against
/// the truth 1.5 s and 10 s later. Gonio started its low-pass from that
/// one reading and leaned 7.8° after 1.5 s and up to 1.4° after 10 s; it
/// now averages its first τ, as VQF does (3.4° and 1.1°: a swing's
/// acceleration does not average out within less than one swing).
#[test]
fn gonio_switched_on_in_motion_finds_the_vertical_within_seconds() {
    let (r, amp, w) = (0.3f32, 40f32.to_radians(), core::f32::consts::PI);
    let mut f = Gonio::new(gonio_firmware::fusion::gonio::DEFAULT_PARAMS);
    let (mut at_1_5, mut worst_after_10) = (f32::NAN, 0.0f32);
    let start = 0.5; // s: the swing's end, θ = amp
    for k in 0..2000 {
        let t = start + k as f32 * DT;
        let (th, dth, ddth) = (amp * (w * t).sin(), amp * w * (w * t).cos(), -amp * w * w * (w * t).sin());
        let truth = Quat::from_axis_angle([0.0, 1.0, 0.0], th);
        // The board at (−r sin θ, 0, −r cos θ) below the pivot: its
        // acceleration, and the specific force the accelerometer reads.
        let acc = [-r * (ddth * th.cos() - dth * dth * th.sin()), 0.0, r * (ddth * th.sin() + dth * dth * th.cos())];
        let force = [acc[0], acc[1], acc[2] + G];
        f.update([0.0, dth, 0.0], truth.rotate_inv(force), DT);
        let e = inclination_error_deg(f.quaternion(), truth.rotate_inv([0.0, 0.0, 1.0]));
        if k == 150 {
            at_1_5 = e;
        }
        if k >= 1000 {
            worst_after_10 = worst_after_10.max(e);
        }
    }
    eprintln!("inclination error: {at_1_5:.2}° after 1.5 s, at most {worst_after_10:.2}° after 10 s");
    assert!(at_1_5 < 5.0, "{at_1_5:.2}° off 1.5 s after switching on in motion");
    assert!(worst_after_10 < 1.25, "{worst_after_10:.2}° off 10 s after");
}
