//! LSM6DSO32 6-axis IMU driver: configuration, timestamp and FIFO access.
//!
//! No LSM6DSO32 driver is published for Rust; this one follows the shape of
//! ST's own Rust MEMS drivers: typed registers, a bus trait, a FIFO tag enum.

pub mod bus;
pub mod fifo;
pub mod registers;

use bus::Bus;
use registers::*;

/// Words per sample slot: gyroscope, accelerometer and timestamp.
pub const WORDS_PER_SAMPLE: u16 = 3;

/// How the sensor is set up for acquisition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    pub odr: DataRate,
    pub accel_range: AccelRange,
    pub gyro_range: GyroRange,
    /// FIFO threshold in samples (each sample is three FIFO words). The
    /// thesis used 39; every sample of watermark adds one ODR period of
    /// latency, so live use wants a small one.
    pub watermark_samples: u16,
}

/// The gyroscope range a host sets up for joint angles: ±1000 °/s. The
/// power-on ±250 °/s (the thesis' protocol stayed below it) clips an elbow
/// moving at 300 °/s on average, whose peaks reach ~600 °/s, and a clipped
/// rate is angle lost for good; at ±1000 °/s a count is 35 mdps, about the
/// sensor's noise over one sample at 104 Hz.
pub const MOVEMENT_GYRO_RANGE: GyroRange = GyroRange::Dps1000;

impl Default for Config {
    fn default() -> Self {
        Config {
            odr: DataRate::Hz104,
            accel_range: AccelRange::G4,
            gyro_range: GyroRange::Dps250,
            watermark_samples: 39,
        }
    }
}

impl Config {
    pub const MAX_WATERMARK_SAMPLES: u16 = MAX_WATERMARK / WORDS_PER_SAMPLE;

    pub fn watermark_words(&self) -> u16 {
        self.watermark_samples * WORDS_PER_SAMPLE
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.odr == DataRate::Off {
            return Err(ConfigError::RateOff);
        }
        if self.watermark_samples == 0 || self.watermark_samples > Self::MAX_WATERMARK_SAMPLES {
            return Err(ConfigError::Watermark);
        }
        Ok(())
    }

    pub fn ctrl1_xl(&self) -> u8 {
        ((self.odr as u8) << 4) | ((self.accel_range as u8) << 2)
    }

