//! The commands a station takes (the API's buttons, and the reports its own
//! tasks send back), and where each is handled.

use gonio_firmware::fusion::Algorithm;
use gonio_firmware::protocol::{Command, Role};
use serde_json::{json, Value};
use tokio::sync::oneshot;

use super::error::{HubError, Reply};
use super::Hub;
use crate::device::link::Link;
use crate::pipeline::method_by_name;
use crate::pipeline::reference::{IfMoving, ReferencePose};
use crate::records::recorder::Finished;
use crate::records::store::{NewSession, StoreError};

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
        role: Role,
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
        if_moving: IfMoving,
        reply: Reply<Value>,
    },
    StartRecording {
        // Boxed: the largest command by far, and the rarest.
        session: Box<NewSession>,
        reply: Reply<Value>,
    },
    StopRecording {
        reply: Reply<Finished>,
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
    /// Internal: the session Start asked for is in the database (or not).
    SessionCreated {
        created: Result<i64, StoreError>,
        session: Box<NewSession>,
        reply: Reply<Value>,
    },
}

impl Hub {
    pub(super) fn command(&mut self, c: HubCmd) {
        match c {
            HubCmd::Connect { port, reply } => {
                let _ = reply.send(self.connect(port));
            }
            HubCmd::Disconnect { port, reply } => {
                let _ = reply.send(self.disconnect(&port));
            }
            HubCmd::SetRole { port, role, reply } => {
                let _ = reply.send(self.set_role(&port, role));
            }
            HubCmd::GyroCalibration { port, samples, reply } => self.gyro_calibration(port, samples, reply),
            HubCmd::GyroCalFailed { port, error } => self.gyro_calibration_failed(&port, error),
            HubCmd::SelectAlgorithm { algorithm, params, reply } => self.select_algorithm(algorithm, params, reply),
            HubCmd::SetMethod { method, reply } => {
                let _ = reply.send(self.set_method(method));
            }
            HubCmd::ResetCalibration { reply } => {
                let _ = reply.send(self.reset_calibration());
            }
            HubCmd::MeasureFrequency { seconds, reply } => self.measure_frequency(seconds, reply),
            HubCmd::RelativeCalibration { seconds, if_moving, reply } => {
                self.relative_calibration(seconds, if_moving, reply)
            }
            HubCmd::StartRecording { session, reply } => self.start_recording(session, reply),
            HubCmd::SessionCreated { created, session, reply } => self.session_created(created, *session, reply),
            HubCmd::StopRecording { reply } => {
                if self.recording.is_none() {
                    let _ = reply.send(Err(HubError::NotRecording));
                } else {
                    // Answered once the session is on disk.
                    self.stop_recording("completed", Some(reply));
                }
            }
            HubCmd::Shutdown { .. } => unreachable!("handled in run"),
        }
    }

    /// The filter every board runs, selected on each; a new filter starts
    /// from an arbitrary heading, which the boards' restart tells the hub.
    fn select_algorithm(&mut self, algorithm: Algorithm, params: [f32; 4], reply: Reply<Value>) {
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
                // Restarting the stream tells the hub where the new
                // heading starts (its sequence restarts), so the heading
                // stays continuous.
                let _ = l.ack(|seq| Command::Start { seq }).await;
            }
            let _ = reply.send(if errors.is_empty() {
                Ok(json!({ "algorithm": algorithm.name(), "params": params, "boards": links.len() }))
            } else {
                Err(HubError::Device(errors.join("; ")))
            });
        });
    }

    fn set_method(&mut self, method: String) -> Result<(), HubError> {
        let Some(mut m) = method_by_name(&method) else {
            return Err(HubError::UnknownMethod { method, known: crate::pipeline::METHODS.join(", ") });
        };
        // A method that cannot take a functional pose is left without one
        // (untrusted until a still reference), as it would have refused it.
        match &self.reference_pairs {
            Some((pairs, ReferencePose::Functional { .. })) => drop(m.set_moving_reference(pairs)),
            Some((pairs, _)) => drop(m.set_reference(pairs)),
            None => {}
        }
        self.pipeline.method = m;
        self.method = method;
        Ok(())
    }
}
