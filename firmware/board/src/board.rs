//! The thin board layer: the Apollo3 peripherals the acquisition loop needs,
//! written over the `apollo3-pac` register API. (The published `ambiq-hal`
//! 0.3 does not build its SPI and UART support; a PAC keeps the layer small
//! and every register write visible.)
//!
//! Pins follow the SparkFun Artemis module wiring used by the thesis board;
//! change them here if a board is wired differently.

use core::cell::Cell;

use apollo3_pac as pac;
use embedded_hal::spi::{ErrorType, Operation, SpiDevice};
use pac::{ctimer, gpio, iom0, pwrctrl, uart0};

/// IOM0 in SPI mode: SCK pad 5, MISO pad 6, MOSI pad 7; chip select is a
/// GPIO (pad 11) so that one transaction can span several operations.
pub const PAD_CS: u32 = 11;
/// LSM6DSO32 INT1 (FIFO threshold).
pub const PAD_INT1: u32 = 4;
/// Status LED.
pub const PAD_LED: u32 = 26;
/// UART0: TX pad 48, RX pad 49.
const PAD_TX: u32 = 48;
const PAD_RX: u32 = 49;

const PADKEY: u32 = 0x73;
/// PADREG function selects (datasheet table "Pad function mapping").
const FNC_IOM0: u32 = 1;
const FNC_UART0_TX_RX: u32 = 0;
const FNC_GPIO: u32 = 3;
/// PADREG bits: input enable, 12 mA drive.
const PAD_INPEN: u32 = 1 << 1;
const PAD_STRNG: u32 = 1 << 2;

/// Writes the 8-bit pad field of `pad` in its PADREG (4 pads per register).
fn pad_config(pad: u32, bits: u32) {
    let base = gpio::Gpio::as_ptr(&pac::GPIO) as *mut u32;
    let shift = (pad % 4) * 8;
    // PADREGA is at offset 0, one word per 4 pads.
    let reg = unsafe { base.add((pad / 4) as usize) };
    unsafe {
        let v = core::ptr::read_volatile(reg);
        core::ptr::write_volatile(reg, (v & !(0xFF << shift)) | (bits << shift));
    }
}

/// Writes the 4-bit GPIO config field of `pad` (8 pads per CFG register).
fn gpio_config(pad: u32, bits: u32) {
    let base = unsafe { (gpio::Gpio::as_ptr(&pac::GPIO) as *mut u32).add(0x40 / 4) };
    let shift = (pad % 8) * 4;
    let reg = unsafe { base.add((pad / 8) as usize) };
    unsafe {
        let v = core::ptr::read_volatile(reg);
        core::ptr::write_volatile(reg, (v & !(0xF << shift)) | (bits << shift));
    }
}

fn gpio_set(pad: u32, high: bool) {
    // Every GPIO this board drives is below pad 32 (bank A).
    debug_assert!(pad < 32);
    if high {
        pac::GPIO.wtsa().write_value(1 << pad);
    } else {
        pac::GPIO.wtca().write_value(1 << pad);
    }
}

fn gpio_output_enable(pad: u32) {
    debug_assert!(pad < 32);
    pac::GPIO.ensa().write_value(1 << pad);
}

/// Powers the peripherals and muxes the pads.
pub fn init() {
    pac::PWRCTRL.devpwren().modify(|w: &mut pwrctrl::regs::Devpwren| {
        w.set_pwriom0(true);
        w.set_pwruart0(true);
    });
    pac::GPIO.padkey().write_value(gpio::regs::Padkey(PADKEY));
    for pad in [5, 7] {
        pad_config(pad, (FNC_IOM0 << 3) | PAD_STRNG);
    }
    pad_config(6, (FNC_IOM0 << 3) | PAD_INPEN);
    pad_config(PAD_CS, (FNC_GPIO << 3) | PAD_STRNG);
    gpio_config(PAD_CS, 0b010); // push-pull output
    gpio_set(PAD_CS, true);
    gpio_output_enable(PAD_CS);
    pad_config(PAD_LED, (FNC_GPIO << 3) | PAD_STRNG);
    gpio_config(PAD_LED, 0b010);
    gpio_output_enable(PAD_LED);
    // INT1: input, interrupt on the rising edge (INTD = 0, INCFG = 0).
    pad_config(PAD_INT1, (FNC_GPIO << 3) | PAD_INPEN);
    gpio_config(PAD_INT1, 0b000);
    pad_config(PAD_TX, (FNC_UART0_TX_RX << 3) | PAD_STRNG);
    pad_config(PAD_RX, (FNC_UART0_TX_RX << 3) | PAD_INPEN);
    pac::GPIO.padkey().write_value(gpio::regs::Padkey(0));
    pac::GPIO.int0clr().write_value(gpio::regs::Int0clr(1 << PAD_INT1));
    pac::GPIO.int0en().modify(|w| w.0 |= 1 << PAD_INT1);

    // STIMER from the HFRC / 16 = 3 MHz: the loop's clock.
    pac::CTIMER.stcfg().write(|w: &mut ctimer::regs::Stcfg| w.set_clksel(ctimer::vals::Clksel::HfrcDiv16));
}

