//! The station's calibrations and measurements: a board's gyroscope, the
//! reference pose (the thesis' relative calibration, which also zeroes the
//! encoder), the real sampling rate, and forgetting them all.

use gonio_firmware::protocol::{Command, Role};
use serde_json::{json, Value};

use super::error::{HubError, Reply};
use super::live::Live;
use super::Hub;
use crate::device::DeviceState;
use crate::pipeline::reference::{
    quietest, still_at_end, IfMoving, ReferencePose, FUNCTIONAL_REFERENCE_S, LATER_REFERENCE_S, WAIT_FOR_STILL_S,
};
use crate::pipeline::{check_still, method_by_name, BoardSample};

/// A reference pose being taken: the pairs from `started` until `until`,
/// and after it, if the arm moved and the therapist asked to wait, until
/// the first still moment (at the latest `waiting_until`).
pub(super) struct Collect {
    started: f64,
    until: f64,
    if_moving: IfMoving,
    /// Waiting for a still moment: until when, and why the period asked
    /// for was refused.
    waiting: Option<(f64, String)>,
    pub(super) pairs: Vec<(BoardSample, BoardSample)>,
    reply: Reply<Value>,
}

impl Collect {
    pub(super) fn waiting(&self) -> bool {
        self.waiting.is_some()
    }
}

/// An accepted reference: the method's offset, the pose it was taken in,
/// and whether the arm is in that pose now (so the encoder is zeroed too).
struct Accepted {
    offset_deg: f64,
    pose: ReferencePose,
    held_now: bool,
    pairs: Vec<(BoardSample, BoardSample)>,
}

pub(super) struct FreqMeasure {
    until: f64,
    reply: Reply<Value>,
}

impl Hub {
    /// A relative calibration or a gyroscope calibration is running.
    pub(super) fn calibrating(&self) -> bool {
        self.reference.is_some() || self.devices.values().any(|d| d.gyro_waiter.is_some())
    }

    pub(super) fn gyro_calibration(&mut self, port: String, samples: u16, reply: Reply<Value>) {
        let Some(d) = self.devices.get_mut(&port) else {
            let _ = reply.send(Err(HubError::NotConnected { port }));
            return;
        };
        if !d.is_imu() {
            let _ = reply.send(Err(HubError::NotAnImu { port }));
            return;
        }
        if d.gyro_waiter.is_some() {
            let _ = reply.send(Err(HubError::AlreadyRunning { what: "gyroscope calibration" }));
            return;
        }
        d.gyro_waiter = Some(reply);
        d.status.state = DeviceState::Calibrating;
        let link = d.link.clone();
        let tx = self.self_tx.clone();
        tokio::spawn(async move {
            let r = async {
                link.ack(|seq| Command::Stop { seq }).await?;
                link.ack(|seq| Command::GyroCalibration { seq, samples }).await
            }
            .await;
            if let Err(error) = r {
                let _ = tx.send(super::HubCmd::GyroCalFailed { port, error }).await;
            }
        });
    }

    pub(super) fn gyro_calibration_failed(&mut self, port: &str, error: String) {
        if let Some(d) = self.devices.get_mut(port) {
            d.status.state = DeviceState::Connected;
            if let Some(w) = d.gyro_waiter.take() {
                let _ = w.send(Err(HubError::Device(error)));
            }
        }
    }

    /// The board's answer to a gyroscope calibration.
    pub(super) fn gyro_calibrated(&mut self, port: &str, g: gonio_firmware::protocol::GyroCalReport) {
        let Some(d) = self.devices.get_mut(port) else { return };
        let v = json!({
            "status": format!("{:?}", g.status).to_lowercase(),
            "samples": g.samples,
            "bias_rad_s": g.bias,
            "std_dps": g.std_dps,
        });
        d.status.gyro_calibration = Some(v.clone());
        d.status.state = DeviceState::Connected;
        if let Some(w) = d.gyro_waiter.take() {
            let _ = w.send(Ok(v));
        }
        // Back to preview streaming.
        let link = d.link.clone();
        tokio::spawn(async move {
            let _ = link.ack(|seq| Command::Start { seq }).await;
        });
    }

