//! The acquisition loop end to end: virtual board (real loop, emulated
//! sensor) ↔ protocol, as the host sees it.
#![allow(clippy::needless_range_loop)]

mod common;
use common::{cmd, reports, samples};

use gonio_firmware::calibration::gyro::GyroCalStatus;
use gonio_firmware::calibration::Calibration;
use gonio_firmware::emulator::{Reading, Still, VirtualImuBoard};
use gonio_firmware::fusion::Algorithm;
use gonio_firmware::lsm6dso32::registers::DataRate;
use gonio_firmware::lsm6dso32::Config;
use gonio_firmware::processing::{ProcessingSetup, SampleProcessor};
use gonio_firmware::protocol::{sample_flags, Command, DeviceKind, DeviceState, ErrorCode, EventCode, Report};

fn board(source: impl gonio_firmware::emulator::MotionSource + Send + 'static, ff: i8) -> VirtualImuBoard {
    let mut out = Vec::new();
    let b = VirtualImuBoard::new(source, ff, 0xC0FFEE, &mut out);
    assert_eq!(reports(&out), vec![Report::Event { code: EventCode::Boot, detail: 1 }]);
    b
}

fn ask(b: &mut VirtualImuBoard, c: Command) -> Vec<Report> {
    let mut out = Vec::new();
    b.receive(&cmd(c), &mut out);
    reports(&out)
}

fn run(b: &mut VirtualImuBoard, seconds: f64) -> Vec<Report> {
    let mut out = Vec::new();
    b.advance((seconds * 1e6) as u64, &mut out);
    reports(&out)
}

fn small_watermark(b: &mut VirtualImuBoard) {
    let r =
        ask(b, Command::SetConfig { seq: 9, odr: DataRate::Hz104 as u8, accel_range: 0, gyro_range: 0, watermark: 2 });
    assert_eq!(r, vec![Report::Ack { seq: 9, command: 0x06 }]);
}