pub fn set_led(on: bool) {
    gpio_set(PAD_LED, on);
}

/// Whether INT1 is high right now (the FIFO is above its threshold).
pub fn int1_level() -> bool {
    pac::GPIO.rda().read() & (1 << PAD_INT1) != 0
}

pub fn clear_int1() {
    pac::GPIO.int0clr().write_value(gpio::regs::Int0clr(1 << PAD_INT1));
}

/// Unique device id from the chip id registers.
pub fn chip_id() -> u32 {
    pac::MCUCTRL.chipid0().read().0 ^ pac::MCUCTRL.chipid1().read().0.rotate_left(16)
}

// ---- SPI -------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpiError;

impl embedded_hal::spi::Error for SpiError {
    fn kind(&self) -> embedded_hal::spi::ErrorKind {
        embedded_hal::spi::ErrorKind::Other
    }
}

/// IOM0 as an SPI master, mode 0 (CPOL = 0, CPHA = 0), 4 MHz.
pub struct Iom0Spi;

impl Iom0Spi {
    pub fn new() -> Self {
        let iom = pac::IOM0;
        iom.submodctrl().write(|w: &mut iom0::regs::Submodctrl| {
            w.set_smod1type(iom0::vals::Smod1type::Mspi);
            w.set_smod1en(true);
        });
        iom.mspicfg().write(|w: &mut iom0::regs::Mspicfg| {
            w.set_spol(pac::shared::Spol::ClkBase0);
            w.set_spha(pac::shared::Spha::SampleLeadingEdge);
        });
        // 48 MHz HFRC / 12 = 4 MHz (the LSM6DSO32 takes up to 10 MHz).
        iom.clkcfg().write(|w: &mut iom0::regs::Clkcfg| {
            w.set_fsel(pac::shared::Fsel::Hfrc);
            w.set_diven(true);
            w.set_totper(11);
            w.set_lowper(5);
            w.set_ioclken(true);
        });
        iom.fifothr().write(|w| {
            w.set_fiforthr(16);
            w.set_fifowthr(16);
        });
        Iom0Spi
    }

    fn wait_done(&self) -> Result<(), SpiError> {
        let iom = pac::IOM0;
        for _ in 0..100_000 {
            let st = iom.intstat().read();
            if st.cmdcmp() {
                iom.intclr().write_value(iom0::regs::Intclr(0xFFFF_FFFF));
                return if st.nak() || st.fovfl() || st.fundfl() { Err(SpiError) } else { Ok(()) };
            }
        }
        Err(SpiError)
    }

    fn command(&self, cmd: iom0::vals::Cmd, len: usize, cont: bool) {
        pac::IOM0.intclr().write_value(iom0::regs::Intclr(0xFFFF_FFFF));
        pac::IOM0.cmd().write(|w| {
            w.set_cmd(cmd);
            w.set_tsize(len as u16);
            w.set_cont(cont);
            w.set_offsetcnt(0);
        });
    }

    fn write_bytes(&mut self, bytes: &[u8], cont: bool) -> Result<(), SpiError> {
        for chunk in bytes.chunks(32) {
            self.command(iom0::vals::Cmd::Write, chunk.len(), cont);
            for word in chunk.chunks(4) {
                let mut w = [0u8; 4];
                w[..word.len()].copy_from_slice(word);
                while pac::IOM0.fifoptr().read().fifo0rem() < 4 {}
                pac::IOM0.fifopush().write_value(u32::from_le_bytes(w));
            }
            self.wait_done()?;
        }
        Ok(())
    }

    fn read_bytes(&mut self, buf: &mut [u8], cont: bool) -> Result<(), SpiError> {
        for chunk in buf.chunks_mut(32) {
            self.command(iom0::vals::Cmd::Read, chunk.len(), cont);
            for word in chunk.chunks_mut(4) {
                let mut spins = 0u32;
                while (pac::IOM0.fifoptr().read().fifo1siz() as usize) < word.len() {
                    spins += 1;
                    if spins > 100_000 {
                        return Err(SpiError);
                    }
                }
                let v = pac::IOM0.fifopop().read().to_le_bytes();
                word.copy_from_slice(&v[..word.len()]);
            }
            self.wait_done()?;
        }
        Ok(())
    }
}

