//! The register bus under the driver. The board wires SPI; the trait keeps
//! the driver independent of it (an I²C implementation would slot in here).

use embedded_hal::spi::{Operation, SpiDevice};

use super::registers::SPI_READ;

/// Register-level access: a read or write of consecutive registers starting
/// at `addr` (the device auto-increments the address, IF_INC).
pub trait Bus {
    type Error: core::fmt::Debug;
    fn write_regs(&mut self, addr: u8, data: &[u8]) -> Result<(), Self::Error>;
    fn read_regs(&mut self, addr: u8, data: &mut [u8]) -> Result<(), Self::Error>;
}

/// 4-wire SPI in mode 0 (CPOL = 0, CPHA = 0): the first byte is the R/W bit
/// and the 7-bit address, then the data bytes, all under one chip select.
pub struct SpiBus<S> {
    spi: S,
}

impl<S: SpiDevice> SpiBus<S> {
    pub fn new(spi: S) -> Self {
        SpiBus { spi }
    }

    pub fn release(self) -> S {
        self.spi
    }

    pub fn inner(&mut self) -> &mut S {
        &mut self.spi
    }
}

impl<S: SpiDevice> Bus for SpiBus<S> {
    type Error = S::Error;

    fn write_regs(&mut self, addr: u8, data: &[u8]) -> Result<(), S::Error> {
        self.spi.transaction(&mut [Operation::Write(&[addr & !SPI_READ]), Operation::Write(data)])
    }

    fn read_regs(&mut self, addr: u8, data: &mut [u8]) -> Result<(), S::Error> {
        self.spi.transaction(&mut [Operation::Write(&[addr | SPI_READ]), Operation::Read(data)])
    }
}
