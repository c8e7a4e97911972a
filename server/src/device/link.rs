//! One serial port: open it (tokio-serial, 460800 8N1), decode its frames,
//! send commands and match their answers, notice unplugging and silence,
//! reconnect on its own. Everything it learns goes to the hub as events.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Duration;

use gonio_firmware::protocol::{frame_command, Command, FrameDecoder, LinkStats, Report, MAX_ENCODED};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{mpsc, oneshot};
use tokio_serial::SerialStream;

use crate::clock::Clock;

pub const BAUD: u32 = 460_800;
/// A command's answer must come within this.
pub const ANSWER_TIMEOUT: Duration = Duration::from_millis(1500);
/// No byte for this long: the device is asked for its status; no answer to
/// that either, and it is "not answering". (A calibrating board sends no
/// samples for a minute but answers.)
pub const SILENCE: Duration = Duration::from_secs(2);
/// Sequence number of the link's own keep-alive requests.
const PING_SEQ: u8 = 0xFF;
const RETRY: Duration = Duration::from_millis(500);

/// What a port task tells the hub.
#[derive(Debug)]
pub enum LinkEvent {
    /// The port opened; identification follows as a report.
    Opened { port: String },
    /// A decoded report, with the host time its bytes arrived.
    Report { port: String, report: Report, host_s: f64 },
    /// Link statistics changed (sent with every read that decoded frames).
    Stats { port: String, stats: LinkStats },
    /// The line went away (unplugged) or the device stopped answering.
    Lost { port: String, kind: LossKind, reason: String },
    /// The port was closed on request; the task ends.
    Closed { port: String },
}

/// How a device was lost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossKind {
    /// The port is gone, or cannot be opened (unplugged, a write failed).
    Gone,
    /// The port is open, but nothing has come from the device for a while.
    NotAnswering,
}

/// Requests to a port task.
pub enum LinkCmd {
    /// Send a command; its direct answer (Ack, Nack or reply) comes back.
    Send {
        command: Command,
        reply: oneshot::Sender<Result<Report, String>>,
    },
    Close,
}

/// A handle to a running port task.
#[derive(Clone)]
pub struct Link {
    pub port: String,
    tx: mpsc::Sender<LinkCmd>,
    seq: Arc<AtomicU8>,
}

impl Link {
    /// Sends `make(seq)` and waits for its answer.
    pub async fn request(&self, make: impl FnOnce(u8) -> Command) -> Result<Report, String> {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed).wrapping_add(1);
        let (reply, rx) = oneshot::channel();
        self.tx
            .send(LinkCmd::Send { command: make(seq), reply })
            .await
            .map_err(|_| format!("{}: link closed", self.port))?;
        rx.await.map_err(|_| format!("{}: link closed", self.port))?
    }

    /// A command that must be acknowledged.
    pub async fn ack(&self, make: impl FnOnce(u8) -> Command) -> Result<(), String> {
        match self.request(make).await? {
            Report::Ack { .. } => Ok(()),
            Report::Nack { error, .. } => Err(format!("{}: refused: {error:?}", self.port)),
            other => Err(format!("{}: unexpected answer {other:?}", self.port)),
        }
    }

    pub async fn close(&self) {
        let _ = self.tx.send(LinkCmd::Close).await;
    }
}

/// Whether a report answers the command with `seq` (and type `kind`).
fn answers(report: &Report, seq: u8, kind: u8) -> bool {
    match report {
        Report::Ack { seq: s, command } | Report::Nack { seq: s, command, .. } => *s == seq && *command == kind,
        Report::Identity(i) => i.seq == seq && kind == gonio_firmware::protocol::types::IDENTIFY,
        Report::Config(c) => c.seq == seq && kind == gonio_firmware::protocol::types::GET_CONFIG,
        Report::Status(s) => s.seq == seq && kind == gonio_firmware::protocol::types::GET_STATUS,
        _ => false,
    }
}

/// Starts the task for `port`.
pub fn spawn(port: String, clock: Clock, events: mpsc::Sender<LinkEvent>) -> Link {
    let (tx, rx) = mpsc::channel(32);
    let link = Link { port: port.clone(), tx, seq: Arc::new(AtomicU8::new(0)) };
    tokio::spawn(run(port, clock, rx, events));
    link
}

struct Pending {
    seq: u8,
    kind: u8,
    reply: oneshot::Sender<Result<Report, String>>,
    deadline: tokio::time::Instant,
}

async fn run(port: String, clock: Clock, mut cmds: mpsc::Receiver<LinkCmd>, events: mpsc::Sender<LinkEvent>) {
    let mut announced_missing = false;
    loop {
        let builder = tokio_serial::new(port.clone(), BAUD)
            .data_bits(tokio_serial::DataBits::Eight)
            .parity(tokio_serial::Parity::None)
            .stop_bits(tokio_serial::StopBits::One)
            .flow_control(tokio_serial::FlowControl::None);
        let stream = match SerialStream::open(&builder) {
            Ok(s) => s,
            Err(e) => {
                if !announced_missing {
                    let _ = events
                        .send(LinkEvent::Lost {
                            port: port.clone(),
                            kind: LossKind::Gone,
                            reason: format!("cannot open: {e}"),
                        })
                        .await;
                    announced_missing = true;
                }
                // Wait for the device to come back, still serving Close.
                tokio::select! {
                    _ = tokio::time::sleep(RETRY) => continue,
                    c = cmds.recv() => match c {
                        None | Some(LinkCmd::Close) => break,
                        Some(LinkCmd::Send { reply, .. }) => {
                            let _ = reply.send(Err(format!("{port}: not connected")));
                            continue;
                        }
                    },
                }
            }
        };
        announced_missing = false;
        let _ = events.send(LinkEvent::Opened { port: port.clone() }).await;
        match serve(&port, stream, &clock, &mut cmds, &events).await {
            Ended::Closed => break,
            Ended::Lost(reason) => {
                let _ = events.send(LinkEvent::Lost { port: port.clone(), kind: LossKind::Gone, reason }).await;
                tokio::time::sleep(RETRY).await;
            }
        }
    }
    let _ = events.send(LinkEvent::Closed { port }).await;
}

