//! Board clocks onto the host's time base. A board's timestamps (already
//! FREQ_FINE-corrected, see `gonio_firmware::time`) run at its own pace and
//! start at its own zero; frames reach the host late by a varying amount
//! (FIFO batching, USB, scheduling) but never early. So the offset host −
//! device is tracked as the lower envelope of the observed differences,
//! allowed to creep upward at a rate that covers what FREQ_FINE leaves of
//! the clock error (tens of ppm): the sample that arrived quickest fixes
//! the offset, and a slow clock cannot push the estimate away.

/// Upward creep of the offset estimate, s/s (200 ppm).
const CREEP: f64 = 200e-6;

#[derive(Clone, Debug, Default)]
pub struct ClockSync {
    offset: Option<f64>,
    last_device: f64,
}

impl ClockSync {
    pub fn new() -> Self {
        Self::default()
    }

    /// A sample taken at `device_s` (board clock) that arrived at `host_s`;
    /// returns its time on the host base.
    pub fn observe(&mut self, device_s: f64, host_s: f64) -> f64 {
        let seen = host_s - device_s;
        let offset = match self.offset {
            None => seen,
            Some(o) => {
                let crept = o + CREEP * (device_s - self.last_device).max(0.0);
                crept.min(seen)
            }
        };
        self.offset = Some(offset);
        self.last_device = device_s;
        device_s + offset
    }

    /// Host time of a device time without a new observation.
    pub fn host_time(&self, device_s: f64) -> Option<f64> {
        self.offset.map(|o| o + device_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_offset_and_residual_drift_through_jittery_arrivals() {
        // Device clock 50 ppm slow, 12.3 s offset; arrivals 2–40 ms late,
        // in bursts of 4 (a FIFO watermark).
        let mut s = ClockSync::new();
        let mut worst: f64 = 0.0;
        for i in 0..100_000u64 {
            let true_t = i as f64 / 104.0;
            let device = true_t * (1.0 - 50e-6) - 12.3;
            let burst_end = ((i / 4) * 4 + 3) as f64 / 104.0;
            let late = 0.002 + ((i * 7919) % 13) as f64 * 0.003;
            let host = burst_end + late;
            let est = s.observe(device, host);
            if i > 1000 {
                worst = worst.max((est - true_t).abs());
            }
        }
        // Error bounded by the fastest arrivals' latency, not the slowest.
        assert!(worst < 0.006, "worst {worst} s");
    }
}