    pub(super) fn reset_calibration(&mut self) -> Result<(), HubError> {
        if let Some(r) = &self.recording {
            return Err(HubError::Recording { session_id: Some(r.session_id) });
        }
        if self.starting {
            return Err(HubError::Recording { session_id: None });
        }
        if self.calibrating() {
            return Err(HubError::CalibrationRunning { what: "calibration", then: "wait for it to end" });
        }
        self.reference_pairs = None;
        if let Some(m) = method_by_name(&self.method) {
            self.pipeline.method = m;
        }
        for d in self.devices.values_mut().filter(|d| d.is_imu()) {
            d.kept_calibration = None;
            d.status.gyro_calibration = None;
            let link = d.link.clone();
            // The board streams on with none (its Config at Start tells the hub).
            tokio::spawn(async move {
                let _ = link.ack(|seq| Command::Stop { seq }).await;
                let calibration = Default::default();
                let _ = link.ack(|seq| Command::SetCalibration { seq, calibration }).await;
                let _ = link.ack(|seq| Command::Start { seq }).await;
            });
        }
        Ok(())
    }

    pub(super) fn measure_frequency(&mut self, seconds: f64, reply: Reply<Value>) {
        if self.frequency.is_some() {
            let _ = reply.send(Err(HubError::AlreadyRunning { what: "frequency measurement" }));
            return;
        }
        for d in self.devices.values_mut() {
            d.freq = None;
        }
        self.frequency = Some(FreqMeasure { until: self.clock.now() + seconds, reply });
    }

    pub(super) fn relative_calibration(&mut self, seconds: f64, if_moving: IfMoving, reply: Reply<Value>) {
        if self.reference.is_some() {
            let _ = reply.send(Err(HubError::AlreadyRunning { what: "relative calibration" }));
            return;
        }
        // The pose would be taken from a pipeline about to restart.
        if self.starting {
            let _ = reply.send(Err(HubError::Recording { session_id: None }));
            return;
        }
        // The encoder is zeroed in the same pose, once the pose is accepted
        // (see `end_due_calibrations`): a refused one leaves it be.
        let now = self.clock.now();
        self.reference =
            Some(Collect { started: now, until: now + seconds, if_moving, waiting: None, pairs: Vec::new(), reply });
    }

    /// While waiting for a still moment, after each new pair: the arm has
    /// been still for [`LATER_REFERENCE_S`] up to now, so it is in the pose
    /// now (the encoder is zeroed in it).
    pub(super) fn take_waited_reference(&mut self) {
        let Some(c) = self.reference.as_mut().filter(|c| c.waiting()) else { return };
        let Some(window) = still_at_end(&c.pairs) else { return };
        let (window, started) = (window.to_vec(), c.started);
        let result = self.pipeline.method.set_reference(&window).map(|offset_deg| Accepted {
            offset_deg,
            pose: ReferencePose::LaterStill { at_s: window[0].1.t - started },
            held_now: true,
            pairs: window,
        });
        self.end_reference(result.map_err(HubError::Reference));
    }

