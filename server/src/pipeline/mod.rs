//! The joint-angle pipeline, the same code live (fed by the device
//! manager) and offline (fed by stored or recorded samples):
//!
//! 1. [`stream`]: each board's samples onto the host time base ([`sync`]),
//!    its filter restarts found, its heading carried across them, in units;
//! 2. [`Pairer`]: the upper-arm orientation interpolated (slerp) at each
//!    forearm sample's time (the thesis paired samples within one period);
//! 3. a [`JointMethod`] turns the pair into angles: [`total::Total`] is the
//!    thesis' method (relative quaternion q_upper⁻¹ ⊗ q_forearm, total angle
//!    2·acos|w| minus the relative-calibration offset, Euler angles, yaw
//!    de-drift at rest); [`flexion::Flexion`] is the anatomical flexion
//!    angle on the estimated hinge axis, drift-free;
//!    [`pronation::Pronation`] the forearm's rotation about its own axis.

pub mod flexion;
pub mod pronation;
pub mod reference;
pub mod stream;
pub mod sync;
pub mod total;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

pub type Q = UnitQuaternion<f64>;
pub type V = Vector3<f64>;

/// One board sample on the host time base, in physical units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardSample {
    pub t: f64,
    /// Orientation, sensor → earth (z up).
    pub q: Q,
    /// rad/s, sensor frame.
    pub gyro: V,
    /// m/s², sensor frame.
    pub accel: V,
}

impl BoardSample {
    pub fn new(t: f64, q: [f32; 4], gyro: [f32; 3], accel: [f32; 3]) -> Self {
        BoardSample {
            t,
            q: UnitQuaternion::new_normalize(Quaternion::new(q[0].into(), q[1].into(), q[2].into(), q[3].into())),
            gyro: V::new(gyro[0].into(), gyro[1].into(), gyro[2].into()),
            accel: V::new(accel[0].into(), accel[1].into(), accel[2].into()),
        }
    }
}

/// Trust flags of a joint sample.
pub mod joint_flags {
    /// A reference pose (relative calibration) is set.
    pub const REFERENCED: u8 = 1 << 0;
    /// Heading drift correction is active.
    pub const DEDRIFTED: u8 = 1 << 1;
    /// The method does not trust this value yet (e.g. no reference, axis
    /// not converged): show it as provisional.
    pub const UNTRUSTED: u8 = 1 << 2;
    /// The sample is a still one (both boards at rest).
    pub const STILL: u8 = 1 << 3;
}

/// What a method reports for one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSample {
    pub t: f64,
    /// The method's joint angle, degrees, relative to the reference pose.
    pub angle_deg: f64,
    /// Euler angles of the relative orientation (Z, Y, X), degrees.
    pub euler_deg: [f64; 3],
    /// One standard deviation of `angle_deg`, degrees, where the method
    /// can tell.
    pub uncertainty_deg: Option<f64>,
    pub flags: u8,
}

impl JointSample {
    /// Whether the method stands by this value (see [`joint_flags::UNTRUSTED`]).
    pub fn trusted(&self) -> bool {
        self.flags & joint_flags::UNTRUSTED == 0
    }
}

