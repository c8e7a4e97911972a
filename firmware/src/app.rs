//! The IMU board's acquisition loop, generic over the SPI device, the UART
//! and a clock, so the Apollo3 binary and the host simulator run this same
//! code. The board calls [`ImuApp::receive`] with UART bytes and
//! [`ImuApp::poll`] from its main loop (with the INT1 flag), nothing else.

use embedded_hal::spi::SpiDevice;
use embedded_io::Write;

use crate::calibration::accel::{PositionCapture, SixPosition, DEFAULT_SAMPLES as ACCEL_DEFAULT_SAMPLES, POSITIONS};
use crate::calibration::gyro::{GyroCalStatus, GyroCalibrator, DEFAULT_SAMPLES as GYRO_DEFAULT_SAMPLES};
use crate::calibration::Calibration;
use crate::fusion::Algorithm;
use crate::lsm6dso32::bus::SpiBus;
use crate::lsm6dso32::fifo::{RawSample, Reassembler};
use crate::lsm6dso32::registers::{AccelRange, DataRate, GyroRange, FIFO_DEPTH_WORDS};
use crate::lsm6dso32::{Config, Lsm6dso32};
use crate::processing::{ProcessingSetup, SampleProcessor};
use crate::protocol::{
    frame_report, sample_flags, Command, ConfigReport, DecodeError, DeviceKind, DeviceState, ErrorCode, EventCode,
    FrameDecoder, GyroCalReport, Identity, Report, Role, Sample, StatusCounters, StatusReport, MAX_ENCODED,
};

/// Firmware version reported by Identify.
pub const FIRMWARE_VERSION: [u8; 3] = [0, 1, 0];
/// Streaming with no FIFO threshold interrupt for this long means the
/// sensor (or the INT1 line) stalled: the loop polls and checks it.
pub const STALL_MS: u32 = 500;

/// Milliseconds since boot, wrapping.
pub trait Clock {
    fn now_ms(&self) -> u32;
}

#[derive(Clone, Copy, Debug)]
enum Mode {
    Idle,
    Streaming,
    GyroCal(GyroCalibrator),
    AccelCapture(PositionCapture),
    Fault,
}

impl Mode {
    fn state(&self) -> DeviceState {
        match self {
            Mode::Idle => DeviceState::Idle,
            Mode::Streaming => DeviceState::Streaming,
            Mode::GyroCal(_) => DeviceState::GyroCalibrating,
            Mode::AccelCapture(_) => DeviceState::AccelCapturing,
            Mode::Fault => DeviceState::Fault,
        }
    }
}

pub struct ImuApp<S, C> {
    imu: Lsm6dso32<SpiBus<S>>,
    clock: C,
    device_id: u32,
    role: Role,
    config: Config,
    freq_fine: i8,
    calibration: Calibration,
    algorithm: Algorithm,
    params: [f32; 4],
    processor: SampleProcessor,
    mode: Mode,
    six: SixPosition,
    fifo: Reassembler,
    rx: FrameDecoder,
    seq: u32,
    fifo_overruns: u32,
    overrun_pending: bool,
    last_data_ms: u32,
    last_error: u8,
    led: bool,
}

impl<S: SpiDevice, C: Clock> ImuApp<S, C> {
    pub fn new(spi: S, clock: C, device_id: u32) -> Self {
        let config = Config::default();
        let algorithm = Algorithm::Complementary;
        let params = algorithm.default_params();
        let calibration = Calibration::default();
        ImuApp {
            imu: Lsm6dso32::new(SpiBus::new(spi)),
            clock,
            device_id,
            role: Role::Unassigned,
            config,
            freq_fine: 0,
            calibration,
            algorithm,
            params,
            processor: SampleProcessor::new(ProcessingSetup::new(config, 0, calibration, algorithm, params)),
            mode: Mode::Idle,
            six: SixPosition::default(),
            fifo: Reassembler::new(),
            rx: FrameDecoder::new(),
            seq: 0,
            fifo_overruns: 0,
            overrun_pending: false,
            last_data_ms: 0,
            last_error: 0,
            led: false,
        }
    }

    /// Checks and configures the sensor, then announces itself. A failed
    /// identity check leaves the board in `Fault`, still answering.
    pub fn boot<W: Write>(&mut self, out: &mut W) {
        let ok = self.imu.init(&self.config).is_ok();
        if ok {
            self.freq_fine = self.imu.freq_fine().unwrap_or(0);
            self.rebuild_processor();
            self.mode = Mode::Idle;
        } else {
            self.mode = Mode::Fault;
            self.led = true;
        }
        send(out, &Report::Event { code: EventCode::Boot, detail: u32::from(ok) });
        if !ok {
            send(out, &Report::Event { code: EventCode::SensorFault, detail: 0 });
        }
    }

