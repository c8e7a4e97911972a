//! The motion model: a seated subject performing the thesis' validation
//! protocol (§4.3) with an IMU on the upper arm and one on the forearm.
//!
//! Frames. Earth E: x anterior, y left, z up. Segment frames after ISB
//! (Wu et al. 2005), right arm: Y along the segment pointing proximally,
//! X anterior, Z lateral. Arm hanging, elbow extended: X = x, Y = z, Z = −y.
//! Elbow: R_UF = Rz(θ) · Rx(−γ) (flexion θ about the humerus' Z, carrying
//! angle γ); pronation/supination ψ turns the radius about the forearm's Y,
//! and with it the skin a forearm board sits on, by a fraction that grows
//! towards the wrist. Units: metres, seconds, radians inside, degrees at
//! the edges.

use nalgebra::{UnitQuaternion, Vector3};

use super::rng::{Rng, Smooth};

pub type Q = UnitQuaternion<f64>;
pub type V = Vector3<f64>;

/// Where the boards sit (thesis fig. 4.10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Placement {
    /// Near the shoulder and near the elbow, away from muscle bellies.
    P1,
    /// On the biceps and on the forearm muscles (EMG sites): more soft tissue.
    P2,
}

/// How carefully the boards are strapped on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Mounting {
    /// The protocol's orientation, within ±10° about each axis.
    Protocol,
    /// Any rotation on the segment.
    Free,
}

/// Plane in which the upper arm is raised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Plane {
    Sagittal,
    Frontal,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scenario {
    pub placement: Placement,
    pub mounting: Mounting,
    /// Upper-arm elevation from hanging, degrees (thesis: 0, 45, 90).
    pub inclination_deg: f64,
    pub plane: Plane,
    pub reps: usize,
    /// Mean forearm angular speed per block, °/s (thesis: 37.3, 42.7, 104.2).
    pub velocities_dps: Vec<f64>,
    pub rest_start_s: f64,
    pub rest_after_block_s: f64,
    /// Scales the soft-tissue motion under the boards (1 = the model's;
    /// 0 = boards fixed to the bone): for ablation studies.
    #[serde(default = "one")]
    pub soft_tissue_scale: f64,
    /// Scales the gyroscopes' bias random walk (1 = the model's).
    #[serde(default = "one")]
    pub gyro_drift_scale: f64,
    /// Scales the forearm's pronation during a flexion test, the coupled
    /// part and the wandering one (1 = the model's; 0 = the forearm held
    /// at its rest pronation): for ablation studies. With a carrying angle
    /// the pronation axis is not square to the flexion axis, so a board
    /// sees part of the pronation as a turn about the hinge.
    #[serde(default = "one")]
    pub pronation_coupling_scale: f64,
    /// The plane the upper arm is raised in, degrees about the vertical
    /// from the sagittal (90 = frontal); overrides `plane` when set.
    #[serde(default)]
    pub elevation_plane_deg: Option<f64>,
    /// The carrying angle, degrees; the subject's own when not set.
    #[serde(default)]
    pub carrying_deg: Option<f64>,
    /// Movement that follows no protocol: each repetition its own range
    /// (a fifth of the subject's to all of it), speed (from the block's
    /// down to a third of it and up to three times it) and pause.
    #[serde(default)]
    pub free_movement: bool,
    /// The clinical pronation–supination test instead of the flexion
    /// protocol: after the hanging rest the elbow bends to about 90°, the
    /// thumb up, holds still, and each repetition turns the palm down as far
    /// as it goes, back, up as far as it goes and back ([`PronationTest`]).
    /// The forearm board sits on the back of the hand.
    #[serde(default)]
    pub pronation_test: bool,
    /// Arm swing while walking instead of any protocol ([`Walking`]): the
    /// recording starts in motion and is never still.
    #[serde(default)]
    pub walking: Option<Walking>,
}

/// Arm swing while walking (issue 17 met real recordings of it: 6–14 s,
/// 200 Hz, starting in motion, never still). The upper arm hanging at the
/// side swings about the shoulder, the elbow flexes and extends with it a
/// little behind, and the body bounces twice a stride and sways once.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Walking {
    /// Strides per second (the arm forward and back once).
    pub stride_hz: f64,
    /// The upper arm's swing about the shoulder, degrees either side.
    pub shoulder_swing_deg: f64,
    /// The elbow's flexion above the rest pose it swings about, and its
    /// swing either side, degrees.
    pub elbow_mean_deg: f64,
    pub elbow_swing_deg: f64,
    /// How far the elbow's swing lags the shoulder's, rad.
    pub elbow_lag_rad: f64,
    /// The body's vertical bounce, m.
    pub bounce_m: f64,
    /// Walking recorded after Start, s.
    pub duration_s: f64,
}

