//! The station's calibrations and measurements: a board's gyroscope, the
//! reference pose (the thesis' relative calibration, which also zeroes the
//! encoder), the real sampling rate, and forgetting them all.

use gonio_firmware::protocol::{Command, Role};
use serde_json::{json, Value};

use super::error::{HubError, Reply};
use super::live::Live;
use super::Hub;
use crate::device::DeviceState;
use crate::pipeline::{method_by_name, BoardSample};

/// A reference pose being taken: the pairs until `until`.
pub(super) struct Collect {
    until: f64,
    pub(super) pairs: Vec<(BoardSample, BoardSample)>,
    reply: Reply<Value>,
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
        self.reference_pairs.clear();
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

    pub(super) fn relative_calibration(&mut self, seconds: f64, reply: Reply<Value>) {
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
        self.reference = Some(Collect { until: self.clock.now() + seconds, pairs: Vec::new(), reply });
    }

    /// Ends the reference pose and the rate measurement when their time is up.
    pub(super) fn end_due_calibrations(&mut self, now: f64) {
        if self.reference.as_ref().is_some_and(|c| now >= c.until) {
            let c = self.reference.take().expect("checked");
            let result = self
                .pipeline
                .method
                .set_reference(&c.pairs)
                .map(|offset| json!({ "offset_deg": offset, "pairs": c.pairs.len(), "method": self.method }))
                .map_err(HubError::Reference);
            if let Ok(v) = &result {
                self.publish(Live::Reference { result: v });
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
            self.publish(Live::ReferenceProgress { remaining_s: (c.until - now).max(0.0), pairs: c.pairs.len() });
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