#[test]
fn identify_and_status() {
    let mut b = board(Still::default(), 0);
    match ask(&mut b, Command::Identify { seq: 3 }).as_slice() {
        [Report::Identity(i)] => {
            assert_eq!((i.seq, i.kind, i.device_id), (3, DeviceKind::Imu, 0xC0FFEE));
        }
        other => panic!("{other:?}"),
    }
    match ask(&mut b, Command::GetStatus { seq: 4 }).as_slice() {
        [Report::Status(s)] => assert_eq!((s.seq, s.state), (4, DeviceState::Idle)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn streams_at_the_real_rate_with_config_first() {
    let ff = 8; // +1.2 % oscillator
    let mut b = board(Still::default(), ff);
    small_watermark(&mut b);
    let r = ask(&mut b, Command::Start { seq: 1 });
    assert_eq!(r[0], Report::Ack { seq: 1, command: 0x02 });
    let Report::Config(c) = r[1] else { panic!("{r:?}") };
    assert_eq!((c.freq_fine, c.watermark, c.algorithm), (ff, 2, Algorithm::Complementary));
    let s = samples(&run(&mut b, 10.0));
    // 104 Hz × 1.012 for 10 s, minus what still sits in the FIFO.
    let expect = 104.0 * 1.012 * 10.0;
    assert!((s.len() as f64 - expect).abs() <= 3.0, "{} samples", s.len());
    for (i, w) in s.windows(2).enumerate() {
        assert_eq!(w[1].seq, w[0].seq + 1, "gap at {i}");
        let dticks = w[1].ticks.wrapping_sub(w[0].ticks);
        // One ODR period in ticks: 40000·k / (104·k) ≈ 384.6.
        assert!((384..=386).contains(&dticks), "dticks {dticks}");
        assert_eq!(w[1].flags & (sample_flags::GYRO_VALID | sample_flags::ACCEL_VALID | sample_flags::TICKS_VALID), 7);
    }
    // Flat and still: orientation stays level.
    let q = s.last().unwrap().quat;
    assert!(q[1].abs() < 1e-3 && q[2].abs() < 1e-3, "{q:?}");
    assert_eq!(ask(&mut b, Command::Stop { seq: 2 }).last(), Some(&Report::Ack { seq: 2, command: 0x03 }));
    assert!(samples(&run(&mut b, 1.0)).is_empty(), "nothing after stop");
}

#[test]
fn timestamp_wrap_does_not_disturb_the_stream() {
    let mut b = board(Still { gyro_dps: [0.0, 0.0, 10.0] }, 0);
    small_watermark(&mut b);
    ask(&mut b, Command::Start { seq: 1 });
    // Half a second before the 32-bit counter wraps.
    b.sensor().set_timestamp_offset(u32::MAX - 20_000);
    let s = samples(&run(&mut b, 2.0));
    assert!(s.windows(2).any(|w| w[1].ticks < w[0].ticks), "no wrap seen");
    for w in s.windows(2) {
        assert!((384..=386).contains(&w[1].ticks.wrapping_sub(w[0].ticks)));
    }
    // 10 dps about z for ~2 s: heading turned by ≈ 20°, no jump at the wrap.
    let q = s.last().unwrap().quat;
    let yaw = 2.0 * q[3].atan2(q[0]);
    assert!((yaw.to_degrees() - 10.0 * (s.len() as f32 - 1.0) / 104.0).abs() < 0.5, "yaw {}", yaw.to_degrees());
}

#[test]
fn gyro_calibration_measures_the_bias_and_rejects_movement() {
    let bias = [0.7, -0.35, 0.2];
    let mut b = board(Still { gyro_dps: bias }, 0);
    small_watermark(&mut b);
    assert_eq!(
        ask(&mut b, Command::GyroCalibration { seq: 5, samples: 400 }),
        vec![Report::Ack { seq: 5, command: 0x04 }]
    );
    assert_eq!(
        ask(&mut b, Command::Start { seq: 6 }),
        vec![Report::Nack { seq: 6, command: 0x02, error: ErrorCode::Busy }]
    );
    let r = run(&mut b, 5.0);
    let cal = r.iter().find_map(|r| if let Report::GyroCal(g) = r { Some(*g) } else { None }).expect("result");
    assert_eq!(cal.status, GyroCalStatus::Ok);
    assert_eq!(cal.samples, 400);
    for i in 0..3 {
        // Quantised to 8.75 mdps.
        assert!((cal.bias[i].to_degrees() as f64 - bias[i]).abs() < 0.005, "{:?}", cal.bias);
    }
    // The new bias is applied and reported.
    let Some(Report::Config(c)) = ask(&mut b, Command::GetConfig { seq: 7 }).pop() else { panic!() };
    assert_eq!(c.calibration.gyro_bias, cal.bias);

    // A board being handled: a 3 dps wobble.
    let mut moving =
        board(|t: f64| Reading { gyro_dps: [3.0 * (t * 20.0).sin(), 0.0, 0.0], accel_g: [0.0, 0.0, 1.0] }, 0);
    small_watermark(&mut moving);
    ask(&mut moving, Command::GyroCalibration { seq: 1, samples: 200 });
    let r = run(&mut moving, 3.0);
    let cal = r.iter().find_map(|r| if let Report::GyroCal(g) = r { Some(*g) } else { None }).unwrap();
    assert_eq!(cal.status, GyroCalStatus::Moved);
    let Some(Report::Config(c)) = ask(&mut moving, Command::GetConfig { seq: 2 }).pop() else { panic!() };
    assert_eq!(c.calibration.gyro_bias, [0.0; 3], "a rejected calibration is not applied");
}

#[test]
fn six_position_calibration_over_the_protocol() {
    use std::sync::{Arc, Mutex};
    // The board's accelerometer has scale, cross-axis and offset errors;
    // the test turns the board into each position in turn.
    let up = Arc::new(Mutex::new([1.0, 0.0, 0.0f64]));
    let k = [[1.02, 0.01, 0.0], [-0.01, 0.98, 0.02], [0.0, 0.015, 1.04]];
    let off = [0.03, -0.02, 0.05];
    let u = up.clone();
    let mut b = board(
        move |_t: f64| {
            let g = *u.lock().unwrap();
            let a = [0, 1, 2].map(|i| k[i][0] * g[0] + k[i][1] * g[1] + k[i][2] * g[2] + off[i]);
            Reading { gyro_dps: [0.0; 3], accel_g: a }
        },
        0,
    );
    small_watermark(&mut b);
    let ups = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for p in 0..6u8 {
        let s = if p < 3 { 1.0 } else { -1.0 };
        *up.lock().unwrap() = ups[usize::from(p % 3)].map(|v| v * s);
        assert_eq!(ask(&mut b, Command::AccelCalCapture { seq: p, position: p, samples: 100 }).len(), 1);
        let r = run(&mut b, 1.5);
        assert!(r.iter().any(|r| matches!(r, Report::AccelPosition { position, .. } if *position == p)), "{r:?}");
    }
    let r = ask(&mut b, Command::AccelCalCompute { seq: 42 });
    assert_eq!(r[0], Report::Ack { seq: 42, command: 0x0A });
    let Report::AccelCal { error: 0, captured: 0x3F, calibration } = r[1] else { panic!("{r:?}") };
    // Applied: a tilted board now reads its true gravity direction.
    let tilt = [0.0, 0.6, 0.8];
    let raw = [0, 1, 2].map(|i| (k[i][0] * tilt[0] + k[i][1] * tilt[1] + k[i][2] * tilt[2] + off[i]) as f32);
    let counts = raw.map(|g| (g / 0.000122).round() as i16);
    let scales = gonio_firmware::calibration::Scales::of(&Config::default());
    let a = calibration.accel(&scales, counts).map(|v| v / 9.80665);
    for i in 0..3 {
        assert!((a[i] - tilt[i] as f32).abs() < 0.01, "{a:?}");
    }
}

#[test]
fn bad_commands_get_clear_errors_and_garbage_is_survived() {
    let mut b = board(Still::default(), 0);
    // Unknown command type 0x3E with seq 17.
    let mut raw = [0u8; gonio_firmware::protocol::MAX_ENCODED + 1];
    let n = gonio_firmware::protocol::frame(&[0x3E, 17], &mut raw);
    let mut out = Vec::new();
    b.receive(&raw[..n], &mut out);
    assert_eq!(reports(&out), vec![Report::Nack { seq: 17, command: 0x3E, error: ErrorCode::UnknownCommand }]);
    // Truncated SetConfig.
    let mut buf = [0u8; gonio_firmware::protocol::MAX_ENCODED + 1];
    let n = gonio_firmware::protocol::frame(&[0x06, 8, 4], &mut buf);
    let mut out = Vec::new();
    b.receive(&buf[..n], &mut out);
    assert_eq!(reports(&out), vec![Report::Nack { seq: 8, command: 0x06, error: ErrorCode::BadLength }]);
    // Out-of-range values.
    assert_eq!(
        ask(&mut b, Command::SetConfig { seq: 1, odr: 0x0F, accel_range: 0, gyro_range: 0, watermark: 2 }),
        vec![Report::Nack { seq: 1, command: 0x06, error: ErrorCode::BadValue }]
    );
    assert_eq!(
        ask(&mut b, Command::AccelCalCapture { seq: 2, position: 6, samples: 10 }),
        vec![Report::Nack { seq: 2, command: 0x09, error: ErrorCode::BadValue }]
    );
    assert_eq!(
        ask(&mut b, Command::Zero { seq: 3 }),
        vec![Report::Nack { seq: 3, command: 0x0D, error: ErrorCode::NotSupported }]
    );
    // Line noise, then a valid command: the noise is reported, the command works.
    let mut out = Vec::new();
    let mut noise: Vec<u8> = (0..500u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
    noise.push(0);
    b.receive(&noise, &mut out);
    let r = reports(&out);
    assert!(
        !r.is_empty()
            && r.iter().all(|r| matches!(r, Report::Event { code: EventCode::RxFrameError, .. } | Report::Nack { .. })),
        "{r:?}"
    );
    assert!(matches!(ask(&mut b, Command::Identify { seq: 1 }).as_slice(), [Report::Identity(_)]));
}

#[test]
fn missing_sensor_answers_with_fault() {
    let mut emu = gonio_firmware::emulator::Lsm6dso32Emulator::new(Still::default(), 0);
    emu.faults.disconnected = true;
    let clock = gonio_firmware::emulator::board::SimClock::default();
    let mut app = gonio_firmware::app::ImuApp::new(emu, clock, 1);
    let mut uart = gonio_firmware::emulator::board::Uart::default();
    app.boot(&mut uart);
    assert_eq!(
        reports(&uart.0),
        vec![
            Report::Event { code: EventCode::Boot, detail: 0 },
            Report::Event { code: EventCode::SensorFault, detail: 0 }
        ]
    );
    let mut uart = gonio_firmware::emulator::board::Uart::default();
    app.receive(&cmd(Command::Start { seq: 4 }), &mut uart);
    assert_eq!(reports(&uart.0), vec![Report::Nack { seq: 4, command: 0x02, error: ErrorCode::SensorFault }]);
}

#[test]
fn stalled_sensor_is_detected_while_streaming() {
    let mut b = board(Still::default(), 0);
    small_watermark(&mut b);
    ask(&mut b, Command::Start { seq: 1 });
    assert!(!samples(&run(&mut b, 1.0)).is_empty());
    b.sensor().faults.disconnected = true;
    let r = run(&mut b, 1.0);
    let faults = r.iter().filter(|r| matches!(r, Report::Event { code: EventCode::SensorFault, .. })).count();
    assert_eq!(faults, 1, "one fault event, then silence");
    assert!(
        !r.iter().any(|r| matches!(r, Report::Event { code: EventCode::FifoOverrun, .. })),
        "all-ones is not an overrun"
    );
    match ask(&mut b, Command::GetStatus { seq: 2 }).as_slice() {
        [Report::Status(s)] => assert_eq!(s.state, DeviceState::Fault),
        other => panic!("{other:?}"),
    }
}

#[test]
fn host_reprocessing_reproduces_the_board_exactly() {
    // A board turning irregularly, with a known bias loaded.
    let mut b = board(
        |t: f64| Reading {
            gyro_dps: [40.0 * (1.3 * t).sin(), 25.0 * (0.7 * t).cos(), 60.0 * (0.4 * t).sin()],
            accel_g: [0.1 * (2.0 * t).sin(), 0.05, 1.0],
        },
        -5,
    );
    small_watermark(&mut b);
    let cal = Calibration { gyro_bias: [0.001, -0.002, 0.0005], ..Calibration::default() };
    ask(&mut b, Command::SetCalibration { seq: 1, calibration: cal });
    for algorithm in Algorithm::ALL {
        ask(&mut b, Command::SelectAlgorithm { seq: 2, algorithm, params: [0.0; 4] });
        let start = ask(&mut b, Command::Start { seq: 3 });
        let Report::Config(c) = start[1] else { panic!() };
        let s = samples(&run(&mut b, 5.0));
        ask(&mut b, Command::Stop { seq: 4 });
        let config = Config { watermark_samples: c.watermark, ..Config::default() };
        let mut p =
            SampleProcessor::new(ProcessingSetup::new(config, c.freq_fine, c.calibration, c.algorithm, c.params));
        for x in &s {
            let f = x.flags;
            let out = p.process(
                (f & sample_flags::TICKS_VALID != 0).then_some(x.ticks),
                (f & sample_flags::GYRO_VALID != 0).then_some(x.gyro),
                (f & sample_flags::ACCEL_VALID != 0).then_some(x.accel),
            );
            assert_eq!(out.quat.to_array(), x.quat, "{algorithm:?} seq {}", x.seq);
        }
        assert!(s.len() > 500);
    }
}
