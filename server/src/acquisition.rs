//! The hub: one task that owns the devices' state, the joint-angle pipeline
//! and the recording. Port tasks send it what they read; the API sends it
//! the thesis' buttons as commands; it publishes live messages to every
//! WebSocket client through a broadcast channel and a status snapshot
//! through a watch channel. Nothing in here waits on a device: commands
//! that need an answer run in their own small tasks and report back.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use gonio_firmware::fusion::Algorithm;
use gonio_firmware::processing::ProcessingSetup;
use gonio_firmware::protocol::{sample_flags as sf, Command, DeviceKind, Report, Role};
use serde_json::{json, Value};
use tokio::sync::{broadcast, mpsc, oneshot, watch};

use crate::clock::Clock;
use crate::device::link::{self, Link, LinkEvent};
use crate::device::DeviceStatus;
use crate::pipeline::stream::{BoardStream, DeviceClock, RawSample, SeqTracker};
use crate::pipeline::{method_by_name, BoardSample, Pipeline};
use crate::recorder::{self, RecMsg, Recorder};
use crate::store::chunk::{EncoderRecord, JointRecord};
use crate::store::{NewSession, Record, Store};

/// How the server sets up every IMU board it finds.
#[derive(Clone, Debug)]
pub struct BoardSetup {
    pub odr: u8,
    /// FIFO threshold in samples: each one adds an ODR period of latency
    /// (39, the thesis' value, waits 375 ms at 104 Hz; 2 waits 19 ms).
    pub watermark: u16,
    /// Gyroscope full scale (register bits).
    pub gyro_range: u8,
}

impl Default for BoardSetup {
    fn default() -> Self {
        BoardSetup { odr: 4, watermark: 2, gyro_range: gonio_firmware::lsm6dso32::MOVEMENT_GYRO_RANGE as u8 }
    }
}

type Reply<T> = oneshot::Sender<Result<T, String>>;

/// A write about a session that failed is said on the console (it used to
/// be dropped without a word).
fn logged<T, E: std::fmt::Display>(session: i64, what: &str, r: Result<T, E>) {
    if let Err(e) = r {
        eprintln!("session {session}: {what} could not be stored: {e}");
    }
}

/// Devices one hub holds at most (a station uses three).
pub const MAX_DEVICES: usize = 16;

pub enum HubCmd {
    Connect {
        port: String,
        reply: Reply<()>,
    },
    Disconnect {
        port: String,
        reply: Reply<()>,
    },
    SetRole {
        port: String,
        role: String,
        reply: Reply<()>,
    },
    GyroCalibration {
        port: String,
        samples: u16,
        reply: Reply<Value>,
    },
    SelectAlgorithm {
        algorithm: Algorithm,
        params: [f32; 4],
        reply: Reply<Value>,
    },
    SetMethod {
        method: String,
        reply: Reply<()>,
    },
    MeasureFrequency {
        seconds: f64,
        reply: Reply<Value>,
    },
    RelativeCalibration {
        seconds: f64,
        reply: Reply<Value>,
    },
    StartRecording {
        // Boxed: the largest command by far, and the rarest.
        session: Box<NewSession>,
        reply: Reply<Value>,
    },
    StopRecording {
        reply: Reply<Value>,
    },
    /// Forget every calibration: the reference pose (the method starts
    /// afresh) and each board's gyroscope calibration (the boards' and the
    /// kept copies). Refused during a recording or a calibration.
    ResetCalibration {
        reply: Reply<()>,
    },
    Shutdown {
        reply: oneshot::Sender<()>,
    },
    /// Internal: a calibration's commands were refused.
    GyroCalFailed {
        port: String,
        error: String,
    },
}

/// What the API reads without asking the hub.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Snapshot {
    pub devices: Vec<DeviceStatus>,
    pub algorithm: String,
    pub method: String,
    pub reference_deg: Option<f64>,
    /// The method's account of its estimate (for `flexion`: whether the
    /// axis has converged, how much movement it has seen).
    pub method_status: serde_json::Value,
    pub recording: Option<recorder::RecorderStatus>,
    pub live_clients: usize,
}

#[derive(Clone)]
pub struct HubHandle {
    tx: mpsc::Sender<HubCmd>,
    pub live: broadcast::Sender<Arc<str>>,
    pub snapshot: watch::Receiver<Snapshot>,
    pub clock: Clock,
}

impl HubHandle {
    pub async fn call<T>(&self, make: impl FnOnce(Reply<T>) -> HubCmd) -> Result<T, String> {
        let (reply, rx) = oneshot::channel();
        self.tx.send(make(reply)).await.map_err(|_| "the acquisition hub has stopped".to_string())?;
        rx.await.map_err(|_| "the acquisition hub dropped the request".to_string())?
    }

