//! Atomic file writes: a temporary file in the target's folder, fsync of the file,
//! rename over the target, fsync of the folder; on any error the temporary file is
//! removed and the old content stays intact.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an atomic write failed: what was being done, to which file.
#[derive(Debug)]
pub struct AtomicWriteError {
    /// The step that failed (`creating`, `writing`, `syncing`, `renaming`, ...).
    pub action: &'static str,
    /// The file the step worked on.
    pub path: PathBuf,
    /// The operating system's error.
    pub source: std::io::Error,
}

impl std::fmt::Display for AtomicWriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}: {}",
            self.action,
            self.path.display(),
            self.source
        )
    }
}

/// The message already ends with the operating system's error, so it is not
/// also returned as a source (error chains would print it twice).
impl std::error::Error for AtomicWriteError {}

impl From<AtomicWriteError> for std::io::Error {
    fn from(e: AtomicWriteError) -> Self {
        std::io::Error::new(e.source.kind(), e.to_string())
    }
}

/// Distinguishes temporary files of concurrent writes in one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically (see [`write_atomic_with`]).
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("result.json");
/// common::write_atomic(&path, b"{}")?;
/// assert_eq!(std::fs::read(&path)?, b"{}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// The temporary file cannot be created, written, synced or renamed; the error
/// names the step and the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), AtomicWriteError> {
    write_atomic_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(bytes)
    })
}

/// Writes `bytes` to `path` through a temporary file renamed over it, like
/// [`write_atomic`] but without syncing: a reader, or a run interrupted at any
/// point, never sees a half-written file, but after a power loss the file may
/// be missing or empty. For outputs that are regenerated, not restored (the
/// files of a generated dataset, whose report is written last with
/// [`write_atomic`]), where two syncs per file cost more than making them.
///
/// # Errors
/// As [`write_atomic`], without the syncing step.
pub fn write_atomic_unsynced(path: &Path, bytes: &[u8]) -> Result<(), AtomicWriteError> {
    replace_with(path, false, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(bytes)
    })
}

/// Lets `write` produce the file at a temporary path in the same folder (the
/// temporary name keeps `path`'s extension, for encoders that choose a format by
/// it), then syncs it, renames it over `path` and syncs the folder. Readers never
/// see a half-written file; an interrupted or failed write leaves the old content
/// and no temporary file.
///
/// # Errors
/// The target exists and is not a regular file (a link, a device, a folder),
/// `write` fails, or a file-system step does; the error names the step and the file.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<(), AtomicWriteError> {
    replace_with(path, true, write)
}

/// The temporary file, its rename over `path`, and with `durable` the syncs.
fn replace_with(
    path: &Path,
    durable: bool,
    write: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<(), AtomicWriteError> {
    let fail = |action, path: &Path, source| AtomicWriteError {
        action,
        path: path.to_path_buf(),
        source,
    };
    let name = path.file_name().ok_or_else(|| {
        fail(
            "writing",
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file path"),
        )
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // A result only ever replaces a regular file: never a link, a device or a folder.
    if let Ok(meta) = std::fs::symlink_metadata(path)
        && !meta.file_type().is_file()
    {
        return Err(fail(
            "refusing to replace a non-regular file",
            path,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the target is a link, a device or a folder",
            ),
        ));
    }
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = dir.join(format!(
        ".{}.{}-{n}.tmp{ext}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        // Errors name the target: the temporary file is an implementation detail.
        write(&tmp).map_err(|e| fail("writing", path, e))?;
        if durable {
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| fail("syncing", path, e))?;
        }
        std::fs::rename(&tmp, path).map_err(|e| fail("renaming into place", path, e))?;
        // The rename is durable once the folder entry is: best effort, since some
        // file systems cannot open a folder for syncing.
        if durable && let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .expect("read_dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_content_and_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("a.json");
        write_atomic(&path, b"old").expect("first write");
        write_atomic(&path, b"new").expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"new");
        assert_eq!(entries(dir.path()), vec!["a.json".to_string()]);
        write_atomic_unsynced(&path, b"newer").expect("unsynced write");
        assert_eq!(std::fs::read(&path).expect("read"), b"newer");
        assert_eq!(entries(dir.path()), vec!["a.json".to_string()]);
        let folder = dir.path().join("sub");
        std::fs::create_dir(&folder).expect("mkdir");
        let err = write_atomic_unsynced(&folder, b"x").expect_err("a folder is not replaced");
        assert!(err.to_string().contains("non-regular"), "{err}");
    }

    #[test]
    fn a_failed_write_keeps_the_old_content_and_cleans_up() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("a.png");
        write_atomic(&path, b"old").expect("first write");
        let err = write_atomic_with(&path, |tmp| {
            assert!(tmp.to_string_lossy().ends_with(".png"), "{}", tmp.display());
            std::fs::write(tmp, b"half")?;
            Err(std::io::Error::other("encoder failed"))
        })
        .expect_err("must fail");
        assert_eq!(err.action, "writing");
        assert!(err.to_string().contains("encoder failed"), "{err}");
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        assert_eq!(entries(dir.path()), vec!["a.png".to_string()]);
    }

    #[test]
    fn a_rename_onto_a_folder_fails_cleanly() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("occupied");
        std::fs::create_dir(&target).expect("mkdir");
        std::fs::write(target.join("keep"), b"x").expect("write");
        let err = write_atomic(&target, b"data").expect_err("must fail");
        assert_eq!(err.action, "refusing to replace a non-regular file");
        assert_eq!(entries(dir.path()), vec!["occupied".to_string()]);
        assert_eq!(entries(&target), vec!["keep".to_string()]);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_is_never_replaced() {
        let dir = tempfile::tempdir().expect("tempdir");
        let real = dir.path().join("real.txt");
        std::fs::write(&real, b"keep").expect("write");
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink(&real, &link).expect("symlink");
        let err = write_atomic(&link, b"new").expect_err("must refuse");
        assert!(err.to_string().contains("link.txt"), "{err}");
        assert_eq!(std::fs::read(&real).expect("read"), b"keep");
        assert!(
            std::fs::symlink_metadata(&link)
                .expect("meta")
                .file_type()
                .is_symlink()
        );
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("no/such/dir/a.txt");
        let err = write_atomic(&path, b"x").expect_err("must fail");
        // The message names the target, not the temporary file, and says the
        // operating system's reason once, also in an error chain.
        assert!(
            err.to_string()
                .starts_with(&format!("writing {}: ", path.display())),
            "{err}"
        );
        let chain = format!("{:#}", anyhow::Error::new(err));
        assert_eq!(chain.matches("(os error").count(), 1, "{chain}");
    }
}
