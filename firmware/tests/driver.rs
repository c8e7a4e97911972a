//! The LSM6DSO32 driver against the register-level emulator.

use gonio_firmware::emulator::{Lsm6dso32Emulator, Still};
use gonio_firmware::lsm6dso32::bus::SpiBus;
use gonio_firmware::lsm6dso32::fifo::Reassembler;
use gonio_firmware::lsm6dso32::registers::*;
use gonio_firmware::lsm6dso32::{Config, ConfigError, Error, Lsm6dso32};

fn driver(freq_fine: i8) -> Lsm6dso32<SpiBus<Lsm6dso32Emulator>> {
    Lsm6dso32::new(SpiBus::new(Lsm6dso32Emulator::new(Still::default(), freq_fine)))
}

fn writes(d: &mut Lsm6dso32<SpiBus<Lsm6dso32Emulator>>) -> Vec<(u8, u8)> {
    std::mem::take(&mut d.bus().inner().writes)
}

#[test]
fn default_configuration_writes_the_thesis_setup() {
    let mut d = driver(0);
    d.init(&Config::default()).unwrap();
    let w = writes(&mut d);
    // Reset first, then the configuration.
    assert_eq!(w[0], (Reg::CTRL3_C.addr(), CTRL3_SW_RESET));
    let expect = [
        (0x12, 0x44), // CTRL3_C: BDU | IF_INC
        (0x13, 0x04), // CTRL4_C: I2C disabled
        (0x10, 0x40), // CTRL1_XL: 104 Hz, ±4 g
        (0x11, 0x40), // CTRL2_G: 104 Hz, ±250 dps
        (0x19, 0x20), // CTRL10_C: timestamp on
        (0x07, 117),  // FIFO_CTRL1: 39 samples × 3 words
        (0x08, 0x00), // FIFO_CTRL2: WTM8 = 0
        (0x09, 0x44), // FIFO_CTRL3: gyro and accel batched at 104 Hz
        (0x0A, 0x40), // FIFO_CTRL4: timestamp every batch, bypass
        (0x0D, 0x08), // INT1_CTRL: FIFO threshold
    ];
    assert_eq!(&w[1..], &expect);
    d.start_fifo().unwrap();
    assert_eq!(writes(&mut d), vec![(0x0A, 0x40), (0x42, 0xAA), (0x0A, 0x46)]);
}

#[test]
fn other_ranges_rates_and_watermarks() {
    let mut d = driver(0);
    let c = Config {
        odr: DataRate::Hz833,
        accel_range: AccelRange::G32,
        gyro_range: GyroRange::Dps2000,
        watermark_samples: 170,
    };
    d.init(&c).unwrap();
    let w = writes(&mut d);
    assert!(w.contains(&(0x10, 0x74)), "{w:x?}"); // 833 Hz, FS 01 = ±32 g
    assert!(w.contains(&(0x11, 0x7C)));
    assert!(w.contains(&(0x07, (510 & 0xFF) as u8)));
    assert!(w.contains(&(0x08, 1)));
    // 125 dps uses the FS_125 bit.
    assert_eq!(Config { gyro_range: GyroRange::Dps125, ..Config::default() }.ctrl2_g(), 0x42);
    assert_eq!(AccelRange::G16.mg_per_lsb(), 0.488);
    assert_eq!(GyroRange::Dps1000.mdps_per_lsb(), 35.0);
    let too_big = Config { watermark_samples: 171, ..Config::default() };
    assert_eq!(d.configure(&too_big), Err(Error::Config(ConfigError::Watermark)));
}

#[test]
fn wrong_who_am_i_is_a_clear_error() {
    let mut d = driver(0);
    d.bus().inner().faults.disconnected = true;
    assert_eq!(d.init(&Config::default()), Err(Error::WrongId(0xFF)));
}

#[test]
fn freq_fine_and_timestamp() {
    let mut d = driver(-7);
    d.init(&Config::default()).unwrap();
    assert_eq!(d.freq_fine().unwrap(), -7);
    d.start_fifo().unwrap();
    d.bus().inner().advance(1.0);
    let ticks = d.timestamp().unwrap();
    let expect = 40_000.0 * (1.0 - 0.0015 * 7.0);
    assert!((f64::from(ticks) - expect).abs() <= 1.0, "{ticks} vs {expect}");
}

#[test]
fn fifo_words_reassemble_into_samples_and_corruption_is_counted() {
    let mut d = driver(0);
    d.init(&Config { watermark_samples: 10, ..Config::default() }).unwrap();
    d.bus().inner().faults.corrupt_tag_every = Some(7);
    d.bus().inner().faults.unknown_tag_every = Some(5);
    d.start_fifo().unwrap();
    d.bus().inner().advance(1.0);
    assert!(d.bus().inner().int1());
    let status = d.fifo_status().unwrap();
    assert!(status.watermark_reached && !status.overrun);
    let mut r = Reassembler::new();
    let mut out = Vec::new();
    for _ in 0..status.level {
        out.extend(r.push(&d.read_fifo_word().unwrap()));
    }
    out.extend(r.flush());
    // 104 samples in one second; each slot has 3 words, every 5th slot one
    // more (unknown); every 7th word has its parity broken.
    let words = u32::from(status.level);
    assert_eq!(r.stats.words, words);
    assert_eq!(r.stats.parity_errors, words / 7);
    // Every word is accounted for: dropped, or a part of exactly one sample.
    let parts: u32 = out
        .iter()
        .map(|s| u32::from(s.ticks.is_some()) + u32::from(s.gyro.is_some()) + u32::from(s.accel.is_some()))
        .sum();
    assert_eq!(words, r.stats.parity_errors + r.stats.unknown_tags + parts);
    let complete = out.iter().filter(|s| s.is_complete()).count() as u32;
    assert_eq!(complete + r.stats.incomplete_samples, out.len() as u32);
    assert!(r.stats.incomplete_samples > 0);
    // Flat and still: gravity on +Z, about 8197 counts at ±4 g.
    for s in out.iter().filter(|s| s.is_complete()) {
        let a = s.accel.unwrap();
        assert_eq!(a[2], (1.0f64 / 0.000122).round() as i16);
    }
}

#[test]
fn fifo_overrun_is_reported() {
    let mut d = driver(0);
    d.init(&Config::default()).unwrap();
    d.start_fifo().unwrap();
    // 438 words hold 146 samples: 2 s at 104 Hz overflow it.
    d.bus().inner().advance(2.0);
    let s = d.fifo_status().unwrap();
    assert!(s.overrun);
    assert!(!d.fifo_status().unwrap().overrun, "the latch clears on read");
}
