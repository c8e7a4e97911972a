//! The thesis' joint angle (§4.2, "Relative calibration", "Start button"):
//! the relative quaternion q_rel = q_upper⁻¹ ⊗ q_forearm, the total angle
//! 2·acos|w(q_rel)| minus the offset measured in the reference pose, and
//! its Euler angles; plus the yaw de-drift: 0.5 s windows in which neither
//! board moves give points of the boards' relative heading, a straight line
//! through those points (the "rectification function", updated only at
//! rest) is the drift, and it is taken off the forearm's heading.
//!
//! Where the de-drift is right, and only there (issue 17): the thesis'
//! method assumes the rests are in the reference pose, where the boards'
//! relative heading can only change by drift. So
//! * a board's heading is its rotation about the vertical since the
//!   reference pose (the twist of q·q_ref⁻¹), not the direction of its x
//!   axis: a board strapped along a hanging arm has its x axis vertical,
//!   whose direction is noise (that turned one rest into a 70–120° error
//!   for the rest of a session);
//! * a still window counts only when the joint is back within
//!   [`REST_POSE_DEG`] of the reference pose: a rest elsewhere turns the
//!   boards for reasons that are not drift;
//! * the line's slope is used only once its points span [`MIN_SPAN_S`]: two
//!   close points extrapolated over minutes turned a 5 s rest into 158°.
//!
//! It measures every rotation between the boards (flexion, pronation, the
//! carrying angle, mounting misalignment): that is why the thesis found it
//! off by 30–50° with the arm raised.

use super::{joint_flags, mean_q, twist_z, BoardSample, JointMethod, JointSample, Q, V};

/// A window is still when both gyroscopes stay below this, rad/s.
pub const STILL_GYRO_RAD_S: f64 = 0.05;
pub const WINDOW_S: f64 = 0.5;
/// A still window this close to the reference pose (total angle less the
/// offset, degrees) is a point of the drift line.
pub const REST_POSE_DEG: f64 = 10.0;
/// The drift line's points must span this long before its slope is used, s.
pub const MIN_SPAN_S: f64 = 20.0;

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Line {
    n: f64,
    st: f64,
    sy: f64,
    stt: f64,
    sty: f64,
}

impl Line {
    fn add(&mut self, t: f64, y: f64) {
        self.n += 1.0;
        self.st += t;
        self.sy += y;
        self.stt += t * t;
        self.sty += t * y;
    }

