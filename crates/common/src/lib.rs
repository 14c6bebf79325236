//! The small pieces every frenetshift crate shares, with no dependencies:
//!
//! * [`write_atomic`] / [`write_atomic_with`]: the one way this project writes a
//!   result file, so an interrupted run never leaves a half-written file;
//! * [`SplitMix64`]: the one seeded generator (its output sequence never changes
//!   between versions, unlike `rand`'s `StdRng`).

mod atomic;
mod rng;

pub use atomic::{AtomicWriteError, write_atomic, write_atomic_with};
pub use rng::SplitMix64;