    pub fn led(&self) -> bool {
        self.led
    }

    pub fn state(&self) -> DeviceState {
        self.mode.state()
    }

    pub fn spi(&mut self) -> &mut S {
        self.imu.bus().inner()
    }

    pub fn set_device_id(&mut self, id: u32) {
        self.device_id = id;
    }

    /// Bytes from the UART.
    pub fn receive<W: Write>(&mut self, bytes: &[u8], out: &mut W) {
        for &b in bytes {
            match self.rx.push(b) {
                None => {}
                Some(Ok(body)) => match Command::decode(body.as_bytes()) {
                    Ok(cmd) => self.handle(cmd, out),
                    Err(e) => self.refuse_undecodable(body.as_bytes(), e, out),
                },
                Some(Err(_)) => {
                    let n = self.rx.stats.frame_errors();
                    send(out, &Report::Event { code: EventCode::RxFrameError, detail: n as u32 });
                }
            }
        }
    }

    /// Main-loop step: reads the FIFO when INT1 fired, and checks for a
    /// stalled sensor while acquiring.
    pub fn poll<W: Write>(&mut self, int1: bool, out: &mut W) {
        let acquiring = matches!(self.mode, Mode::Streaming | Mode::GyroCal(_) | Mode::AccelCapture(_));
        if !acquiring {
            return;
        }
        let now = self.clock.now_ms();
        if int1 || now.wrapping_sub(self.last_data_ms) >= STALL_MS {
            self.service_fifo(out);
            if now.wrapping_sub(self.last_data_ms) >= STALL_MS {
                self.check_sensor(out);
                if !matches!(self.mode, Mode::Fault) {
                    // Answers, but produces nothing: stalled.
                    send(out, &Report::Event { code: EventCode::SensorFault, detail: 2 });
                }
                self.last_data_ms = now;
            }
        }
    }

    fn check_sensor<W: Write>(&mut self, out: &mut W) {
        if !matches!(self.mode, Mode::Fault) && self.imu.check_id().is_err() {
            self.mode = Mode::Fault;
            self.led = true;
            send(out, &Report::Event { code: EventCode::SensorFault, detail: 1 });
        }
    }

    fn service_fifo<W: Write>(&mut self, out: &mut W) {
        let status = match self.imu.fifo_status() {
            // More words than the FIFO holds: the bus reads all ones (a
            // sensor gone from the bus), not data.
            Ok(s) if usize::from(s.level) <= FIFO_DEPTH_WORDS => s,
            _ => {
                self.check_sensor(out);
                return;
            }
        };
        if status.overrun {
            self.fifo_overruns = self.fifo_overruns.wrapping_add(1);
            self.overrun_pending = true;
            send(out, &Report::Event { code: EventCode::FifoOverrun, detail: self.fifo_overruns });
        }
        let words = usize::from(status.level);
        if words > 0 {
            self.last_data_ms = self.clock.now_ms();
        }
        for _ in 0..words {
            let Ok(w) = self.imu.read_fifo_word() else { break };
            if let Some(sample) = self.fifo.push(&w) {
                self.on_sample(sample, out);
            }
        }
    }

    fn on_sample<W: Write>(&mut self, s: RawSample, out: &mut W) {
        match &mut self.mode {
            Mode::Streaming => {
                let p = self.processor.process(s.ticks, s.gyro, s.accel);
                let mut flags = p.flags;
                if core::mem::take(&mut self.overrun_pending) {
                    flags |= sample_flags::FIFO_OVERRUN;
                }
                let report = Report::Sample(Sample {
                    seq: self.seq,
                    ticks: s.ticks.unwrap_or(0),
                    flags,
                    gyro: s.gyro.unwrap_or([0; 3]),
                    accel: s.accel.unwrap_or([0; 3]),
                    quat: p.quat.to_array(),
                });
                self.seq = self.seq.wrapping_add(1);
                send(out, &report);
            }
            Mode::GyroCal(cal) => {
                // Only complete samples count toward the calibration.
                let (Some(g), Some(a)) = (s.gyro, s.accel) else { return };
                let scales = *self.processor.scales();
                // Blink while calibrating (≈ 1 Hz at 104 Hz).
                if cal.progress().0 % 52 == 0 {
                    self.led = !self.led;
                }
                if let Some(result) = cal.push(g, a, &scales) {
                    if result.status == GyroCalStatus::Ok {
                        self.calibration.gyro_bias = result.bias;
                        self.rebuild_processor();
                    }
                    self.finish_acquisition();
                    // Thesis: the LED toggles when the calibration completes.
                    self.led = !self.led;
                    send(out, &gyro_report(&result));
                }
            }
            Mode::AccelCapture(cap) => {
                let Some(a) = s.accel else { return };
                let scales = *self.processor.scales();
                if let Some(mean) = cap.push(a, &scales) {
                    self.six.set(mean);
                    self.finish_acquisition();
                    send(
                        out,
                        &Report::AccelPosition { position: mean.position, mean_g: mean.mean_g, std_g: mean.std_g },
                    );
                }
            }
            Mode::Idle | Mode::Fault => {}
        }
    }

