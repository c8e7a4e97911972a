//! Emulated parts for the host: the simulator's boards and the tests run
//! the real driver and acquisition loop against these.

pub mod amt20;
pub mod lsm6dso32;

pub use amt20::Amt20Emulator;
pub use lsm6dso32::{Faults, Lsm6dso32Emulator, MotionSource, Reading, Still};
pub mod board;
pub use board::{VirtualEncoderBoard, VirtualImuBoard};
