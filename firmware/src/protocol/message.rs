//! The messages: commands from the host, reports from the device. Each is a
//! type byte followed by a fixed little-endian payload (see PROTOCOL.md).

use crate::calibration::gyro::GyroCalStatus;
use crate::calibration::Calibration;
use crate::fusion::Algorithm;

/// Host → device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    Identify {
        seq: u8,
    },
    /// Thesis `start`: stream samples (IMU) or positions (encoder).
    Start {
        seq: u8,
    },
    /// Thesis `stop`.
    Stop {
        seq: u8,
    },
    /// Thesis `gyr_calibration`: average `samples` static readings.
    GyroCalibration {
        seq: u8,
        samples: u16,
    },
    /// Thesis `madgwick` / `kalman_filter` / `complementary_filter`, with the
    /// algorithm's parameters (zeros mean "the default").
    SelectAlgorithm {
        seq: u8,
        algorithm: Algorithm,
        params: [f32; 4],
    },
    SetConfig {
        seq: u8,
        odr: u8,
        accel_range: u8,
        gyro_range: u8,
        watermark: u16,
    },
    GetConfig {
        seq: u8,
    },
    GetStatus {
        seq: u8,
    },
    /// Capture one of the six accelerometer positions (0..6: +X +Y +Z −X −Y −Z up).
    AccelCalCapture {
        seq: u8,
        position: u8,
        samples: u16,
    },
    AccelCalCompute {
        seq: u8,
    },
    /// Load calibration parameters the host stored earlier.
    SetCalibration {
        seq: u8,
        calibration: Calibration,
    },
    SetRole {
        seq: u8,
        role: Role,
    },
    /// Encoder: the current position becomes zero.
    Zero {
        seq: u8,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum DeviceKind {
    Imu = 1,
    Encoder = 2,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Role {
    Unassigned = 0,
    UpperArm = 1,
    Forearm = 2,
    Encoder = 3,
}

impl Role {
    pub fn from_u8(v: u8) -> Option<Role> {
        [Role::Unassigned, Role::UpperArm, Role::Forearm, Role::Encoder].into_iter().find(|r| *r as u8 == v)
    }
}

/// Why a command was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ErrorCode {
    UnknownCommand = 1,
    BadLength = 2,
    BadValue = 3,
    /// A calibration or capture is running.
    Busy = 4,
    /// The sensor does not answer (or answers with the wrong id).
    SensorFault = 5,
    /// Not a command this kind of device has.
    NotSupported = 6,
    /// Six-position calibration could not be computed (see the report).
    CalibrationFailed = 7,
}

impl ErrorCode {
    pub fn from_u8(v: u8) -> Option<ErrorCode> {
        use ErrorCode::*;
        [UnknownCommand, BadLength, BadValue, Busy, SensorFault, NotSupported, CalibrationFailed]
            .into_iter()
            .find(|e| *e as u8 == v)
    }
}

/// What a device is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum DeviceState {
    Idle = 0,
    Streaming = 1,
    GyroCalibrating = 2,
    AccelCapturing = 3,
    /// The sensor failed its identity check; only Identify/GetStatus work.
    Fault = 4,
}

impl DeviceState {
    pub fn from_u8(v: u8) -> Option<DeviceState> {
        use DeviceState::*;
        [Idle, Streaming, GyroCalibrating, AccelCapturing, Fault].into_iter().find(|s| *s as u8 == v)
    }
}

/// Sample flags.
pub mod sample_flags {
    pub const GYRO_VALID: u8 = 1 << 0;
    pub const ACCEL_VALID: u8 = 1 << 1;
    pub const TICKS_VALID: u8 = 1 << 2;
    /// The filter did not update on this sample (missing part, zero dt,
    /// unusable accelerometer): the quaternion is the previous one.
    pub const FUSION_HELD: u8 = 1 << 3;
    /// The FIFO overran before this sample: older samples were lost.
    pub const FIFO_OVERRUN: u8 = 1 << 4;
    /// The accelerometer was not used for correction (rejected or saturated).
    pub const ACCEL_REJECTED: u8 = 1 << 5;
}

/// Asynchronous events.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum EventCode {
    Boot = 1,
    FifoOverrun = 2,
    SensorFault = 3,
    /// Bytes from the host that did not make a valid frame.
    RxFrameError = 4,
}