    /// Least-squares line; a constant (the mean) until the points span
    /// [`MIN_SPAN_S`].
    fn at(&self, t: f64) -> Option<f64> {
        if self.n == 0.0 {
            return None;
        }
        let d = self.n * self.stt - self.st * self.st;
        // n·Σt² − (Σt)² = n²·var(t): the points' spread in time.
        let spread = if self.n >= 2.0 { (d.max(0.0)).sqrt() / self.n } else { 0.0 };
        if spread * 2.0 < MIN_SPAN_S {
            return Some(self.sy / self.n);
        }
        let b = (self.n * self.sty - self.st * self.sy) / d;
        let a = (self.sy - b * self.st) / self.n;
        Some(a + b * t)
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[derive(Default, serde::Serialize, serde::Deserialize)]
pub struct Total {
    offset_deg: Option<f64>,
    /// The boards' orientations in the reference pose.
    #[serde(default)]
    pose: Option<(Q, Q)>,
    /// Relative heading (forearm − upper) in the reference pose.
    ref_heading: f64,
    drift: Line,
    #[serde(skip)]
    window: Vec<(f64, f64, bool)>,
    #[serde(skip)]
    window_start: Option<f64>,
    /// Unwrapping of the relative heading.
    last_heading: Option<f64>,
    turns: f64,
}

impl Total {
    /// The boards' relative heading: each one's rotation about the vertical
    /// since the reference pose (0 before there is one).
    fn rel_heading(&mut self, u: &BoardSample, f: &BoardSample) -> f64 {
        let Some((qu, qf)) = self.pose else { return 0.0 };
        let h = wrap(twist_z(&(f.q * qf.inverse())) - twist_z(&(u.q * qu.inverse())));
        if let Some(last) = self.last_heading {
            let d = h - last;
            if d > std::f64::consts::PI {
                self.turns -= 1.0;
            } else if d < -std::f64::consts::PI {
                self.turns += 1.0;
            }
        }
        self.last_heading = Some(h);
        h + self.turns * std::f64::consts::TAU
    }

    /// The de-drifted relative quaternion at `t`.
    fn relative(&self, u: &BoardSample, f: &BoardSample) -> (Q, bool) {
        let drift = match self.drift.at(u.t) {
            Some(d) if self.offset_deg.is_some() => d - self.ref_heading,
            _ => 0.0,
        };
        let f_corr = Q::from_axis_angle(&V::z_axis(), -drift) * f.q;
        (u.q.inverse() * f_corr, self.drift.n > 0.0)
    }

    fn total_deg(rel: &Q) -> f64 {
        2.0 * rel.w.abs().min(1.0).acos().to_degrees()
    }
}

impl JointMethod for Total {
    fn name(&self) -> &'static str {
        "total"
    }

    fn set_reference(&mut self, pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String> {
        let pairs = super::reference::still_part(pairs)?;
        // A fresh reference: the drift line restarts from this pose.
        self.drift = Line::default();
        self.last_heading = None;
        self.turns = 0.0;
        self.pose = mean_q(pairs.iter().map(|p| p.0.q)).zip(mean_q(pairs.iter().map(|p| p.1.q)));
        let mut heading_sum = 0.0;
        let mut angle_sum = 0.0;
        for (u, f) in pairs {
            heading_sum += self.rel_heading(u, f);
            angle_sum += Self::total_deg(&(u.q.inverse() * f.q));
        }
        let n = pairs.len() as f64;
        self.ref_heading = heading_sum / n;
        let (u, _) = pairs[pairs.len() / 2];
        self.drift.add(u.t, self.ref_heading);
        let offset = angle_sum / n;
        self.offset_deg = Some(offset);
        Ok(offset)
    }

    fn update(&mut self, u: &BoardSample, f: &BoardSample) -> JointSample {
        let h = self.rel_heading(u, f);
        let still = u.gyro.norm() < STILL_GYRO_RAD_S && f.gyro.norm() < STILL_GYRO_RAD_S;
        // 0.5 s windows: a window where every sample was still adds a
        // point to the rectification line (only at rest, as the thesis).
        let start = *self.window_start.get_or_insert(u.t);
        self.window.push((u.t, h, still));
        if u.t - start >= WINDOW_S {
            let (rel, _) = self.relative(u, f);
            let near_reference = self.offset_deg.is_some_and(|o| (Self::total_deg(&rel) - o).abs() <= REST_POSE_DEG);
            if near_reference && self.window.iter().all(|w| w.2) {
                let n = self.window.len() as f64;
                let (ts, hs) = self.window.iter().fold((0.0, 0.0), |(a, b), w| (a + w.0, b + w.1));
                self.drift.add(ts / n, hs / n);
            }
            self.window.clear();
            self.window_start = None;
        }
        let (rel, dedrifted) = self.relative(u, f);
        let (roll, pitch, yaw) = rel.euler_angles();
        let mut flags = if still { joint_flags::STILL } else { 0 };
        let angle = match self.offset_deg {
            Some(o) => {
                flags |= joint_flags::REFERENCED;
                Self::total_deg(&rel) - o
            }
            None => {
                flags |= joint_flags::UNTRUSTED;
                Self::total_deg(&rel)
            }
        };
        if dedrifted {
            flags |= joint_flags::DEDRIFTED;
        }
        JointSample {
            t: u.t,
            angle_deg: angle,
            euler_deg: [yaw.to_degrees(), pitch.to_degrees(), roll.to_degrees()],
            uncertainty_deg: None,
            flags,
        }
    }

    fn reference_deg(&self) -> Option<f64> {
        self.offset_deg
    }

    fn begin_recording(&mut self) {
        self.window.clear();
        self.window_start = None;
    }

    fn state(&self) -> serde_json::Value {
        super::serde_state(self)
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String> {
        super::serde_restore(self, state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: V, deg: f64) -> Q {
        Q::from_scaled_axis(axis.normalize() * deg.to_radians())
    }

    /// Boards strapped along a hanging arm with their x axes exactly
    /// vertical; flexion about the lateral axis; the forearm board's filter
    /// drifts in heading at 0.05 °/s; the rests after each block are in the
    /// reference pose but a few tenths of a degree off it (soft tissue).
    /// Returns (t, truth, angle) after the reference.
    fn session(drift_dps: f64) -> Vec<(f64, f64, f64)> {
        // Sensor x down the arm (earth −z), y left, z forward.
        let down = Q::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[-V::z(), V::y(), V::x()]));
        let mount_u = down;
        let mount_f = down;
        let flexion = |t: f64| -> f64 {
            // 10 s still, then 3 blocks of 4 reps (4 s each) with 10 s rests.
            let s = t - 10.0;
            if s < 0.0 {
                return 0.0;
            }
            let block = (s / 26.0).floor();
            let within = s - block * 26.0;
            if block >= 3.0 || within >= 16.0 {
                return 0.0;
            }
            55.0 * (1.0 - (within * std::f64::consts::TAU / 4.0).cos())
        };
        let mut m = Total::default();
        let mut reference = Vec::new();
        let mut out = Vec::new();
        let dt = 0.01;
        let mut t = 0.0;
        while t < 100.0 {
            let theta = flexion(t);
            let sway = rot(V::x(), 0.3 * (t * 0.37).sin()); // the body sways a little
            let upper = sway * mount_u;
            // The forearm's skin wobbles on its own by a few tenths of a degree.
            let skin = rot(V::new(1.0, 0.3, 0.0), 0.4 * (t * 0.53).sin());
            let forearm = rot(V::z(), drift_dps * t) * sway * rot(-V::y(), theta) * skin * mount_f;
            let d = (theta - flexion(t - dt)).to_radians() / dt;
            let still = d.abs() < 1e-6;
            let g = if still { V::zeros() } else { V::new(0.0, d, 0.0) };
            let u = BoardSample { t, q: upper, gyro: V::zeros(), accel: V::z() * 9.81 };
            let f = BoardSample { t, q: forearm, gyro: g, accel: V::z() * 9.81 };
            if t < 8.0 {
                reference.push((u, f));
            } else if !reference.is_empty() {
                m.set_reference(&reference).unwrap();
                reference.clear();
            }
            if t >= 8.0 {
                out.push((t, theta, m.update(&u, &f).angle_deg));
            }
            t += dt;
        }
        out
    }

    #[test]
    fn the_de_drift_holds_across_rests_with_vertical_board_axes() {
        for drift in [0.0, 0.05] {
            let out = session(drift);
            let err = |from: f64, to: f64| {
                let e: Vec<f64> = out.iter().filter(|s| s.0 >= from && s.0 < to).map(|s| s.2 - s.1).collect();
                (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
            };
            // After the first rest (36–62 s) and in the final rest (88–100 s).
            assert!(err(36.0, 62.0) < 2.0, "drift {drift}: {:.2}° after the first rest", err(36.0, 62.0));
            assert!(err(88.0, 100.0) < 2.0, "drift {drift}: {:.2}° in the final rest", err(88.0, 100.0));
        }
    }

    #[test]
    fn a_rest_away_from_the_reference_pose_is_no_drift_point() {
        let mut m = Total::default();
        let q = Q::identity();
        let pairs: Vec<_> = (0..100)
            .map(|k| {
                let s = BoardSample { t: k as f64 * 0.01, q, gyro: V::zeros(), accel: V::z() * 9.81 };
                (s, s)
            })
            .collect();
        m.set_reference(&pairs).unwrap();
        let n0 = m.drift.n;
        // A still 2 s at 60° of flexion: not the reference pose.
        for k in 0..200 {
            let t = 1.0 + k as f64 * 0.01;
            let u = BoardSample { t, q, gyro: V::zeros(), accel: V::z() * 9.81 };
            let f = BoardSample { t, q: rot(V::y(), 60.0), gyro: V::zeros(), accel: V::z() * 9.81 };
            m.update(&u, &f);
        }
        assert_eq!(m.drift.n, n0, "no drift point from a rest at 60°");
    }
}
