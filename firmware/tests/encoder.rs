//! The AMT20 bridge: driver against the emulated part, and its loop.

mod common;
use common::{cmd, reports};

use gonio_firmware::emulator::{Amt20Emulator, VirtualEncoderBoard};
use gonio_firmware::encoder::{Amt20, Amt20Error};
use gonio_firmware::protocol::{Command, DeviceKind, ErrorCode, EventCode, Report};

#[test]
fn driver_reads_12_bit_positions() {
    let mut e = Amt20::new(Amt20Emulator::default());
    for deg in [0.0, 0.088, 90.0, 180.0, 359.9] {
        e.spi().set_angle_deg(deg);
        let p = e.read_position().unwrap();
        assert_eq!(p, ((deg / 360.0 * 4096.0_f64).round() as u16) % 4096);
    }
    e.spi().busy_polls = 5;
    e.spi().set_angle_deg(45.0);
    assert_eq!(e.read_position().unwrap(), 512);
    e.set_zero_point().unwrap();
    e.spi().disconnected = true;
    assert_eq!(e.read_position(), Err(Amt20Error::NoAnswer));
}

#[test]
fn bridge_streams_zeroed_angles_at_200_hz() {
    let mut out = Vec::new();
    let mut b = VirtualEncoderBoard::new(7, &mut out);
    assert_eq!(reports(&out), vec![Report::Event { code: EventCode::Boot, detail: 1 }]);
    let ask = |b: &mut VirtualEncoderBoard, c| {
        let mut out = Vec::new();
        b.receive(&cmd(c), &mut out);
        reports(&out)
    };
    assert!(
        matches!(ask(&mut b, Command::Identify { seq: 1 }).as_slice(), [Report::Identity(i)] if i.kind == DeviceKind::Encoder)
    );
    // The arm rests at 30° on the encoder's own scale: zero there.
    b.encoder().set_angle_deg(30.0);
    assert_eq!(ask(&mut b, Command::Zero { seq: 2 }), vec![Report::Ack { seq: 2, command: 0x0D }]);
    assert_eq!(ask(&mut b, Command::Start { seq: 3 }), vec![Report::Ack { seq: 3, command: 0x02 }]);
    let mut out = Vec::new();
    // 1 s of a 0→90° ramp on top of the 30° rest.
    b.advance(1_000_000, |t| 30.0 + 90.0 * t.min(1.0), &mut out);
    let s: Vec<_> =
        reports(&out).into_iter().filter_map(|r| if let Report::Encoder(e) = r { Some(e) } else { None }).collect();
    assert!((199..=201).contains(&s.len()), "{}", s.len());
    for (i, w) in s.windows(2).enumerate() {
        assert_eq!(w[1].seq, w[0].seq + 1);
        // The first reading comes at the first 1 ms loop tick after Start.
        if i > 0 {
            assert_eq!(w[1].time_us - w[0].time_us, 5000);
        }
    }
    let last_deg = f64::from(s.last().unwrap().position) * 360.0 / 4096.0;
    assert!((last_deg - 90.0).abs() < 0.2, "{last_deg}");
    assert_eq!(
        ask(&mut b, Command::GyroCalibration { seq: 4, samples: 1 }),
        vec![Report::Nack { seq: 4, command: 0x04, error: ErrorCode::NotSupported }]
    );
    assert_eq!(ask(&mut b, Command::Stop { seq: 5 }), vec![Report::Ack { seq: 5, command: 0x03 }]);
}