enum Ended {
    Closed,
    Lost(String),
}

async fn serve(
    port: &str,
    mut stream: SerialStream,
    clock: &Clock,
    cmds: &mut mpsc::Receiver<LinkCmd>,
    events: &mpsc::Sender<LinkEvent>,
) -> Ended {
    let mut decoder = FrameDecoder::new();
    let mut buf = [0u8; 4096];
    let mut pending: Vec<Pending> = Vec::new();
    let mut last_byte = tokio::time::Instant::now();
    let mut ping_sent: Option<tokio::time::Instant> = None;
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        tokio::select! {
            r = stream.read(&mut buf) => {
                let n = match r {
                    // A read of 0 bytes is the line going away, not data.
                    Ok(0) => return Ended::Lost("unplugged (end of stream)".into()),
                    Ok(n) => n,
                    Err(e) => return Ended::Lost(format!("unplugged ({e})")),
                };
                let host_s = clock.now();
                last_byte = tokio::time::Instant::now();
                ping_sent = None;
                let before = decoder.stats;
                for &b in &buf[..n] {
                    let Some(frame) = decoder.push(b) else { continue };
                    let Ok(body) = frame else { continue };
                    let Ok(report) = Report::decode(body.as_bytes()) else { continue };
                    if let Some(i) = pending.iter().position(|p| answers(&report, p.seq, p.kind)) {
                        let p = pending.swap_remove(i);
                        let _ = p.reply.send(Ok(report));
                        // Replies are also events (the hub keeps the Config).
                    }
                    if events.send(LinkEvent::Report { port: port.to_string(), report, host_s }).await.is_err() {
                        return Ended::Closed;
                    }
                }
                if decoder.stats.frame_errors() != before.frame_errors() || decoder.stats.frames / 100 != before.frames / 100 {
                    let _ = events.send(LinkEvent::Stats { port: port.to_string(), stats: decoder.stats }).await;
                }
            }
            c = cmds.recv() => match c {
                None | Some(LinkCmd::Close) => {
                    for p in pending.drain(..) {
                        let _ = p.reply.send(Err(format!("{port}: closed")));
                    }
                    return Ended::Closed;
                }
                Some(LinkCmd::Send { command, reply }) => {
                    let mut frame = [0u8; MAX_ENCODED + 1];
                    let n = frame_command(&command, &mut frame);
                    if let Err(e) = stream.write_all(&frame[..n]).await {
                        let _ = reply.send(Err(format!("{port}: write failed: {e}")));
                        return Ended::Lost(format!("write failed ({e})"));
                    }
                    pending.push(Pending { seq: command.seq(), kind: command.kind(), reply, deadline: tokio::time::Instant::now() + ANSWER_TIMEOUT });
                }
            },
            _ = tick.tick() => {
                let now = tokio::time::Instant::now();
                let mut i = 0;
                while i < pending.len() {
                    if pending[i].deadline <= now {
                        let p = pending.swap_remove(i);
                        let _ = p.reply.send(Err(format!("{port}: no answer within {} ms", ANSWER_TIMEOUT.as_millis())));
                    } else {
                        i += 1;
                    }
                }
                if now - last_byte > SILENCE {
                    match ping_sent {
                        None => {
                            let mut frame = [0u8; MAX_ENCODED + 1];
                            let n = frame_command(&Command::GetStatus { seq: PING_SEQ }, &mut frame);
                            if stream.write_all(&frame[..n]).await.is_err() {
                                return Ended::Lost("write failed".into());
                            }
                            ping_sent = Some(now);
                        }
                        Some(at) if now - at > ANSWER_TIMEOUT => {
                            // Report once per silence period; keep the port:
                            // the device may come back.
                            let _ = events.send(LinkEvent::Lost { port: port.to_string(), kind: LossKind::NotAnswering, reason: format!("not answering for {} s", (now - last_byte).as_secs()) }).await;
                            last_byte = now;
                            ping_sent = None;
                        }
                        Some(_) => {}
                    }
                }
            }
        }
    }
}

/// Candidate serial ports: USB serial devices and our virtual devices.
pub fn candidate_ports(extra_dirs: &[PathBuf]) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir("/dev") {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("ttyACM") || name.starts_with("ttyUSB") {
                out.push(format!("/dev/{name}"));
            }
        }
    }
    for d in extra_dirs {
        if let Ok(rd) = std::fs::read_dir(d) {
            for e in rd.flatten() {
                out.push(e.path().to_string_lossy().into_owned());
            }
        }
    }
    out.sort();
    out
}
