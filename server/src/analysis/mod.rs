//! What is computed from what was recorded: it reads `records` and runs
//! `pipeline`, and neither of them reads it. The live station counts
//! repetitions and exercises with [`assessment`]'s own counters, so the
//! live figures and the saved session's are the same.
//! * [`validation`] — joint angles re-processed offline and scored against the encoder;
//! * [`assessment`] — repetitions, range of motion against norms, exercise counts;
//! * [`report`] — a session's and a patient's report;
//! * [`accuracy`] — orientation error against a reference (BROAD metric);
//! * [`joint_accuracy`] — joint angles against a reference (real hinge recordings, simulated sessions);
//! * [`fuse`] — the boards' fusion filters re-run on recorded raw data.
pub mod accuracy;
pub mod assessment;
pub mod fuse;
pub mod joint_accuracy;
pub mod report;
pub mod validation;
