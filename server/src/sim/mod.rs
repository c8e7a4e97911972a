//! The simulator: a subject performing the thesis' validation protocol
//! ([`arm`]), sensors with the LSM6DSO32's errors on it ([`imu`]), the real
//! firmware running on emulated parts, and two ways out: a recording folder
//! written faster than real time ([`record`]) and live virtual devices on
//! pseudo-terminals ([`pty`]).
pub mod arm;
pub mod imu;
pub mod pty;
pub mod record;
pub mod rng;
