//! LSM6DSO32 register map (datasheet DS13473) and the typed settings that go
//! into it. Only the registers the acquisition uses are named.

/// Register addresses.
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Reg {
    FIFO_CTRL1 = 0x07,
    FIFO_CTRL2 = 0x08,
    FIFO_CTRL3 = 0x09,
    FIFO_CTRL4 = 0x0A,
    INT1_CTRL = 0x0D,
    WHO_AM_I = 0x0F,
    CTRL1_XL = 0x10,
    CTRL2_G = 0x11,
    CTRL3_C = 0x12,
    CTRL4_C = 0x13,
    CTRL10_C = 0x19,
    STATUS_REG = 0x1E,
    OUTX_L_G = 0x22,
    OUTX_L_A = 0x28,
    FIFO_STATUS1 = 0x3A,
    FIFO_STATUS2 = 0x3B,
    TIMESTAMP0 = 0x40,
    TIMESTAMP2 = 0x42,
    INTERNAL_FREQ_FINE = 0x63,
    FIFO_DATA_OUT_TAG = 0x78,
}

impl Reg {
    pub const fn addr(self) -> u8 {
        self as u8
    }
}

pub const WHO_AM_I_VALUE: u8 = 0x6C;

/// SPI: bit 7 of the first byte is R/W (1 = read), bits 6..0 the address.
pub const SPI_READ: u8 = 0x80;

// CTRL3_C bits.
pub const CTRL3_BOOT: u8 = 1 << 7;
pub const CTRL3_BDU: u8 = 1 << 6;
pub const CTRL3_IF_INC: u8 = 1 << 2;
pub const CTRL3_SW_RESET: u8 = 1 << 0;
// CTRL4_C: keep the I²C block off, the board talks SPI only.
pub const CTRL4_I2C_DISABLE: u8 = 1 << 2;
// CTRL10_C.
pub const CTRL10_TIMESTAMP_EN: u8 = 1 << 5;
// INT1_CTRL.
pub const INT1_FIFO_TH: u8 = 1 << 3;
pub const INT1_FIFO_OVR: u8 = 1 << 4;
// FIFO_STATUS2.
pub const FIFO_STATUS2_WTM_IA: u8 = 1 << 7;
pub const FIFO_STATUS2_OVR_IA: u8 = 1 << 6;
pub const FIFO_STATUS2_FULL_IA: u8 = 1 << 5;
pub const FIFO_STATUS2_OVR_LATCHED: u8 = 1 << 3;
/// Writing this to TIMESTAMP2 resets the timestamp counter.
pub const TIMESTAMP_RESET: u8 = 0xAA;

/// Output data rate, shared by CTRL1_XL/CTRL2_G (ODR field) and FIFO_CTRL3
/// (batch data rate field): the codes coincide for the rates used here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum DataRate {
    Off = 0b0000,
    Hz12_5 = 0b0001,
    Hz26 = 0b0010,
    Hz52 = 0b0011,
    Hz104 = 0b0100,
    Hz208 = 0b0101,
    Hz417 = 0b0110,
    Hz833 = 0b0111,
    Hz1667 = 0b1000,
    Hz3333 = 0b1001,
    Hz6667 = 0b1010,
}

impl DataRate {
    pub const ALL: [DataRate; 10] = [
        DataRate::Hz12_5,
        DataRate::Hz26,
        DataRate::Hz52,
        DataRate::Hz104,
        DataRate::Hz208,
        DataRate::Hz417,
        DataRate::Hz833,
        DataRate::Hz1667,
        DataRate::Hz3333,
        DataRate::Hz6667,
    ];

    /// Nominal rate in Hz (the real one is off by the FREQ_FINE error).
    pub fn hz(self) -> f32 {
        match self {
            DataRate::Off => 0.0,
            DataRate::Hz12_5 => 12.5,
            DataRate::Hz26 => 26.0,
            DataRate::Hz52 => 52.0,
            DataRate::Hz104 => 104.0,
            DataRate::Hz208 => 208.0,
            DataRate::Hz417 => 416.0,
            DataRate::Hz833 => 833.0,
            DataRate::Hz1667 => 1666.0,
            DataRate::Hz3333 => 3332.0,
            DataRate::Hz6667 => 6664.0,
        }
    }