    fn begin_acquisition(&mut self, mode: Mode) -> Result<(), ErrorCode> {
        self.fifo.discard_pending();
        self.imu.start_fifo().map_err(|_| ErrorCode::SensorFault)?;
        self.last_data_ms = self.clock.now_ms();
        self.overrun_pending = false;
        self.mode = mode;
        Ok(())
    }

    fn finish_acquisition(&mut self) {
        // A failing bus here is noticed by the next command or poll.
        let _ = self.imu.stop_fifo();
        self.mode = Mode::Idle;
    }

    fn rebuild_processor(&mut self) {
        let setup = ProcessingSetup::new(self.config, self.freq_fine, self.calibration, self.algorithm, self.params);
        self.params = setup.params;
        self.processor = SampleProcessor::new(setup);
    }

    fn config_report(&self, seq: u8) -> Report {
        Report::Config(ConfigReport {
            seq,
            odr: self.config.odr as u8,
            accel_range: self.config.accel_range as u8,
            gyro_range: self.config.gyro_range as u8,
            watermark: self.config.watermark_samples,
            freq_fine: self.freq_fine,
            algorithm: self.algorithm,
            params: self.params,
            calibration: self.calibration,
        })
    }

    fn status_report(&self, seq: u8) -> Report {
        let st = &self.fifo.stats;
        Report::Status(StatusReport {
            seq,
            state: self.mode.state(),
            led: self.led,
            counters: StatusCounters {
                samples: self.seq,
                fifo_overruns: self.fifo_overruns,
                parity_errors: st.parity_errors,
                unknown_tags: st.unknown_tags,
                incomplete_samples: st.incomplete_samples,
                rx_frame_errors: self.rx.stats.frame_errors() as u32,
            },
            last_error: self.last_error,
        })
    }

    fn handle<W: Write>(&mut self, cmd: Command, out: &mut W) {
        let (seq, kind) = (cmd.seq(), cmd.kind());
        match self.execute(cmd, out) {
            Ok(None) => send(out, &Report::Ack { seq, command: kind }),
            Ok(Some(reply)) => send(out, &reply),
            Err(error) => {
                self.last_error = error as u8;
                send(out, &Report::Nack { seq, command: kind, error });
            }
        }
    }