impl EventCode {
    pub fn from_u8(v: u8) -> Option<EventCode> {
        use EventCode::*;
        [Boot, FifoOverrun, SensorFault, RxFrameError].into_iter().find(|e| *e as u8 == v)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identity {
    pub seq: u8,
    pub kind: DeviceKind,
    pub device_id: u32,
    pub firmware: [u8; 3],
    pub role: Role,
}

/// Everything needed to turn this board's raw counts into its numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigReport {
    pub seq: u8,
    pub odr: u8,
    pub accel_range: u8,
    pub gyro_range: u8,
    pub watermark: u16,
    pub freq_fine: i8,
    pub algorithm: Algorithm,
    pub params: [f32; 4],
    pub calibration: Calibration,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StatusCounters {
    pub samples: u32,
    pub fifo_overruns: u32,
    pub parity_errors: u32,
    pub unknown_tags: u32,
    pub incomplete_samples: u32,
    pub rx_frame_errors: u32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusReport {
    pub seq: u8,
    pub state: DeviceState,
    pub led: bool,
    pub counters: StatusCounters,
    /// Last command error, 0 if none.
    pub last_error: u8,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Samples since Start, including incomplete ones: a gap means a loss.
    pub seq: u32,
    /// Raw sensor timestamp (40 kHz nominal, see `time`).
    pub ticks: u32,
    pub flags: u8,
    pub gyro: [i16; 3],
    pub accel: [i16; 3],
    /// Orientation of the selected algorithm after this sample.
    pub quat: [f32; 4],
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroCalReport {
    pub status: GyroCalStatus,
    pub samples: u16,
    pub bias: [f32; 3],
    pub std_dps: [f32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderSample {
    pub seq: u32,
    /// Bridge clock, µs, wrapping.
    pub time_us: u32,
    /// 12-bit position relative to the zero, 0..4096.
    pub position: u16,
    pub flags: u8,
}

/// Device → host.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Report {
    Ack {
        seq: u8,
        command: u8,
    },
    Nack {
        seq: u8,
        command: u8,
        error: ErrorCode,
    },
    Identity(Identity),
    Config(ConfigReport),
    Status(StatusReport),
    Sample(Sample),
    GyroCal(GyroCalReport),
    AccelPosition {
        position: u8,
        mean_g: [f32; 3],
        std_g: [f32; 3],
    },
    /// `error` 0: computed and applied; otherwise an `AccelCalError` code.
    AccelCal {
        error: u8,
        captured: u8,
        calibration: Calibration,
    },
    Encoder(EncoderSample),
    Event {
        code: EventCode,
        detail: u32,
    },
}

/// Message type bytes.
pub mod types {
    pub const IDENTIFY: u8 = 0x01;
    pub const START: u8 = 0x02;
    pub const STOP: u8 = 0x03;
    pub const GYRO_CALIBRATION: u8 = 0x04;
    pub const SELECT_ALGORITHM: u8 = 0x05;
    pub const SET_CONFIG: u8 = 0x06;
    pub const GET_CONFIG: u8 = 0x07;
    pub const GET_STATUS: u8 = 0x08;
    pub const ACCEL_CAL_CAPTURE: u8 = 0x09;
    pub const ACCEL_CAL_COMPUTE: u8 = 0x0A;
    pub const SET_CALIBRATION: u8 = 0x0B;
    pub const SET_ROLE: u8 = 0x0C;
    pub const ZERO: u8 = 0x0D;

    pub const ACK: u8 = 0x80;
    pub const NACK: u8 = 0x81;
    pub const IDENTITY: u8 = 0x82;
    pub const CONFIG: u8 = 0x83;
    pub const STATUS: u8 = 0x84;
    pub const SAMPLE: u8 = 0x85;
    pub const GYRO_CAL: u8 = 0x86;
    pub const ACCEL_POSITION: u8 = 0x87;
    pub const ACCEL_CAL: u8 = 0x88;
    pub const ENCODER: u8 = 0x89;
    pub const EVENT: u8 = 0x8A;
}

/// Why a frame body did not decode into a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    Empty,
    UnknownType(u8),
    /// Wrong payload length for its type.
    BadLength {
        kind: u8,
        len: usize,
    },
    /// A field outside its range (e.g. an unknown algorithm id).
    BadValue {
        kind: u8,
    },
}

// ---- little-endian cursor --------------------------------------------------

pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Writer { buf, pos: 0 }
    }
    pub(crate) fn len(&self) -> usize {
        self.pos
    }
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn i16(&mut self, v: i16) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        v.iter().for_each(|x| self.f32(*x));
    }
    fn calibration(&mut self, c: &Calibration) {
        self.f32s(&c.gyro_bias);
        c.accel_matrix.iter().for_each(|r| self.f32s(r));
        self.f32s(&c.accel_offset);
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn bytes<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.buf[self.pos..self.pos + N]);
        self.pos += N;
        a
    }
    fn u8(&mut self) -> u8 {
        self.bytes::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.bytes())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.bytes())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.bytes())
    }
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        core::array::from_fn(|_| self.f32())
    }
    fn i16s(&mut self) -> [i16; 3] {
        core::array::from_fn(|_| self.i16())
    }
    fn calibration(&mut self) -> Calibration {
        Calibration {
            gyro_bias: self.f32s(),
            accel_matrix: core::array::from_fn(|_| self.f32s()),
            accel_offset: self.f32s(),
        }
    }
}

