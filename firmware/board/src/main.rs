//! Gonio board image: the acquisition loop of `gonio-firmware` on an Ambiq
//! Apollo3 Blue. Interrupts only move bytes and flags; all the work is in
//! the loop, which sleeps (WFI) when there is nothing to do.
#![no_std]
#![no_main]

mod board;

use core::cell::RefCell;
use core::sync::atomic::{AtomicBool, Ordering};

use apollo3_pac::{interrupt, Interrupt};
use cortex_m::interrupt::Mutex;
use cortex_m_rt::entry;
use panic_halt as _;

/// Bytes from the UART interrupt to the loop.
struct RxRing {
    buf: [u8; 256],
    head: usize,
    tail: usize,
}

static RX: Mutex<RefCell<RxRing>> = Mutex::new(RefCell::new(RxRing { buf: [0; 256], head: 0, tail: 0 }));
static INT1: AtomicBool = AtomicBool::new(false);

#[interrupt]
fn UART0() {
    cortex_m::interrupt::free(|cs| {
        let mut rx = RX.borrow(cs).borrow_mut();
        board::Uart0::drain_rx(|b| {
            let next = (rx.head + 1) % rx.buf.len();
            // A full ring drops the byte: the frame's CRC then fails and
            // the host retries; nothing half-read is acted on.
            if next != rx.tail {
                let h = rx.head;
                rx.buf[h] = b;
                rx.head = next;
            }
        });
    });
}

#[interrupt]
fn GPIO() {
    board::clear_int1();
    INT1.store(true, Ordering::Release);
}

/// Copies pending UART bytes out of the ring.
fn take_rx(out: &mut [u8]) -> usize {
    cortex_m::interrupt::free(|cs| {
        let mut rx = RX.borrow(cs).borrow_mut();
        let mut n = 0;
        while rx.tail != rx.head && n < out.len() {
            out[n] = rx.buf[rx.tail];
            rx.tail = (rx.tail + 1) % rx.buf.len();
            n += 1;
        }
        n
    })
}

#[entry]
fn main() -> ! {
    board::init();
    let spi = board::Iom0Spi::new();
    let mut uart = board::Uart0::new();
    let clock = board::StimerClock::new();
    unsafe {
        cortex_m::peripheral::NVIC::unmask(Interrupt::UART0);
        cortex_m::peripheral::NVIC::unmask(Interrupt::GPIO);
    }
    run(spi, clock, &mut uart)
}

#[cfg(not(feature = "encoder-bridge"))]
fn run(spi: board::Iom0Spi, clock: board::StimerClock, uart: &mut board::Uart0) -> ! {
    let mut app = gonio_firmware::app::ImuApp::new(spi, clock, board::chip_id());
    app.boot(uart);
    let mut bytes = [0u8; 64];
    loop {
        let n = take_rx(&mut bytes);
        app.receive(&bytes[..n], uart);
        // The edge may have come while the FIFO was being read: the level
        // says whether there is still a threshold's worth waiting.
        let int1 = INT1.swap(false, Ordering::Acquire) || board::int1_level();
        app.poll(int1, uart);
        board::set_led(app.led());
        if n == 0 && !int1 {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(feature = "encoder-bridge")]
fn run(spi: board::Iom0Spi, clock: board::StimerClock, uart: &mut board::Uart0) -> ! {
    let mut app = gonio_firmware::encoder::EncoderApp::new(spi, clock, board::chip_id());
    app.boot(uart);
    let mut bytes = [0u8; 64];
    loop {
        let n = take_rx(&mut bytes);
        app.receive(&bytes[..n], uart);
        app.poll(uart);
        board::set_led(app.led());
    }
}