    pub fn ctrl2_g(&self) -> u8 {
        ((self.odr as u8) << 4) | self.gyro_range as u8
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigError {
    RateOff,
    Watermark,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error<E> {
    Bus(E),
    /// WHO_AM_I answered something other than 0x6C: wrong part, or the bus
    /// is miswired (0x00/0xFF usually mean no device at all).
    WrongId(u8),
    Config(ConfigError),
    /// The software reset bit did not clear.
    ResetTimeout,
}

impl<E> From<ConfigError> for Error<E> {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

/// FIFO_STATUS1/2 decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FifoStatus {
    /// Unread words in the FIFO.
    pub level: u16,
    pub watermark_reached: bool,
    pub overrun: bool,
    pub full: bool,
}

pub struct Lsm6dso32<B> {
    bus: B,
}

impl<B: Bus> Lsm6dso32<B> {
    pub fn new(bus: B) -> Self {
        Lsm6dso32 { bus }
    }

    pub fn bus(&mut self) -> &mut B {
        &mut self.bus
    }

    pub fn release(self) -> B {
        self.bus
    }

    pub fn read_reg(&mut self, reg: Reg) -> Result<u8, Error<B::Error>> {
        let mut b = [0u8];
        self.bus.read_regs(reg.addr(), &mut b).map_err(Error::Bus)?;
        Ok(b[0])
    }

    pub fn write_reg(&mut self, reg: Reg, value: u8) -> Result<(), Error<B::Error>> {
        self.bus.write_regs(reg.addr(), &[value]).map_err(Error::Bus)
    }

    pub fn who_am_i(&mut self) -> Result<u8, Error<B::Error>> {
        self.read_reg(Reg::WHO_AM_I)
    }

    pub fn check_id(&mut self) -> Result<(), Error<B::Error>> {
        match self.who_am_i()? {
            WHO_AM_I_VALUE => Ok(()),
            other => Err(Error::WrongId(other)),
        }
    }

    /// Software reset, then wait (bounded) for the bit to clear.
    pub fn reset(&mut self) -> Result<(), Error<B::Error>> {
        self.write_reg(Reg::CTRL3_C, CTRL3_SW_RESET)?;
        for _ in 0..1000 {
            if self.read_reg(Reg::CTRL3_C)? & CTRL3_SW_RESET == 0 {
                return Ok(());
            }
        }
        Err(Error::ResetTimeout)
    }

    /// Identity check, reset and the full acquisition set-up, with the FIFO
    /// left in bypass (empty) until [`start_fifo`](Self::start_fifo).
    pub fn init(&mut self, config: &Config) -> Result<(), Error<B::Error>> {
        self.check_id()?;
        self.reset()?;
        self.configure(config)
    }

    pub fn configure(&mut self, config: &Config) -> Result<(), Error<B::Error>> {
        config.validate()?;
        // Block data update keeps the two bytes of a reading together;
        // auto-increment makes burst reads possible.
        self.write_reg(Reg::CTRL3_C, CTRL3_BDU | CTRL3_IF_INC)?;
        self.write_reg(Reg::CTRL4_C, CTRL4_I2C_DISABLE)?;
        self.write_reg(Reg::CTRL1_XL, config.ctrl1_xl())?;
        self.write_reg(Reg::CTRL2_G, config.ctrl2_g())?;
        self.write_reg(Reg::CTRL10_C, CTRL10_TIMESTAMP_EN)?;
        let wtm = config.watermark_words();
        self.write_reg(Reg::FIFO_CTRL1, (wtm & 0xFF) as u8)?;
        self.write_reg(Reg::FIFO_CTRL2, ((wtm >> 8) & 1) as u8)?;
        let bdr = config.odr as u8;
        self.write_reg(Reg::FIFO_CTRL3, (bdr << 4) | bdr)?;
        self.set_fifo_mode(FifoMode::Bypass)?;
        self.write_reg(Reg::INT1_CTRL, INT1_FIFO_TH)
    }

    pub fn set_fifo_mode(&mut self, mode: FifoMode) -> Result<(), Error<B::Error>> {
        self.write_reg(Reg::FIFO_CTRL4, ((TimestampBatch::Every1 as u8) << 6) | mode as u8)
    }

    /// Empties the FIFO, restarts the timestamp counter and starts batching
    /// in continuous mode (the oldest words are overwritten if the host
    /// falls behind, and the overrun flag says so).
    pub fn start_fifo(&mut self) -> Result<(), Error<B::Error>> {
        self.set_fifo_mode(FifoMode::Bypass)?;
        self.write_reg(Reg::TIMESTAMP2, TIMESTAMP_RESET)?;
        self.set_fifo_mode(FifoMode::Continuous)
    }

    pub fn stop_fifo(&mut self) -> Result<(), Error<B::Error>> {
        self.set_fifo_mode(FifoMode::Bypass)
    }

    pub fn power_down(&mut self) -> Result<(), Error<B::Error>> {
        self.stop_fifo()?;
        self.write_reg(Reg::CTRL1_XL, 0)?;
        self.write_reg(Reg::CTRL2_G, 0)
    }

    /// INTERNAL_FREQ_FINE: the timestamp and ODR error, 0.15 % per LSB.
    pub fn freq_fine(&mut self) -> Result<i8, Error<B::Error>> {
        Ok(self.read_reg(Reg::INTERNAL_FREQ_FINE)? as i8)
    }

    pub fn timestamp(&mut self) -> Result<u32, Error<B::Error>> {
        let mut b = [0u8; 4];
        self.bus.read_regs(Reg::TIMESTAMP0.addr(), &mut b).map_err(Error::Bus)?;
        Ok(u32::from_le_bytes(b))
    }

    pub fn fifo_status(&mut self) -> Result<FifoStatus, Error<B::Error>> {
        let mut b = [0u8; 2];
        self.bus.read_regs(Reg::FIFO_STATUS1.addr(), &mut b).map_err(Error::Bus)?;
        Ok(FifoStatus {
            level: u16::from(b[0]) | (u16::from(b[1] & 0b11) << 8),
            watermark_reached: b[1] & FIFO_STATUS2_WTM_IA != 0,
            overrun: b[1] & (FIFO_STATUS2_OVR_IA | FIFO_STATUS2_OVR_LATCHED) != 0,
            full: b[1] & FIFO_STATUS2_FULL_IA != 0,
        })
    }

    /// Reads one 7-byte word (tag + data) in a single burst.
    pub fn read_fifo_word(&mut self) -> Result<[u8; fifo::WORD_LEN], Error<B::Error>> {
        let mut w = [0u8; fifo::WORD_LEN];
        self.bus.read_regs(Reg::FIFO_DATA_OUT_TAG.addr(), &mut w).map_err(Error::Bus)?;
        Ok(w)
    }
}
