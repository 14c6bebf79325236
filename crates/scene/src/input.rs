//! Input guards every reader shares: what a file must be before it is read (a
//! regular file within a size cap, [`check_input_file`]), and reads that never
//! go past the cap ([`read_bytes`], [`read_text`]). Re-exported for users in
//! [`crate::dataset`].

use std::path::Path;

use crate::error::{ErrorKind, Result, SceneError};

/// Largest scenario or map file read, bytes (2 GiB): memory stays proportional
/// to real inputs, and a device or a runaway file is refused before reading.
pub const MAX_FILE_BYTES: u64 = 2 << 30;

/// Largest Argoverse 2 map JSON (`log_map_archive_*.json`) read, bytes
/// (64 MiB). The maps of the motion-forecasting release are local to one
/// scenario, 0.1 to 0.2 MB in the public samples; the whole file is parsed in
/// memory (a few times its size), so a far smaller cap than for scenario files
/// keeps a wrong or runaway file from taking the machine.
pub const MAX_AV2_MAP_BYTES: u64 = 64 << 20;

/// Refuses what is not a regular file of at most [`MAX_FILE_BYTES`] (devices such
/// as `/dev/zero` and links to them, FIFOs, sockets, folders), naming the file.
/// Every file a reader opens goes through this check (scenario files, the
/// pedestrian file beside an INTERACTION track file, every map).
///
/// # Errors
/// Missing, not a regular file, or too large.
pub fn check_input_file(path: &Path) -> Result<()> {
    check_input(path, MAX_FILE_BYTES, "a scenario or map file")
}

/// `text` without a leading UTF-8 byte-order mark (some editors and Windows
/// exports write one; every reader accepts it the same way).
pub(crate) fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Refuses what is not a regular file of at most `cap` bytes, naming the file:
/// a device such as `/dev/zero` (or a link to one), a FIFO, a socket, a folder.
/// Checked by path before opening, since opening a FIFO would wait for a writer.
///
/// # Errors
/// Missing, not a regular file, or larger than `cap`.
pub(crate) fn check_input(path: &Path, cap: u64, what: &str) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, &e))?;
    check_meta(path, &meta, cap, what)
}

fn check_meta(path: &Path, meta: &std::fs::Metadata, cap: u64, what: &str) -> Result<()> {
    if !meta.is_file() {
        use std::os::unix::fs::FileTypeExt;
        let ft = meta.file_type();
        let kind = if ft.is_fifo() {
            "a FIFO"
        } else if ft.is_char_device() || ft.is_block_device() {
            "a device"
        } else if ft.is_socket() {
            "a socket"
        } else if ft.is_dir() {
            "a folder"
        } else {
            "neither file nor folder"
        };
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!("not a regular file ({kind}), refused for {what}")),
        ));
    }
    if meta.len() > cap {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!(
                "{} bytes, more than the limit of {cap} for {what}",
                meta.len()
            )),
        ));
    }
    Ok(())
}

/// Opens `path` for reading after [`check_input`], and checks the opened file
/// again (it may have been replaced in between).
///
/// # Errors
/// As [`check_input`], or the file cannot be opened.
pub(crate) fn open_input(path: &Path, cap: u64, what: &str) -> Result<std::fs::File> {
    check_input(path, cap, what)?;
    let file = std::fs::File::open(path).map_err(|e| SceneError::io(path, &e))?;
    let meta = file.metadata().map_err(|e| SceneError::io(path, &e))?;
    check_meta(path, &meta, cap, what)?;
    Ok(file)
}

/// Reads all of `path`, a regular file of at most `cap` bytes ([`open_input`]);
/// never more than `cap` bytes, even from a file that grows while read.
///
/// # Errors
/// As [`open_input`], a read error, or a file that grew past `cap`.
pub(crate) fn read_bytes(path: &Path, cap: u64, what: &str) -> Result<Vec<u8>> {
    use std::io::Read as _;
    let file = open_input(path, cap, what)?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut bytes = Vec::with_capacity(usize::try_from(len.min(cap)).unwrap_or(0));
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| SceneError::io(path, &e))?;
    if bytes.len() as u64 > cap {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!(
                "grew past the limit of {cap} bytes for {what} while being read"
            )),
        ));
    }
    Ok(bytes)
}

/// Reads `path` (a regular file of at most `cap` bytes) as UTF-8 text without
/// its byte-order mark, if any.
///
/// # Errors
/// As [`read_bytes`], or the file is not UTF-8 (naming the file).
pub(crate) fn read_text_at_most(path: &Path, cap: u64, what: &str) -> Result<String> {
    let bytes = read_bytes(path, cap, what)?;
    let mut text = String::from_utf8(bytes).map_err(|e| {
        SceneError::in_file(
            path,
            ErrorKind::Io(format!("stream did not contain valid UTF-8: {e}")),
        )
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// Reads `path` as UTF-8 text without its byte-order mark, if any: a regular
/// file of at most [`MAX_FILE_BYTES`].
///
/// # Errors
/// As [`read_text_at_most`].
pub(crate) fn read_text(path: &Path) -> Result<String> {
    read_text_at_most(path, MAX_FILE_BYTES, "an input file")
}
