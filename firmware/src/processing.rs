//! Raw sample → calibrated units → orientation. The board runs this on every
//! FIFO sample; the host runs the very same code on stored raw samples to
//! re-process a session offline, and gets bit-identical quaternions.

use crate::calibration::{Calibration, Scales};
use crate::fusion::{status, Algorithm, AnyFilter, OrientationFilter};
use crate::lsm6dso32::Config;
use crate::math::Quat;
use crate::protocol::sample_flags as sf;
use crate::time::dt_seconds;

/// Everything that decides the numbers, as carried by a Config report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessingSetup {
    pub config: Config,
    pub freq_fine: i8,
    pub calibration: Calibration,
    pub algorithm: Algorithm,
    /// Resolved parameters (no zeros standing for defaults).
    pub params: [f32; 4],
}

impl ProcessingSetup {
    /// The setup a board announced in its Config report (sent after every
    /// Start); `None` if a code in it is not one this firmware knows.
    pub fn from_report(c: &crate::protocol::ConfigReport) -> Option<Self> {
        use crate::lsm6dso32::registers::{AccelRange, DataRate, GyroRange};
        let config = Config {
            odr: DataRate::from_bits(c.odr)?,
            accel_range: AccelRange::from_bits(c.accel_range)?,
            gyro_range: GyroRange::from_bits(c.gyro_range)?,
            watermark_samples: c.watermark,
        };
        Some(ProcessingSetup::new(config, c.freq_fine, c.calibration, c.algorithm, c.params))
    }

    /// Calibrated gyroscope (rad/s) and accelerometer (m/s²) of raw counts.
    pub fn physical(&self, gyro: [i16; 3], accel: [i16; 3]) -> (crate::math::Vec3, crate::math::Vec3) {
        let scales = Scales::of(&self.config);
        (self.calibration.gyro(&scales, gyro), self.calibration.accel(&scales, accel))
    }

    pub fn new(
        config: Config,
        freq_fine: i8,
        calibration: Calibration,
        algorithm: Algorithm,
        params: [f32; 4],
    ) -> Self {
        ProcessingSetup { config, freq_fine, calibration, algorithm, params: algorithm.resolve_params(params) }
    }
}

/// Output of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Processed {
    /// `sample_flags` bits describing this sample.
    pub flags: u8,
    pub quat: Quat,
}

#[derive(Clone, Debug)]
pub struct SampleProcessor {
    setup: ProcessingSetup,
    scales: Scales,
    filter: AnyFilter,
    last_ticks: Option<u32>,
}

impl SampleProcessor {
    pub fn new(setup: ProcessingSetup) -> Self {
        SampleProcessor {
            scales: Scales::of(&setup.config),
            filter: AnyFilter::new(setup.algorithm, setup.params),
            setup,
            last_ticks: None,
        }
    }

    pub fn setup(&self) -> &ProcessingSetup {
        &self.setup
    }

    pub fn scales(&self) -> &Scales {
        &self.scales
    }

    /// Forget the orientation and the last timestamp (a new acquisition).
    pub fn restart(&mut self) {
        self.filter.reset();
        self.last_ticks = None;
    }

    /// One sample; a missing part is never invented: without a timestamp
    /// or a gyroscope reading the filter holds, without a usable
    /// accelerometer reading it integrates the gyroscope only.
    pub fn process(&mut self, ticks: Option<u32>, gyro: Option<[i16; 3]>, accel: Option<[i16; 3]>) -> Processed {
        let mut flags = 0u8;
        if ticks.is_some() {
            flags |= sf::TICKS_VALID;
        }
        if gyro.is_some() {
            flags |= sf::GYRO_VALID;
        }
        if accel.is_some() {
            flags |= sf::ACCEL_VALID;
        }
        let (Some(t), Some(g)) = (ticks, gyro) else {
            return Processed { flags: flags | sf::FUSION_HELD, quat: self.filter.quaternion() };
        };
        let dt = match self.last_ticks {
            Some(prev) => dt_seconds(prev, t, self.setup.freq_fine),
            // The first sample only initialises (the filters take their
            // inclination from its accelerometer).
            None => 1.0 / (self.setup.config.odr.hz() * (1.0 + 0.0015 * f32::from(self.setup.freq_fine))),
        };
        self.last_ticks = Some(t);
        let saturated = accel.is_some_and(|a| a.iter().any(|&c| c == i16::MAX || c == i16::MIN));
        let acc = match accel {
            // A clipped axis gives a wrong direction: integrate instead.
            Some(a) if !saturated => self.setup.calibration.accel(&self.scales, a),
            _ => [0.0; 3],
        };
        let gyr = self.setup.calibration.gyro(&self.scales, g);
        let st = self.filter.update(gyr, acc, dt);
        if st & status::HELD != 0 {
            flags |= sf::FUSION_HELD;
        }
        if st & status::ACCEL_REJECTED != 0 || saturated {
            flags |= sf::ACCEL_REJECTED;
        }
        Processed { flags, quat: self.filter.quaternion() }
    }
}
