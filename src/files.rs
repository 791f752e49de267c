//! Reading a file a user named (a config, the fault latch, a frame, a data set): regular files
//! only, and no more than a limit set per kind of file.
//!
//! Owns: [`read`] and [`read_text`] with their [`Limit`]s, and the one-line reason a file is
//! refused ([`ReadError`], "cannot read: it is a FIFO, not a regular file"; the caller puts
//! the key or flag and the path in front of it).
//! Never: blocks on a FIFO or a terminal, or reads a device, a directory or an endless file:
//! the file is opened without blocking (`O_NONBLOCK`, `O_NOCTTY`), its type is checked on
//! the open descriptor (no window between the check and the read), and at most the limit
//! plus one byte is read, whatever its size says.
//!
//! The limits (README, "Files"): a config file (servo's, the rig's, collect's, a camera
//! file) 1 MiB, the fault latch 4 KiB, a training data set 256 MiB; a raw frame is read with
//! its exact size as the limit.
use std::prelude::rust_2021::*;

use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// The most a kind of file may hold, and what it is called in a refusal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limit {
    pub bytes: u64,
    /// "a config file", "the fault latch", …
    pub what: &'static str,
}

/// A TOML configuration: ours are a few kB; 1 MiB leaves room for long comments.
pub const CONFIG: Limit = Limit {
    bytes: 1 << 20,
    what: "a config file",
};

/// The fault latch holds one line (`running: …`, `fault: …`, `jog: …`).
pub const LATCH: Limit = Limit {
    bytes: 4 << 10,
    what: "the fault latch",
};

/// A collected data set (CSV): the shipped one is 100 kB; 256 MiB is a million rows and more.
pub const DATASET: Limit = Limit {
    bytes: 256 << 20,
    what: "a data set",
};

/// Why a file was not read.
#[derive(Debug)]
pub enum ReadError {
    /// It could not be opened (absent, no permission, …).
    Open(io::Error),
    /// It is not a regular file: what it is ("a FIFO", "a directory", …).
    NotRegular(&'static str),
    /// It holds more than the limit (`len`: its size, or at least how much was there).
    TooLarge { len: u64, limit: Limit },
    /// Reading it failed.
    Read(io::Error),
    /// `read_text`: it is not UTF-8.
    NotUtf8,
}

impl ReadError {
    /// The file does not exist (a clear fault latch, for one).
    pub fn is_not_found(&self) -> bool {
        matches!(self, ReadError::Open(e) if e.kind() == io::ErrorKind::NotFound)
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::Open(e) | ReadError::Read(e) => write!(f, "cannot read: {e}"),
            ReadError::NotRegular(kind) => {
                write!(f, "cannot read: it is {kind}, not a regular file")
            }
            ReadError::TooLarge { len, limit } => write!(
                f,
                "cannot read: it is {len} bytes, more than the {} {} may hold",
                Size(limit.bytes),
                limit.what
            ),
            ReadError::NotUtf8 => f.write_str("cannot read: it is not UTF-8 text"),
        }
    }
}

/// A limit as a person says it: `1 MiB`, `4 KiB`, else bytes.
struct Size(u64);

impl fmt::Display for Size {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.0;
        if n >= 1 << 20 && n % (1 << 20) == 0 {
            write!(f, "{} MiB", n >> 20)
        } else if n >= 1 << 10 && n % (1 << 10) == 0 {
            write!(f, "{} KiB", n >> 10)
        } else {
            write!(f, "{n} bytes")
        }
    }
}

fn kind(t: fs::FileType) -> Option<&'static str> {
    Some(if t.is_file() {
        return None;
    } else if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    })
}

/// The bytes of the regular file at `path`, at most `limit.bytes` of them.
pub fn read(path: &Path, limit: Limit) -> Result<Vec<u8>, ReadError> {
    let (file, len) = open_regular(path)?;
    if len > limit.bytes {
        return Err(ReadError::TooLarge { len, limit });
    }
    // The size said it fits; one byte more than the limit tells a file that grew (or a
    // /proc-style file whose size says 0) that it does not.
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit.bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadError::Read)?;
    if bytes.len() as u64 > limit.bytes {
        return Err(ReadError::TooLarge {
            len: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// [`read`], as UTF-8 text.
pub fn read_text(path: &Path, limit: Limit) -> Result<String, ReadError> {
    String::from_utf8(read(path, limit)?).map_err(|_| ReadError::NotUtf8)
}

/// Opens `path` for reading without blocking (a FIFO, a terminal) and checks that what was
/// opened is a regular file; returns it with its size (for readers that bound their reads
/// themselves, e.g. the recording reader).
pub fn open_regular(path: &Path) -> Result<(File, u64), ReadError> {
    let file = open(path)?;
    let meta = file.metadata().map_err(ReadError::Read)?;
    if let Some(k) = kind(meta.file_type()) {
        return Err(ReadError::NotRegular(k));
    }
    Ok((file, meta.len()))
}

/// Opens for reading without blocking: a FIFO with no writer, a terminal or a device opens at
/// once (and is then refused by its type).
fn open(path: &Path) -> Result<File, ReadError> {
    let flags = nix::libc::O_NONBLOCK | nix::libc::O_NOCTTY;
    OpenOptions::new()
        .read(true)
        .custom_flags(flags)
        .open(path)
        .map_err(|e| {
            // A socket cannot be opened at all: say what it is rather than ENXIO.
            match fs::metadata(path).ok().and_then(|m| kind(m.file_type())) {
                Some(k) => ReadError::NotRegular(k),
                None => ReadError::Open(e),
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(path: &Path, limit: Limit) -> String {
        read(path, limit).unwrap_err().to_string()
    }

    #[test]
    fn only_regular_files_within_their_limit_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let ok = dir.path().join("ok.toml");
        std::fs::write(&ok, "a = 1\n").unwrap();
        assert_eq!(read_text(&ok, CONFIG).unwrap(), "a = 1\n");

        let fifo = dir.path().join("fifo");
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
        // No writer: opening it for reading would block without O_NONBLOCK.
        assert_eq!(
            refusal(&fifo, CONFIG),
            "cannot read: it is a FIFO, not a regular file"
        );
        assert_eq!(
            refusal(Path::new("/dev/zero"), CONFIG),
            "cannot read: it is a character device, not a regular file"
        );
        assert_eq!(
            refusal(dir.path(), CONFIG),
            "cannot read: it is a directory, not a regular file"
        );
        let sock = dir.path().join("sock");
        let _listener = std::os::unix::net::UnixListener::bind(&sock).unwrap();
        assert_eq!(
            refusal(&sock, CONFIG),
            "cannot read: it is a socket, not a regular file"
        );

        let big = dir.path().join("big");
        std::fs::write(&big, vec![b'#'; (4 << 10) + 1]).unwrap();
        assert_eq!(
            refusal(&big, LATCH),
            "cannot read: it is 4097 bytes, more than the 4 KiB the fault latch may hold"
        );
        let exact = Limit {
            bytes: 4097,
            what: "a frame",
        };
        assert_eq!(read(&big, exact).unwrap().len(), 4097);

        let absent = dir.path().join("absent");
        assert!(read(&absent, CONFIG).unwrap_err().is_not_found());
        std::fs::write(&ok, [0xff, 0xfe]).unwrap();
        assert_eq!(
            read_text(&ok, CONFIG).unwrap_err().to_string(),
            "cannot read: it is not UTF-8 text"
        );
    }
}
