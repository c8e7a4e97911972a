//! The thesis' joint angle (§4.2, "Relative calibration", "Start button"):
//! the relative quaternion q_rel = q_upper⁻¹ ⊗ q_forearm, the total angle
//! 2·acos|w(q_rel)| minus the offset measured in the reference pose, and
//! its Euler angles; plus the yaw de-drift: 0.5 s windows in which neither
//! board moves give points of the boards' relative heading, a straight line
//! through those points (the "rectification function", updated only at
//! rest) is the drift, and it is taken off the forearm's heading.
//!
//! It measures every rotation between the boards (flexion, pronation, the
//! carrying angle, mounting misalignment): that is why the thesis found it
//! off by 30–50° with the arm raised.

use super::{joint_flags, BoardSample, JointMethod, JointSample, Q, V};

/// A window is still when both gyroscopes stay below this, rad/s.
pub const STILL_GYRO_RAD_S: f64 = 0.05;
pub const WINDOW_S: f64 = 0.5;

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

    /// Least-squares line; with one point (or no spread) a constant.
    fn at(&self, t: f64) -> Option<f64> {
        if self.n == 0.0 {
            return None;
        }
        let d = self.n * self.stt - self.st * self.st;
        if self.n < 2.0 || d.abs() < 1e-9 {
            return Some(self.sy / self.n);
        }
        let b = (self.n * self.sty - self.st * self.sy) / d;
        let a = (self.sy - b * self.st) / self.n;
        Some(a + b * t)
    }
}

/// Heading of an orientation (rotation of its x axis about earth z), rad.
fn heading(q: &Q) -> f64 {
    let x = q * V::x();
    x.y.atan2(x.x)
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[derive(Default, serde::Serialize, serde::Deserialize)]
pub struct Total {
    offset_deg: Option<f64>,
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
    fn rel_heading(&mut self, u: &BoardSample, f: &BoardSample) -> f64 {
        let h = wrap(heading(&f.q) - heading(&u.q));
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
        super::check_still(pairs)?;
        // A fresh reference: the drift line restarts from this pose.
        self.drift = Line::default();
        self.last_heading = None;
        self.turns = 0.0;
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
            if self.offset_deg.is_some() && self.window.iter().all(|w| w.2) {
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
        serde_json::to_value(self).unwrap_or_default()
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String> {
        *self = serde_json::from_value(state.clone()).map_err(|e| format!("method state: {e}"))?;
        Ok(())
    }
}
