//! Register-level LSM6DSO32: what the driver and the acquisition loop see
//! over SPI, fed by a motion source in (simulated) time.

use std::collections::VecDeque;
use std::vec::Vec;

use embedded_hal::spi::{ErrorType, Operation, SpiDevice};

use crate::lsm6dso32::fifo::{make_tag, Tag, WORD_LEN};
use crate::lsm6dso32::registers::*;

/// True motion at the sensor, in its own axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reading {
    pub gyro_dps: [f64; 3],
    pub accel_g: [f64; 3],
}

/// What the sensor measures at time `t` (seconds of true time).
pub trait MotionSource {
    fn reading(&mut self, t: f64) -> Reading;
}

/// A sensor lying still, flat, with an optional constant rate.
#[derive(Clone, Copy, Debug, Default)]
pub struct Still {
    pub gyro_dps: [f64; 3],
}

impl MotionSource for Still {
    fn reading(&mut self, _t: f64) -> Reading {
        Reading { gyro_dps: self.gyro_dps, accel_g: [0.0, 0.0, 1.0] }
    }
}

impl<F: FnMut(f64) -> Reading> MotionSource for F {
    fn reading(&mut self, t: f64) -> Reading {
        self(t)
    }
}

/// Faults a test can inject.
#[derive(Clone, Copy, Debug, Default)]
pub struct Faults {
    /// Flip a tag bit (parity error) of every n-th FIFO word.
    pub corrupt_tag_every: Option<u32>,
    /// Write a word with an unknown tag after every n-th slot.
    pub unknown_tag_every: Option<u32>,
    /// Stop producing samples (the oscillator or the sensor hangs).
    pub stalled: bool,
    /// MISO stuck high: every read returns 0xFF (unplugged or dead sensor).
    pub disconnected: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmulatorError;

impl embedded_hal::spi::Error for EmulatorError {
    fn kind(&self) -> embedded_hal::spi::ErrorKind {
        embedded_hal::spi::ErrorKind::Other
    }
}

pub struct Lsm6dso32Emulator {
    regs: [u8; 128],
    fifo: VecDeque<[u8; WORD_LEN]>,
    freq_fine: i8,
    /// True time since power-on, s.
    t: f64,
    next_sample: f64,
    /// True time of the last timestamp reset.
    ts_origin: f64,
    /// Added to the timestamp counter (to test wrap-around quickly).
    ts_offset: u32,
    /// Oscillator error left over after the FREQ_FINE correction, ppm.
    residual_ppm: f64,
    tag_counter: u8,
    overrun_latched: bool,
    words_written: u32,
    slots_written: u32,
    source: Box<dyn MotionSource + Send>,
    pub faults: Faults,
    /// Every register write, in order: (address, value).
    pub writes: Vec<(u8, u8)>,
}

impl Lsm6dso32Emulator {
    pub fn new(source: impl MotionSource + Send + 'static, freq_fine: i8) -> Self {
        let mut e = Lsm6dso32Emulator {
            regs: [0; 128],
            fifo: VecDeque::new(),
            freq_fine,
            t: 0.0,
            next_sample: 0.0,
            ts_origin: 0.0,
            ts_offset: 0,
            residual_ppm: 0.0,
            tag_counter: 0,
            overrun_latched: false,
            words_written: 0,
            slots_written: 0,
            source: Box::new(source),
            faults: Faults::default(),
            writes: Vec::new(),
        };
        e.power_on_reset();
        e
    }

    fn power_on_reset(&mut self) {
        self.regs = [0; 128];
        self.regs[Reg::WHO_AM_I.addr() as usize] = WHO_AM_I_VALUE;
        self.regs[Reg::CTRL3_C.addr() as usize] = CTRL3_IF_INC;
        self.regs[Reg::INTERNAL_FREQ_FINE.addr() as usize] = self.freq_fine as u8;
        self.fifo.clear();
        self.overrun_latched = false;
    }