/// The walk begins this long before Start (after the boards' gyroscope
/// calibration, in the still preparation), fading in over a second: the
/// recording starts in full swing.
pub const WALK_LEAD_S: f64 = 1.2;

/// The widened cohort (issue 17): every parameter drawn per session over a
/// wide range, so that the joint-angle method meets what it was not tuned
/// on — the axis in any direction in each board's frame (free mounting),
/// carrying angle 0–25°, any elevation plane and inclination 0–120°,
/// blocks at 10–300 °/s, rests of 1–15 s, protocol or free movement, soft
/// tissue and gyroscope drift scaled ×0–3. The sample rate is drawn by
/// [`wide_rate`].
pub fn wide_scenario(seed: u64) -> Scenario {
    let mut r = Rng::new(seed).fork(17);
    let blocks = 1 + (r.range(0.0, 3.0) as usize).min(2);
    Scenario {
        placement: if r.range(0.0, 1.0) < 0.5 { Placement::P1 } else { Placement::P2 },
        mounting: if r.range(0.0, 1.0) < 0.3 { Mounting::Protocol } else { Mounting::Free },
        inclination_deg: r.range(0.0, 120.0),
        plane: Plane::Sagittal,
        reps: 4 + r.range(0.0, 7.0) as usize,
        velocities_dps: (0..blocks).map(|_| (r.range(10f64.ln(), 300f64.ln())).exp()).collect(),
        rest_start_s: r.range(3.0, 12.0),
        rest_after_block_s: r.range(1.0, 15.0),
        soft_tissue_scale: r.range(0.0, 3.0),
        gyro_drift_scale: r.range(0.0, 3.0),
        pronation_coupling_scale: 1.0,
        elevation_plane_deg: Some(r.range(-30.0, 120.0)),
        carrying_deg: Some(r.range(0.0, 25.0)),
        free_movement: r.range(0.0, 1.0) < 0.5,
        pronation_test: false,
        walking: None,
    }
}

/// Arm swing while walking drawn widely: 0.7–1.1 strides/s, the shoulder
/// swinging 8–30° and the elbow 4–15° either side of 5–40° above its rest,
/// 6–14 s, any mounting of the boards, carrying angle 0–25°, soft tissue
/// and drift ×0–3; the rate by [`wide_rate`].
pub fn walking_scenario(seed: u64) -> Scenario {
    let mut r = Rng::new(seed).fork(23);
    Scenario {
        placement: if r.range(0.0, 1.0) < 0.5 { Placement::P1 } else { Placement::P2 },
        mounting: if r.range(0.0, 1.0) < 0.3 { Mounting::Protocol } else { Mounting::Free },
        inclination_deg: 0.0,
        plane: Plane::Sagittal,
        reps: 0,
        velocities_dps: Vec::new(),
        rest_start_s: 0.0,
        rest_after_block_s: 0.0,
        soft_tissue_scale: r.range(0.0, 3.0),
        gyro_drift_scale: r.range(0.0, 3.0),
        pronation_coupling_scale: 1.0,
        elevation_plane_deg: None,
        carrying_deg: Some(r.range(0.0, 25.0)),
        free_movement: false,
        pronation_test: false,
        walking: Some(Walking {
            stride_hz: r.range(0.7, 1.1),
            shoulder_swing_deg: r.range(8.0, 30.0),
            elbow_mean_deg: r.range(5.0, 40.0),
            elbow_swing_deg: r.range(4.0, 15.0),
            elbow_lag_rad: r.range(0.0, 1.0),
            bounce_m: r.range(0.01, 0.04),
            duration_s: r.range(6.0, 14.0),
        }),
    }
}

