//! The filters on an emulated Cortex-M4F: prints each filter's digest of the
//! reference run (to compare with the host's, bit for bit) and the
//! instructions one update executes. Run by `scripts/qemu-check.sh` under
//! `qemu-system-arm -icount shift=0`, where the virtual clock, and so
//! SysTick, advances with every executed instruction.
#![no_std]
#![no_main]

use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use gonio_firmware::fusion::reference::{self, Motion, DT};
use gonio_firmware::fusion::{Algorithm, AnyFilter, OrientationFilter};
use gonio_firmware::math::Vec3;

/// Updates timed per filter, after as many to settle.
const TIMED: usize = 256;

fn ticks_of(f: impl FnOnce()) -> u32 {
    let start = SYST::get_current();
    f();
    // SysTick counts down, 24 bits.
    start.wrapping_sub(SYST::get_current()) & 0x00ff_ffff
}

#[entry]
fn main() -> ! {
    let mut core = cortex_m::Peripherals::take().unwrap();
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(0x00ff_ffff);
    core.SYST.clear_current();
    core.SYST.enable_counter();

    // Instructions per SysTick tick, from blocks of known length: 2000
    // passes of 50 `nop`s less 2000 passes of 25, so that the loop's own
    // instructions cancel (a longer block would be out of reach of the
    // loop's short branch).
    let nops50 = ticks_of(|| {
        for _ in 0..2000 {
            unsafe { core::arch::asm!(".rept 50", "nop", ".endr") };
        }
    });
    let nops25 = ticks_of(|| {
        for _ in 0..2000 {
            unsafe { core::arch::asm!(".rept 25", "nop", ".endr") };
        }
    });
    let cal = nops50 - nops25;
    let per_tick = 50_000.0 / cal as f32;
    hprintln!("calibration {} ticks for 50000 nop: {:.3} instructions per tick", cal, per_tick);

    let mut samples: [(Vec3, Vec3); 2 * TIMED] = [([0.0; 3], [0.0; 3]); 2 * TIMED];
    for (slot, s) in samples.iter_mut().zip(Motion::default()) {
        *slot = s;
    }
    for a in Algorithm::ALL {
        hprintln!("{}", reference::digest(a, reference::UPDATES));
        let mut filter = AnyFilter::new(a, a.default_params());
        for (g, acc) in &samples[..TIMED] {
            filter.update(*g, *acc, DT);
        }
        let t = ticks_of(|| {
            for (g, acc) in &samples[TIMED..] {
                core::hint::black_box(filter.update(*g, *acc, DT));
            }
        });
        hprintln!("instructions {} {:.0}", a.name(), t as f32 * per_tick / TIMED as f32);
    }
    debug::exit(debug::EXIT_SUCCESS);
    // Only reached without semihosting (not under QEMU).
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