const CAL_LEN: usize = 15 * 4;

fn payload_len_command(kind: u8) -> Option<usize> {
    use types::*;
    Some(match kind {
        IDENTIFY | START | STOP | GET_CONFIG | GET_STATUS | ACCEL_CAL_COMPUTE | ZERO => 1,
        GYRO_CALIBRATION => 3,
        SELECT_ALGORITHM => 2 + 16,
        SET_CONFIG => 6,
        ACCEL_CAL_CAPTURE => 4,
        SET_CALIBRATION => 1 + CAL_LEN,
        SET_ROLE => 2,
        _ => return None,
    })
}

fn payload_len_report(kind: u8) -> Option<usize> {
    use types::*;
    Some(match kind {
        ACK => 2,
        NACK => 3,
        IDENTITY => 10,
        CONFIG => 8 + 16 + CAL_LEN,
        STATUS => 3 + 24 + 1,
        SAMPLE => 4 + 4 + 1 + 12 + 16,
        GYRO_CAL => 3 + 24,
        ACCEL_POSITION => 1 + 24,
        ACCEL_CAL => 2 + CAL_LEN,
        ENCODER => 11,
        EVENT => 5,
        _ => return None,
    })
}

fn checked<'a>(body: &'a [u8], len_of: fn(u8) -> Option<usize>) -> Result<(u8, Reader<'a>), DecodeError> {
    let (&kind, payload) = body.split_first().ok_or(DecodeError::Empty)?;
    let want = len_of(kind).ok_or(DecodeError::UnknownType(kind))?;
    if payload.len() != want {
        return Err(DecodeError::BadLength { kind, len: payload.len() });
    }
    Ok((kind, Reader { buf: payload, pos: 0 }))
}

impl Command {
    pub fn kind(&self) -> u8 {
        use types::*;
        match self {
            Command::Identify { .. } => IDENTIFY,
            Command::Start { .. } => START,
            Command::Stop { .. } => STOP,
            Command::GyroCalibration { .. } => GYRO_CALIBRATION,
            Command::SelectAlgorithm { .. } => SELECT_ALGORITHM,
            Command::SetConfig { .. } => SET_CONFIG,
            Command::GetConfig { .. } => GET_CONFIG,
            Command::GetStatus { .. } => GET_STATUS,
            Command::AccelCalCapture { .. } => ACCEL_CAL_CAPTURE,
            Command::AccelCalCompute { .. } => ACCEL_CAL_COMPUTE,
            Command::SetCalibration { .. } => SET_CALIBRATION,
            Command::SetRole { .. } => SET_ROLE,
            Command::Zero { .. } => ZERO,
        }
    }

    pub fn seq(&self) -> u8 {
        match *self {
            Command::Identify { seq }
            | Command::Start { seq }
            | Command::Stop { seq }
            | Command::GyroCalibration { seq, .. }
            | Command::SelectAlgorithm { seq, .. }
            | Command::SetConfig { seq, .. }
            | Command::GetConfig { seq }
            | Command::GetStatus { seq }
            | Command::AccelCalCapture { seq, .. }
            | Command::AccelCalCompute { seq }
            | Command::SetCalibration { seq, .. }
            | Command::SetRole { seq, .. }
            | Command::Zero { seq } => seq,
        }
    }

