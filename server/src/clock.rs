//! The server's time base: seconds since the server started, monotonic.
//! Every host timestamp (sample times after clock sync, arrivals, live
//! messages) is on it.

use std::time::Instant;

#[derive(Clone, Copy, Debug)]
pub struct Clock {
    epoch: Instant,
}

impl Default for Clock {
    fn default() -> Self {
        Clock { epoch: Instant::now() }
    }
}

impl Clock {
    pub fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// An instant on this time base (negative before the epoch).
    pub fn at(&self, i: Instant) -> f64 {
        match i.checked_duration_since(self.epoch) {
            Some(d) => d.as_secs_f64(),
            None => -(self.epoch - i).as_secs_f64(),
        }
    }
}
