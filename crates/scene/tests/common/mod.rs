//! Shared by the scene test crates: where the real sample data lives.

use std::path::PathBuf;

/// `../shared/data/<sub>` (a folder or a file), or `None` with a SKIP message
/// when it is absent (a user's fresh clone; CI has it).
pub fn shared_data(sub: &str) -> Option<PathBuf> {
    let path = common::manifest_dir(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(sub);
    if path.exists() {
        Some(path)
    } else {
        eprintln!(
            "SKIP: {} not found (real sample data is outside the repository)",
            path.display()
        );
        None
    }
}