impl ErrorType for Iom0Spi {
    type Error = SpiError;
}

impl SpiDevice for Iom0Spi {
    fn transaction(&mut self, operations: &mut [Operation<'_, u8>]) -> Result<(), SpiError> {
        gpio_set(PAD_CS, false);
        let n = operations.len();
        let mut result = Ok(());
        for (i, op) in operations.iter_mut().enumerate() {
            let cont = i + 1 < n;
            result = match op {
                Operation::Write(b) => self.write_bytes(b, cont),
                Operation::Read(b) => self.read_bytes(b, cont),
                Operation::DelayNs(ns) => {
                    cortex_m::asm::delay(*ns / 21 + 1); // 48 MHz ≈ 21 ns per cycle
                    Ok(())
                }
                // Full duplex is not needed by the LSM6DSO32 driver.
                Operation::Transfer(..) | Operation::TransferInPlace(_) => Err(SpiError),
            };
            if result.is_err() {
                break;
            }
        }
        gpio_set(PAD_CS, true);
        result
    }
}

// ---- UART ------------------------------------------------------------------

/// UART0 at 460800 8N1 from the 24 MHz UART clock.
pub struct Uart0;

impl Uart0 {
    pub fn new() -> Self {
        let u = pac::UART0;
        u.cr().write(|w: &mut uart0::regs::Cr| {
            w.set_clken(true);
            w.set_clksel(uart0::vals::Clksel::_24mhz);
        });
        // Divisor 24 MHz / (16 · 460800) = 3.2552: IBRD 3, FBRD round(0.2552·64) = 16.
        u.ibrd().write(|w| w.set_divint(3));
        u.fbrd().write(|w| w.set_divfrac(16));
        u.lcrh().write(|w| {
            w.set_wlen(3); // 8 bits
            w.set_fen(true);
        });
        u.ier().write(|w| {
            w.set_rxim(true);
            w.set_rtim(true);
        });
        u.cr().modify(|w| {
            w.set_uarten(true);
            w.set_txe(true);
            w.set_rxe(true);
        });
        Uart0
    }

    /// Drains the receive FIFO into `f` (called from the UART interrupt).
    pub fn drain_rx(mut f: impl FnMut(u8)) {
        let u = pac::UART0;
        while !u.fr().read().rxfe() {
            f((u.dr().read().0 & 0xFF) as u8);
        }
        u.iec().write_value(uart0::regs::Iec(0xFFFF_FFFF));
    }
}

impl embedded_io::ErrorType for Uart0 {
    type Error = core::convert::Infallible;
}

impl embedded_io::Write for Uart0 {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        let u = pac::UART0;
        for &b in buf {
            while u.fr().read().txff() {}
            u.dr().write_value(uart0::regs::Dr(u32::from(b)));
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        while pac::UART0.fr().read().busy() {}
        Ok(())
    }
}

// ---- Clock -----------------------------------------------------------------

/// STIMER at 3 MHz; milliseconds and microseconds kept as wrapping 32-bit
/// counters advanced by the elapsed ticks (no 64-bit division on the M4).
pub struct StimerClock {
    last: Cell<u32>,
    rem_us: Cell<u32>,
    rem_ms: Cell<u32>,
    us: Cell<u32>,
    ms: Cell<u32>,
}

impl StimerClock {
    pub fn new() -> Self {
        let now = pac::CTIMER.sttmr().read();
        StimerClock {
            last: Cell::new(now),
            rem_us: Cell::new(0),
            rem_ms: Cell::new(0),
            us: Cell::new(0),
            ms: Cell::new(0),
        }
    }

    fn update(&self) {
        let now = pac::CTIMER.sttmr().read();
        let dt = now.wrapping_sub(self.last.replace(now));
        let us = self.rem_us.get() + dt;
        self.us.set(self.us.get().wrapping_add(us / 3));
        self.rem_us.set(us % 3);
        let ms = self.rem_ms.get() + dt;
        self.ms.set(self.ms.get().wrapping_add(ms / 3000));
        self.rem_ms.set(ms % 3000);
    }
}

impl gonio_firmware::app::Clock for StimerClock {
    fn now_ms(&self) -> u32 {
        self.update();
        self.ms.get()
    }
}

impl gonio_firmware::encoder::MicrosClock for StimerClock {
    fn now_us(&self) -> u32 {
        self.update();
        self.us.get()
    }
}
