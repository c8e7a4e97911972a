//! A station's devices: what the hub knows of each (its state, kind, role,
//! set-up, clock, stream) and what connecting, roles and each device's
//! reports change. Samples go on to [`super::board`].

use gonio_firmware::calibration::Calibration;
use gonio_firmware::processing::ProcessingSetup;
use gonio_firmware::protocol::{Command, DeviceKind, Report, Role};
use serde_json::Value;

use super::error::{HubError, Reply};
use super::{Hub, MAX_DEVICES};
use crate::device::link::{self, Link, LinkEvent, LossKind};
use crate::device::{role_name, DeviceState, DeviceStatus};
use crate::pipeline::stream::{BoardStream, DeviceClock, SeqTracker};
use crate::records::setup::BoardConfig;

pub(super) struct Device {
    pub(super) link: Link,
    pub(super) status: DeviceStatus,
    pub(super) kind: Option<DeviceKind>,
    pub(super) role: Option<Role>,
    pub(super) setup: Option<ProcessingSetup>,
    /// Its last Config report, as a session's set-up stores it.
    pub(super) config: Option<BoardConfig>,
    /// The device's clock on the host's time base.
    pub(super) clock: DeviceClock,
    /// An IMU board's samples through the stage re-processing shares.
    pub(super) stream: BoardStream,
    /// The encoder bridge's sequence numbers.
    pub(super) encoder_seq: SeqTracker,
    /// Device-time window for the rate figure.
    rate_window: (f64, f64, u64),
    pub(super) gyro_waiter: Option<Reply<Value>>,
    /// Timestamps collected by a frequency measurement: (first, last, n).
    pub(super) freq: Option<(f64, f64, u64)>,
    /// Restarted for a recording, its first new sample not here yet: the
    /// samples still arriving belong to the filter run before, which the
    /// recording cannot replay.
    pub(super) awaiting_restart: bool,
    /// Raw samples given to the current recording.
    pub(super) recorded: u64,
    /// The board's last calibration (by its device id): a board that
    /// powers up again (a replug, a reset) has lost it, and gets it back
    /// before it streams — else its gyroscopes' zero-rate offset, up to
    /// ~0.5 °/s, runs into every angle until someone recalibrates.
    pub(super) kept_calibration: Option<(u32, Calibration)>,
}

impl Device {
    fn new(link: Link, port: String) -> Self {
        Device {
            link,
            status: DeviceStatus { port, state: DeviceState::Connecting, ..Default::default() },
            kind: None,
            role: None,
            setup: None,
            config: None,
            clock: DeviceClock::default(),
            stream: BoardStream::live(),
            encoder_seq: SeqTracker::default(),
            rate_window: (0.0, 0.0, 0),
            gyro_waiter: None,
            freq: None,
            awaiting_restart: false,
            recorded: 0,
            kept_calibration: None,
        }
    }

    pub(super) fn is_imu(&self) -> bool {
        self.kind == Some(DeviceKind::Imu)
    }

    /// The rate figure, over device time, refreshed every ~2 s.
    pub(super) fn note_rate(&mut self, t_dev: f64) {
        let w = &mut self.rate_window;
        // A restarted board's clock starts again: so does the window.
        if w.2 == 0 || t_dev < w.1 {
            *w = (t_dev, t_dev, 1);
        } else {
            w.1 = t_dev;
            w.2 += 1;
            if w.1 - w.0 >= 2.0 {
                self.status.rate_hz = (w.2 - 1) as f64 / (w.1 - w.0);
                *w = (t_dev, t_dev, 1);
            }
        }
    }
}

pub fn parse_role(s: &str) -> Result<Role, HubError> {
    match s {
        "upper_arm" | "upper" => Ok(Role::UpperArm),
        "forearm" => Ok(Role::Forearm),
        "encoder" => Ok(Role::Encoder),
        "unassigned" | "none" => Ok(Role::Unassigned),
        _ => Err(HubError::UnknownRole { role: s.to_string() }),
    }
}

impl Hub {
    pub(super) fn role_device(&self, role: Role) -> Option<&Device> {
        self.devices.values().find(|d| d.role == Some(role))
    }

