//! The run's line files (`--transcript`, `--telemetry`), kept across runs and bounded in size.
//!
//! Owns: [`LineFile`], one output file written a whole line at a time, and its rotation
//! policy ([`Policy`], from `telemetry.max_file_mb` and `telemetry.keep_files`), logrotate's
//! numbered scheme: the current file is always `FILE`; `FILE` → `FILE.1` → … →
//! `FILE.<keep>`, newest first. A start rotates an earlier `FILE` that has anything in it
//! (so every run begins its own `FILE` and no run's file is truncated); a line that would
//! take `FILE` past the size cap rotates it first (a file is never cut inside a line). The
//! file that would become `FILE.<keep + 1>` is deleted, and every rotation returns the line
//! saying what was kept and what was deleted (with its size), for stderr.
//! Only a regular file (or a path that does not exist yet) is rotated: a device, a FIFO or a
//! symlink (`/dev/stdout`, `/dev/full`) is written as it is, appended to, never renamed.
//! Never: runs on the loop thread (the logger thread writes these; start-up before the loop),
//! or truncates a file that holds a run's lines.
use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// When a file is rotated and how many rotated files are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Policy {
    /// The cap of `FILE`'s size in bytes (a line that would pass it goes to a new `FILE`).
    pub max_bytes: u64,
    /// Rotated files kept: `FILE.1` ..= `FILE.<keep>` (at least 1).
    pub keep: u16,
}

/// What the rotations of a file have deleted so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dropped {
    pub files: u32,
    pub bytes: u64,
}

/// One output file, written line by line (see the module doc).
pub struct LineFile {
    what: &'static str,
    path: PathBuf,
    w: BufWriter<File>,
    /// Bytes in the current `FILE` (buffered ones included).
    bytes: u64,
    /// `None`: not a regular file, never rotated.
    policy: Option<Policy>,
    pub dropped: Dropped,
}

impl LineFile {
    /// Opens `path` for a new run: an earlier regular `path` with anything in it is rotated
    /// first. Returns the file and the rotation's line, if there was one. `what` names the
    /// file in messages (`transcript`, `telemetry`).
    pub fn open(
        path: &Path,
        what: &'static str,
        policy: Policy,
    ) -> Result<(LineFile, Option<String>), String> {
        let cannot = |e: io::Error| format!("{what} {}: cannot create: {e}", path.display());
        let kind = match fs::symlink_metadata(path) {
            Ok(m) => Some(m),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(cannot(e)),
        };
        let regular = kind.as_ref().is_none_or(|m| m.file_type().is_file());
        let earlier = kind
            .as_ref()
            .filter(|m| m.file_type().is_file() && m.len() > 0);
        let mut f = LineFile {
            what,
            path: path.to_path_buf(),
            w: BufWriter::new(open_append(path).map_err(cannot)?),
            bytes: 0,
            policy: regular.then_some(Policy {
                keep: policy.keep.max(1),
                ..policy
            }),
            dropped: Dropped::default(),
        };
        let note = match earlier {
            Some(_) => Some(
                f.rotate()
                    .map_err(|e| format!("{what} {}: cannot rotate: {e}", path.display()))?,
            ),
            None => None,
        };
        Ok((f, note))
    }

    pub fn what(&self) -> &'static str {
        self.what
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `line` and a line end, rotating first if it would take the file past the cap;
    /// returns the rotation's line, if there was one.
    pub fn write_line(&mut self, line: &[u8]) -> io::Result<Option<String>> {
        let len = line.len() as u64 + 1;
        let note = match self.policy {
            Some(p) if self.bytes > 0 && self.bytes + len > p.max_bytes => Some(self.rotate()?),
            _ => None,
        };
        self.w.write_all(line)?;
        self.w.write_all(b"\n")?;
        self.bytes += len;
        Ok(note)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }

