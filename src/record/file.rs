//! Opening the files a replay reads: regular files only, read to a bound.
//!
//! Owns: [`open_regular`] (open without blocking, then check what was opened, after
//! following links), [`read_regular`] (that, and a size cap) and [`read_rest`] (the rest of
//! an open file, never past the size it had when opened). Messages say what the path is and
//! what was expected; the caller names the path.
//! Never: blocks on a FIFO or a device (the open is `O_NONBLOCK`, and a path that is not a
//! regular file is refused before a byte is read), or reads more than it has bounded: a link
//! to `/dev/zero` is refused, not read until the memory runs out.

use std::format;
use std::prelude::rust_2021::*;

use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Opens `path` for reading if it is a regular file; returns it with its size (the one
/// opener of both binaries: [`crate::files::open_regular`]).
pub fn open_regular(path: &Path) -> Result<(File, u64), String> {
    crate::files::open_regular(path).map_err(|e| {
        let m = e.to_string();
        // The caller names the path; this says what it is ("a FIFO, not a regular file").
        m.strip_prefix("cannot read: it is ")
            .map_or(m.clone(), str::to_string)
    })
}

/// The bytes of the regular file `path`, if it has at most `max`.
pub fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, String> {
    let (mut f, len) = open_regular(path)?;
    if len > max {
        return Err(format!("{len} bytes, more than the {max} expected at most"));
    }
    let mut bytes = Vec::new();
    read_rest(&mut f, len, &mut bytes)?;
    Ok(bytes)
}

/// Appends the rest of `f`, which had `len` bytes when it was opened, to `bytes` (which holds
/// what was read of it before). A file that grew since is refused, not read on.
pub fn read_rest(f: &mut File, len: u64, bytes: &mut Vec<u8>) -> Result<(), String> {
    let left = len.saturating_sub(bytes.len() as u64);
    f.by_ref()
        .take(left.saturating_add(1))
        .read_to_end(bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > len {
        return Err(format!(
            "it grew while it was read (it had {len} bytes when opened): is something still \
             writing to it?"
        ));
    }
    Ok(())
}