    pub(super) fn imu_links(&self) -> Vec<Link> {
        self.devices.values().filter(|d| d.is_imu()).map(|d| d.link.clone()).collect()
    }

    pub(super) fn connect(&mut self, port: String) -> Result<(), HubError> {
        if self.devices.contains_key(&port) {
            return Err(HubError::AlreadyConnected { port });
        }
        // Each device is a task retrying its port for ever: a station has
        // three; a flood of requests must not make thousands.
        if self.devices.len() >= MAX_DEVICES {
            return Err(HubError::TooManyDevices { max: MAX_DEVICES });
        }
        let link = link::spawn(port.clone(), self.clock, self.link_tx.clone());
        self.devices.insert(port.clone(), Device::new(link, port));
        Ok(())
    }

    pub(super) fn disconnect(&mut self, port: &str) -> Result<(), HubError> {
        let d = self.devices.remove(port).ok_or_else(|| HubError::NotConnected { port: port.to_string() })?;
        let link = d.link.clone();
        tokio::spawn(async move {
            let _ = link.ack(|seq| Command::Stop { seq }).await;
            link.close().await;
        });
        self.mark_fault(port, "disconnected by the operator");
        Ok(())
    }

    pub(super) fn set_role(&mut self, port: &str, r: Role) -> Result<(), HubError> {
        if !self.devices.contains_key(port) {
            return Err(HubError::NotConnected { port: port.to_string() });
        }
        // A role belongs to one device: whoever had it gives it up.
        for d in self.devices.values_mut() {
            if d.role == Some(r) && d.status.port != port && r != Role::Unassigned {
                d.role = Some(Role::Unassigned);
                d.status.role = Some(role_name(Role::Unassigned).into());
            }
        }
        let d = self.devices.get_mut(port).expect("checked");
        d.role = Some(r);
        d.status.role = Some(role_name(r).into());
        let link = d.link.clone();
        tokio::spawn(async move {
            let _ = link.ack(|seq| Command::SetRole { seq, role: r }).await;
        });
        self.pipeline.pairer = Default::default();
        Ok(())
    }

    pub(super) fn link_event(&mut self, e: LinkEvent) {
        match e {
            LinkEvent::Opened { port } => {
                let Some(d) = self.devices.get_mut(&port) else { return };
                d.status.state = DeviceState::Connected;
                d.status.last_error = None;
                let link = d.link.clone();
                // Identify; the answer comes back as a report like any other.
                tokio::spawn(async move {
                    for _ in 0..3 {
                        if link.request(|seq| Command::Identify { seq }).await.is_ok() {
                            break;
                        }
                    }
                });
            }
            LinkEvent::Stats { port, stats } => {
                if let Some(d) = self.devices.get_mut(&port) {
                    d.status.frames = stats.frames;
                    d.status.crc_errors = stats.crc_errors;
                    d.status.frame_errors = stats.frame_errors();
                }
            }
            LinkEvent::Lost { port, kind, reason } => {
                if let Some(d) = self.devices.get_mut(&port) {
                    d.status.state = match kind {
                        LossKind::NotAnswering => DeviceState::NotAnswering,
                        LossKind::Gone => DeviceState::Unplugged,
                    };
                    d.status.last_error = Some(reason.clone());
                    d.status.rate_hz = 0.0;
                    if let Some(w) = d.gyro_waiter.take() {
                        let _ = w.send(Err(HubError::Device(format!("{port}: {reason}"))));
                    }
                }
                self.mark_fault(&port, &reason);
            }
            LinkEvent::Closed { .. } => {}
            LinkEvent::Report { port, report, host_s } => self.report(&port, report, host_s),
        }
    }