    pub fn from_bits(bits: u8) -> Option<DataRate> {
        if bits == 0 {
            return Some(DataRate::Off);
        }
        DataRate::ALL.iter().copied().find(|r| *r as u8 == bits)
    }
}

/// Accelerometer full scale. The LSM6DSO32's FS_XL codes differ from the
/// LSM6DSO's: 00 is ±4 g, 01 is ±32 g.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum AccelRange {
    G4 = 0b00,
    G32 = 0b01,
    G8 = 0b10,
    G16 = 0b11,
}

impl AccelRange {
    /// Sensitivity in mg/LSB (datasheet table 3).
    pub fn mg_per_lsb(self) -> f32 {
        match self {
            AccelRange::G4 => 0.122,
            AccelRange::G8 => 0.244,
            AccelRange::G16 => 0.488,
            AccelRange::G32 => 0.976,
        }
    }

    pub fn full_scale_g(self) -> f32 {
        match self {
            AccelRange::G4 => 4.0,
            AccelRange::G8 => 8.0,
            AccelRange::G16 => 16.0,
            AccelRange::G32 => 32.0,
        }
    }

    pub fn from_bits(bits: u8) -> Option<AccelRange> {
        [AccelRange::G4, AccelRange::G32, AccelRange::G8, AccelRange::G16].into_iter().find(|r| *r as u8 == bits)
    }
}

/// Gyroscope full scale; `Dps125` uses the FS_125 bit, the others FS_G.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum GyroRange {
    Dps125 = 0b0010,
    Dps250 = 0b0000,
    Dps500 = 0b0100,
    Dps1000 = 0b1000,
    Dps2000 = 0b1100,
}

impl GyroRange {
    /// Sensitivity in mdps/LSB (datasheet table 3).
    pub fn mdps_per_lsb(self) -> f32 {
        match self {
            GyroRange::Dps125 => 4.375,
            GyroRange::Dps250 => 8.75,
            GyroRange::Dps500 => 17.5,
            GyroRange::Dps1000 => 35.0,
            GyroRange::Dps2000 => 70.0,
        }
    }

    pub fn full_scale_dps(self) -> f32 {
        match self {
            GyroRange::Dps125 => 125.0,
            GyroRange::Dps250 => 250.0,
            GyroRange::Dps500 => 500.0,
            GyroRange::Dps1000 => 1000.0,
            GyroRange::Dps2000 => 2000.0,
        }
    }

    /// Decodes the low nibble of CTRL2_G (FS_G and FS_125).
    pub fn from_bits(bits: u8) -> Option<GyroRange> {
        if bits & 0b0010 != 0 {
            return Some(GyroRange::Dps125);
        }
        [GyroRange::Dps250, GyroRange::Dps500, GyroRange::Dps1000, GyroRange::Dps2000]
            .into_iter()
            .find(|r| *r as u8 == bits & 0b1100)
    }
}

/// FIFO_CTRL4 FIFO_MODE.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum FifoMode {
    Bypass = 0b000,
    Fifo = 0b001,
    ContinuousToFifo = 0b011,
    BypassToContinuous = 0b100,
    Continuous = 0b110,
    BypassToFifo = 0b111,
}

/// FIFO_CTRL4 DEC_TS_BATCH: a timestamp word every N gyro/accel batches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum TimestampBatch {
    Off = 0b00,
    Every1 = 0b01,
    Every8 = 0b10,
    Every32 = 0b11,
}

/// Largest watermark FIFO_CTRL1/2 can hold (9 bits), in FIFO words.
pub const MAX_WATERMARK: u16 = 511;
/// FIFO depth in 7-byte words (3 kB).
pub const FIFO_DEPTH_WORDS: usize = 438;
