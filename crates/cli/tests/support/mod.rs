//! What the CLI test binaries share: running the binary in a folder.

#![allow(dead_code)] // each test binary uses a part

use std::path::Path;
use std::process::{Command, Output};

/// Runs `frenetshift args` in `dir`.
pub fn frenetshift(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_frenetshift"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run frenetshift")
}

/// A run's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