    fn report(&mut self, port: &str, report: Report, host_s: f64) {
        let Some(d) = self.devices.get_mut(port) else { return };
        if d.status.state != DeviceState::Calibrating {
            d.status.state = if d.status.rate_hz > 0.0 { DeviceState::Streaming } else { DeviceState::Connected };
        }
        match report {
            Report::Identity(i) => self.identified(port, i),
            Report::Config(c) => {
                if let Some(id) = d.status.device_id.filter(|_| c.calibration != Default::default()) {
                    d.kept_calibration = Some((id, c.calibration));
                }
                d.setup = ProcessingSetup::from_report(&c);
                d.status.algorithm = Some(c.algorithm.name().into());
                d.config = Some(BoardConfig::from_report(&c));
                // A new acquisition: its clock starts over (its rate is kept:
                // the same oscillator). Its sequence numbers do too, but the
                // stream keeps the last one: the first sample numbered below
                // it is how a restarted filter (at an arbitrary heading) is
                // told from a Config on request.
                d.clock.restart();
            }
            Report::Sample(s) => self.sample(port, s, host_s),
            Report::Encoder(e) => self.encoder_sample(port, e, host_s),
            Report::GyroCal(g) => self.gyro_calibrated(port, g),
            Report::Event { code, detail } => {
                use gonio_firmware::protocol::EventCode;
                match code {
                    EventCode::FifoOverrun => d.status.fifo_overruns += 1,
                    EventCode::SensorFault => {
                        d.status.state = DeviceState::Fault;
                        d.status.last_error = Some(format!("sensor fault ({detail})"));
                        self.mark_fault(port, &format!("sensor fault ({detail})"));
                    }
                    // A board that rebooted while we knew it lost its set-up:
                    // identify it again (which sets it up and restarts it).
                    EventCode::Boot if d.kind.is_some() => {
                        let link = d.link.clone();
                        tokio::spawn(async move {
                            let _ = link.request(|seq| Command::Identify { seq }).await;
                        });
                        self.mark_fault(port, "board rebooted");
                    }
                    EventCode::Boot => {}
                    EventCode::RxFrameError => {}
                }
            }
            Report::Nack { error, command, .. } => {
                d.status.last_error = Some(format!("command 0x{command:02x} refused: {error:?}"));
            }
            _ => {}
        }
    }

    /// A device said what it is: it gets its role and set-up, and streams.
    fn identified(&mut self, port: &str, i: gonio_firmware::protocol::Identity) {
        let Some(d) = self.devices.get_mut(port) else { return };
        d.kind = Some(i.kind);
        d.status.kind = Some(if i.kind == DeviceKind::Imu { "imu" } else { "encoder" }.into());
        d.status.device_id = Some(i.device_id);
        d.status.firmware = Some(format!("{}.{}.{}", i.firmware[0], i.firmware[1], i.firmware[2]));
        let current = d.role.filter(|r| *r != Role::Unassigned);
        let role = match (i.kind, i.role) {
            (DeviceKind::Encoder, _) => Role::Encoder,
            (_, r) if r != Role::Unassigned && r != Role::Encoder => r,
            _ => current.unwrap_or(Role::Unassigned),
        };
        let role = if role == Role::Unassigned {
            // First arm role no other device holds, upper arm first.
            [Role::UpperArm, Role::Forearm]
                .into_iter()
                .find(|r| !self.devices.values().any(|o| o.status.port != port && o.role == Some(*r)))
                .unwrap_or(Role::Unassigned)
        } else {
            role
        };
        let d = self.devices.get_mut(port).expect("present");
        d.role = Some(role);
        d.status.role = Some(role_name(role).into());
        let link = d.link.clone();
        let kind = i.kind;
        let (setup, algorithm, params) = (self.setup.clone(), self.algorithm, self.params);
        // The same board back (a replug): its calibration with it.
        let restore = d.kept_calibration.filter(|(id, _)| *id == i.device_id).map(|(_, c)| c);
        // Preview streaming starts as soon as a board is known.
        tokio::spawn(async move {
            if kind == DeviceKind::Imu {
                let _ = link.ack(|seq| Command::Stop { seq }).await;
                let _ = link.ack(|seq| Command::SetRole { seq, role }).await;
                if let Some(calibration) = restore {
                    let _ = link.ack(|seq| Command::SetCalibration { seq, calibration }).await;
                }
                let _ = link
                    .ack(|seq| Command::SetConfig {
                        seq,
                        odr: setup.odr,
                        accel_range: 0,
                        gyro_range: setup.gyro_range,
                        watermark: setup.watermark,
                    })
                    .await;
                let _ = link.ack(|seq| Command::SelectAlgorithm { seq, algorithm, params }).await;
            }
            let _ = link.ack(|seq| Command::Start { seq }).await;
        });
    }
}
