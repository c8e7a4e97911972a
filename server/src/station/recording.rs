//! A station's recording: Start (the session created by a task, the boards
//! restarted), the joint angles it keeps and counts while it runs, the
//! faults said on it, and Stop. Every database write goes through the
//! recording's recorder (`records::recorder`) or a task: the hub itself
//! never awaits the database.

use gonio_firmware::protocol::{Command, Role};
use serde_json::{json, Value};

use super::error::{HubError, Reply};
use super::live::{ExerciseNow, Live, RecordingState};
use super::{Hub, HubCmd};
use crate::analysis::assessment::exercise::{Counter, Event};
use crate::analysis::assessment::{Repetition, SessionFinder, Turn};
use crate::device::role_name;
use crate::pipeline::JointSample;
use crate::records::recorder::{self, Ending, Finished, Recorder, SessionWrite};
use crate::records::setup::{DeviceSetup, PerBoard, ReplayStart, SessionSetup};
use crate::records::store::chunk::JointRecord;
use crate::records::store::{NewSession, Record, StoreError, Stream};
use crate::records::summary::RangeOfMotion;

pub(super) struct Recording {
    pub(super) session_id: i64,
    pub(super) recorder: Recorder,
    /// Joint angles are recorded once both boards restarted; then the
    /// pipeline starts afresh and its state is stored with the session.
    pub(super) joints_started: bool,
    /// The range of motion over the trusted angles recorded so far (stored
    /// with the session at Stop, so nothing re-reads it for that).
    rom: Option<RangeOfMotion>,
    /// The exercise's counter, fed the recorded angles (stored at Stop).
    exercise: Option<Counter>,
    /// The repetitions found so far, as the session's assessment finds them.
    repetitions: SessionFinder,
    repetitions_found: u32,
    /// The arm measured (a right one when the session did not say).
    side: crate::vocabulary::Side,
}

impl Recording {
    /// A joint angle of the recording: stored, counted towards its range of
    /// motion, its repetitions and its exercise. Returns what it did to the
    /// exercise, and the repetition it completed (numbered).
    pub(super) fn joint(&mut self, j: &JointSample) -> (Option<Event>, Option<(u32, Turn, Repetition)>) {
        if !self.joints_started {
            return (None, None);
        }
        // As stored (f32), so the figures equal those from the database.
        let stored = f64::from(j.angle_deg as f32);
        if j.trusted() {
            self.rom = Some(RangeOfMotion::take(self.rom.take(), stored));
        }
        let repetition = self.repetitions.update(j.t, stored, j.trusted()).map(|(turn, rep)| {
            self.repetitions_found += 1;
            (self.repetitions_found, turn, rep)
        });
        let event = self.exercise.as_mut().and_then(|c| c.update(j.t, stored, j.trusted()));
        let rec = JointRecord {
            t: j.t,
            angle_deg: j.angle_deg as f32,
            euler_deg: j.euler_deg.map(|v| v as f32),
            uncertainty_deg: j.uncertainty_deg.map(|u| u as f32),
            flags: j.flags,
        };
        self.recorder.row(Stream::Joint, Record::Joint(rec));
        (event, repetition)
    }

    /// The exercise's counter for the live feed (while angles are recorded).
    pub(super) fn exercise_now(&self, event: Option<Event>) -> Option<ExerciseNow<'_>> {
        let counter = self.exercise.as_ref().filter(|_| self.joints_started)?;
        Some(ExerciseNow { counter, event })
    }
}

impl Hub {
    pub(super) fn start_recording(&mut self, mut session: Box<NewSession>, reply: Reply<Value>) {
        if let Some(r) = &self.recording {
            let _ = reply.send(Err(HubError::AlreadyRecording { session_id: Some(r.session_id) }));
            return;
        }
        if self.starting {
            let _ = reply.send(Err(HubError::AlreadyRecording { session_id: None }));
            return;
        }
        // A recording begun while the reference pose is being taken would
        // start with angles from no reference, and the pose itself may be
        // spoiled by the patient starting to move.
        if self.reference.is_some() {
            let _ = reply.send(Err(HubError::CalibrationRunning {
                what: "relative calibration",
                then: "wait until it ends, then start the recording",
            }));
            return;
        }
        // A recording is labelled with what actually runs, whatever the
        // request said.
        session.algorithm = self.algorithm.name().into();
        session.method = self.method.clone();
        session.algorithm_params = json!(self.params).to_string();
        for (field, default) in [(&mut session.protocol, "validation"), (&mut session.configuration, "P1")] {
            if field.is_empty() {
                *field = default.into();
            }
        }
        // The set-up as it is now: what the boards will record with.
        let setup = SessionSetup(
            self.devices
                .values()
                .filter_map(|d| {
                    let role = role_name(d.role?).to_string();
                    Some((role, DeviceSetup { status: d.status.clone(), config: d.config.clone() }))
                })
                .collect(),
        );
        let offset = self.pipeline.method.reference_deg();
        self.starting = true;
        let (store, hub) = (self.store.clone(), self.self_tx.clone());
        tokio::spawn(async move {
            let created = async {
                let id = store.create_session(&session).await?;
                store.set_session_setup(id, &setup.to_text(), offset).await?;
                store.set_session_status(id, "recording").await?;
                Ok::<i64, StoreError>(id)
            }
            .await;
            let id = created.as_ref().ok().copied();
            if hub.send(HubCmd::SessionCreated { created, session, reply }).await.is_err() {
                // The station ended meanwhile: the session never recorded.
                if let Some(id) = id {
                    if let Err(e) = store.set_session_status(id, "interrupted").await {
                        eprintln!("session {id}: its status could not be stored: {e}");
                    }
                }
            }
        });
    }

