//! Sensor time: LSM6DSO32 timestamp ticks to seconds.
//!
//! The timestamp counter runs at a nominal 40 kHz (25 µs) from the sensor's
//! internal oscillator, whose error INTERNAL_FREQ_FINE reports in steps of
//! 0.15 %. Thesis eq. 4.5: ticks per second = 40000 · (1 + 0.0015 · FREQ_FINE).
//! The same oscillator paces the ODR, so the correction applies to both.

pub const NOMINAL_TICKS_PER_SECOND: f32 = 40_000.0;

/// Ticks per second for a given FREQ_FINE (eq. 4.5).
pub fn ticks_per_second(freq_fine: i8) -> f32 {
    NOMINAL_TICKS_PER_SECOND * (1.0 + 0.0015 * freq_fine as f32)
}

/// Seconds between two timestamps, across one 32-bit wrap. Used for the
/// filters' dt, so it is `f32` and identical on board and host.
pub fn dt_seconds(previous: u32, current: u32, freq_fine: i8) -> f32 {
    current.wrapping_sub(previous) as f32 / ticks_per_second(freq_fine)
}

/// Extends the wrapping 32-bit counter (≈ 29.8 h at 40 kHz) to 64 bits.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickUnwrapper {
    last: Option<u32>,
    extended: u64,
}

impl TickUnwrapper {
    pub fn new() -> Self {
        Self::default()
    }

    /// Monotonic 64-bit tick count; assumes calls at least every ~29 h.
    pub fn unwrap(&mut self, ticks: u32) -> u64 {
        match self.last {
            None => self.extended = u64::from(ticks),
            Some(prev) => self.extended += u64::from(ticks.wrapping_sub(prev)),
        }
        self.last = Some(ticks);
        self.extended
    }
}

/// Converts extended ticks to seconds with the board's FREQ_FINE (host side).
pub fn seconds(extended_ticks: u64, freq_fine: i8) -> f64 {
    extended_ticks as f64 / (40_000.0 * (1.0 + 0.0015 * freq_fine as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn freq_fine_scales_the_tick() {
        assert_eq!(ticks_per_second(0), 40_000.0);
        assert!((ticks_per_second(10) - 40_600.0).abs() < 1e-2);
        assert!((ticks_per_second(-10) - 39_400.0).abs() < 1e-2);
        assert!((dt_seconds(0, 40_600, 10) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn wrap_around() {
        let mut u = TickUnwrapper::new();
        assert_eq!(u.unwrap(u32::MAX - 9), u64::from(u32::MAX - 9));
        assert_eq!(u.unwrap(5), u64::from(u32::MAX) + 6);
        assert!((dt_seconds(u32::MAX - 399, 1, 0) - 401.0 / 40_000.0).abs() < 1e-7);
        assert!((seconds(u64::from(u32::MAX) + 1, 0) - 107_374.182_4).abs() < 1e-3);
    }
}
