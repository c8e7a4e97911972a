//! The per-board stream stage, live: each sample placed on the host's time
//! base, counted, given to the recording, and through the stage that
//! re-processing shares (`pipeline::stream`) paired with the other board's
//! into joint angles — **where the live angle is computed** is
//! `pipeline`; this is where its samples come from and its angles go.

use gonio_firmware::protocol::{sample_flags as sf, EncoderSample, Role, Sample};

use super::live::Live;
use super::Hub;
use crate::pipeline::stream::RawSample;
use crate::records::store::chunk::EncoderRecord;
use crate::records::store::{Record, Stream};

impl Hub {
    pub(super) fn sample(&mut self, port: &str, s: Sample, host_s: f64) {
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
        if let Some(f) = d.freq.as_mut().filter(|f| t_dev >= f.1) {
            f.1 = t_dev;
            f.2 += 1;
        } else if self.frequency.is_some() {
            // The first sample, or a board whose clock started again (it
            // restarted within the window, as after its gyroscope
            // calibration): the count starts again from here; across the
            // restart the clock's span would be negative and the rate none.
            d.freq = Some((t_dev, t_dev, 1));
        }
        let role = d.role;
        let stream = role.and_then(Stream::of_board);
        if let (Some(r), Some(stream), false) = (&self.recording, stream, d.awaiting_restart) {
            r.recorder.row(stream, Record::Imu(raw));
            d.recorded += 1;
        }
        if step.heading_uncertain {
            self.pipeline.method.heading_uncertain();
        }
        let Some(bs) = step.sample else { return };
        let is_upper = match role {
            Some(Role::UpperArm) => true,
            Some(Role::Forearm) => false,
            _ => return,
        };
        let push = |hub: &mut Hub| {
            if is_upper {
                hub.pipeline.pairer.push_upper(bs)
            } else {
                hub.pipeline.pairer.push_forearm(bs)
            }
        };
        push(self);
        if self.begin_joints(is_upper) {
            // The pipeline started afresh: this sample is its first.
            push(self);
        }
        self.joints.clear();
        let mut joints = std::mem::take(&mut self.joints);
        self.pipeline.step(&mut joints);
        for (j, u, f) in &joints {
            if let Some(c) = &mut self.reference {
                c.pairs.push((*u, *f));
            }
            let (event, repetition) = match self.recording.as_mut() {
                Some(r) => r.joint(j),
                None => (None, None),
            };
            let exercise = self.recording.as_ref().and_then(|r| r.exercise_now(event));
            self.publish(Live::Joint {
                t: j.t,
                angle_deg: j.angle_deg,
                euler_deg: j.euler_deg,
                uncertainty_deg: j.uncertainty_deg,
                flags: j.flags,
                method: &self.method,
                recording: self.recording.as_ref().is_some_and(|r| r.joints_started),
                exercise,
            });
            if let (Some((number, turn, rep)), Some(r)) = (repetition, &self.recording) {
                self.publish(Live::Repetition { session_id: r.session_id, number, turn, repetition: &rep });
            }
        }
        self.joints = joints;
        self.take_waited_reference();
    }

    pub(super) fn encoder_sample(&mut self, port: &str, e: EncoderSample, host_s: f64) {
        let Some(d) = self.devices.get_mut(port) else { return };
        d.status.dropped_samples += u64::from(d.encoder_seq.next(e.seq).1);
        let (t_dev, t) = d.clock.encoder_time(e.time_us, host_s);
        d.note_rate(t_dev);
        let deg = gonio_firmware::encoder::position_degrees(e.position);
        if let Some(r) = &self.recording {
            r.recorder
                .row(Stream::Encoder, Record::Encoder(EncoderRecord { t, time_us: e.time_us, position: e.position }));
        }
        self.publish(Live::Encoder { t, angle_deg: deg });
    }
}