/// A pronation–supination test drawn widely (issue 19): any mounting of
/// the boards, carrying angle 0–25°, 2–6 repetitions at 20–200 °/s, rests
/// of 1–10 s, protocol or free movement (each repetition its own range,
/// speed and pause), soft tissue and drift ×0–3; the rate by
/// [`wide_rate`]. The upper arm at the side, as the test asks.
pub fn pronation_scenario(seed: u64) -> Scenario {
    let mut r = Rng::new(seed).fork(19);
    let blocks = 1 + (r.range(0.0, 2.0) as usize).min(1);
    Scenario {
        placement: if r.range(0.0, 1.0) < 0.5 { Placement::P1 } else { Placement::P2 },
        mounting: if r.range(0.0, 1.0) < 0.3 { Mounting::Protocol } else { Mounting::Free },
        inclination_deg: r.range(0.0, 15.0),
        plane: Plane::Sagittal,
        reps: 2 + r.range(0.0, 5.0) as usize,
        velocities_dps: (0..blocks).map(|_| (r.range(20f64.ln(), 200f64.ln())).exp()).collect(),
        rest_start_s: r.range(3.0, 12.0),
        rest_after_block_s: r.range(1.0, 10.0),
        soft_tissue_scale: r.range(0.0, 3.0),
        gyro_drift_scale: r.range(0.0, 3.0),
        pronation_coupling_scale: 1.0,
        elevation_plane_deg: Some(r.range(-30.0, 90.0)),
        carrying_deg: Some(r.range(0.0, 25.0)),
        free_movement: r.range(0.0, 1.0) < 0.5,
        pronation_test: true,
        walking: None,
    }
}

/// What `gonio serve --simulate` demonstrates: the thesis' protocol, or
/// the clinical pronation–supination test (4 repetitions at 60 and at
/// 90 °/s, 5 s apart, the boards as the protocol places them).
pub fn demonstration(movement: crate::records::store::clinical::Movement) -> Scenario {
    use crate::records::store::clinical::Movement;
    match movement {
        Movement::FlexionExtension => Scenario::default(),
        Movement::PronationSupination => {
            Scenario { reps: 4, velocities_dps: vec![60.0, 90.0], pronation_test: true, ..Scenario::default() }
        }
    }
}

/// The sample rate of a widened session: 52, 104 or 208 Hz.
pub fn wide_rate(seed: u64) -> gonio_firmware::lsm6dso32::registers::DataRate {
    use gonio_firmware::lsm6dso32::registers::DataRate;
    match Rng::new(seed).fork(18).range(0.0, 3.0) as usize {
        0 => DataRate::Hz52,
        1 => DataRate::Hz104,
        _ => DataRate::Hz208,
    }
}

fn one() -> f64 {
    1.0
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            placement: Placement::P1,
            mounting: Mounting::Protocol,
            inclination_deg: 0.0,
            plane: Plane::Sagittal,
            reps: 10,
            velocities_dps: vec![37.284, 42.746, 104.234],
            rest_start_s: 10.0,
            rest_after_block_s: 5.0,
            soft_tissue_scale: 1.0,
            gyro_drift_scale: 1.0,
            pronation_coupling_scale: 1.0,
            elevation_plane_deg: None,
            carrying_deg: None,
            free_movement: false,
            pronation_test: false,
            walking: None,
        }
    }
}

/// One person, drawn from a seed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Subject {
    pub seed: u64,
    pub upper_arm_m: f64,
    pub forearm_m: f64,
    pub carrying_deg: f64,
    pub rom_deg: f64,
    /// Elbow flexion in the relaxed reference pose.
    pub rest_flexion_deg: f64,
    /// How closely they match the requested speed (1 = exactly).
    pub speed_factor: f64,
    /// Pronation change over a full flexion, degrees.
    pub pronation_coupling_deg: f64,
    pub pronation_rest_deg: f64,
    /// Shoulder wander amplitude in movement, degrees.
    pub wander_deg: f64,
}