    /// Stops the hub: the recording (if any) is flushed and closed first.
    pub async fn shutdown(&self) {
        let (reply, rx) = oneshot::channel();
        if self.tx.send(HubCmd::Shutdown { reply }).await.is_ok() {
            let _ = rx.await;
        }
    }
}

struct Device {
    link: Link,
    status: DeviceStatus,
    kind: Option<DeviceKind>,
    role: Option<Role>,
    setup: Option<ProcessingSetup>,
    config_json: Option<Value>,
    /// The device's clock on the host's time base.
    clock: DeviceClock,
    /// An IMU board's samples through the stage re-processing shares.
    stream: BoardStream,
    /// The encoder bridge's sequence numbers.
    encoder_seq: SeqTracker,
    /// Device-time window for the rate figure.
    rate_window: (f64, f64, u64),
    gyro_waiter: Option<Reply<Value>>,
    /// Timestamps collected by a frequency measurement: (first, last, n).
    freq: Option<(f64, f64, u64)>,
    /// Restarted for a recording, its first new sample not here yet: the
    /// samples still arriving belong to the filter run before, which the
    /// recording cannot replay.
    awaiting_restart: bool,
    /// Raw samples given to the current recording.
    recorded: u64,
    /// The board's last calibration (by its device id): a board that
    /// powers up again (a replug, a reset) has lost it, and gets it back
    /// before it streams — else its gyroscopes' zero-rate offset, up to
    /// ~0.5 °/s, runs into every angle until someone recalibrates.
    kept_calibration: Option<(u32, gonio_firmware::calibration::Calibration)>,
}

impl Device {
    /// The rate figure, over device time, refreshed every ~2 s.
    fn note_rate(&mut self, t_dev: f64) {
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

struct Collect {
    until: f64,
    pairs: Vec<(BoardSample, BoardSample)>,
    reply: Reply<Value>,
}

struct FreqMeasure {
    until: f64,
    reply: Reply<Value>,
}

struct Recording {
    session_id: i64,
    recorder: Recorder,
    /// Joint angles are recorded once both boards restarted; then the
    /// pipeline starts afresh and its state is stored with the session.
    joints_started: bool,
    /// The range of motion over the trusted angles recorded so far (stored
    /// with the session at Stop, so nothing re-reads it for that).
    rom: Option<crate::summary::RangeOfMotion>,
    /// The exercise's counter, fed the recorded angles (stored at Stop).
    exercise: Option<crate::assessment::exercise::Counter>,
    /// The repetitions found so far, as the session's assessment finds them.
    repetitions: crate::assessment::Finder,
    repetitions_found: u32,
}

struct Hub {
    clock: Clock,
    store: Store,
    setup: BoardSetup,
    self_tx: mpsc::Sender<HubCmd>,
    link_tx: mpsc::Sender<LinkEvent>,
    devices: HashMap<String, Device>,
    algorithm: Algorithm,
    params: [f32; 4],
    pipeline: Pipeline,
    method: String,
    reference: Option<Collect>,
    /// The pairs of the last accepted reference pose: a method chosen
    /// afterwards starts from the same pose.
    reference_pairs: Vec<(BoardSample, BoardSample)>,
    frequency: Option<FreqMeasure>,
    recording: Option<Recording>,
    live: broadcast::Sender<Arc<str>>,
    snapshot: watch::Sender<Snapshot>,
    joints: Vec<(crate::pipeline::JointSample, BoardSample, BoardSample)>,
}

/// Starts the hub and returns its handle.
pub fn start(store: Store, setup: BoardSetup, clock: Clock) -> HubHandle {
    let (tx, rx) = mpsc::channel(64);
    let (link_tx, link_rx) = mpsc::channel(4096);
    let (live, _) = broadcast::channel(4096);
    let (snap_tx, snapshot) = watch::channel(Snapshot::default());
    let algorithm = Algorithm::Gonio;
    let hub = Hub {
        clock,
        store,
        setup,
        self_tx: tx.clone(),
        link_tx,
        devices: HashMap::new(),
        algorithm,
        params: algorithm.default_params(),
        pipeline: Pipeline::new(method_by_name("flexion").expect("flexion exists")),
        method: "flexion".into(),
        reference: None,
        reference_pairs: Vec::new(),
        frequency: None,
        recording: None,
        live: live.clone(),
        snapshot: snap_tx,
        joints: Vec::new(),
    };
    tokio::spawn(hub.run(rx, link_rx));
    HubHandle { tx, live, snapshot, clock }
}

fn role_name(r: Role) -> &'static str {
    match r {
        Role::UpperArm => "upper_arm",
        Role::Forearm => "forearm",
        Role::Encoder => "encoder",
        Role::Unassigned => "unassigned",
    }
}

fn parse_role(s: &str) -> Option<Role> {
    match s {
        "upper_arm" | "upper" => Some(Role::UpperArm),
        "forearm" => Some(Role::Forearm),
        "encoder" => Some(Role::Encoder),
        "unassigned" | "none" => Some(Role::Unassigned),
        _ => None,
    }
}

impl Hub {
    async fn run(mut self, mut cmds: mpsc::Receiver<HubCmd>, mut links: mpsc::Receiver<LinkEvent>) {
        let mut tick = tokio::time::interval(Duration::from_millis(500));
        loop {
            tokio::select! {
                biased;
                c = cmds.recv() => match c {
                    Some(HubCmd::Shutdown { reply }) => {
                        self.stop_recording("interrupted").await;
                        for d in self.devices.values() {
                            d.link.close().await;
                        }
                        let _ = reply.send(());
                        return;
                    }
                    Some(c) => self.command(c).await,
                    None => {
                        self.stop_recording("interrupted").await;
                        return;
                    }
                },
                e = links.recv() => if let Some(e) = e { self.link_event(e).await },
                _ = tick.tick() => self.housekeeping(),
            }
        }
    }