    /// The period asked for is over: its pose, or what the therapist said
    /// to do if the arm moved.
    fn reference_period_over(&mut self, now: f64) {
        let Some(c) = self.reference.as_mut() else { return };
        // (No data at all is refused whatever was asked: waiting or a
        // functional pose would not bring any.)
        let moved = if c.pairs.is_empty() { None } else { check_still(&c.pairs).err() };
        let method = &mut self.pipeline.method;
        let result = match (moved, c.if_moving) {
            (Some(why), IfMoving::Wait) => {
                c.waiting = Some((now + WAIT_FOR_STILL_S, why));
                return;
            }
            (Some(refused), IfMoving::Functional) => {
                match quietest(&c.pairs, FUNCTIONAL_REFERENCE_S, 0.0) {
                    Some((window, turning)) => method
                        .set_moving_reference(window)
                        .map(|offset_deg| Accepted {
                            offset_deg,
                            pose: ReferencePose::Functional {
                                // From the period's first pair (which may
                                // predate the request by a link's latency).
                                at_s: window[0].1.t - c.pairs[0].1.t,
                                turning_deg_s: turning.to_degrees(),
                            },
                            held_now: false,
                            pairs: window.to_vec(),
                        })
                        .map_err(|e| format!("{refused}; and {e}")),
                    None => Err(format!("{refused}; and too little data for a functional reference")),
                }
            }
            _ => method.set_reference(&c.pairs).map(|offset_deg| Accepted {
                offset_deg,
                pose: ReferencePose::Start,
                held_now: true,
                pairs: std::mem::take(&mut c.pairs),
            }),
        };
        self.end_reference(result.map_err(HubError::Reference));
    }

    /// Says how the reference pose ended, and zeroes the encoder in it if
    /// the arm is in it now.
    fn end_reference(&mut self, result: Result<Accepted, HubError>) {
        let Some(c) = self.reference.take() else { return };
        let result = result.map(|a| {
            let v = json!({
                "offset_deg": a.offset_deg,
                "pairs": a.pairs.len(),
                "method": self.method,
                "pose": a.pose,
                "encoder_zeroed": a.held_now && self.role_device(Role::Encoder).is_some(),
            });
            self.publish(Live::Reference { result: &v });
            // A method chosen later measures from the same pose.
            self.reference_pairs = Some((a.pairs, a.pose));
            if let Some(e) = self.role_device(Role::Encoder).filter(|_| a.held_now) {
                let link = e.link.clone();
                tokio::spawn(async move {
                    let _ = link.ack(|seq| Command::Zero { seq }).await;
                });
            }
            v
        });
        let _ = c.reply.send(result);
    }

    /// Ends the reference pose and the rate measurement when their time is up.
    pub(super) fn end_due_calibrations(&mut self, now: f64) {
        match self.reference.as_mut() {
            Some(c) if c.waiting.is_none() && now >= c.until => self.reference_period_over(now),
            Some(c) => match &c.waiting {
                Some((deadline, why)) if now >= *deadline => {
                    let e = format!(
                        "{why}; and the arm was not still for {LATER_REFERENCE_S} s in the {WAIT_FOR_STILL_S} s waited"
                    );
                    self.end_reference(Err(HubError::Reference(e)));
                }
                waiting => {
                    // Only the last seconds can hold the still moment waited for.
                    if waiting.is_some() {
                        let keep_from = c.pairs.last().map_or(0.0, |p| p.1.t) - 2.0 * LATER_REFERENCE_S;
                        let old = c.pairs.partition_point(|p| p.1.t < keep_from);
                        c.pairs.drain(..old);
                    }
                    let (remaining_s, waiting_s) = match waiting {
                        Some((deadline, _)) => (0.0, Some((deadline - now).max(0.0))),
                        None => ((c.until - now).max(0.0), None),
                    };
                    let pairs = c.pairs.len();
                    self.publish(Live::ReferenceProgress { remaining_s, pairs, waiting_s });
                }
            },
            None => {}
        }
        if self.frequency.as_ref().is_some_and(|f| now >= f.until) {
            let f = self.frequency.take().expect("checked");
            let boards: Vec<Value> = self
                .devices
                .values_mut()
                .filter(|d| d.is_imu())
                .map(|d| {
                    let rate = d.freq.take().filter(|f| f.2 > 1 && f.1 > f.0).map(|f| (f.2 - 1) as f64 / (f.1 - f.0));
                    json!({ "port": d.status.port, "role": d.status.role, "rate_hz": rate })
                })
                .collect();
            let _ = f.reply.send(Ok(json!({ "boards": boards })));
        }
    }
}
