//! The small pieces every frenetshift crate shares (one dependency, `sha2`):
//!
//! * [`write_atomic`] / [`write_atomic_with`]: the one way this project writes a
//!   result file, so an interrupted run never leaves a half-written file;
//! * [`fnv1a64`]: the one stable fingerprint;
//! * [`sha256_hex`] / [`hash_file`]: the one content hash (what pins a step's
//!   inputs and outputs, and makes cache file names injective);
//! * [`SplitMix64`]: the one seeded generator (its output sequence never changes
//!   between versions, unlike `rand`'s `StdRng`).

/// FNV-1a, 64 bits: the project's stable fingerprint of bytes (cache keys,
/// benchmark identities). Not cryptographic.
///
/// ```
/// assert_eq!(common::fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
/// assert_eq!(common::fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
/// ```
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

mod atomic;
mod hash;
mod rng;

pub use atomic::{AtomicWriteError, write_atomic, write_atomic_unsynced, write_atomic_with};
pub use hash::{FileHash, hash_file, sha256_hex};
pub use rng::SplitMix64;

/// The package folder of a running test: the `CARGO_MANIFEST_DIR` that cargo
/// sets when it runs the test, else `compiled` (pass
/// `env!("CARGO_MANIFEST_DIR")`). The runtime value is right even when the test
/// binary was built from a clone at another path and reused from a shared
/// target folder, where the compile-time one points at that other clone.
pub fn manifest_dir(compiled: &str) -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR").map_or_else(
        || std::path::PathBuf::from(compiled),
        std::path::PathBuf::from,
    )
}