    /// `FILE.<keep>` deleted, each `FILE.<k>` renamed `FILE.<k + 1>`, `FILE` renamed `FILE.1`,
    /// a new `FILE`; the line that says so.
    fn rotate(&mut self) -> io::Result<String> {
        let Some(p) = self.policy else {
            return Ok(String::new());
        };
        self.w.flush()?;
        let size = self.bytes.max(fs::metadata(&self.path)?.len());
        let oldest = numbered(&self.path, p.keep);
        let deleted = match fs::symlink_metadata(&oldest) {
            Ok(m) => {
                fs::remove_file(&oldest)?;
                self.dropped.files += 1;
                self.dropped.bytes += m.len();
                Some(m.len())
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(e),
        };
        for k in (1..p.keep).rev() {
            match fs::rename(numbered(&self.path, k), numbered(&self.path, k + 1)) {
                Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
        }
        fs::rename(&self.path, numbered(&self.path, 1))?;
        self.w = BufWriter::new(open_append(&self.path)?);
        self.bytes = 0;
        let mut note = format!(
            "{} {}: kept the earlier {size} bytes as {} (the newest of {} kept, telemetry.keep_files)",
            self.what,
            self.path.display(),
            numbered(&self.path, 1).display(),
            p.keep
        );
        if let Some(n) = deleted {
            note.push_str(&format!(
                "; deleted the oldest, {} ({n} bytes; {} file(s), {} bytes deleted by this run)",
                oldest.display(),
                self.dropped.files,
                self.dropped.bytes
            ));
        }
        Ok(note)
    }
}

/// `FILE.<k>`.
pub fn numbered(path: &Path, k: u16) -> PathBuf {
    let mut s = OsString::from(path.as_os_str());
    s.push(format!(".{k}"));
    PathBuf::from(s)
}

fn open_append(path: &Path) -> io::Result<File> {
    OpenOptions::new().append(true).create(true).open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(p: &Path) -> String {
        fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    #[test]
    fn a_new_run_keeps_the_earlier_runs_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("transcript.txt");
        let policy = Policy {
            max_bytes: 1 << 20,
            keep: 3,
        };
        for run in ["first", "second", "third"] {
            let (mut f, _) = LineFile::open(&path, "transcript", policy).unwrap();
            f.write_line(format!("ER {run}").as_bytes()).unwrap();
            f.flush().unwrap();
        }
        assert_eq!(read(&path), "ER third\n");
        assert_eq!(read(&numbered(&path, 1)), "ER second\n");
        assert_eq!(read(&numbered(&path, 2)), "ER first\n");
        // An empty FILE (a run that wrote nothing) is not rotated: nothing to keep.
        let (f, note) = LineFile::open(&dir.path().join("new.txt"), "transcript", policy).unwrap();
        assert_eq!((note, f.dropped), (None, Dropped::default()));
    }

    #[test]
    fn at_the_cap_the_newest_lines_are_kept_and_what_is_deleted_is_said() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("telemetry.jsonl");
        // Lines of 10 bytes (9 + LF), 3 to a file; FILE plus 2 rotated files kept.
        let policy = Policy {
            max_bytes: 30,
            keep: 2,
        };
        let (mut f, note) = LineFile::open(&path, "telemetry", policy).unwrap();
        assert_eq!(note, None);
        let mut notes = Vec::new();
        for i in 0..11 {
            if let Some(n) = f.write_line(format!("line {i:04}").as_bytes()).unwrap() {
                notes.push(n);
            }
        }
        f.flush().unwrap();
        // Lines 0..3 went to the file deleted at the third rotation; 3..6 were FILE.2 then.
        assert_eq!(read(&path), "line 0009\nline 0010\n");
        assert_eq!(
            read(&numbered(&path, 1)),
            "line 0006\nline 0007\nline 0008\n"
        );
        assert_eq!(
            read(&numbered(&path, 2)),
            "line 0003\nline 0004\nline 0005\n"
        );
        assert!(!numbered(&path, 3).exists());
        assert_eq!(
            f.dropped,
            Dropped {
                files: 1,
                bytes: 30
            }
        );
        assert_eq!(notes.len(), 3, "{notes:#?}");
        assert!(!notes[1].contains("deleted"), "{}", notes[1]);
        let gone = numbered(&path, 2);
        assert!(
            notes[2].contains(&format!(
                "deleted the oldest, {} (30 bytes; 1 file(s), 30 bytes deleted by this run)",
                gone.display()
            )),
            "{}",
            notes[2]
        );
    }

    #[test]
    fn a_device_is_written_as_it_is_and_never_renamed() {
        let (mut f, note) = LineFile::open(
            Path::new("/dev/null"),
            "transcript",
            Policy {
                max_bytes: 1,
                keep: 1,
            },
        )
        .unwrap();
        assert_eq!(note, None);
        for _ in 0..3 {
            assert_eq!(f.write_line(b"ER").unwrap(), None);
        }
        assert!(Path::new("/dev/null").exists());
    }
}
