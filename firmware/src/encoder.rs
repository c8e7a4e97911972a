//! The reference encoder: a CUI AMT20 (12-bit absolute, SPI) read by a small
//! bridge board that speaks the same framed protocol as the IMU boards.

use embedded_hal::spi::{Operation, SpiDevice};
use embedded_io::Write;

use crate::app::{send, FIRMWARE_VERSION};
use crate::protocol::{
    Command, DecodeError, DeviceKind, DeviceState, EncoderSample, ErrorCode, EventCode, FrameDecoder, Identity, Report,
    Role, StatusCounters, StatusReport,
};

/// AMT20 SPI commands (datasheet: one byte per chip select, ≥ 20 µs apart).
pub mod amt20 {
    pub const NOP: u8 = 0x00;
    pub const READ_POSITION: u8 = 0x10;
    pub const SET_ZERO: u8 = 0x70;
    /// Answer while the encoder has nothing ready.
    pub const WAIT: u8 = 0xA5;
    /// Answer once a zero point has been stored.
    pub const ZERO_DONE: u8 = 0x80;
    pub const COUNTS: u16 = 4096;
}

/// A position relative to the zero in degrees, in (−180°, 180°]: the
/// elbow extends a little past its zero as often as it flexes.
pub fn position_degrees(position: u16) -> f64 {
    let deg = f64::from(position % amt20::COUNTS) * 360.0 / f64::from(amt20::COUNTS);
    if deg > 180.0 {
        deg - 360.0
    } else {
        deg
    }
}

/// Polls (each a 1-byte transfer) before giving up on an answer.
const MAX_POLLS: usize = 100;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Amt20Error<E> {
    Spi(E),
    /// No echo of the command within `MAX_POLLS` transfers.
    NoAnswer,
}

pub struct Amt20<S> {
    spi: S,
}

impl<S: SpiDevice> Amt20<S> {
    pub fn new(spi: S) -> Self {
        Amt20 { spi }
    }

    pub fn spi(&mut self) -> &mut S {
        &mut self.spi
    }

    fn xfer(&mut self, byte: u8) -> Result<u8, Amt20Error<S::Error>> {
        let mut b = [byte];
        self.spi
            .transaction(&mut [Operation::DelayNs(20_000), Operation::TransferInPlace(&mut b)])
            .map_err(Amt20Error::Spi)?;
        Ok(b[0])
    }

    /// rd_pos: send 0x10, poll with NOPs until it is echoed, then MSB, LSB.
    pub fn read_position(&mut self) -> Result<u16, Amt20Error<S::Error>> {
        let mut r = self.xfer(amt20::READ_POSITION)?;
        for _ in 0..MAX_POLLS {
            if r == amt20::READ_POSITION {
                let msb = self.xfer(amt20::NOP)?;
                let lsb = self.xfer(amt20::NOP)?;
                return Ok((u16::from(msb & 0x0F) << 8) | u16::from(lsb));
            }
            r = self.xfer(amt20::NOP)?;
        }
        Err(Amt20Error::NoAnswer)
    }

    /// set_zero_point: stores the current position as zero in the encoder's
    /// EEPROM. It takes effect after a power cycle, which is why the bridge
    /// zeroes in software (see [`EncoderApp`]) and this is for set-up only.
    pub fn set_zero_point(&mut self) -> Result<(), Amt20Error<S::Error>> {
        let mut r = self.xfer(amt20::SET_ZERO)?;
        for _ in 0..MAX_POLLS {
            if r == amt20::ZERO_DONE {
                return Ok(());
            }
            r = self.xfer(amt20::NOP)?;
        }
        Err(Amt20Error::NoAnswer)
    }
}

/// Microseconds since boot, wrapping.
pub trait MicrosClock {
    fn now_us(&self) -> u32;
}

/// Default streaming period: 200 Hz, twice the IMU rate.
pub const DEFAULT_PERIOD_US: u32 = 5_000;

pub struct EncoderApp<S, C> {
    enc: Amt20<S>,
    clock: C,
    device_id: u32,
    rx: FrameDecoder,
    streaming: bool,
    zero: u16,
    period_us: u32,
    next_us: u32,
    seq: u32,
    read_errors: u32,
    last_error: u8,
}