    /// Writes type byte and payload; returns the length.
    pub fn encode(&self, buf: &mut [u8]) -> usize {
        let mut w = Writer::new(buf);
        w.u8(self.kind());
        w.u8(self.seq());
        match *self {
            Command::GyroCalibration { samples, .. } => w.u16(samples),
            Command::SelectAlgorithm { algorithm, params, .. } => {
                w.u8(algorithm as u8);
                w.f32s(&params);
            }
            Command::SetConfig { odr, accel_range, gyro_range, watermark, .. } => {
                w.u8(odr);
                w.u8(accel_range);
                w.u8(gyro_range);
                w.u16(watermark);
            }
            Command::AccelCalCapture { position, samples, .. } => {
                w.u8(position);
                w.u16(samples);
            }
            Command::SetCalibration { calibration, .. } => w.calibration(&calibration),
            Command::SetRole { role, .. } => w.u8(role as u8),
            _ => {}
        }
        w.len()
    }

    pub fn decode(body: &[u8]) -> Result<Command, DecodeError> {
        use types::*;
        let (kind, mut r) = checked(body, payload_len_command)?;
        let seq = r.u8();
        let bad = DecodeError::BadValue { kind };
        Ok(match kind {
            IDENTIFY => Command::Identify { seq },
            START => Command::Start { seq },
            STOP => Command::Stop { seq },
            GYRO_CALIBRATION => Command::GyroCalibration { seq, samples: r.u16() },
            SELECT_ALGORITHM => {
                let algorithm = Algorithm::from_u8(r.u8()).ok_or(bad)?;
                let params = r.f32s();
                if params.iter().any(|p| !p.is_finite()) {
                    return Err(bad);
                }
                Command::SelectAlgorithm { seq, algorithm, params }
            }
            SET_CONFIG => {
                Command::SetConfig { seq, odr: r.u8(), accel_range: r.u8(), gyro_range: r.u8(), watermark: r.u16() }
            }
            GET_CONFIG => Command::GetConfig { seq },
            GET_STATUS => Command::GetStatus { seq },
            ACCEL_CAL_CAPTURE => Command::AccelCalCapture { seq, position: r.u8(), samples: r.u16() },
            ACCEL_CAL_COMPUTE => Command::AccelCalCompute { seq },
            SET_CALIBRATION => {
                let calibration = r.calibration();
                let finite = calibration.gyro_bias.iter().chain(calibration.accel_matrix.iter().flatten());
                if finite.chain(calibration.accel_offset.iter()).any(|v| !v.is_finite()) {
                    return Err(bad);
                }
                Command::SetCalibration { seq, calibration }
            }
            SET_ROLE => Command::SetRole { seq, role: Role::from_u8(r.u8()).ok_or(bad)? },
            ZERO => Command::Zero { seq },
            _ => unreachable!("checked() knows every command type"),
        })
    }
}

impl Report {
    pub fn kind(&self) -> u8 {
        use types::*;
        match self {
            Report::Ack { .. } => ACK,
            Report::Nack { .. } => NACK,
            Report::Identity(_) => IDENTITY,
            Report::Config(_) => CONFIG,
            Report::Status(_) => STATUS,
            Report::Sample(_) => SAMPLE,
            Report::GyroCal(_) => GYRO_CAL,
            Report::AccelPosition { .. } => ACCEL_POSITION,
            Report::AccelCal { .. } => ACCEL_CAL,
            Report::Encoder(_) => ENCODER,
            Report::Event { .. } => EVENT,
        }
    }