    pub(super) fn session_created(
        &mut self,
        created: Result<i64, StoreError>,
        session: NewSession,
        reply: Reply<Value>,
    ) {
        self.starting = false;
        let id = match created {
            Ok(id) => id,
            Err(e) => {
                let _ = reply.send(Err(HubError::Store(e)));
                return;
            }
        };
        // The thesis' Start: the boards restart their filters, so the
        // recording holds every sample the orientation came from.
        for d in self.devices.values_mut().filter(|d| d.is_imu()) {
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
            recorder: recorder::start(self.store.clone(), id, self.clock),
            joints_started: false,
            rom: None,
            exercise: session.exercise.map(Counter::new),
            repetitions: SessionFinder::new(session.movement, &self.method),
            repetitions_found: 0,
            side: session.side.unwrap_or(crate::vocabulary::Side::Right),
        });
        self.publish(Live::Recording { state: RecordingState::Started, session_id: id });
        let _ = reply.send(Ok(json!({ "session_id": id })));
    }

    /// Once both boards restarted for the recording, the pipeline starts
    /// afresh (true when it did, at this sample), and what it starts from
    /// is stored with the session. `upper` says whose sample this is.
    pub(super) fn begin_joints(&mut self, upper: bool) -> bool {
        let Some(r) = &self.recording else { return false };
        if r.joints_started || self.devices.values().any(|d| d.is_imu() && d.awaiting_restart) {
            return false;
        }
        self.pipeline.pairer = Default::default();
        self.pipeline.method.set_side(r.side);
        self.pipeline.method.begin_recording();
        // What re-processing needs to start where the live pipeline did:
        // how many of each board's recorded samples came before this one
        // (this sample is counted already).
        let board = |role: Role| self.devices.values().find(|d| d.role == Some(role));
        let offset = |role: Role| board(role).map_or(0.0, |d| d.stream.heading_offset_rad());
        let this = |role: Role| u64::from((role == Role::UpperArm) == upper);
        let skip = |role: Role| board(role).map_or(0, |d| d.recorded.saturating_sub(this(role)));
        let start = ReplayStart {
            method: self.pipeline.method.state(),
            heading_offset_rad: PerBoard { upper: offset(Role::UpperArm), forearm: offset(Role::Forearm) },
            skip_samples: PerBoard { upper: skip(Role::UpperArm), forearm: skip(Role::Forearm) },
        };
        let r = self.recording.as_mut().expect("checked");
        r.recorder.write(SessionWrite::ReplayStart(start.to_text()));
        r.joints_started = true;
        true
    }

    /// Ends the recording (if any): it is no longer fed, and its recorder
    /// stores the rest. Once it has, the live feed says so and `reply` (if
    /// any) gets the outcome; the handle ends then too.
    pub(super) fn stop_recording(
        &mut self,
        status: &'static str,
        reply: Option<Reply<Finished>>,
    ) -> Option<tokio::task::JoinHandle<()>> {
        let rec = self.recording.take()?;
        let ending = Ending {
            status,
            range_of_motion: rec.rom.as_ref().map(|rom| json!(rom).to_string()),
            exercise: rec.exercise.as_ref().map(|c| json!(c.outcome()).to_string()),
        };
        let done = rec.recorder.finish(ending);
        let live = self.live.clone();
        let session_id = rec.session_id;
        Some(tokio::spawn(async move {
            let finished = done.await.map_err(|_| HubError::Stopped);
            // Said once the session is on disk: a page that opens it then
            // finds everything.
            let _ = live.send(Live::Recording { state: RecordingState::Stopped, session_id }.text().into());
            if let Some(reply) = reply {
                let _ = reply.send(finished);
            }
        }))
    }

    /// A device's fault: on the live feed, and on the session if recording.
    pub(super) fn mark_fault(&mut self, port: &str, what: &str) {
        if let Some(r) = &self.recording {
            let v = json!({ "t": self.clock.now(), "port": port, "fault": what });
            r.recorder.write(SessionWrite::Fault(v.to_string()));
        }
        self.publish(Live::DeviceFault { port, fault: what });
    }
}
