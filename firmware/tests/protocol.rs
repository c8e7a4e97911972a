//! Frames and messages: round trips, corruption, garbage.

mod common;
use common::cmd;

use gonio_firmware::calibration::gyro::GyroCalStatus;
use gonio_firmware::calibration::Calibration;
use gonio_firmware::fusion::Algorithm;
use gonio_firmware::protocol::*;
use proptest::prelude::*;

fn all_commands() -> Vec<Command> {
    let cal = Calibration {
        gyro_bias: [0.1, -0.2, 0.3],
        accel_matrix: [[1.0, 0.01, 0.0], [0.0, 0.99, 0.02], [0.0, 0.0, 1.01]],
        accel_offset: [0.01, 0.02, -0.03],
    };
    vec![
        Command::Identify { seq: 1 },
        Command::Start { seq: 2 },
        Command::Stop { seq: 3 },
        Command::GyroCalibration { seq: 4, samples: 4000 },
        Command::SelectAlgorithm { seq: 5, algorithm: Algorithm::Ekf, params: [0.3, 0.5, 0.2, 0.0] },
        Command::SetConfig { seq: 6, odr: 4, accel_range: 0, gyro_range: 0, watermark: 39 },
        Command::GetConfig { seq: 7 },
        Command::GetStatus { seq: 8 },
        Command::AccelCalCapture { seq: 9, position: 5, samples: 500 },
        Command::AccelCalCompute { seq: 10 },
        Command::SetCalibration { seq: 11, calibration: cal },
        Command::SetRole { seq: 12, role: Role::Forearm },
        Command::Zero { seq: 13 },
    ]
}

fn all_reports() -> Vec<Report> {
    let cal = Calibration::default();
    vec![
        Report::Ack { seq: 1, command: 2 },
        Report::Nack { seq: 1, command: 2, error: ErrorCode::Busy },
        Report::Identity(Identity {
            seq: 3,
            kind: DeviceKind::Encoder,
            device_id: 0xDEADBEEF,
            firmware: [1, 2, 3],
            role: Role::Encoder,
        }),
        Report::Config(ConfigReport {
            seq: 4,
            odr: 4,
            accel_range: 0,
            gyro_range: 0,
            watermark: 2,
            freq_fine: -9,
            algorithm: Algorithm::Madgwick,
            params: [0.1, 0.0, 0.0, 0.0],
            calibration: cal,
        }),
        Report::Status(StatusReport {
            seq: 5,
            state: DeviceState::Streaming,
            led: true,
            counters: StatusCounters {
                samples: 1,
                fifo_overruns: 2,
                parity_errors: 3,
                unknown_tags: 4,
                incomplete_samples: 5,
                rx_frame_errors: 6,
            },
            last_error: 7,
        }),
        Report::Sample(Sample {
            seq: 123456,
            ticks: u32::MAX,
            flags: 0x2F,
            gyro: [-32768, 0, 32767],
            accel: [1, -1, 8196],
            quat: [1.0, 0.0, -0.0, 0.5],
        }),
        Report::GyroCal(GyroCalReport {
            status: GyroCalStatus::Moved,
            samples: 4000,
            bias: [0.01, 0.02, 0.03],
            std_dps: [0.4, 0.1, 0.1],
        }),
        Report::AccelPosition { position: 2, mean_g: [0.0, 0.01, 1.0], std_g: [0.001; 3] },
        Report::AccelCal { error: 0, captured: 0x3F, calibration: cal },
        Report::Encoder(EncoderSample { seq: 9, time_us: 1_000_000, position: 4095, flags: 0 }),
        Report::Event { code: EventCode::FifoOverrun, detail: 77 },
    ]
}

fn decode_stream(bytes: &[u8]) -> (Vec<Result<Body, FrameError>>, LinkStats) {
    let mut d = FrameDecoder::new();
    let out = bytes.iter().filter_map(|&b| d.push(b)).collect();
    (out, d.stats)
}

#[test]
fn every_message_round_trips() {
    for c in all_commands() {
        let (frames, _) = decode_stream(&cmd(c));
        assert_eq!(Command::decode(frames[0].unwrap().as_bytes()), Ok(c));
    }
    for r in all_reports() {
        let mut buf = [0u8; MAX_ENCODED + 1];
        let n = frame_report(&r, &mut buf);
        assert!(!buf[..n - 1].contains(&0), "COBS leaves no zero inside");
        let (frames, _) = decode_stream(&buf[..n]);
        assert_eq!(Report::decode(frames[0].unwrap().as_bytes()), Ok(r));
    }
}

