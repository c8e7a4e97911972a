//! FIFO words and their reassembly into samples.
//!
//! Each FIFO word is 7 bytes: a tag byte (`TAG_SENSOR[7:3]`, `TAG_CNT[2:1]`,
//! `TAG_PARITY[0]`) and 6 data bytes. Words written in the same batch time
//! slot share `TAG_CNT`, which is how gyroscope, accelerometer and timestamp
//! words are put back together into one sample.

/// Sensor field of the tag byte (datasheet table "FIFO tag").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Tag {
    GyroscopeNc = 0x01,
    AccelerometerNc = 0x02,
    Temperature = 0x03,
    Timestamp = 0x04,
    CfgChange = 0x05,
    AccelerometerNcT2 = 0x06,
    AccelerometerNcT1 = 0x07,
    Accelerometer2xC = 0x08,
    Accelerometer3xC = 0x09,
    GyroscopeNcT2 = 0x0A,
    GyroscopeNcT1 = 0x0B,
    Gyroscope2xC = 0x0C,
    Gyroscope3xC = 0x0D,
    SensorHubSlave0 = 0x0E,
    SensorHubSlave1 = 0x0F,
    SensorHubSlave2 = 0x10,
    SensorHubSlave3 = 0x11,
    StepCounter = 0x12,
    SensorHubNack = 0x19,
}

impl Tag {
    pub fn from_bits(sensor: u8) -> Option<Tag> {
        use Tag::*;
        Some(match sensor {
            0x01 => GyroscopeNc,
            0x02 => AccelerometerNc,
            0x03 => Temperature,
            0x04 => Timestamp,
            0x05 => CfgChange,
            0x06 => AccelerometerNcT2,
            0x07 => AccelerometerNcT1,
            0x08 => Accelerometer2xC,
            0x09 => Accelerometer3xC,
            0x0A => GyroscopeNcT2,
            0x0B => GyroscopeNcT1,
            0x0C => Gyroscope2xC,
            0x0D => Gyroscope3xC,
            0x0E => SensorHubSlave0,
            0x0F => SensorHubSlave1,
            0x10 => SensorHubSlave2,
            0x11 => SensorHubSlave3,
            0x12 => StepCounter,
            0x19 => SensorHubNack,
            _ => return None,
        })
    }
}

pub const WORD_LEN: usize = 7;

/// Parity bit for the upper seven bits of a tag byte. The datasheet calls
/// TAG_PARITY "parity check of TAG content" without naming the sense; we
/// take it as even parity over the whole byte, in this one place.
pub const fn tag_parity(tag_byte: u8) -> u8 {
    ((tag_byte >> 1).count_ones() & 1) as u8
}

/// Builds a tag byte with a correct parity bit (used by the emulator).
pub const fn make_tag(tag: Tag, counter: u8) -> u8 {
    let upper = ((tag as u8) << 3) | ((counter & 0b11) << 1);
    upper | tag_parity(upper)
}

/// One decoded FIFO word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Word {
    pub tag: Tag,
    pub counter: u8,
    pub data: [u8; 6],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WordError {
    Parity,
    UnknownTag(u8),
}

impl Word {
    pub fn parse(raw: &[u8; WORD_LEN]) -> Result<Word, WordError> {
        let t = raw[0];
        if t & 1 != tag_parity(t) {
            return Err(WordError::Parity);
        }
        let sensor = t >> 3;
        let tag = Tag::from_bits(sensor).ok_or(WordError::UnknownTag(sensor))?;
        let mut data = [0u8; 6];
        data.copy_from_slice(&raw[1..]);
        Ok(Word { tag, counter: (t >> 1) & 0b11, data })
    }

    pub fn axes(&self) -> [i16; 3] {
        let d = &self.data;
        [i16::from_le_bytes([d[0], d[1]]), i16::from_le_bytes([d[2], d[3]]), i16::from_le_bytes([d[4], d[5]])]
    }

    pub fn timestamp(&self) -> u32 {
        u32::from_le_bytes([self.data[0], self.data[1], self.data[2], self.data[3]])
    }
}

/// A time slot put back together. A missing part stays `None`: it is
/// reported, never invented.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RawSample {
    pub ticks: Option<u32>,
    pub gyro: Option<[i16; 3]>,
    pub accel: Option<[i16; 3]>,
}

impl RawSample {
    pub fn is_complete(&self) -> bool {
        self.ticks.is_some() && self.gyro.is_some() && self.accel.is_some()
    }

    fn is_empty(&self) -> bool {
        self.ticks.is_none() && self.gyro.is_none() && self.accel.is_none()
    }
}

/// What the FIFO decoder has seen, for the device status.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FifoStats {
    pub words: u32,
    pub parity_errors: u32,
    pub unknown_tags: u32,
    /// Valid words of sensors we do not batch (temperature, config change…).
    pub ignored_words: u32,
    pub samples: u32,
    pub incomplete_samples: u32,
    /// A second word of the same sensor in one slot (the first is kept).
    pub duplicate_words: u32,
}

