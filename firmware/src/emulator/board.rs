//! Whole virtual boards: the real acquisition loops running on emulated
//! parts in simulated time. The simulator puts these behind pseudo-terminals;
//! the tests talk to them directly.

use std::cell::Cell;
use std::rc::Rc;
use std::vec::Vec;

use super::{Amt20Emulator, Lsm6dso32Emulator, MotionSource};
use crate::app::{Clock, ImuApp};
use crate::encoder::{EncoderApp, MicrosClock};

/// Simulated time shared by a board's loop and its parts, in µs.
#[derive(Clone, Default)]
pub struct SimClock(Rc<Cell<u64>>);

impl SimClock {
    pub fn set_us(&self, us: u64) {
        self.0.set(us);
    }
    pub fn us(&self) -> u64 {
        self.0.get()
    }
}

impl Clock for SimClock {
    fn now_ms(&self) -> u32 {
        (self.0.get() / 1000) as u32
    }
}

impl MicrosClock for SimClock {
    fn now_us(&self) -> u32 {
        self.0.get() as u32
    }
}

/// Bytes a board sends, collected for the caller.
#[derive(Default)]
pub struct Uart(pub Vec<u8>);

impl embedded_io::ErrorType for Uart {
    type Error = core::convert::Infallible;
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// Main-loop step of the simulation: 1 ms, like a board that sleeps
/// until an interrupt and wakes within a millisecond.
const STEP_US: u64 = 1000;

pub struct VirtualImuBoard {
    app: ImuApp<Lsm6dso32Emulator, SimClock>,
    clock: SimClock,
}

impl VirtualImuBoard {
    /// Powers the board on: the loop checks and configures the sensor and
    /// announces itself into `out`.
    pub fn new(source: impl MotionSource + Send + 'static, freq_fine: i8, device_id: u32, out: &mut Vec<u8>) -> Self {
        let clock = SimClock::default();
        let mut app = ImuApp::new(Lsm6dso32Emulator::new(source, freq_fine), clock.clone(), device_id);
        let mut uart = Uart(core::mem::take(out));
        app.boot(&mut uart);
        *out = uart.0;
        VirtualImuBoard { app, clock }
    }

    pub fn app(&mut self) -> &mut ImuApp<Lsm6dso32Emulator, SimClock> {
        &mut self.app
    }

    pub fn sensor(&mut self) -> &mut Lsm6dso32Emulator {
        self.app.spi()
    }

    pub fn time_us(&self) -> u64 {
        self.clock.us()
    }

    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        let mut uart = Uart(core::mem::take(out));
        self.app.receive(bytes, &mut uart);
        *out = uart.0;
    }

    /// Runs the board for `us` microseconds of simulated time.
    pub fn advance(&mut self, us: u64, out: &mut Vec<u8>) {
        let mut uart = Uart(core::mem::take(out));
        let end = self.clock.us() + us;
        while self.clock.us() < end {
            let step = STEP_US.min(end - self.clock.us());
            self.app.spi().advance(step as f64 * 1e-6);
            self.clock.set_us(self.clock.us() + step);
            let int1 = self.app.spi().int1();
            self.app.poll(int1, &mut uart);
        }
        *out = uart.0;
    }
}

pub struct VirtualEncoderBoard {
    app: EncoderApp<Amt20Emulator, SimClock>,
    clock: SimClock,
    /// True time, µs; the bridge's own clock runs `clock_ppm` fast.
    true_us: u64,
    pub clock_ppm: f64,
}

impl VirtualEncoderBoard {
    pub fn new(device_id: u32, out: &mut Vec<u8>) -> Self {
        let clock = SimClock::default();
        let mut app = EncoderApp::new(Amt20Emulator::default(), clock.clone(), device_id);
        let mut uart = Uart(core::mem::take(out));
        app.boot(&mut uart);
        *out = uart.0;
        VirtualEncoderBoard { app, clock, true_us: 0, clock_ppm: 0.0 }
    }

    pub fn time_us(&self) -> u64 {
        self.true_us
    }

    pub fn encoder(&mut self) -> &mut Amt20Emulator {
        self.app.spi()
    }

    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        let mut uart = Uart(core::mem::take(out));
        self.app.receive(bytes, &mut uart);
        *out = uart.0;
    }

    /// Runs for `us` µs of true time; `angle_deg(t_s)` is the shaft angle
    /// at true time `t_s`.
    pub fn advance(&mut self, us: u64, mut angle_deg: impl FnMut(f64) -> f64, out: &mut Vec<u8>) {
        let mut uart = Uart(core::mem::take(out));
        let end = self.true_us + us;
        while self.true_us < end {
            let step = STEP_US.min(end - self.true_us);
            self.true_us += step;
            self.clock.set_us((self.true_us as f64 * (1.0 + self.clock_ppm * 1e-6)) as u64);
            let a = angle_deg(self.true_us as f64 * 1e-6);
            self.app.spi().set_angle_deg(a);
            self.app.poll(&mut uart);
        }
        *out = uart.0;
    }
}