#[test]
fn every_single_bit_flip_is_caught() {
    // Exhaustive over every bit of every report: a flipped bit never
    // yields a valid frame (CRC-16 catches all single-bit errors; a flip
    // that creates a delimiter splits the frame into two invalid ones).
    let mut checked = 0;
    for r in all_reports() {
        let mut buf = [0u8; MAX_ENCODED + 1];
        let n = frame_report(&r, &mut buf);
        for bit in 0..(n - 1) * 8 {
            let mut bad = buf[..n].to_vec();
            bad[bit / 8] ^= 1 << (bit % 8);
            let (frames, stats) = decode_stream(&bad);
            assert!(frames.iter().all(|f| f.is_err()), "{r:?} bit {bit}");
            assert_eq!(stats.frames, 0);
            checked += 1;
        }
    }
    assert!(checked > 2000);
}

#[test]
fn truncation_and_concatenation() {
    let mut stream = Vec::new();
    for r in all_reports() {
        let mut buf = [0u8; MAX_ENCODED + 1];
        let n = frame_report(&r, &mut buf);
        stream.extend_from_slice(&buf[..n]);
    }
    // Cut the stream in the middle of the fourth frame and lose 5 bytes:
    // that frame fails, every other one survives.
    let cut = stream.iter().enumerate().filter(|(_, b)| **b == 0).nth(2).unwrap().0 + 10;
    let mut damaged = stream.clone();
    damaged.drain(cut..cut + 5);
    let (frames, stats) = decode_stream(&damaged);
    let good: Vec<Report> =
        frames.iter().filter_map(|f| f.ok()).map(|b| Report::decode(b.as_bytes()).unwrap()).collect();
    let mut expect = all_reports();
    expect.remove(3);
    assert_eq!(good, expect);
    assert_eq!(stats.frame_errors(), 1);
}

#[test]
fn oversize_garbage_resynchronises() {
    let mut bytes = vec![0x55u8; 1000];
    bytes.push(0);
    bytes.extend(cmd(Command::Identify { seq: 1 }));
    let (frames, stats) = decode_stream(&bytes);
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].unwrap_err(), FrameError::TooLong);
    assert_eq!(Command::decode(frames[1].unwrap().as_bytes()), Ok(Command::Identify { seq: 1 }));
    assert_eq!(stats.oversize_frames, 1);
}

#[test]
fn bad_payloads_are_refused() {
    assert_eq!(Command::decode(&[]), Err(DecodeError::Empty));
    assert_eq!(Command::decode(&[0x7F, 1]), Err(DecodeError::UnknownType(0x7F)));
    assert_eq!(Command::decode(&[0x04, 1]), Err(DecodeError::BadLength { kind: 0x04, len: 1 }));
    let mut sel = vec![0x05, 1, 99];
    sel.extend([0u8; 16]);
    assert_eq!(Command::decode(&sel), Err(DecodeError::BadValue { kind: 0x05 }));
    let mut nan = vec![0x05, 1, 1];
    nan.extend(f32::NAN.to_le_bytes());
    nan.extend([0u8; 12]);
    assert_eq!(Command::decode(&nan), Err(DecodeError::BadValue { kind: 0x05 }));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary bytes never panic the decoder, and whatever it accepts is
    /// a well-formed frame that re-encodes to itself.
    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let (frames, stats) = decode_stream(&bytes);
        prop_assert_eq!(stats.bytes, bytes.len() as u64);
        for f in frames.into_iter().flatten() {
            let body = f.as_bytes();
            let mut buf = [0u8; MAX_ENCODED + 1];
            let n = frame(body, &mut buf);
            let (again, _) = decode_stream(&buf[..n]);
            let round = again[0].unwrap();
            prop_assert_eq!(round.as_bytes(), body);
            let _ = Command::decode(body);
            let _ = Report::decode(body);
        }
    }

    /// Valid frames survive any garbage between them.
    #[test]
    fn frames_survive_interleaved_noise(noise in proptest::collection::vec(any::<u8>(), 0..200), seq in any::<u8>()) {
        let mut bytes = cmd(Command::GetStatus { seq });
        bytes.extend(&noise);
        bytes.push(0);
        bytes.extend(cmd(Command::Identify { seq }));
        let (frames, _) = decode_stream(&bytes);
        let ok: Vec<_> = frames.iter().filter_map(|f| f.ok()).filter_map(|b| Command::decode(b.as_bytes()).ok()).collect();
        prop_assert_eq!(ok.first(), Some(&Command::GetStatus { seq }));
        prop_assert_eq!(ok.last(), Some(&Command::Identify { seq }));
    }
}