/// Groups words by tag counter into samples. A slot is emitted as soon as it
/// has all three parts, or when a word of another slot arrives.
#[derive(Clone, Debug, Default)]
pub struct Reassembler {
    pending: RawSample,
    pending_counter: u8,
    pub stats: FifoStats,
}

impl Reassembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds one raw FIFO word; returns the sample it completes, if any.
    pub fn push(&mut self, raw: &[u8; WORD_LEN]) -> Option<RawSample> {
        self.stats.words = self.stats.words.wrapping_add(1);
        let word = match Word::parse(raw) {
            Ok(w) => w,
            Err(WordError::Parity) => {
                self.stats.parity_errors = self.stats.parity_errors.wrapping_add(1);
                return None;
            }
            Err(WordError::UnknownTag(_)) => {
                self.stats.unknown_tags = self.stats.unknown_tags.wrapping_add(1);
                return None;
            }
        };
        let mut emitted = None;
        if !self.pending.is_empty() && word.counter != self.pending_counter {
            emitted = self.take();
        }
        self.pending_counter = word.counter;
        let slot_taken = match word.tag {
            Tag::GyroscopeNc => set_once(&mut self.pending.gyro, word.axes()),
            Tag::AccelerometerNc => set_once(&mut self.pending.accel, word.axes()),
            Tag::Timestamp => set_once(&mut self.pending.ticks, word.timestamp()),
            _ => {
                self.stats.ignored_words = self.stats.ignored_words.wrapping_add(1);
                true
            }
        };
        if !slot_taken {
            self.stats.duplicate_words = self.stats.duplicate_words.wrapping_add(1);
        }
        // After an emission the new slot holds one word, so it cannot be
        // complete yet: at most one sample leaves per word.
        if emitted.is_none() && self.pending.is_complete() {
            return self.take();
        }
        emitted
    }

    /// Drops a half-assembled slot (a new acquisition starts), keeping the
    /// statistics.
    pub fn discard_pending(&mut self) {
        self.pending = RawSample::default();
    }

    /// Emits whatever is pending (used when acquisition stops).
    pub fn flush(&mut self) -> Option<RawSample> {
        if self.pending.is_empty() {
            None
        } else {
            self.take()
        }
    }

    fn take(&mut self) -> Option<RawSample> {
        let s = core::mem::take(&mut self.pending);
        self.stats.samples = self.stats.samples.wrapping_add(1);
        if !s.is_complete() {
            self.stats.incomplete_samples = self.stats.incomplete_samples.wrapping_add(1);
        }
        Some(s)
    }
}

fn set_once<T>(slot: &mut Option<T>, v: T) -> bool {
    if slot.is_some() {
        return false;
    }
    *slot = Some(v);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn word(tag: Tag, cnt: u8, data: [u8; 6]) -> [u8; 7] {
        let mut w = [0u8; 7];
        w[0] = make_tag(tag, cnt);
        w[1..].copy_from_slice(&data);
        w
    }

    #[test]
    fn parity_and_tags() {
        let w = word(Tag::GyroscopeNc, 2, [1, 0, 2, 0, 0xff, 0xff]);
        let p = Word::parse(&w).unwrap();
        assert_eq!(p.tag, Tag::GyroscopeNc);
        assert_eq!(p.counter, 2);
        assert_eq!(p.axes(), [1, 2, -1]);
        let mut bad = w;
        bad[0] ^= 0b1000_0000;
        assert_eq!(Word::parse(&bad), Err(WordError::Parity));
        let mut unknown = [0u8; 7];
        unknown[0] = 0x1F << 3;
        unknown[0] |= tag_parity(unknown[0]);
        assert_eq!(Word::parse(&unknown), Err(WordError::UnknownTag(0x1F)));
    }

    #[test]
    fn reassembles_and_flags_missing_parts() {
        let mut r = Reassembler::new();
        assert!(r.push(&word(Tag::Timestamp, 0, [10, 0, 0, 0, 0, 0])).is_none());
        assert!(r.push(&word(Tag::GyroscopeNc, 0, [1, 0, 1, 0, 1, 0])).is_none());
        let s = r.push(&word(Tag::AccelerometerNc, 0, [2, 0, 2, 0, 2, 0])).unwrap();
        assert!(s.is_complete());
        assert_eq!(s.ticks, Some(10));
        // Slot 1 loses its accelerometer word (corrupted on the bus).
        r.push(&word(Tag::Timestamp, 1, [20, 0, 0, 0, 0, 0]));
        r.push(&word(Tag::GyroscopeNc, 1, [1, 0, 1, 0, 1, 0]));
        let mut corrupted = word(Tag::AccelerometerNc, 1, [2, 0, 2, 0, 2, 0]);
        corrupted[0] ^= 0b0000_1000;
        assert!(r.push(&corrupted).is_none());
        let s = r.push(&word(Tag::Timestamp, 2, [30, 0, 0, 0, 0, 0])).unwrap();
        assert_eq!(s.ticks, Some(20));
        assert!(s.gyro.is_some() && s.accel.is_none());
        assert_eq!(r.stats.parity_errors, 1);
        assert_eq!(r.stats.incomplete_samples, 1);
        assert_eq!(r.stats.samples, 2);
    }
}