impl Subject {
    pub fn generate(seed: u64) -> Subject {
        let mut r = Rng::new(seed).fork(1);
        Subject {
            seed,
            upper_arm_m: r.range(0.27, 0.34),
            forearm_m: r.range(0.23, 0.29),
            carrying_deg: r.range(5.0, 15.0),
            rom_deg: r.range(110.0, 135.0),
            rest_flexion_deg: r.range(5.0, 15.0),
            speed_factor: 1.0 + 0.03 * r.normal(),
            pronation_coupling_deg: r.range(5.0, 20.0),
            pronation_rest_deg: r.range(-20.0, 20.0),
            wander_deg: r.range(1.0, 3.0),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Repetition {
    pub block: usize,
    pub start_s: f64,
    pub end_s: f64,
    /// The flexion (or, in a pronation test, the pronation) reached from
    /// the start, degrees.
    pub rom_deg: f64,
    /// Fraction of the repetition spent flexing (the rest extends); in a
    /// pronation test, pronating and back (the rest supinates and back).
    pub flex_fraction: f64,
    /// In a pronation test, the supination reached, degrees (0 otherwise).
    pub supination_deg: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Block {
    pub velocity_dps: f64,
    pub start_s: f64,
    pub end_s: f64,
}

/// True state of the arm at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    /// Board orientations, sensor → earth.
    pub upper_sensor: Q,
    pub forearm_sensor: Q,
    pub upper_pos: V,
    pub forearm_pos: V,
    pub flexion_deg: f64,
    pub pronation_deg: f64,
}

/// Which board.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Segment {
    Upper,
    Forearm,
}

#[derive(Clone, Debug)]
pub struct Arm {
    pub scenario: Scenario,
    pub subject: Subject,
    pub reps: Vec<Repetition>,
    pub blocks: Vec<Block>,
    pub duration_s: f64,
    incline: Q,
    wander: [Smooth; 3],
    tremor: [Smooth; 3],
    pronation: Smooth,
    sta: [[Smooth; 3]; 2],
    sta_gain_deg: [f64; 2],
    /// Segment → sensor mounting (includes the misalignment).
    mount: [Q; 2],
    /// Board positions in their segment frame.
    offset: [V; 2],
    /// Fraction of pronation the forearm board's skin follows.
    skin_pronation: f64,
    pronation_test: Option<PronationTest>,
}

/// The script of a pronation–supination test (see
/// [`Scenario::pronation_test`]). Pronation is positive (ISB).
#[derive(Clone, Debug)]
pub struct PronationTest {
    /// The elbow bends from the hanging rest to the test pose here, s.
    pub bend_from_s: f64,
    pub bend_to_s: f64,
    /// The arm is lowered back to hanging here, s (so that a looping
    /// demonstration starts again where it began).
    pub lower_from_s: f64,
    pub lower_to_s: f64,
    /// The elbow's flexion in the test pose, degrees.
    pub hold_flexion_deg: f64,
    /// Pronation with the palm against the thigh (hanging) and with the
    /// thumb up (the test's zero as the subject holds it), degrees.
    pub hang_deg: f64,
    pub hold_deg: f64,
    /// The elbow's wander during the test, degrees, and how much it follows
    /// the forearm's rotation (degrees per degree).
    wobble_deg: f64,
    coupling: f64,
    wobble: Smooth,
    /// The wrist's flexion and deviation as the hand turns, degrees.
    wrist_deg: f64,
    wrist: [Smooth; 2],
}

fn axis_angle(axis: V, deg: f64) -> Q {
    UnitQuaternion::from_scaled_axis(axis.normalize() * deg.to_radians())
}

/// How far into its swing a walk is at `t` (0 before [`WALK_LEAD_S`]
/// ahead of Start, 1 a second later).
fn walk_fade(t: f64) -> f64 {
    min_jerk(t + WALK_LEAD_S)
}

/// Minimum-jerk rise from 0 to 1 over s ∈ [0, 1].
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

impl Arm {
    pub fn new(scenario: Scenario, subject: Subject) -> Arm {
        let mut r = Rng::new(subject.seed).fork(2);
        let mut reps = Vec::new();
        let mut blocks = Vec::new();
        let mut t = scenario.rest_start_s;
        // The pronation test's own draws come from a stream of their own, so
        // that every flexion session stays what it was.
        let mut p = Rng::new(subject.seed).fork(3);
        let mut pronation_test = scenario.pronation_test.then(|| {
            let bend = p.range(1.2, 2.5);
            let hold = p.range(2.0, 4.0);
            let test = PronationTest {
                bend_from_s: t,
                bend_to_s: t + bend,
                lower_from_s: f64::INFINITY,
                lower_to_s: f64::INFINITY,
                hold_flexion_deg: p.range(80.0, 100.0),
                hang_deg: p.range(-5.0, 5.0),
                hold_deg: p.range(-5.0, 5.0),
                wobble_deg: p.range(1.0, 8.0),
                coupling: p.range(-0.08, 0.08),
                wobble: Smooth::new(&mut p, 0.1, 0.6),
                wrist_deg: p.range(2.0, 12.0),
                wrist: [Smooth::new(&mut p, 0.1, 0.8), Smooth::new(&mut p, 0.1, 0.8)],
            };
            t += bend + hold;
            test
        });
        let (pron_max, sup_max) = (p.range(60.0, 90.0), p.range(70.0, 100.0));
        for (b, &v) in scenario.velocities_dps.iter().enumerate() {
            let start = t;
            if pronation_test.is_some() {
                for _ in 0..scenario.reps {
                    let (mut pron, mut sup) =
                        (pron_max * (1.0 + 0.04 * p.normal()), sup_max * (1.0 + 0.04 * p.normal()));
                    let mut speed = v * subject.speed_factor * (1.0 + 0.03 * p.normal());
                    if scenario.free_movement {
                        pron = pron_max * p.range(0.3, 1.0);
                        sup = sup_max * p.range(0.3, 1.0);
                        speed = (v * p.range(0.5, 2.0)).clamp(15.0, 300.0);
                        t += p.range(0.0, 2.0);
                    }
                    let dur = 2.0 * (pron + sup) / speed;
                    reps.push(Repetition {
                        block: b,
                        start_s: t,
                        end_s: t + dur,
                        rom_deg: pron,
                        flex_fraction: pron / (pron + sup),
                        supination_deg: sup,
                    });
                    t += dur;
                }
                blocks.push(Block { velocity_dps: v, start_s: start, end_s: t });
                t += scenario.rest_after_block_s;
                continue;
            }
            for _ in 0..scenario.reps {
                let (mut rom, mut speed) =
                    (subject.rom_deg * (1.0 + 0.04 * r.normal()), v * subject.speed_factor * (1.0 + 0.03 * r.normal()));
                if scenario.free_movement {
                    rom = subject.rom_deg * r.range(0.2, 1.0);
                    speed = (v * r.range(1.0f64 / 3.0, 3.0)).clamp(10.0, 300.0);
                    t += r.range(0.0, 2.0);
                }
                // Mean |θ̇| of a flex–extend cycle is 2·ROM/T.
                let dur = 2.0 * rom / speed;
                reps.push(Repetition {
                    block: b,
                    start_s: t,
                    end_s: t + dur,
                    rom_deg: rom,
                    flex_fraction: r.range(0.45, 0.55),
                    supination_deg: 0.0,
                });
                t += dur;
            }
            blocks.push(Block { velocity_dps: v, start_s: start, end_s: t });
            t += scenario.rest_after_block_s;
        }
        let incline_axis = match (scenario.elevation_plane_deg, scenario.plane) {
            // Raising forward is about the lateral axis (−y), sideways about
            // −x; a plane between them about the axis between.
            (Some(p), _) => V::new(-p.to_radians().sin(), -p.to_radians().cos(), 0.0),
            (None, Plane::Sagittal) => V::new(0.0, -1.0, 0.0),
            (None, Plane::Frontal) => V::new(-1.0, 0.0, 0.0),
        };
        let smooth3 = |r: &mut Rng, lo, hi| [Smooth::new(r, lo, hi), Smooth::new(r, lo, hi), Smooth::new(r, lo, hi)];
        let wander = smooth3(&mut r, 0.05, 0.4);
        let tremor = smooth3(&mut r, 0.2, 1.0);
        let pronation = Smooth::new(&mut r, 0.1, 0.5);
        let sta = [smooth3(&mut r, 2.0, 7.0), smooth3(&mut r, 2.0, 7.0)];
        let (sta_gain_deg, offset, skin_pronation) = match scenario.placement {
            // Lateral humerus near the shoulder; dorsal forearm near the elbow.
            Placement::P1 => ([0.3, 0.3], [V::new(0.0, -0.06, 0.045), V::new(0.02, -0.05, 0.035)], 0.2),
            // Biceps belly (anterior, mid humerus); forearm muscle belly.
            Placement::P2 => ([1.5, 1.2], [V::new(0.05, -0.15, 0.0), V::new(0.04, -0.09, 0.0)], 0.5),
        };
        let mount = [Segment::Upper, Segment::Forearm].map(|seg| {
            // Nominal: board z out of the skin, x down the segment.
            // Lateral sides for P1, anterior muscle bellies for P2.
            // In a pronation test the forearm board is on the back of the
            // hand, which faces laterally with the thumb forward.
            let nominal = match scenario.placement {
                _ if seg == Segment::Forearm && scenario.pronation_test => nominal_mount(V::new(0.0, 0.0, 1.0)),
                Placement::P1 => nominal_mount(V::new(0.0, 0.0, 1.0)),
                Placement::P2 => nominal_mount(V::new(1.0, 0.0, 0.0)),
            };
            let mis = match scenario.mounting {
                Mounting::Protocol => UnitQuaternion::from_euler_angles(
                    r.range(-10.0, 10.0).to_radians(),
                    r.range(-10.0, 10.0).to_radians(),
                    r.range(-10.0, 10.0).to_radians(),
                ),
                Mounting::Free => {
                    let q = r.rotation();
                    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
                }
            };
            nominal * mis
        });
        if let Some(p) = pronation_test.as_mut() {
            p.lower_from_s = t;
            t += p.bend_to_s - p.bend_from_s;
            p.lower_to_s = t;
            t += 2.0;
        }
        let mut duration_s = t;
        if let Some(w) = &scenario.walking {
            // One block, the whole walk: its effort drives soft tissue and
            // the shoulder's wander (the mean |θ̇| of a sine is 4·A·f).
            duration_s = w.duration_s;
            let velocity_dps = 4.0 * w.elbow_swing_deg * w.stride_hz;
            blocks = vec![Block { velocity_dps, start_s: -WALK_LEAD_S, end_s: w.duration_s }];
        }
        let (mut offset, mut skin_pronation) = (offset, skin_pronation);
        if pronation_test.is_some() {
            // On the back of the hand, which turns with the radius; the
            // strap lets it lag by a few per cent.
            offset[1] = V::new(0.0, -(subject.forearm_m + 0.06), 0.025);
            skin_pronation = p.range(0.93, 1.0);
        }
        Arm {
            incline: axis_angle(incline_axis, scenario.inclination_deg),
            scenario,
            subject,
            reps,
            blocks,
            duration_s,
            wander,
            tremor,
            pronation,
            sta,
            sta_gain_deg,
            mount,
            offset,
            skin_pronation,
            pronation_test,
        }
    }

    /// Elbow flexion (degrees, anatomical) and a muscle activity (0 at rest,
    /// ~1 in fast movement). Both are smooth in time: activity scales soft
    /// tissue and shoulder motion, and a jump in it would be a jump in pose.
    pub fn flexion(&self, t: f64) -> (f64, f64) {
        if let Some(p) = &self.pronation_test {
            return self.test_flexion(p, t);
        }
        let rest = self.subject.rest_flexion_deg;
        if let Some(w) = &self.scenario.walking {
            let phase = std::f64::consts::TAU * w.stride_hz * t - w.elbow_lag_rad;
            let theta = rest + walk_fade(t) * (w.elbow_mean_deg + w.elbow_swing_deg * phase.sin());
            return (theta, 0.6 * self.effort(t));
        }
        let i = self.reps.partition_point(|r| r.end_s <= t);
        let (theta, up) = match self.reps.get(i) {
            Some(r) if t >= r.start_s => {
                let s = (t - r.start_s) / (r.end_s - r.start_s);
                let up = if s < r.flex_fraction {
                    min_jerk(s / r.flex_fraction)
                } else {
                    1.0 - min_jerk((s - r.flex_fraction) / (1.0 - r.flex_fraction))
                };
                (rest + r.rom_deg * up, up)
            }
            _ => (rest, 0.0),
        };
        // Effort of the block (faster = more); plus holding the forearm up
        // against gravity.
        (theta, self.effort(t) * (0.5 + 0.5 * up))
    }

    /// The block's effort at `t` (faster = more; 0 outside the blocks,
    /// faded in and out over 1 s around each).
    fn effort(&self, t: f64) -> f64 {
        let mut envelope = 0.0f64;
        let mut effort = 0.0;
        for b in &self.blocks {
            let e = min_jerk((t - b.start_s + 0.5) / 1.0) * (1.0 - min_jerk((t - b.end_s + 0.5) / 1.0));
            if e > envelope {
                envelope = e;
                effort = 0.4 + 0.6 * (b.velocity_dps / 100.0).min(1.5);
            }
        }
        envelope * effort
    }

    /// Pronation in a pronation test, degrees, and how far through its
    /// excursion the repetition is (0 at the thumb-up pose, 1 at an end).
    pub fn test_pronation(&self, p: &PronationTest, t: f64) -> (f64, f64) {
        if t < p.bend_from_s {
            return (p.hang_deg, 0.0);
        }
        if t < p.bend_to_s || t >= p.lower_from_s {
            let s = if t < p.bend_to_s {
                min_jerk((t - p.bend_from_s) / (p.bend_to_s - p.bend_from_s))
            } else {
                1.0 - min_jerk((t - p.lower_from_s) / (p.lower_to_s - p.lower_from_s))
            };
            return (p.hang_deg + (p.hold_deg - p.hang_deg) * s, 0.0);
        }
        // Out and back: up to 1 at half of the span, 0 at both ends.
        let bump = |x: f64| if x < 0.5 { min_jerk(2.0 * x) } else { 1.0 - min_jerk(2.0 * x - 1.0) };
        let i = self.reps.partition_point(|r| r.end_s <= t);
        match self.reps.get(i) {
            Some(r) if t >= r.start_s => {
                let s = (t - r.start_s) / (r.end_s - r.start_s);
                let (deg, up) = if s < r.flex_fraction {
                    let u = bump(s / r.flex_fraction);
                    (r.rom_deg * u, u)
                } else {
                    let u = bump((s - r.flex_fraction) / (1.0 - r.flex_fraction));
                    (-r.supination_deg * u, u)
                };
                (p.hold_deg + deg, up)
            }
            _ => (p.hold_deg, 0.0),
        }
    }

    fn test_flexion(&self, p: &PronationTest, t: f64) -> (f64, f64) {
        let rest = self.subject.rest_flexion_deg;
        let (psi, up) = self.test_pronation(p, t);
        let activity = self.effort(t) * (0.5 + 0.5 * up);
        let theta = if t < p.bend_from_s || t >= p.lower_to_s {
            rest
        } else if t < p.bend_to_s {
            rest + (p.hold_flexion_deg - rest) * min_jerk((t - p.bend_from_s) / (p.bend_to_s - p.bend_from_s))
        } else if t >= p.lower_from_s {
            rest + (p.hold_flexion_deg - rest)
                * (1.0 - min_jerk((t - p.lower_from_s) / (p.lower_to_s - p.lower_from_s)))
        } else {
            let settle = min_jerk((t - p.bend_to_s) / 1.0);
            p.hold_flexion_deg
                + settle * (p.wobble_deg * (0.3 + activity) * p.wobble.at(t) + p.coupling * (psi - p.hold_deg))
        };
        (theta, activity)
    }

    fn upper_orientation(&self, t: f64, activity: f64, rel_flex: f64) -> Q {
        // Hanging arm: X_U = x, Y_U = z, Z_U = −y.
        let hanging = UnitQuaternion::from_basis_unchecked(&[V::x(), V::z(), -V::y()]);
        // Sitting still the shoulder barely moves (the boards calibrate
        // then); in movement it wanders by degrees.
        let amp = self.subject.wander_deg * (0.02 + activity);
        let w = V::new(self.wander[0].at(t), self.wander[1].at(t), self.wander[2].at(t)) * amp
            + V::new(self.tremor[0].at(t), self.tremor[1].at(t), self.tremor[2].at(t)) * 0.01;
        // The shoulder extends a little as the elbow flexes; walking, it
        // swings the arm forward and back.
        let swing = self
            .scenario
            .walking
            .map_or(0.0, |w| walk_fade(t) * w.shoulder_swing_deg * (std::f64::consts::TAU * w.stride_hz * t).sin());
        let co = V::new(0.0, -1.0, 0.0) * (swing - 4.0 * rel_flex);
        self.incline * UnitQuaternion::from_scaled_axis((w + co) * std::f64::consts::PI / 180.0) * hanging
    }

    fn sta(&self, seg: usize, t: f64, activity: f64) -> Q {
        let s = &self.sta[seg];
        let v = V::new(s[0].at(t), s[1].at(t), s[2].at(t))
            * (self.sta_gain_deg[seg] * self.scenario.soft_tissue_scale * activity).to_radians();
        UnitQuaternion::from_scaled_axis(v)
    }

    pub fn pose(&self, t: f64) -> Pose {
        self.pose_on(t, t)
    }

    /// The pose with the protocol's timeline at `timeline_t` and the slow
    /// random signals (shoulder wander, soft tissue) at `t`: a looping
    /// demonstration repeats the protocol without a jump in those.
    pub fn pose_on(&self, t: f64, timeline_t: f64) -> Pose {
        let (theta, activity) = self.flexion(timeline_t);
        let rel = (theta - self.subject.rest_flexion_deg) / self.subject.rom_deg;
        let (psi, wrist) = match &self.pronation_test {
            Some(p) => {
                let w = p.wrist_deg * activity;
                let wrist = V::new(p.wrist[0].at(t), 0.0, p.wrist[1].at(t)) * w;
                (self.test_pronation(p, timeline_t).0 + activity * self.pronation.at(t), wrist)
            }
            None => {
                // Written as before the scale, term by term: at 1 the
                // cohort is the same to the last bit.
                let k = self.scenario.pronation_coupling_scale;
                (
                    self.subject.pronation_rest_deg
                        + k * self.subject.pronation_coupling_deg * rel
                        + k * 5.0 * activity * self.pronation.at(t),
                    V::zeros(),
                )
            }
        };
        let q_u = self.upper_orientation(t, activity, rel);
        let carrying = self.scenario.carrying_deg.unwrap_or(self.subject.carrying_deg);
        let elbow = axis_angle(V::z(), theta) * axis_angle(V::x(), -carrying);
        let q_f = q_u * elbow;
        let skin = axis_angle(V::y(), self.skin_pronation * psi);
        let upper_sensor = q_u * self.sta(0, t, activity) * self.mount[0];
        // The hand's wrist flexion (about X) and deviation (about Z): none
        // but in a pronation test.
        let wrist = UnitQuaternion::from_scaled_axis(wrist * std::f64::consts::PI / 180.0);
        let forearm_sensor = q_f * skin * wrist * self.sta(1, t, activity) * self.mount[1];
        let stride = self.scenario.walking.map_or(V::zeros(), |w| {
            // Up twice a stride, sideways once (the body's forward speed is
            // steady: no force).
            let a = std::f64::consts::TAU * w.stride_hz * t;
            V::new(0.0, 0.3 * w.bounce_m * a.sin(), w.bounce_m * (2.0 * a).sin()) * walk_fade(t)
        });
        let shoulder = V::new(0.0, 0.0, 1.3)
            + stride
            + V::new(self.wander[1].at(t), self.wander[2].at(t), self.wander[0].at(t)) * 0.003 * (0.02 + activity);
        let elbow_pos = shoulder + q_u * V::new(0.0, -self.subject.upper_arm_m, 0.0);
        let upper_pos = shoulder + q_u * self.offset[0];
        let forearm_pos = elbow_pos + q_f * self.offset[1];
        Pose { upper_sensor, forearm_sensor, upper_pos, forearm_pos, flexion_deg: theta, pronation_deg: psi }
    }

    /// Body-frame angular velocity (rad/s) and specific force (m/s²) of a
    /// board, by central differences of the pose (step well below a sample).
    pub fn kinematics(&self, seg: Segment, t: f64) -> (V, V) {
        self.kinematics_on(seg, t, 0.0)
    }

    /// As [`kinematics`](Self::kinematics), the timeline running `shift`
    /// seconds behind `t` (see [`pose_on`](Self::pose_on)).
    pub fn kinematics_on(&self, seg: Segment, t: f64, shift: f64) -> (V, V) {
        let pose = |t: f64| self.pose_on(t, t - shift);
        let pick = |p: &Pose| match seg {
            Segment::Upper => (p.upper_sensor, p.upper_pos),
            Segment::Forearm => (p.forearm_sensor, p.forearm_pos),
        };
        let h = 5e-4;
        let (q0, _) = pick(&pose(t - h));
        let (q1, _) = pick(&pose(t + h));
        let omega = (q0.inverse() * q1).scaled_axis() / (2.0 * h);
        let hp = 2e-3;
        let (_, pa) = pick(&pose(t - hp));
        let (q, p) = pick(&pose(t));
        let (_, pb) = pick(&pose(t + hp));
        let acc = (pa - 2.0 * p + pb) / (hp * hp);
        let force = q.inverse() * (acc + V::new(0.0, 0.0, 9.806_65));
        (omega, force)
    }
}

/// A board's frame on a segment with its z axis along `out` (out of the
/// skin, in segment coordinates) and x pointing distally (−Y).
fn nominal_mount(out: V) -> Q {
    let x = -V::y();
    let z = out.normalize();
    let y = z.cross(&x);
    UnitQuaternion::from_basis_unchecked(&[x, y, z])
}
