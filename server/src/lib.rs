//! The Gonio host. Where things are:
//! * [`device`] — serial ports: opening, **where a frame is decoded**, reconnecting;
//! * [`station`] — one treatment room's hub: its devices, commands, recording and live feed;
//! * [`pipeline`] — **where the joint angle is computed** (live and offline);
//! * [`records`] — **where a sample is stored** (all SQL is in `records::store`), exports;
//! * [`analysis`] — validation against the encoder, assessment, reports, accuracy;
//! * [`api`] — the HTTP API and the WebSocket (the guard on every route is `api::guard`);
//! * [`auth`] — accounts, logins, API tokens;
//! * [`sim`] — the simulated subject and the virtual devices;
//! * [`clock`] — the host's time base every stream is placed on;
//! * [`json`] — JSON spellings the API and the stored types both accept;
//! * [`vocabulary`] — closed sets of names (the arm's side) every layer may use.
//!
//! The `gonio` binary's subcommands are in `src/cli/`.
#![allow(clippy::needless_range_loop)]
pub mod analysis;
pub mod api;
pub mod auth;
pub mod clock;
pub mod device;
pub mod json;
pub mod pipeline;
pub mod records;
pub mod sim;
pub mod station;
pub mod vocabulary;