impl<S: SpiDevice, C: MicrosClock> EncoderApp<S, C> {
    pub fn new(spi: S, clock: C, device_id: u32) -> Self {
        EncoderApp {
            enc: Amt20::new(spi),
            clock,
            device_id,
            rx: FrameDecoder::new(),
            streaming: false,
            zero: 0,
            period_us: DEFAULT_PERIOD_US,
            next_us: 0,
            seq: 0,
            read_errors: 0,
            last_error: 0,
        }
    }

    pub fn spi(&mut self) -> &mut S {
        self.enc.spi()
    }

    pub fn boot<W: Write>(&mut self, out: &mut W) {
        let ok = self.enc.read_position().is_ok();
        send(out, &Report::Event { code: EventCode::Boot, detail: u32::from(ok) });
    }

    pub fn led(&self) -> bool {
        self.streaming
    }

    pub fn receive<W: Write>(&mut self, bytes: &[u8], out: &mut W) {
        for &b in bytes {
            match self.rx.push(b) {
                None => {}
                Some(Ok(body)) => {
                    let body = body.as_bytes();
                    let (command, seq) = (body[0], body.get(1).copied().unwrap_or(0));
                    let reply = match Command::decode(body) {
                        Ok(cmd) => self.execute(cmd),
                        Err(DecodeError::BadLength { .. }) => Err(ErrorCode::BadLength),
                        Err(DecodeError::BadValue { .. }) => Err(ErrorCode::BadValue),
                        Err(_) => Err(ErrorCode::UnknownCommand),
                    };
                    match reply {
                        Ok(Some(r)) => send(out, &r),
                        Ok(None) => send(out, &Report::Ack { seq, command }),
                        Err(error) => {
                            self.last_error = error as u8;
                            send(out, &Report::Nack { seq, command, error });
                        }
                    }
                }
                Some(Err(_)) => {
                    let n = self.rx.stats.frame_errors() as u32;
                    send(out, &Report::Event { code: EventCode::RxFrameError, detail: n });
                }
            }
        }
    }

    fn execute(&mut self, cmd: Command) -> Result<Option<Report>, ErrorCode> {
        match cmd {
            Command::Identify { seq } => Ok(Some(Report::Identity(Identity {
                seq,
                kind: DeviceKind::Encoder,
                device_id: self.device_id,
                firmware: FIRMWARE_VERSION,
                role: Role::Encoder,
            }))),
            Command::GetStatus { seq } => Ok(Some(Report::Status(StatusReport {
                seq,
                state: if self.streaming { DeviceState::Streaming } else { DeviceState::Idle },
                led: self.streaming,
                counters: StatusCounters {
                    samples: self.seq,
                    incomplete_samples: self.read_errors,
                    rx_frame_errors: self.rx.stats.frame_errors() as u32,
                    ..StatusCounters::default()
                },
                last_error: self.last_error,
            }))),
            Command::Start { .. } => {
                self.streaming = true;
                self.seq = 0;
                // Stream from the next poll on.
                self.next_us = self.clock.now_us();
                Ok(None)
            }
            Command::Stop { .. } => {
                self.streaming = false;
                Ok(None)
            }
            Command::Zero { .. } => {
                self.zero = self.enc.read_position().map_err(|_| ErrorCode::SensorFault)?;
                Ok(None)
            }
            _ => Err(ErrorCode::NotSupported),
        }
    }

    /// Main-loop step: one position reading per period while streaming.
    pub fn poll<W: Write>(&mut self, out: &mut W) {
        if !self.streaming {
            return;
        }
        let now = self.clock.now_us();
        if (now.wrapping_sub(self.next_us) as i32) < 0 {
            return;
        }
        self.next_us = self.next_us.wrapping_add(self.period_us);
        // After a long stall, skip missed slots instead of bursting.
        if (now.wrapping_sub(self.next_us) as i32) > self.period_us as i32 {
            self.next_us = now.wrapping_add(self.period_us);
        }
        match self.enc.read_position() {
            Ok(raw) => {
                let position = (raw + amt20::COUNTS - self.zero) % amt20::COUNTS;
                send(out, &Report::Encoder(EncoderSample { seq: self.seq, time_us: now, position, flags: 0 }));
                self.seq = self.seq.wrapping_add(1);
            }
            Err(_) => {
                self.read_errors = self.read_errors.wrapping_add(1);
                send(out, &Report::Event { code: EventCode::SensorFault, detail: self.read_errors });
            }
        }
    }
}
