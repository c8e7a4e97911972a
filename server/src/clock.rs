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
}