/// A joint-angle method: fed paired samples, in time order.
pub trait JointMethod: Send {
    fn name(&self) -> &'static str;
    /// The reference pose: the subject is still in it now. Called with the
    /// pairs of the still period (the thesis used 30 s).
    fn set_reference(&mut self, pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String>;
    /// A functional reference, for a recording with no still moment at all
    /// (an arm swinging while walking): a pose the arm passed through while
    /// moving, which becomes the angle's zero. Only a method whose zero is
    /// all the reference gives it can take one; a method that learns from
    /// the stillness itself (`total`'s drift points, `pronation`'s hanging
    /// forearm) refuses, as here.
    fn set_moving_reference(&mut self, _pairs: &[(BoardSample, BoardSample)]) -> Result<f64, String> {
        Err(format!("the `{}` angle needs a still reference pose", self.name()))
    }
    fn update(&mut self, upper: &BoardSample, forearm: &BoardSample) -> JointSample;
    /// The reference offset in degrees, if set.
    fn reference_deg(&self) -> Option<f64>;
    /// After a whole recording: a fresh method that knows from the start
    /// what this one learnt of the joint by the end (for a method that
    /// learns, such as `flexion`'s axes), to run the recording again with
    /// the same reference — re-processing with hindsight, which the live
    /// angle cannot have. None where nothing was learnt that holds for the
    /// whole recording.
    fn hindsight(&self) -> Option<Hindsight> {
        None
    }
    /// A recording starts: drop half-finished windows, keep the reference.
    fn begin_recording(&mut self);
    /// The arm a recording measures, told before [`begin_recording`]
    /// (`JointMethod::begin_recording`): a method whose sign is anatomical
    /// mirrors for a left arm. Without it, a right arm.
    fn set_side(&mut self, _side: crate::vocabulary::Side) {}
    /// Everything that decides the next outputs, for re-processing.
    fn state(&self) -> serde_json::Value;
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String>;
    /// A board's filter restarted after a gap in which the arm may have
    /// moved: its heading was carried across only approximately.
    fn heading_uncertain(&mut self) {}
    /// What the method can say about its own estimate, for displays and
    /// reports (e.g. whether its axis has converged).
    fn status(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

/// A second run over a recording (see [`JointMethod::hindsight`]).
pub struct Hindsight {
    pub method: Box<dyn JointMethod>,
    /// From this time on (s, the samples' time base) the first run's
    /// values are as good as hindsight's: what it learnt had been learnt by
    /// then. Infinite where that was never so.
    pub until_t: f64,
}

/// A method's whole state as JSON, for a method that is plain serde data
/// (its [`JointMethod::state`]), and back ([`JointMethod::restore`]).
fn serde_state<T: serde::Serialize>(method: &T) -> serde_json::Value {
    serde_json::to_value(method).unwrap_or_default()
}

fn serde_restore<T: serde::de::DeserializeOwned>(method: &mut T, state: &serde_json::Value) -> Result<(), String> {
    *method = serde_json::from_value(state.clone()).map_err(|e| format!("method state: {e}"))?;
    Ok(())
}

/// The mean of orientations (their quaternions averaged on one hemisphere):
/// a still period's pose.
pub fn mean_q(qs: impl Iterator<Item = Q>) -> Option<Q> {
    let mut sum = nalgebra::Vector4::zeros();
    let mut first: Option<nalgebra::Vector4<f64>> = None;
    for q in qs {
        let v = q.into_inner().coords;
        let f = *first.get_or_insert(v);
        sum += if v.dot(&f) < 0.0 { -v } else { v };
    }
    first.map(|_| Q::new_normalize(nalgebra::Quaternion::from(sum)))
}

/// The twist of `q` about the unit axis `a` (swing–twist), radians in
/// (−π, π]. The one place a rotation is read about an axis: flexion's
/// projection, forearm rotation, the relative heading.
pub fn twist_about(q: &Q, a: &V) -> f64 {
    let t = 2.0 * q.imag().dot(a).atan2(q.w);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else if t <= -std::f64::consts::PI {
        t + std::f64::consts::TAU
    } else {
        t
    }
}

/// Rotation of `q` about the earth's vertical (its twist about z), rad.
pub fn twist_z(q: &Q) -> f64 {
    twist_about(q, &V::z())
}

/// Host times on a microsecond grid: the recorder stores them exactly so,
/// and a re-processed session sees the very times the live pipeline saw.
pub fn quantize_time(t: f64) -> f64 {
    (t * 1e6).round() / 1e6
}

/// Pairs the two boards' streams: every forearm sample gets the upper-arm
/// orientation at its own time, interpolated between the two upper samples
/// around it. A forearm sample waits until the upper stream has passed its
/// time; if the upper stream falls silent for more than `max_gap_s`, the
/// forearm samples are paired with the newest upper sample instead
/// (flagged by the caller as a device fault).
pub struct Pairer {
    upper: std::collections::VecDeque<BoardSample>,
    forearm: std::collections::VecDeque<BoardSample>,
    pub max_gap_s: f64,
}

impl Default for Pairer {
    fn default() -> Self {
        Pairer { upper: Default::default(), forearm: Default::default(), max_gap_s: 0.25 }
    }
}

impl Pairer {
    pub fn push_upper(&mut self, s: BoardSample) {
        if self.upper.back().is_some_and(|b| s.t <= b.t) {
            return; // out of order: keep time monotonic
        }
        self.upper.push_back(s);
    }

    pub fn push_forearm(&mut self, s: BoardSample) {
        if self.forearm.back().is_some_and(|b| s.t <= b.t) {
            return;
        }
        self.forearm.push_back(s);
    }

    /// Pairs ready now.
    pub fn drain(&mut self, out: &mut Vec<(BoardSample, BoardSample)>) {
        while let Some(f) = self.forearm.front().copied() {
            // Drop upper samples no longer needed for interpolation.
            while self.upper.len() >= 2 && self.upper[1].t <= f.t {
                self.upper.pop_front();
            }
            let Some(u0) = self.upper.front().copied() else { break };
            let u = match self.upper.get(1) {
                Some(u1) if u0.t <= f.t => {
                    let s = (f.t - u0.t) / (u1.t - u0.t);
                    interpolate(&u0, u1, s)
                }
                // The forearm sample predates the upper stream: skip it.
                _ if f.t < u0.t => {
                    self.forearm.pop_front();
                    continue;
                }
                // Upper has not passed f.t yet: wait, unless it is silent.
                _ => {
                    let newest_forearm = self.forearm.back().map_or(f.t, |b| b.t);
                    if newest_forearm - u0.t > self.max_gap_s {
                        u0
                    } else {
                        break;
                    }
                }
            };
            self.forearm.pop_front();
            out.push((u, f));
        }
    }
}

fn interpolate(a: &BoardSample, b: &BoardSample, s: f64) -> BoardSample {
    let s = s.clamp(0.0, 1.0);
    BoardSample {
        t: a.t + (b.t - a.t) * s,
        q: a.q.try_slerp(&b.q, s, 1e-9).unwrap_or(a.q),
        gyro: a.gyro.lerp(&b.gyro, s),
        accel: a.accel.lerp(&b.accel, s),
    }
}

/// A pipeline: pairing and one method.
pub struct Pipeline {
    pub pairer: Pairer,
    pub method: Box<dyn JointMethod>,
    pairs: Vec<(BoardSample, BoardSample)>,
}

impl Pipeline {
    pub fn new(method: Box<dyn JointMethod>) -> Self {
        Pipeline { pairer: Pairer::default(), method, pairs: Vec::new() }
    }

    /// Runs every ready pair through the method.
    pub fn step(&mut self, out: &mut Vec<(JointSample, BoardSample, BoardSample)>) {
        self.pairs.clear();
        self.pairer.drain(&mut self.pairs);
        for (u, f) in self.pairs.drain(..) {
            out.push((self.method.update(&u, &f), u, f));
        }
    }
}

/// A method by name.
pub fn method_by_name(name: &str) -> Option<Box<dyn JointMethod>> {
    match name {
        "total" => Some(Box::new(total::Total::default())),
        "flexion" => Some(Box::new(flexion::Flexion::default())),
        "pronation" => Some(Box::new(pronation::Pronation::default())),
        _ => None,
    }
}

pub const METHODS: [&str; 3] = ["total", "flexion", "pronation"];

/// The methods whose angle is the elbow's flexion: what the encoder reads,
/// so what validation against it can score (`pronation` measures the
/// forearm's rotation, which no encoder of the rig sees).
pub const FLEXION_METHODS: [&str; 2] = ["total", "flexion"];

/// Whether either board of a pair turns too fast for a reference pose.
pub fn moves((u, f): &(BoardSample, BoardSample)) -> bool {
    let limit = total::STILL_GYRO_RAD_S * 2.0;
    u.gyro.norm() > limit || f.gyro.norm() > limit
}

/// A reference pose needs the arm still: at most a tenth of the samples
/// may move (the pose is then that of the period's still part:
/// [`reference::still_part`]).
pub fn check_still(pairs: &[(BoardSample, BoardSample)]) -> Result<(), String> {
    if pairs.is_empty() {
        return Err("no samples from both boards during the reference period".into());
    }
    let moving = pairs.iter().filter(|p| moves(p)).count();
    if moving * 10 > pairs.len() {
        return Err(format!(
            "the arm moved during the reference period ({moving} of {} samples moving): keep still and repeat",
            pairs.len()
        ));
    }
    Ok(())
}
