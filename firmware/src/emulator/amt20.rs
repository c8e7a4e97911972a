//! An AMT20 on SPI: answers rd_pos and set_zero_point the way the part
//! does (one byte per transfer, 0xA5 while busy, the command echoed when
//! the data follows).

use std::collections::VecDeque;

use embedded_hal::spi::{ErrorType, Operation, SpiDevice};

use super::lsm6dso32::EmulatorError;
use crate::encoder::amt20;

pub struct Amt20Emulator {
    /// Absolute position in counts (0..4096), as the encoder's own zero has it.
    position: u16,
    queue: VecDeque<u8>,
    /// Polls answered with 0xA5 before the echo.
    pub busy_polls: usize,
    pub disconnected: bool,
}

impl Default for Amt20Emulator {
    fn default() -> Self {
        Amt20Emulator { position: 0, queue: VecDeque::new(), busy_polls: 1, disconnected: false }
    }
}

impl Amt20Emulator {
    /// Sets the shaft angle; quantised to 12 bits like the real part.
    pub fn set_angle_deg(&mut self, deg: f64) {
        let counts = (deg / 360.0 * f64::from(amt20::COUNTS)).round() as i64;
        self.position = counts.rem_euclid(i64::from(amt20::COUNTS)) as u16;
    }

    pub fn position(&self) -> u16 {
        self.position
    }

    fn xfer(&mut self, b: u8) -> u8 {
        if self.disconnected {
            return 0xFF;
        }
        let out = self.queue.pop_front().unwrap_or(amt20::WAIT);
        match b {
            amt20::READ_POSITION => {
                self.queue.clear();
                self.queue.extend(std::iter::repeat_n(amt20::WAIT, self.busy_polls));
                let p = self.position;
                self.queue.extend([amt20::READ_POSITION, (p >> 8) as u8, (p & 0xFF) as u8]);
            }
            amt20::SET_ZERO => {
                self.queue.clear();
                self.queue.extend(std::iter::repeat_n(amt20::WAIT, self.busy_polls));
                self.queue.push_back(amt20::ZERO_DONE);
            }
            _ => {}
        }
        out
    }
}

impl ErrorType for Amt20Emulator {
    type Error = EmulatorError;
}

impl SpiDevice for Amt20Emulator {
    fn transaction(&mut self, operations: &mut [Operation<'_, u8>]) -> Result<(), EmulatorError> {
        for op in operations.iter_mut() {
            match op {
                Operation::TransferInPlace(buf) => buf.iter_mut().for_each(|b| *b = self.xfer(*b)),
                Operation::DelayNs(_) => {}
                _ => return Err(EmulatorError),
            }
        }
        Ok(())
    }
}
