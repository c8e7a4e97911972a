//! The Gonio host. Where things are:
//! * [`device`] — serial ports: opening, framing, reconnecting;
//! * [`acquisition`] — the hub: devices, pipeline, recording, live feed;
//! * [`pipeline`] — **where the joint angle is computed** (live and offline);
//! * [`recorder`], [`store`] — **where a sample is stored** (all SQL is in `store`);
//! * [`api`] — the HTTP API and the WebSocket; [`export`] — sessions as CSV/JSON;
//! * [`auth`] — accounts, logins, API tokens (the guard on every route is `api::guard`);
//! * [`accuracy`] — orientation error against a reference (BROAD metric);
//! * [`joint_accuracy`] — joint angles against a reference (real hinge recordings, simulated sessions);
//! * [`csv`] — the CSV layouts shared by the offline tools;
//! * [`offline`] — `gonio fuse` and the other offline commands;
//! * [`sim`] — the simulated subject and the virtual devices;
//! * [`validation`] — joint angles offline and their validation against the encoder.
#![allow(clippy::needless_range_loop)]
pub mod accuracy;
pub mod acquisition;
pub mod api;
pub mod assessment;
pub mod auth;
pub mod clock;
pub mod csv;
pub mod device;
pub mod export;
pub mod joint_accuracy;
pub mod offline;
pub mod pipeline;
pub mod recorder;
pub mod report;
pub mod sim;
pub mod store;
pub mod summary;
pub mod validation;
