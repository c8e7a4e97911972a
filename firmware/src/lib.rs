//! Gonio board firmware as a library: everything that runs on the
//! acquisition board, `no_std`, so that the board binary, the host
//! simulator and the server's offline re-processing share one
//! implementation.
//!
//! Where things are:
//! * [`lsm6dso32`] — the IMU driver, its registers and the FIFO decoding;
//! * [`time`] — sensor timestamps to seconds (FREQ_FINE, wrap-around);
//! * [`calibration`] — raw counts to units, gyroscope and six-position
//!   accelerometer calibration;
//! * [`fusion`] — the orientation filters;
//! * [`processing`] — one raw sample through calibration and fusion;
//! * [`protocol`] — frames and messages between board and host;
//! * [`app`] — the IMU board's acquisition loop; [`encoder`] — the AMT20
//!   bridge's;
//! * `emulator` (feature) — register-level LSM6DSO32 and AMT20 for tests
//!   and the simulator.
#![cfg_attr(not(feature = "std"), no_std)]
// Index loops read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod app;
pub mod calibration;
pub mod encoder;
pub mod fusion;
pub mod lsm6dso32;
pub mod math;
pub mod processing;
pub mod protocol;
pub mod time;

#[cfg(feature = "emulator")]
pub mod emulator;
