//! The simulator: a subject performing the thesis' validation protocol
//! ([`arm`]), sensors with the LSM6DSO32's errors on it ([`imu`]), the real
//! firmware running on emulated parts, and two ways out: a recording folder
//! written faster than real time ([`record`]) and live virtual devices on
//! pseudo-terminals ([`pty`]); [`timing`] holds stored streams against the
//! truth, for tests of the time base.
pub mod arm;
pub mod imu;
pub mod pty;
pub mod record;
pub mod rng;
pub mod timing;

/// Device ids of a simulated subject's boards: IMU `k` (0 upper, 1 forearm)
/// and the encoder bridge; the same in recordings and on live ports.
pub fn imu_id(seed: u64, k: u32) -> u32 {
    0x6000_0000 | ((seed as u32 & 0xFFFF) << 4) | k
}

pub fn encoder_id(seed: u64) -> u32 {
    0x7000_0000 | (seed as u32 & 0xFFFF)
}
