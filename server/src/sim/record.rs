//! `gonio sim --record DIR`: a whole protocol session, faster than real
//! time and without ports: the real board loops on emulated parts, driven
//! over the real protocol, written in the offline CSV layouts.
//!
//! Layout (the one `gonio joint` and `gonio validate` read):
//! * `upper.csv`, `forearm.csv`: `t,gx,gy,gz,ax,ay,az` (s, rad/s, m/s²), the
//!   boards' calibrated samples on one host time base (t = 0 at Start);
//! * `encoder.csv`: `t,angle_deg`, zeroed at Start, on the encoder's clock;
//! * `truth.csv`: `t,flexion_deg,flexion_rel_deg,pronation_deg,block`
//!   (true anatomical values; `flexion_rel_deg` is relative to the pose at
//!   Start, as the encoder is);
//! * `meta.json`: scenario, subject, sensor errors, board set-up, figures.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use gonio_firmware::emulator::{VirtualEncoderBoard, VirtualImuBoard};
use gonio_firmware::lsm6dso32::registers::DataRate;
use gonio_firmware::processing::ProcessingSetup;
use gonio_firmware::protocol::{frame_command, Command, FrameDecoder, Report, MAX_ENCODED};
use gonio_firmware::time::TickUnwrapper;

use super::arm::{Arm, Scenario, Segment, Subject};
use super::imu::{ImuModel, SensorErrors};
use super::rng::Rng;

/// How the host drives the boards.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HostSetup {
    pub odr: u8,
    pub watermark: u16,
    pub gyro_cal_samples: u16,
    /// Still time before Start, for the gyroscope calibration.
    pub prep_s: f64,
    /// Gyroscope full scale (register bits).
    pub gyro_range: u8,
}

