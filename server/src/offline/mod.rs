//! The offline commands: re-running the board's algorithms on recorded data.
pub mod fuse;