    fn publish(&self, v: Value) {
        // No receiver is fine: nobody is watching.
        let _ = self.live.send(Arc::from(v.to_string()));
    }

    fn role_device(&self, role: Role) -> Option<&Device> {
        self.devices.values().find(|d| d.role == Some(role))
    }

    async fn command(&mut self, c: HubCmd) {
        match c {
            HubCmd::Connect { port, reply } => {
                if self.devices.contains_key(&port) {
                    let _ = reply.send(Err(format!("{port} is already connected")));
                    return;
                }
                // Each device is a task retrying its port for ever: a station
                // has three; a flood of requests must not make thousands.
                if self.devices.len() >= MAX_DEVICES {
                    let _ =
                        reply.send(Err(format!("{MAX_DEVICES} devices are connected already; disconnect one first")));
                    return;
                }
                let link = link::spawn(port.clone(), self.clock, self.link_tx.clone());
                let status = DeviceStatus { port: port.clone(), state: "connecting".into(), ..Default::default() };
                self.devices.insert(
                    port,
                    Device {
                        link,
                        status,
                        kind: None,
                        role: None,
                        setup: None,
                        config_json: None,
                        clock: DeviceClock::default(),
                        stream: BoardStream::live(),
                        encoder_seq: SeqTracker::default(),
                        rate_window: (0.0, 0.0, 0),
                        gyro_waiter: None,
                        freq: None,
                        awaiting_restart: false,
                        recorded: 0,
                        kept_calibration: None,
                    },
                );
                let _ = reply.send(Ok(()));
            }
            HubCmd::Disconnect { port, reply } => match self.devices.remove(&port) {
                Some(d) => {
                    let link = d.link.clone();
                    tokio::spawn(async move {
                        let _ = link.ack(|seq| Command::Stop { seq }).await;
                        link.close().await;
                    });
                    self.mark_fault(&port, "disconnected by the operator").await;
                    let _ = reply.send(Ok(()));
                }
                None => {
                    let _ = reply.send(Err(format!("{port} is not connected")));
                }
            },
            HubCmd::SetRole { port, role, reply } => {
                let Some(r) = parse_role(&role) else {
                    let _ = reply.send(Err(format!("unknown role `{role}` (upper_arm, forearm, encoder)")));
                    return;
                };
                if !self.devices.contains_key(&port) {
                    let _ = reply.send(Err(format!("{port} is not connected")));
                    return;
                }
                // A role belongs to one device: whoever had it gives it up.
                for d in self.devices.values_mut() {
                    if d.role == Some(r) && d.status.port != port && r != Role::Unassigned {
                        d.role = Some(Role::Unassigned);
                        d.status.role = Some("unassigned".into());
                    }
                }
                let d = self.devices.get_mut(&port).expect("checked");
                d.role = Some(r);
                d.status.role = Some(role_name(r).into());
                let link = d.link.clone();
                tokio::spawn(async move {
                    let _ = link.ack(|seq| Command::SetRole { seq, role: r }).await;
                });
                self.pipeline.pairer = Default::default();
                let _ = reply.send(Ok(()));
            }
            HubCmd::GyroCalibration { port, samples, reply } => {
                let Some(d) = self.devices.get_mut(&port) else {
                    let _ = reply.send(Err(format!("{port} is not connected")));
                    return;
                };
                if d.kind != Some(DeviceKind::Imu) {
                    let _ = reply.send(Err(format!("{port} is not an IMU board")));
                    return;
                }
                if d.gyro_waiter.is_some() {
                    let _ = reply.send(Err(format!("{port}: a calibration is already running")));
                    return;
                }
                d.gyro_waiter = Some(reply);
                d.status.state = "calibrating".into();
                let link = d.link.clone();
                let tx = self.self_tx.clone();
                let port2 = port.clone();
                tokio::spawn(async move {
                    let r = async {
                        link.ack(|seq| Command::Stop { seq }).await?;
                        link.ack(|seq| Command::GyroCalibration { seq, samples }).await
                    }
                    .await;
                    if let Err(error) = r {
                        let _ = tx.send(HubCmd::GyroCalFailed { port: port2, error }).await;
                    }
                });
            }
            HubCmd::SelectAlgorithm { algorithm, params, reply } => {
                self.algorithm = algorithm;
                self.params = algorithm.resolve_params(params);
                let links: Vec<Link> = self.imu_links();
                let params = self.params;
                tokio::spawn(async move {
                    let mut errors = Vec::new();
                    for l in &links {
                        if let Err(e) = l.ack(|seq| Command::SelectAlgorithm { seq, algorithm, params }).await {
                            errors.push(e);
                        }
                        // The board answers Config on request: the hub keeps
                        // the new setup from it.
                        let _ = l.request(|seq| Command::GetConfig { seq }).await;
                        // A new filter starts from an arbitrary heading:
                        // restarting the stream tells the hub where (its
                        // sequence restarts), so the heading stays continuous.
                        let _ = l.ack(|seq| Command::Start { seq }).await;
                    }
                    let _ = reply.send(if errors.is_empty() {
                        Ok(json!({ "algorithm": algorithm.name(), "params": params, "boards": links.len() }))
                    } else {
                        Err(errors.join("; "))
                    });
                });
            }
            HubCmd::SetMethod { method, reply } => match method_by_name(&method) {
                Some(mut m) => {
                    if !self.reference_pairs.is_empty() {
                        let _ = m.set_reference(&self.reference_pairs);
                    }
                    self.pipeline.method = m;
                    self.method = method;
                    let _ = reply.send(Ok(()));
                }
                None => {
                    let _ =
                        reply.send(Err(format!("unknown method `{method}` ({})", crate::pipeline::METHODS.join(", "))));
                }
            },
            HubCmd::ResetCalibration { reply } => {
                if let Some(r) = &self.recording {
                    let _ = reply.send(Err(format!("session {} is recording: stop it first", r.session_id)));
                    return;
                }
                if self.reference.is_some() || self.devices.values().any(|d| d.gyro_waiter.is_some()) {
                    let _ = reply.send(Err("a calibration is running: wait for it to end".into()));
                    return;
                }
                self.reference_pairs.clear();
                if let Some(m) = method_by_name(&self.method) {
                    self.pipeline.method = m;
                }
                for d in self.devices.values_mut().filter(|d| d.kind == Some(DeviceKind::Imu)) {
                    d.kept_calibration = None;
                    d.status.gyro_calibration = None;
                    let link = d.link.clone();
                    // The board streams on with none (its Config at Start
                    // tells the hub).
                    tokio::spawn(async move {
                        let _ = link.ack(|seq| Command::Stop { seq }).await;
                        let calibration = Default::default();
                        let _ = link.ack(|seq| Command::SetCalibration { seq, calibration }).await;
                        let _ = link.ack(|seq| Command::Start { seq }).await;
                    });
                }
                let _ = reply.send(Ok(()));
            }
            HubCmd::MeasureFrequency { seconds, reply } => {
                if self.frequency.is_some() {
                    let _ = reply.send(Err("a frequency measurement is already running".into()));
                    return;
                }
                for d in self.devices.values_mut() {
                    d.freq = None;
                }
                self.frequency = Some(FreqMeasure { until: self.clock.now() + seconds, reply });
            }
            HubCmd::RelativeCalibration { seconds, reply } => {
                if self.reference.is_some() {
                    let _ = reply.send(Err("a relative calibration is already running".into()));
                    return;
                }
                // The encoder is zeroed in the same pose, once the pose is
                // accepted (see `housekeeping`): a refused one leaves it be.
                self.reference = Some(Collect { until: self.clock.now() + seconds, pairs: Vec::new(), reply });
            }
            HubCmd::StartRecording { mut session, reply } => {
                if let Some(r) = &self.recording {
                    let _ = reply.send(Err(format!("session {} is already recording", r.session_id)));
                    return;
                }
                // A recording begun while the reference pose is being taken
                // would start with angles from no reference, and the pose
                // itself may be spoiled by the patient starting to move.
                if self.reference.is_some() {
                    let _ = reply.send(Err(
                        "a relative calibration is running: wait until it ends, then start the recording".into(),
                    ));
                    return;
                }
                // A recording is labelled with what actually runs, whatever
                // the request said.
                session.algorithm = self.algorithm.name().into();
                session.method = self.method.clone();
                session.algorithm_params = json!(self.params).to_string();
                for (field, default) in [(&mut session.protocol, "validation"), (&mut session.configuration, "P1")] {
                    if field.is_empty() {
                        *field = default.into();
                    }
                }
                let id = match self.store.create_session(&session).await {
                    Ok(id) => id,
                    Err(e) => {
                        let _ = reply.send(Err(e.to_string()));
                        return;
                    }
                };
                let devices: serde_json::Map<String, Value> = self
                    .devices
                    .values()
                    .filter_map(|d| {
                        Some((role_name(d.role?).to_string(), json!({ "status": d.status, "config": d.config_json })))
                    })
                    .collect();
                let offset = self.pipeline.method.reference_deg();
                if let Err(e) = self.store.set_session_setup(id, &Value::Object(devices).to_string(), offset).await {
                    let _ = reply.send(Err(e.to_string()));
                    return;
                }
                logged(id, "its status", self.store.set_session_status(id, "recording").await);
                // The thesis' Start: the boards restart their filters, so the
                // recording holds every sample the orientation came from.
                for d in self.devices.values_mut().filter(|d| d.kind == Some(DeviceKind::Imu)) {
                    d.awaiting_restart = true;
                    d.recorded = 0;
                    let link = d.link.clone();
                    tokio::spawn(async move {
                        let _ = link.ack(|seq| Command::Stop { seq }).await;
                        let _ = link.ack(|seq| Command::Start { seq }).await;
                    });
                }
                self.recording = Some(Recording {
                    session_id: id,
                    recorder: recorder::start(self.store.clone(), id),
                    joints_started: false,
                    rom: None,
                    exercise: session.exercise.map(crate::assessment::exercise::Counter::new),
                    repetitions: crate::assessment::Finder::new(crate::assessment::Hysteresis::default(), true),
                    repetitions_found: 0,
                });
                self.publish(json!({ "type": "recording", "state": "started", "session_id": id }));
                let _ = reply.send(Ok(json!({ "session_id": id })));
            }
            HubCmd::StopRecording { reply } => match self.stop_recording("completed").await {
                Some(v) => {
                    let _ = reply.send(Ok(v));
                }
                None => {
                    let _ = reply.send(Err("not recording".into()));
                }
            },
            HubCmd::GyroCalFailed { port, error } => {
                if let Some(d) = self.devices.get_mut(&port) {
                    d.status.state = "connected".into();
                    if let Some(w) = d.gyro_waiter.take() {
                        let _ = w.send(Err(error));
                    }
                }
            }
            HubCmd::Shutdown { .. } => unreachable!("handled in run"),
        }
    }