    /// Runs a command: `Ok(None)` is acknowledged, `Ok(Some)` answered.
    fn execute<W: Write>(&mut self, cmd: Command, out: &mut W) -> Result<Option<Report>, ErrorCode> {
        let idle = matches!(self.mode, Mode::Idle);
        let fault = matches!(self.mode, Mode::Fault);
        match cmd {
            Command::Identify { seq } => Ok(Some(Report::Identity(Identity {
                seq,
                kind: DeviceKind::Imu,
                device_id: self.device_id,
                firmware: FIRMWARE_VERSION,
                role: self.role,
            }))),
            Command::GetStatus { seq } => Ok(Some(self.status_report(seq))),
            Command::GetConfig { seq } => Ok(Some(self.config_report(seq))),
            Command::SetRole { role, .. } => {
                self.role = role;
                Ok(None)
            }
            _ if fault => Err(ErrorCode::SensorFault),
            Command::Start { seq } => {
                if !idle && !matches!(self.mode, Mode::Streaming) {
                    return Err(ErrorCode::Busy);
                }
                self.processor.restart();
                self.seq = 0;
                self.begin_acquisition(Mode::Streaming)?;
                self.led = true;
                send(out, &Report::Ack { seq, command: cmd.kind() });
                // Every acquisition starts with what it takes to redo it.
                Ok(Some(self.config_report(seq)))
            }
            Command::Stop { .. } => {
                if let Mode::GyroCal(cal) = self.mode {
                    send(out, &gyro_report(&cal.result(self.processor.scales(), true)));
                }
                if let Some(s) = self.fifo.flush() {
                    self.on_sample(s, out);
                }
                self.finish_acquisition();
                self.led = false;
                Ok(None)
            }
            Command::GyroCalibration { samples, .. } => {
                if !idle {
                    return Err(ErrorCode::Busy);
                }
                let n = if samples == 0 { GYRO_DEFAULT_SAMPLES } else { samples };
                self.begin_acquisition(Mode::GyroCal(GyroCalibrator::new(n)))?;
                Ok(None)
            }
            Command::SelectAlgorithm { algorithm, params, .. } => {
                self.algorithm = algorithm;
                self.params = params;
                self.rebuild_processor();
                Ok(None)
            }
            Command::SetConfig { odr, accel_range, gyro_range, watermark, .. } => {
                if !idle {
                    return Err(ErrorCode::Busy);
                }
                let config = Config {
                    odr: DataRate::from_bits(odr).ok_or(ErrorCode::BadValue)?,
                    accel_range: AccelRange::from_bits(accel_range).ok_or(ErrorCode::BadValue)?,
                    gyro_range: GyroRange::from_bits(gyro_range).ok_or(ErrorCode::BadValue)?,
                    watermark_samples: watermark,
                };
                config.validate().map_err(|_| ErrorCode::BadValue)?;
                self.imu.configure(&config).map_err(|_| ErrorCode::SensorFault)?;
                self.config = config;
                self.rebuild_processor();
                Ok(None)
            }
            Command::AccelCalCapture { position, samples, .. } => {
                if !idle {
                    return Err(ErrorCode::Busy);
                }
                if usize::from(position) >= POSITIONS {
                    return Err(ErrorCode::BadValue);
                }
                let n = if samples == 0 { ACCEL_DEFAULT_SAMPLES } else { samples };
                self.begin_acquisition(Mode::AccelCapture(PositionCapture::new(position, n)))?;
                Ok(None)
            }
            Command::AccelCalCompute { seq } => {
                let captured = self.six.captured();
                match self.six.compute() {
                    Ok((matrix, offset)) => {
                        self.calibration.accel_matrix = matrix;
                        self.calibration.accel_offset = offset;
                        self.rebuild_processor();
                        send(out, &Report::Ack { seq, command: cmd.kind() });
                        Ok(Some(Report::AccelCal { error: 0, captured, calibration: self.calibration }))
                    }
                    Err(e) => {
                        send(out, &Report::AccelCal { error: e as u8, captured, calibration: self.calibration });
                        Err(ErrorCode::CalibrationFailed)
                    }
                }
            }
            Command::SetCalibration { calibration, .. } => {
                if !idle && !matches!(self.mode, Mode::Streaming) {
                    return Err(ErrorCode::Busy);
                }
                self.calibration = calibration;
                self.rebuild_processor();
                Ok(None)
            }
            Command::Zero { .. } => Err(ErrorCode::NotSupported),
        }
    }

    fn refuse_undecodable<W: Write>(&mut self, body: &[u8], e: DecodeError, out: &mut W) {
        let error = match e {
            DecodeError::UnknownType(_) | DecodeError::Empty => ErrorCode::UnknownCommand,
            DecodeError::BadLength { .. } => ErrorCode::BadLength,
            DecodeError::BadValue { .. } => ErrorCode::BadValue,
        };
        self.last_error = error as u8;
        let command = body.first().copied().unwrap_or(0);
        // Every command carries its sequence number first.
        let seq = body.get(1).copied().unwrap_or(0);
        send(out, &Report::Nack { seq, command, error });
    }
}

fn gyro_report(r: &crate::calibration::gyro::GyroCalResult) -> Report {
    Report::GyroCal(GyroCalReport { status: r.status, samples: r.samples, bias: r.bias, std_dps: r.std_dps })
}

/// Frames and writes one report. A UART write error cannot be reported
/// over the UART; the host notices the silence.
pub(crate) fn send<W: Write>(out: &mut W, report: &Report) {
    let mut buf = [0u8; MAX_ENCODED + 1];
    let n = frame_report(report, &mut buf);
    let _ = out.write_all(&buf[..n]);
}