impl Default for HostSetup {
    fn default() -> Self {
        HostSetup {
            odr: DataRate::Hz104 as u8,
            watermark: 2,
            gyro_cal_samples: 400,
            prep_s: 6.0,
            gyro_range: gonio_firmware::lsm6dso32::MOVEMENT_GYRO_RANGE as u8,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuRow {
    pub t: f64,
    pub gyro: [f32; 3],
    pub accel: [f32; 3],
}

impl ImuRow {
    /// `t, gx, gy, gz, ax, ay, az`: a row of an `upper.csv`/`forearm.csv`,
    /// as `validation::fuse` and `joint_angles` take it.
    pub fn row(&self) -> [f64; 7] {
        let (g, a) = (self.gyro.map(f64::from), self.accel.map(f64::from));
        [self.t, g[0], g[1], g[2], a[0], a[1], a[2]]
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub t: f64,
    pub flexion_deg: f64,
    pub flexion_rel_deg: f64,
    pub pronation_deg: f64,
    pub block: i32,
}

#[derive(Debug, serde::Serialize)]
pub struct BoardMeta {
    pub device_id: u32,
    pub errors: SensorErrors,
    pub gyro_cal_std_dps: [f32; 3],
    pub gyro_bias_rad_s: [f32; 3],
    pub samples: usize,
    pub incomplete_samples: usize,
    pub rate_hz: f64,
}

#[derive(Debug, serde::Serialize)]
pub struct BlockFigures {
    pub velocity_target_dps: f64,
    /// Mean norm of the forearm gyroscope over the block (thesis' measure).
    pub forearm_gyro_norm_mean_dps: f64,
    pub start_s: f64,
    pub end_s: f64,
}

#[derive(Debug, serde::Serialize)]
pub struct Meta {
    pub format: &'static str,
    pub seed: u64,
    pub scenario: Scenario,
    pub subject: Subject,
    pub host: HostSetup,
    pub upper: BoardMeta,
    pub forearm: BoardMeta,
    pub encoder_clock_ppm: f64,
    pub encoder_rate_hz: f64,
    pub duration_s: f64,
    pub flexion_range_deg: [f64; 2],
    pub blocks: Vec<BlockFigures>,
    pub repetitions: Vec<super::arm::Repetition>,
}

pub struct Recording {
    pub upper: Vec<ImuRow>,
    pub forearm: Vec<ImuRow>,
    pub encoder: Vec<(f64, f64)>,
    pub truth: Vec<TruthRow>,
    pub meta: Meta,
}

/// Collects one board's reports.
struct Host {
    decoder: FrameDecoder,
    reports: Vec<Report>,
}

impl Host {
    fn new() -> Self {
        Host { decoder: FrameDecoder::new(), reports: Vec::new() }
    }

    fn take(&mut self, bytes: &mut Vec<u8>) -> Result<(), String> {
        for &b in bytes.iter() {
            if let Some(f) = self.decoder.push(b) {
                let body = f.map_err(|e| format!("bad frame from a virtual board: {e:?}"))?;
                self.reports.push(Report::decode(body.as_bytes()).map_err(|e| format!("{e:?}"))?);
            }
        }
        bytes.clear();
        Ok(())
    }
}

fn cmd(c: Command) -> Vec<u8> {
    let mut buf = [0u8; MAX_ENCODED + 1];
    let n = frame_command(&c, &mut buf);
    buf[..n].to_vec()
}

/// The command's direct answer, or an error naming it.
fn expect_ack(host: &mut Host, what: &str) -> Result<(), String> {
    match host.reports.drain(..).find(|r| matches!(r, Report::Ack { .. } | Report::Nack { .. })) {
        Some(Report::Ack { .. }) => Ok(()),
        other => Err(format!("{what}: board answered {other:?}")),
    }
}

/// Runs one subject through the scenario.
pub fn record(seed: u64, scenario: Scenario, host_setup: HostSetup) -> Result<Recording, String> {
    let subject = Subject::generate(seed);
    let arm = Arc::new(Arm::new(scenario.clone(), subject.clone()));
    let root = Rng::new(seed);
    let prep = host_setup.prep_s;
    let mut boards = Vec::new();
    let mut hosts = Vec::new();
    let mut errs = Vec::new();
    for (k, seg) in [Segment::Upper, Segment::Forearm].into_iter().enumerate() {
        let mut errors = SensorErrors::generate(&mut root.fork(10 + k as u64));
        errors.gyro_drift_dps_per_rt_s *= scenario.gyro_drift_scale;
        let model = ImuModel::new(arm.clone(), seg, errors.clone(), root.fork(20 + k as u64), prep);
        let mut out = Vec::new();
        let id = super::imu_id(seed, k as u32);
        let mut b = VirtualImuBoard::new(model, errors.freq_fine, id, &mut out);
        b.sensor().set_clock_residual_ppm(errors.clock_residual_ppm);
        let mut h = Host::new();
        h.take(&mut out)?;
        h.reports.clear();
        b.receive(
            &cmd(Command::SetConfig {
                seq: 1,
                odr: host_setup.odr,
                accel_range: 0,
                gyro_range: host_setup.gyro_range,
                watermark: host_setup.watermark,
            }),
            &mut out,
        );
        h.take(&mut out)?;
        expect_ack(&mut h, "SetConfig")?;
        b.receive(&cmd(Command::GyroCalibration { seq: 2, samples: host_setup.gyro_cal_samples }), &mut out);
        h.take(&mut out)?;
        expect_ack(&mut h, "GyroCalibration")?;
        boards.push(b);
        hosts.push(h);
        errs.push(errors);
    }
    let mut enc_out = Vec::new();
    let mut encoder = VirtualEncoderBoard::new(super::encoder_id(seed), &mut enc_out);
    encoder.clock_ppm = 40.0 * root.fork(30).normal();
    let enc_gain = 1.0 + 0.005 * root.fork(31).normal();
    let mut enc_host = Host::new();
    enc_host.take(&mut enc_out)?;
    enc_host.reports.clear();

    // Preparation: the subject rests while the boards calibrate.
    let step_us = 10_000;
    let prep_us = (prep * 1e6) as u64;
    let arm_angle = {
        let arm = arm.clone();
        move |t_true: f64| arm.flexion(t_true - prep).0
    };
    while boards[0].time_us() < prep_us {
        for (b, h) in boards.iter_mut().zip(hosts.iter_mut()) {
            let mut out = Vec::new();
            b.advance(step_us, &mut out);
            h.take(&mut out)?;
        }
        encoder.advance(step_us, &arm_angle, &mut enc_out);
        enc_host.take(&mut enc_out)?;
    }
    let mut cal = Vec::new();
    for (k, h) in hosts.iter_mut().enumerate() {
        let g = h.reports.drain(..).find_map(|r| if let Report::GyroCal(g) = r { Some(g) } else { None });
        let g = g.ok_or_else(|| format!("board {k}: no gyroscope calibration result after {prep} s"))?;
        if g.status != gonio_firmware::calibration::gyro::GyroCalStatus::Ok {
            return Err(format!("board {k}: gyroscope calibration {:?} (std {:?} dps)", g.status, g.std_dps));
        }
        cal.push(g);
    }
    // Start: all three at the same instant (the simulation's host is ideal).
    let mut setups = Vec::new();
    for (b, h) in boards.iter_mut().zip(hosts.iter_mut()) {
        let mut out = Vec::new();
        b.receive(&cmd(Command::Start { seq: 3 }), &mut out);
        h.take(&mut out)?;
        let c = h.reports.iter().find_map(|r| if let Report::Config(c) = r { Some(*c) } else { None });
        let c = c.ok_or("Start: no Config report")?;
        setups.push(ProcessingSetup::from_report(&c).ok_or("Config report with unknown codes")?);
        h.reports.clear();
    }
    encoder.receive(&cmd(Command::Zero { seq: 1 }), &mut enc_out);
    encoder.receive(&cmd(Command::Start { seq: 2 }), &mut enc_out);
    enc_host.take(&mut enc_out)?;
    enc_host.reports.clear();

    let end_us = prep_us + (arm.duration_s * 1e6) as u64 + 500_000;
    let mut rows: [Vec<ImuRow>; 2] = [Vec::new(), Vec::new()];
    let mut unwrap = [TickUnwrapper::new(), TickUnwrapper::new()];
    let mut incomplete = [0usize; 2];
    let mut encoder_rows = Vec::new();
    let mut enc_first: Option<u32> = None;
    let mut enc_unwrap = TickUnwrapper::new();
    let mut truth = Vec::new();
    let theta0 = arm.flexion(0.0).0;
    while boards[0].time_us() < end_us {
        for (k, (b, h)) in boards.iter_mut().zip(hosts.iter_mut()).enumerate() {
            let mut out = Vec::new();
            b.advance(step_us, &mut out);
            h.take(&mut out)?;
            for r in h.reports.drain(..) {
                let Report::Sample(s) = r else { continue };
                use gonio_firmware::protocol::sample_flags as sf;
                if s.flags & (sf::GYRO_VALID | sf::ACCEL_VALID | sf::TICKS_VALID) != 7 {
                    incomplete[k] += 1;
                    continue;
                }
                let (g, a) = setups[k].physical(s.gyro, s.accel);
                let t = gonio_firmware::time::seconds(unwrap[k].unwrap(s.ticks), setups[k].freq_fine);
                rows[k].push(ImuRow { t, gyro: g, accel: a });
            }
        }
        encoder.advance(step_us, |t| enc_gain * (arm_angle(t) - theta0) + theta0, &mut enc_out);
        enc_host.take(&mut enc_out)?;
        for r in enc_host.reports.drain(..) {
            let Report::Encoder(e) = r else { continue };
            let first = *enc_first.get_or_insert(e.time_us);
            let t = enc_unwrap.unwrap(e.time_us.wrapping_sub(first)) as f64 * 1e-6;
            let deg = gonio_firmware::encoder::position_degrees(e.position);
            encoder_rows.push((t, deg));
        }
        // Truth at 100 Hz on the true time base (t = 0 at Start).
        let t_arm = (boards[0].time_us() - prep_us) as f64 * 1e-6;
        let pose = arm.pose(t_arm);
        let block = arm.blocks.iter().position(|b| t_arm >= b.start_s && t_arm <= b.end_s).map_or(-1, |i| i as i32);
        truth.push(TruthRow {
            t: t_arm,
            flexion_deg: pose.flexion_deg,
            flexion_rel_deg: pose.flexion_deg - theta0,
            pronation_deg: pose.pronation_deg,
            block,
        });
    }
    let [upper, forearm] = rows;
    let rate = |r: &[ImuRow]| if r.len() > 1 { (r.len() - 1) as f64 / (r[r.len() - 1].t - r[0].t) } else { 0.0 };
    let blocks = arm
        .blocks
        .iter()
        .map(|b| {
            let norms: Vec<f64> = forearm
                .iter()
                .filter(|r| r.t >= b.start_s && r.t <= b.end_s)
                .map(|r| (r.gyro.iter().map(|g| f64::from(*g).powi(2)).sum::<f64>()).sqrt().to_degrees())
                .collect();
            BlockFigures {
                velocity_target_dps: b.velocity_dps,
                forearm_gyro_norm_mean_dps: norms.iter().sum::<f64>() / norms.len().max(1) as f64,
                start_s: b.start_s,
                end_s: b.end_s,
            }
        })
        .collect();
    let (lo, hi) =
        truth.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(r.flexion_deg), hi.max(r.flexion_deg)));
    let board_meta = |k: usize, rows: &[ImuRow], id: u32| BoardMeta {
        device_id: id,
        errors: errs[k].clone(),
        gyro_cal_std_dps: cal[k].std_dps,
        gyro_bias_rad_s: cal[k].bias,
        samples: rows.len(),
        incomplete_samples: incomplete[k],
        rate_hz: rate(rows),
    };
    let enc_rate = if encoder_rows.len() > 1 {
        (encoder_rows.len() - 1) as f64 / (encoder_rows[encoder_rows.len() - 1].0 - encoder_rows[0].0)
    } else {
        0.0
    };
    let meta = Meta {
        format: "gonio-recording/1",
        seed,
        scenario,
        subject,
        host: host_setup,
        upper: board_meta(0, &upper, super::imu_id(seed, 0)),
        forearm: board_meta(1, &forearm, super::imu_id(seed, 1)),
        encoder_clock_ppm: encoder.clock_ppm,
        encoder_rate_hz: enc_rate,
        duration_s: arm.duration_s,
        flexion_range_deg: [lo, hi],
        blocks,
        repetitions: arm.reps.clone(),
    };
    Ok(Recording { upper, forearm, encoder: encoder_rows, truth, meta })
}

impl Recording {
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let io = |e: std::io::Error| format!("{}: {e}", dir.display());
        let mut b = ryu::Buffer::new();
        for (name, rows) in [("upper.csv", &self.upper), ("forearm.csv", &self.forearm)] {
            let mut out = Vec::with_capacity(rows.len() * 80);
            out.extend_from_slice(crate::records::csv::IMU_COLUMNS.join(",").as_bytes());
            out.push(b'\n');
            for r in rows {
                out.extend_from_slice(b.format(r.t).as_bytes());
                for v in r.gyro.iter().chain(r.accel.iter()) {
                    out.push(b',');
                    out.extend_from_slice(b.format(*v).as_bytes());
                }
                out.push(b'\n');
            }
            std::fs::write(dir.join(name), out).map_err(io)?;
        }
        let mut out = String::from("t,angle_deg\n");
        for (t, a) in &self.encoder {
            out.push_str(&format!("{},{}\n", b.format(*t), a));
        }
        std::fs::write(dir.join("encoder.csv"), out).map_err(io)?;
        let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("truth.csv")).map_err(io)?);
        writeln!(f, "t,flexion_deg,flexion_rel_deg,pronation_deg,block").map_err(io)?;
        for r in &self.truth {
            writeln!(f, "{:.4},{:.4},{:.4},{:.4},{}", r.t, r.flexion_deg, r.flexion_rel_deg, r.pronation_deg, r.block)
                .map_err(io)?;
        }
        f.flush().map_err(io)?;
        let meta = serde_json::to_string_pretty(&self.meta).map_err(|e| e.to_string())?;
        std::fs::write(dir.join("meta.json"), meta + "\n").map_err(io)
    }
}
