//! A station: one treatment room's devices (two IMU boards and an encoder),
//! its joint-angle pipeline, its recording and its live feed, owned by one
//! task, the hub. Port tasks send it what they read; the API sends it the
//! thesis' buttons as commands; it publishes live messages to every
//! WebSocket client through a broadcast channel and a status snapshot
//! through a watch channel.
//!
//! The hub never waits: not on a device (commands that need an answer run
//! in small tasks of their own and report back), not on the database (a
//! session is created by a task that reports back; every write during and
//! at the end of a recording goes through its recorder).
//! * [`command`] — the commands and their dispatch;
//! * [`devices`] — each device's state and what its reports change;
//! * [`board`] — the per-board stream stage: samples placed in time, paired, turned into angles;
//! * [`calibration`] — gyroscope, reference pose, rate measurement, reset;
//! * [`recording`] — Start and Stop, and what a recording keeps;
//! * [`live`] — the live feed's messages; [`error`] — what commands refuse.

pub mod board;
pub mod calibration;
pub mod command;
pub mod devices;
pub mod error;
pub mod live;
pub mod recording;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use gonio_firmware::fusion::Algorithm;
use tokio::sync::{broadcast, mpsc, oneshot, watch};

use crate::clock::Clock;
use crate::device::link::LinkEvent;
use crate::device::DeviceStatus;
use crate::pipeline::{method_by_name, BoardSample, Pipeline};
use crate::records::recorder::RecorderStatus;
use crate::records::store::Store;

pub use command::HubCmd;
pub use error::{HubError, Reply};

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

/// Devices one hub holds at most (a station uses three).
pub const MAX_DEVICES: usize = 16;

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
    pub recording: Option<RecorderStatus>,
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
    pub async fn call<T>(&self, make: impl FnOnce(Reply<T>) -> HubCmd) -> Result<T, HubError> {
        let (reply, rx) = oneshot::channel();
        self.tx.send(make(reply)).await.map_err(|_| HubError::Stopped)?;
        rx.await.map_err(|_| HubError::Stopped)?
    }

    /// Stops the hub: the recording (if any) is flushed and closed first.
    pub async fn shutdown(&self) {
        let (reply, rx) = oneshot::channel();
        if self.tx.send(HubCmd::Shutdown { reply }).await.is_ok() {
            let _ = rx.await;
        }
    }
}

pub(crate) struct Hub {
    clock: Clock,
    store: Store,
    setup: BoardSetup,
    self_tx: mpsc::Sender<HubCmd>,
    link_tx: mpsc::Sender<LinkEvent>,
    devices: HashMap<String, devices::Device>,
    algorithm: Algorithm,
    params: [f32; 4],
    pipeline: Pipeline,
    method: String,
    reference: Option<calibration::Collect>,
    /// The pairs of the last accepted reference pose and how it was taken:
    /// a method chosen afterwards starts from the same pose.
    reference_pairs: Option<(Vec<(BoardSample, BoardSample)>, crate::pipeline::reference::ReferencePose)>,
    frequency: Option<calibration::FreqMeasure>,
    /// A session being created for Start (the database answers to a task,
    /// not to the hub): Start and calibrations wait for it.
    starting: bool,
    recording: Option<recording::Recording>,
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
        reference_pairs: None,
        frequency: None,
        starting: false,
        recording: None,
        live: live.clone(),
        snapshot: snap_tx,
        joints: Vec::new(),
    };
    tokio::spawn(hub.run(rx, link_rx));
    HubHandle { tx, live, snapshot, clock }
}

impl Hub {
    async fn run(mut self, mut cmds: mpsc::Receiver<HubCmd>, mut links: mpsc::Receiver<LinkEvent>) {
        let mut tick = tokio::time::interval(Duration::from_millis(500));
        loop {
            tokio::select! {
                biased;
                c = cmds.recv() => match c {
                    Some(HubCmd::Shutdown { reply }) => {
                        // The one wait: the hub is ending, and the
                        // recording must be on disk before the process is.
                        if let Some(done) = self.stop_recording("interrupted", None) {
                            let _ = done.await;
                        }
                        for d in self.devices.values() {
                            d.link.close().await;
                        }
                        let _ = reply.send(());
                        return;
                    }
                    Some(c) => self.command(c),
                    None => {
                        if let Some(done) = self.stop_recording("interrupted", None) {
                            let _ = done.await;
                        }
                        return;
                    }
                },
                e = links.recv() => if let Some(e) = e { self.link_event(e) },
                _ = tick.tick() => self.housekeeping(),
            }
        }
    }

    fn publish(&self, m: live::Live) {
        // No receiver is fine: nobody is watching.
        let _ = self.live.send(Arc::from(m.text()));
    }

    /// Ends what is due, then tells everyone where the station is.
    fn housekeeping(&mut self) {
        let now = self.clock.now();
        self.end_due_calibrations(now);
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
        self.publish(live::Live::Status { status: &snap });
        let _ = self.snapshot.send(snap);
    }
}