    pub fn encode(&self, buf: &mut [u8]) -> usize {
        let mut w = Writer::new(buf);
        w.u8(self.kind());
        match self {
            Report::Ack { seq, command } => {
                w.u8(*seq);
                w.u8(*command);
            }
            Report::Nack { seq, command, error } => {
                w.u8(*seq);
                w.u8(*command);
                w.u8(*error as u8);
            }
            Report::Identity(i) => {
                w.u8(i.seq);
                w.u8(i.kind as u8);
                w.u32(i.device_id);
                w.bytes(&i.firmware);
                w.u8(i.role as u8);
            }
            Report::Config(c) => {
                w.u8(c.seq);
                w.u8(c.odr);
                w.u8(c.accel_range);
                w.u8(c.gyro_range);
                w.u16(c.watermark);
                w.u8(c.freq_fine as u8);
                w.u8(c.algorithm as u8);
                w.f32s(&c.params);
                w.calibration(&c.calibration);
            }
            Report::Status(s) => {
                w.u8(s.seq);
                w.u8(s.state as u8);
                w.u8(u8::from(s.led));
                let c = &s.counters;
                for v in [
                    c.samples,
                    c.fifo_overruns,
                    c.parity_errors,
                    c.unknown_tags,
                    c.incomplete_samples,
                    c.rx_frame_errors,
                ] {
                    w.u32(v);
                }
                w.u8(s.last_error);
            }
            Report::Sample(s) => {
                w.u32(s.seq);
                w.u32(s.ticks);
                w.u8(s.flags);
                s.gyro.iter().chain(s.accel.iter()).for_each(|v| w.i16(*v));
                w.f32s(&s.quat);
            }
            Report::GyroCal(g) => {
                w.u8(g.status as u8);
                w.u16(g.samples);
                w.f32s(&g.bias);
                w.f32s(&g.std_dps);
            }
            Report::AccelPosition { position, mean_g, std_g } => {
                w.u8(*position);
                w.f32s(mean_g);
                w.f32s(std_g);
            }
            Report::AccelCal { error, captured, calibration } => {
                w.u8(*error);
                w.u8(*captured);
                w.calibration(calibration);
            }
            Report::Encoder(e) => {
                w.u32(e.seq);
                w.u32(e.time_us);
                w.u16(e.position);
                w.u8(e.flags);
            }
            Report::Event { code, detail } => {
                w.u8(*code as u8);
                w.u32(*detail);
            }
        }
        w.len()
    }

    pub fn decode(body: &[u8]) -> Result<Report, DecodeError> {
        use types::*;
        let (kind, mut r) = checked(body, payload_len_report)?;
        let bad = DecodeError::BadValue { kind };
        Ok(match kind {
            ACK => Report::Ack { seq: r.u8(), command: r.u8() },
            NACK => Report::Nack { seq: r.u8(), command: r.u8(), error: ErrorCode::from_u8(r.u8()).ok_or(bad)? },
            IDENTITY => {
                let seq = r.u8();
                let kind = match r.u8() {
                    1 => DeviceKind::Imu,
                    2 => DeviceKind::Encoder,
                    _ => return Err(bad),
                };
                let device_id = r.u32();
                let firmware = r.bytes();
                let role = Role::from_u8(r.u8()).ok_or(bad)?;
                Report::Identity(Identity { seq, kind, device_id, firmware, role })
            }
            CONFIG => Report::Config(ConfigReport {
                seq: r.u8(),
                odr: r.u8(),
                accel_range: r.u8(),
                gyro_range: r.u8(),
                watermark: r.u16(),
                freq_fine: r.u8() as i8,
                algorithm: Algorithm::from_u8(r.u8()).ok_or(bad)?,
                params: r.f32s(),
                calibration: r.calibration(),
            }),
            STATUS => Report::Status(StatusReport {
                seq: r.u8(),
                state: DeviceState::from_u8(r.u8()).ok_or(bad)?,
                led: r.u8() != 0,
                counters: StatusCounters {
                    samples: r.u32(),
                    fifo_overruns: r.u32(),
                    parity_errors: r.u32(),
                    unknown_tags: r.u32(),
                    incomplete_samples: r.u32(),
                    rx_frame_errors: r.u32(),
                },
                last_error: r.u8(),
            }),
            SAMPLE => Report::Sample(Sample {
                seq: r.u32(),
                ticks: r.u32(),
                flags: r.u8(),
                gyro: r.i16s(),
                accel: r.i16s(),
                quat: r.f32s(),
            }),
            GYRO_CAL => Report::GyroCal(GyroCalReport {
                status: GyroCalStatus::from_u8(r.u8()).ok_or(bad)?,
                samples: r.u16(),
                bias: r.f32s(),
                std_dps: r.f32s(),
            }),
            ACCEL_POSITION => Report::AccelPosition { position: r.u8(), mean_g: r.f32s(), std_g: r.f32s() },
            ACCEL_CAL => Report::AccelCal { error: r.u8(), captured: r.u8(), calibration: r.calibration() },
            ENCODER => {
                Report::Encoder(EncoderSample { seq: r.u32(), time_us: r.u32(), position: r.u16(), flags: r.u8() })
            }
            EVENT => Report::Event { code: EventCode::from_u8(r.u8()).ok_or(bad)?, detail: r.u32() },
            _ => unreachable!("checked() knows every report type"),
        })
    }
}