    fn imu_links(&self) -> Vec<Link> {
        self.devices.values().filter(|d| d.kind == Some(DeviceKind::Imu)).map(|d| d.link.clone()).collect()
    }

    async fn stop_recording(&mut self, status: &str) -> Option<Value> {
        let rec = self.recording.take()?;
        let (done, rx) = oneshot::channel();
        let _ = rec.recorder.tx.send(RecMsg::Finish(done));
        let flushed = rx.await.unwrap_or_else(|_| Err("recorder stopped".into()));
        let st = rec.recorder.status.borrow().clone();
        let final_status = if flushed.is_ok() { status } else { "incomplete" };
        logged(rec.session_id, "its status", self.store.set_session_status(rec.session_id, final_status).await);
        if let Some(rom) = &rec.rom {
            let rom = self.store.set_range_of_motion(rec.session_id, &json!(rom).to_string()).await;
            logged(rec.session_id, "its range of motion", rom);
        }
        if let Some(c) = &rec.exercise {
            let done = self.store.set_session_exercise(rec.session_id, &json!(c.outcome()).to_string()).await;
            logged(rec.session_id, "its exercise's counts", done);
        }
        self.publish(json!({ "type": "recording", "state": "stopped", "session_id": rec.session_id }));
        Some(
            json!({ "session_id": rec.session_id, "status": final_status, "rows_written": st.rows_written, "error": flushed.err() }),
        )
    }

