//! The Gonio host. Where things are:
//! * [`accuracy`] — orientation error against a reference (BROAD metric);
//! * [`csv`] — the CSV layouts shared by the offline tools;
//! * [`offline`] — `gonio fuse` and the other offline commands;
//! * [`sim`] — the simulated subject and the virtual devices.
#![allow(clippy::needless_range_loop)]
pub mod accuracy;
pub mod csv;
pub mod offline;
pub mod sim;