    pub fn set_timestamp_offset(&mut self, ticks: u32) {
        self.ts_offset = ticks;
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    /// A part's oscillator is off by more than FREQ_FINE says; this is
    /// the part the host has to track itself.
    pub fn set_clock_residual_ppm(&mut self, ppm: f64) {
        self.residual_ppm = ppm;
    }

    /// The real rate factor of this part's oscillator.
    pub fn clock_factor(&self) -> f64 {
        (1.0 + 0.0015 * f64::from(self.freq_fine)) * (1.0 + self.residual_ppm * 1e-6)
    }

    pub fn reg(&self, r: Reg) -> u8 {
        self.regs[r.addr() as usize]
    }

    fn odr(&self) -> DataRate {
        let xl = DataRate::from_bits(self.reg(Reg::CTRL1_XL) >> 4).unwrap_or(DataRate::Off);
        let g = DataRate::from_bits(self.reg(Reg::CTRL2_G) >> 4).unwrap_or(DataRate::Off);
        // Both sensors run at the same rate in this product; the emulator
        // samples at the slower of the two if they differ.
        if xl == DataRate::Off || g == DataRate::Off {
            DataRate::Off
        } else if xl.hz() < g.hz() {
            xl
        } else {
            g
        }
    }

    fn fifo_mode_on(&self) -> bool {
        self.reg(Reg::FIFO_CTRL4) & 0b111 != FifoMode::Bypass as u8
    }

    fn watermark_words(&self) -> usize {
        usize::from(self.reg(Reg::FIFO_CTRL1)) | (usize::from(self.reg(Reg::FIFO_CTRL2) & 1) << 8)
    }

    fn ticks(&self) -> u32 {
        let ticks = ((self.t - self.ts_origin).max(0.0) * 40_000.0 * self.clock_factor()) as u64;
        (ticks as u32).wrapping_add(self.ts_offset)
    }

    /// INT1 level: FIFO threshold reached (if routed).
    pub fn int1(&self) -> bool {
        self.reg(Reg::INT1_CTRL) & INT1_FIFO_TH != 0
            && self.watermark_words() > 0
            && self.fifo.len() >= self.watermark_words()
    }

    pub fn fifo_len(&self) -> usize {
        self.fifo.len()
    }

    /// Runs true time forward by `dt` seconds, producing samples at the
    /// configured ODR (off by the FREQ_FINE error, as a real part is).
    pub fn advance(&mut self, dt: f64) {
        let end = self.t + dt;
        let odr = self.odr();
        if odr == DataRate::Off || self.faults.stalled {
            self.t = end;
            self.next_sample = end;
            return;
        }
        let period = 1.0 / (f64::from(odr.hz()) * self.clock_factor());
        if self.next_sample < self.t {
            self.next_sample = self.t;
        }
        while self.next_sample <= end {
            self.t = self.next_sample;
            let reading = self.source.reading(self.t);
            if self.fifo_mode_on() {
                self.batch(reading);
            }
            let (g, a) = (axes_bytes(self.gyro_counts(&reading)), axes_bytes(self.accel_counts(&reading)));
            self.regs[Reg::OUTX_L_G.addr() as usize..][..6].copy_from_slice(&g);
            self.regs[Reg::OUTX_L_A.addr() as usize..][..6].copy_from_slice(&a);
            self.next_sample += period;
        }
        self.t = end;
    }

    fn gyro_counts(&self, r: &Reading) -> [i16; 3] {
        let range = GyroRange::from_bits(self.reg(Reg::CTRL2_G) & 0x0F).unwrap_or(GyroRange::Dps250);
        let lsb = f64::from(range.mdps_per_lsb()) * 1e-3;
        r.gyro_dps.map(|v| quantise(v / lsb))
    }

    fn accel_counts(&self, r: &Reading) -> [i16; 3] {
        let range = AccelRange::from_bits((self.reg(Reg::CTRL1_XL) >> 2) & 0b11).unwrap_or(AccelRange::G4);
        let lsb = f64::from(range.mg_per_lsb()) * 1e-3;
        r.accel_g.map(|v| quantise(v / lsb))
    }

    fn batch(&mut self, reading: Reading) {
        let cnt = self.tag_counter;
        let ticks = self.ticks();
        let mut ts = [0u8; 6];
        ts[..4].copy_from_slice(&ticks.to_le_bytes());
        let ts_on = self.reg(Reg::FIFO_CTRL4) >> 6 != 0;
        if ts_on {
            self.push_word(make_tag(Tag::Timestamp, cnt), ts);
        }
        self.push_word(make_tag(Tag::GyroscopeNc, cnt), axes_bytes(self.gyro_counts(&reading)));
        self.push_word(make_tag(Tag::AccelerometerNc, cnt), axes_bytes(self.accel_counts(&reading)));
        self.slots_written += 1;
        if let Some(n) = self.faults.unknown_tag_every {
            if n > 0 && self.slots_written % n == 0 {
                let upper = (0x1F << 3) | (cnt << 1);
                self.push_word(upper | crate::lsm6dso32::fifo::tag_parity(upper), [0xEE; 6]);
            }
        }
        self.tag_counter = (cnt + 1) & 0b11;
    }

    fn push_word(&mut self, mut tag: u8, data: [u8; 6]) {
        self.words_written += 1;
        if let Some(n) = self.faults.corrupt_tag_every {
            if n > 0 && self.words_written % n == 0 {
                tag ^= 0b0100_0000;
            }
        }
        if self.fifo.len() >= FIFO_DEPTH_WORDS {
            // Continuous mode: the oldest word is overwritten.
            self.fifo.pop_front();
            self.overrun_latched = true;
        }
        let mut w = [0u8; WORD_LEN];
        w[0] = tag;
        w[1..].copy_from_slice(&data);
        self.fifo.push_back(w);
    }

    fn read_reg(&mut self, addr: u8) -> u8 {
        if self.faults.disconnected {
            return 0xFF;
        }
        match addr {
            0x3A => (self.fifo.len() & 0xFF) as u8,
            0x3B => {
                let level = self.fifo.len();
                let mut v = ((level >> 8) & 0b11) as u8;
                let wtm = self.watermark_words();
                if wtm > 0 && level >= wtm {
                    v |= FIFO_STATUS2_WTM_IA;
                }
                if level >= FIFO_DEPTH_WORDS {
                    v |= FIFO_STATUS2_FULL_IA;
                }
                if self.overrun_latched {
                    v |= FIFO_STATUS2_OVR_LATCHED;
                    // Latched until FIFO_STATUS2 is read.
                    self.overrun_latched = false;
                }
                v
            }
            0x40..=0x43 => self.ticks().to_le_bytes()[usize::from(addr - 0x40)],
            _ => self.regs[usize::from(addr & 0x7F)],
        }
    }

    fn write_reg(&mut self, addr: u8, value: u8) {
        self.writes.push((addr, value));
        match addr {
            0x12 if value & CTRL3_SW_RESET != 0 => self.power_on_reset(),
            0x12 if value & CTRL3_BOOT != 0 => self.power_on_reset(),
            0x42 if value == TIMESTAMP_RESET => {
                self.ts_origin = self.t;
                self.ts_offset = 0;
            }
            0x0A => {
                self.regs[0x0A] = value;
                if value & 0b111 == FifoMode::Bypass as u8 {
                    self.fifo.clear();
                    self.tag_counter = 0;
                }
            }
            // Read-only registers keep their value.
            0x0F | 0x1E | 0x3A | 0x3B | 0x40 | 0x41 | 0x43 | 0x63 | 0x78..=0x7E => {}
            _ => self.regs[usize::from(addr & 0x7F)] = value,
        }
    }

    fn auto_increment(&self) -> bool {
        self.regs[Reg::CTRL3_C.addr() as usize] & CTRL3_IF_INC != 0
    }

    /// A burst read starting at FIFO_DATA_OUT_TAG serves (and pops) words.
    fn read_burst(&mut self, start: u8, buf: &mut [u8]) {
        if start == Reg::FIFO_DATA_OUT_TAG.addr() && !self.faults.disconnected {
            for chunk in buf.chunks_mut(WORD_LEN) {
                let w = self.fifo.pop_front().unwrap_or([0; WORD_LEN]);
                chunk.copy_from_slice(&w[..chunk.len()]);
            }
            return;
        }
        let inc = self.auto_increment();
        for (i, b) in buf.iter_mut().enumerate() {
            let a = if inc { start.wrapping_add(i as u8) } else { start };
            *b = self.read_reg(a);
        }
    }
}

fn quantise(v: f64) -> i16 {
    v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn axes_bytes(a: [i16; 3]) -> [u8; 6] {
    let mut b = [0u8; 6];
    for (i, v) in a.iter().enumerate() {
        b[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
    }
    b
}

impl ErrorType for Lsm6dso32Emulator {
    type Error = EmulatorError;
}

impl SpiDevice for Lsm6dso32Emulator {
    fn transaction(&mut self, operations: &mut [Operation<'_, u8>]) -> Result<(), EmulatorError> {
        // The first byte under chip select is R/W + address; the rest is data.
        let mut header: Option<(u8, bool)> = None;
        let mut index: u8 = 0;
        for op in operations.iter_mut() {
            match op {
                Operation::Write(bytes) => {
                    for &b in bytes.iter() {
                        match header {
                            None => header = Some((b & 0x7F, b & SPI_READ != 0)),
                            Some((addr, false)) => {
                                let a = if self.auto_increment() { addr.wrapping_add(index) } else { addr };
                                self.write_reg(a, b);
                                index = index.wrapping_add(1);
                            }
                            Some((_, true)) => {}
                        }
                    }
                }
                Operation::Read(buf) => match header {
                    Some((addr, true)) => {
                        self.read_burst(addr.wrapping_add(index), buf);
                        index = index.wrapping_add(buf.len() as u8);
                    }
                    _ => buf.fill(0),
                },
                // The driver never uses full-duplex transfers.
                Operation::Transfer(..) | Operation::TransferInPlace(_) => return Err(EmulatorError),
                Operation::DelayNs(_) => {}
            }
        }
        Ok(())
    }
}