    async fn mark_fault(&mut self, port: &str, what: &str) {
        if let Some(r) = &self.recording {
            let v = json!({ "t": self.clock.now(), "port": port, "fault": what });
            logged(r.session_id, "a device fault", self.store.add_session_fault(r.session_id, &v.to_string()).await);
        }
        self.publish(json!({ "type": "device_fault", "port": port, "fault": what }));
    }

    async fn link_event(&mut self, e: LinkEvent) {
        match e {
            LinkEvent::Opened { port } => {
                let Some(d) = self.devices.get_mut(&port) else { return };
                d.status.state = "connected".into();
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
            LinkEvent::Lost { port, reason } => {
                if let Some(d) = self.devices.get_mut(&port) {
                    d.status.state =
                        if reason.starts_with("not answering") { "not answering" } else { "unplugged" }.into();
                    d.status.last_error = Some(reason.clone());
                    d.status.rate_hz = 0.0;
                    if let Some(w) = d.gyro_waiter.take() {
                        let _ = w.send(Err(format!("{port}: {reason}")));
                    }
                }
                self.mark_fault(&port, &reason).await;
            }
            LinkEvent::Closed { .. } => {}
            LinkEvent::Report { port, report, host_s } => self.report(&port, report, host_s).await,
        }
    }

    async fn report(&mut self, port: &str, report: Report, host_s: f64) {
        let Some(d) = self.devices.get_mut(port) else { return };
        if d.status.state != "calibrating" {
            d.status.state = if d.status.rate_hz > 0.0 { "streaming" } else { "connected" }.into();
        }
        match report {
            Report::Identity(i) => {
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
                let link = d.link.clone();
                let kind = i.kind;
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
            Report::Config(c) => {
                if let Some(id) = d.status.device_id.filter(|_| c.calibration != Default::default()) {
                    d.kept_calibration = Some((id, c.calibration));
                }
                d.setup = ProcessingSetup::from_report(&c);
                d.status.algorithm = Some(c.algorithm.name().into());
                d.config_json = Some(json!({
                    "odr": c.odr, "accel_range": c.accel_range, "gyro_range": c.gyro_range, "watermark": c.watermark,
                    "freq_fine": c.freq_fine, "algorithm": c.algorithm.name(), "params": c.params,
                    "gyro_bias": c.calibration.gyro_bias, "accel_matrix": c.calibration.accel_matrix,
                    "accel_offset": c.calibration.accel_offset,
                }));
                // A new acquisition: its clock starts over (its rate is kept:
                // the same oscillator). Its sequence numbers do too, but the
                // stream keeps the last one: the first sample numbered below
                // it is how a restarted filter (at an arbitrary heading) is
                // told from a Config on request.
                d.clock.restart();
            }
            Report::Sample(s) => self.sample(port, s, host_s),
            Report::Encoder(e) => self.encoder_sample(port, e, host_s),
            Report::GyroCal(g) => {
                let v = json!({
                    "status": format!("{:?}", g.status).to_lowercase(),
                    "samples": g.samples,
                    "bias_rad_s": g.bias,
                    "std_dps": g.std_dps,
                });
                d.status.gyro_calibration = Some(v.clone());
                d.status.state = "connected".into();
                if let Some(w) = d.gyro_waiter.take() {
                    let _ = w.send(Ok(v));
                }
                // Back to preview streaming.
                let link = d.link.clone();
                tokio::spawn(async move {
                    let _ = link.ack(|seq| Command::Start { seq }).await;
                });
            }
            Report::Event { code, detail } => {
                use gonio_firmware::protocol::EventCode;
                match code {
                    EventCode::FifoOverrun => d.status.fifo_overruns += 1,
                    EventCode::SensorFault => {
                        d.status.state = "fault".into();
                        d.status.last_error = Some(format!("sensor fault ({detail})"));
                        self.mark_fault(port, &format!("sensor fault ({detail})")).await;
                    }
                    // A board that rebooted while we knew it lost its set-up:
                    // identify it again (which sets it up and restarts it).
                    EventCode::Boot if d.kind.is_some() => {
                        let link = d.link.clone();
                        tokio::spawn(async move {
                            let _ = link.request(|seq| Command::Identify { seq }).await;
                        });
                        self.mark_fault(port, "board rebooted").await;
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

    fn sample(&mut self, port: &str, s: gonio_firmware::protocol::Sample, host_s: f64) {
        let Some(d) = self.devices.get_mut(port) else { return };
        let Some(setup) = d.setup else { return };
        if s.flags & sf::TICKS_VALID == 0 {
            // Not placeable in time, so neither stored nor used; it still
            // tells a new filter run and losses.
            let (restarted, lost) = d.stream.note(s.seq);
            d.awaiting_restart &= !restarted;
            d.status.dropped_samples += u64::from(lost);
            return;
        }
        let (t_dev, t) = d.clock.imu_time(s.ticks, setup.freq_fine, host_s);
        let raw = RawSample { t, seq: s.seq, ticks: s.ticks, flags: s.flags, gyro: s.gyro, accel: s.accel };
        let step = d.stream.push(&raw, s.quat, &setup);
        // The first sample of a new acquisition: samples still in flight
        // from before are behind us.
        d.awaiting_restart &= !step.restarted;
        d.status.dropped_samples += u64::from(step.lost);
        d.note_rate(t_dev);
        if let Some(f) = &mut d.freq {
            f.1 = t_dev;
            f.2 += 1;
        } else if self.frequency.is_some() {
            d.freq = Some((t_dev, t_dev, 1));
        }
        let role = d.role;
        let restarted = !d.awaiting_restart;
        if let (Some(r), true) = (&self.recording, restarted) {
            let stream = match role {
                Some(Role::UpperArm) => Some("upper"),
                Some(Role::Forearm) => Some("forearm"),
                _ => None,
            };
            if let Some(stream) = stream {
                let _ = r.recorder.tx.send(RecMsg::Row { stream, record: Record::Imu(raw) });
                d.recorded += 1;
            }
        }
        if step.heading_uncertain {
            self.pipeline.method.heading_uncertain();
        }
        let Some(bs) = step.sample else { return };
        match role {
            Some(Role::UpperArm) => self.pipeline.pairer.push_upper(bs),
            Some(Role::Forearm) => self.pipeline.pairer.push_forearm(bs),
            _ => return,
        }
        // Both boards restarted for the recording: the pipeline starts
        // afresh, and what it starts from is stored with the session.
        let both_restarted = !self.devices.values().any(|d| d.kind == Some(DeviceKind::Imu) && d.awaiting_restart);
        if let Some(r) = &mut self.recording {
            if both_restarted && !r.joints_started {
                r.joints_started = true;
                self.pipeline.pairer = Default::default();
                self.pipeline.method.begin_recording();
                // What re-processing needs to start where the live pipeline
                // did: the method's state, the boards' heading offsets, and
                // how many of each board's recorded samples came before this
                // one (the board that restarted first has a few; its filter
                // ran on them, the joint pipeline did not).
                let board = |r: Role| self.devices.values().find(|d| d.role == Some(r));
                let offset = |r: Role| board(r).map_or(0.0, |d| d.stream.heading_offset_rad());
                let skip = |r: Role| board(r).map_or(0, |d| d.recorded.saturating_sub(u64::from(role == Some(r))));
                let state = json!({
                    "method": self.pipeline.method.state(),
                    "heading_offset_rad": { "upper": offset(Role::UpperArm), "forearm": offset(Role::Forearm) },
                    "skip_samples": { "upper": skip(Role::UpperArm), "forearm": skip(Role::Forearm) },
                })
                .to_string();
                let (store, id) = (self.store.clone(), r.session_id);
                tokio::spawn(async move {
                    // Without it the session cannot be re-processed: say so
                    // on the console and on the session itself.
                    if let Err(e) = store.set_method_state(id, &state).await {
                        let what = format!("the state re-processing starts from was not stored: {e}");
                        eprintln!("session {id}: {what}");
                        let fault = json!({ "t": 0.0, "port": "", "fault": what }).to_string();
                        if let Err(e) = store.add_session_fault(id, &fault).await {
                            eprintln!("session {id}: neither was the fault: {e}");
                        }
                    }
                });
                if role == Some(Role::UpperArm) {
                    self.pipeline.pairer.push_upper(bs);
                } else {
                    self.pipeline.pairer.push_forearm(bs);
                }
            }
        }
        self.joints.clear();
        let mut joints = std::mem::take(&mut self.joints);
        self.pipeline.step(&mut joints);
        for (j, u, f) in &joints {
            if let Some(c) = &mut self.reference {
                c.pairs.push((*u, *f));
            }
            let mut exercise = Value::Null;
            let mut repetition = None;
            if let Some(r) = self.recording.as_mut().filter(|r| r.joints_started) {
                // As stored (f32), so the figures equal those from the database.
                let stored = f64::from(j.angle_deg as f32);
                if j.trusted() {
                    r.rom = Some(crate::summary::RangeOfMotion::take(r.rom.take(), stored));
                }
                if let Some(rep) = r.repetitions.update(j.t, stored, j.trusted()) {
                    r.repetitions_found += 1;
                    // For the guided assessment: what the session's page
                    // will find, as it is found.
                    repetition = Some(json!({
                        "type": "repetition", "session_id": r.session_id, "number": r.repetitions_found,
                        "repetition": rep,
                    }));
                }
                if let Some(c) = &mut r.exercise {
                    let event = c.update(j.t, stored, j.trusted());
                    exercise = json!({
                        "target": c.target, "phase": c.phase, "held_s": c.held_s, "repetitions": c.repetitions,
                        "attempts_not_held": c.attempts_not_held, "best_deg": c.best_deg, "event": event,
                    });
                }
                let rec = JointRecord {
                    t: j.t,
                    angle_deg: j.angle_deg as f32,
                    euler_deg: j.euler_deg.map(|v| v as f32),
                    uncertainty_deg: j.uncertainty_deg.map(|u| u as f32),
                    flags: j.flags,
                };
                let _ = r.recorder.tx.send(RecMsg::Row { stream: "joint", record: Record::Joint(rec) });
            }
            self.publish(json!({
                "type": "joint", "t": j.t, "angle_deg": j.angle_deg, "euler_deg": j.euler_deg,
                "uncertainty_deg": j.uncertainty_deg,
                "flags": j.flags, "method": self.method,
                // True exactly for the angles that go into the recording.
                "recording": self.recording.as_ref().is_some_and(|r| r.joints_started),
                // During an exercise's recording: its counter after this angle.
                "exercise": exercise,
            }));
            if let Some(m) = repetition {
                self.publish(m);
            }
        }
        self.joints = joints;
    }

    fn encoder_sample(&mut self, port: &str, e: gonio_firmware::protocol::EncoderSample, host_s: f64) {
        let Some(d) = self.devices.get_mut(port) else { return };
        d.status.dropped_samples += u64::from(d.encoder_seq.next(e.seq).1);
        let (t_dev, t) = d.clock.encoder_time(e.time_us, host_s);
        d.note_rate(t_dev);
        let deg = gonio_firmware::encoder::position_degrees(e.position);
        if let Some(r) = &self.recording {
            let rec = EncoderRecord { t, time_us: e.time_us, position: e.position };
            let _ = r.recorder.tx.send(RecMsg::Row { stream: "encoder", record: Record::Encoder(rec) });
        }
        self.publish(json!({ "type": "encoder", "t": t, "angle_deg": deg }));
    }

    fn housekeeping(&mut self) {
        let now = self.clock.now();
        if self.reference.as_ref().is_some_and(|c| now >= c.until) {
            let c = self.reference.take().expect("checked");
            let result = self
                .pipeline
                .method
                .set_reference(&c.pairs)
                .map(|offset| json!({ "offset_deg": offset, "pairs": c.pairs.len(), "method": self.method }));
            if let Ok(v) = &result {
                self.publish(json!({ "type": "reference", "result": v }));
                self.reference_pairs = c.pairs.clone();
                // The arm was still throughout: it is still in the pose now.
                if let Some(e) = self.role_device(Role::Encoder) {
                    let link = e.link.clone();
                    tokio::spawn(async move {
                        let _ = link.ack(|seq| Command::Zero { seq }).await;
                    });
                }
            }
            let _ = c.reply.send(result);
        } else if let Some(c) = &self.reference {
            self.publish(json!({ "type": "reference_progress", "remaining_s": (c.until - now).max(0.0), "pairs": c.pairs.len() }));
        }
        if self.frequency.as_ref().is_some_and(|f| now >= f.until) {
            let f = self.frequency.take().expect("checked");
            let boards: Vec<Value> = self
                .devices
                .values_mut()
                .filter(|d| d.kind == Some(DeviceKind::Imu))
                .map(|d| {
                    let rate = d.freq.take().filter(|f| f.2 > 1 && f.1 > f.0).map(|f| (f.2 - 1) as f64 / (f.1 - f.0));
                    json!({ "port": d.status.port, "role": d.status.role, "rate_hz": rate })
                })
                .collect();
            let _ = f.reply.send(Ok(json!({ "boards": boards })));
        }
        let snap = Snapshot {
            devices: {
                let mut v: Vec<DeviceStatus> = self.devices.values().map(|d| d.status.clone()).collect();
                v.sort_by(|a, b| a.port.cmp(&b.port));
                v
            },
            algorithm: self.algorithm.name().into(),
            method: self.method.clone(),
            reference_deg: self.pipeline.method.reference_deg(),
            method_status: self.pipeline.method.status(),
            recording: self.recording.as_ref().map(|r| r.recorder.status.borrow().clone()),
            live_clients: self.live.receiver_count(),
        };
        self.publish(json!({ "type": "status", "status": snap }));
        let _ = self.snapshot.send(snap);
    }
}
