//! The fault latch (DESIGN.md §4, invariant 8): a small state file that keeps a run that
//! faulted, or was killed (the systemd watchdog, a power cut of the PC), or an arm moved by
//! hand with `servo-tools arm jog`, from being followed by an unattended start into motion.
//!
//! Owns: the latch file's life and its format — [`Latch::check`] before anything is opened
//! (set → the start is refused), [`Latch::arm`] just before the first byte goes to the arm
//! (`running: …`), [`Latch::finish`] at the end (a clean end removes it, a fault writes its
//! reason into it: `fault: …`), [`Latch::jogged`] before a jog's first move (`jog: …`), and
//! [`Latch::clear`] for `servo --clear-fault`, which removes only a file that holds one of
//! those lines. Every write is atomic (temporary file + rename + fsync of the directory), so
//! a crash leaves the old content or the new one. The file is read as a regular file of at
//! most 4 KiB ([`crate::files::LATCH`]): a FIFO, a device or a directory is refused, never
//! waited on.
//! Never: removes a latch on its own (only `--clear-fault` or a clean end of the run that set
//! it do), removes a file that is not a latch, or lets a start through when the latch cannot
//! be read.
//!
//! A library module (std) because both binaries write it: `servo` and `servo-tools arm jog`.
use std::prelude::rust_2021::*;

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use crate::files;

/// How each line this module writes begins: a file whose one line does not is not a latch.
const KINDS: [&str; 3] = ["running: pid ", "fault: reason ", "jog: "];

/// Whether `text` (the file's content) is what a latch holds: one line this module writes.
fn is_latch_text(text: &str) -> bool {
    let line = text.strip_suffix('\n').unwrap_or(text);
    !line.contains(['\n', '\r']) && KINDS.iter().any(|k| line.starts_with(k))
}

/// The latch file at `path`.
pub struct Latch {
    path: PathBuf,
}

/// The time now as a person reads it in a log: UTC, to the second (`Tue, 22 Dec 2026
/// 12:43:22 GMT`, HTTP's date format).
fn now_utc() -> String {
    httpdate::fmt_http_date(SystemTime::now())
}

impl Latch {
    pub fn new(path: &Path) -> Latch {
        Latch {
            path: path.to_path_buf(),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `Ok(None)` when the latch is clear (no file), `Ok(Some(content))` when it is set. A
    /// file that cannot be read, or that holds something else than a latch's line, is an
    /// error naming the path.
    pub fn read(&self) -> Result<Option<String>, String> {
        let text = match files::read_text(&self.path, files::LATCH) {
            Ok(text) => text,
            Err(e) if e.is_not_found() => return Ok(None),
            Err(e) => return Err(format!("safety.fault_latch {}: {e}", self.path.display())),
        };
        if !is_latch_text(&text) {
            return Err(format!(
                "safety.fault_latch {}: is not a fault latch (a latch holds one line beginning \
                 `running:`, `fault:` or `jog:`; this file begins {:?}): is the key pointing \
                 at the wrong file?",
                self.path.display(),
                text.chars().take(40).collect::<String>()
            ));
        }
        Ok(Some(text.trim().to_string()))
    }

    /// Refuses the start while the latch is set (the message says what it holds and how to
    /// clear it), or when it cannot be read.
    pub fn check(&self) -> Result<(), String> {
        let held = self
            .read()
            .map_err(|e| format!("{e} (refusing to start: the last run's end is unknown)"))?;
        match held {
            None => Ok(()),
            Some(what) => Err(format!(
                "fault latch {} is set ({what}): the last run ended in a fault or was killed, \
                 or the arm was jogged by hand, so the arm may not be where the firmware would \
                 assume; check the arm and its pose, then run `servo --config FILE --clear-fault`",
                self.path.display()
            )),
        }
    }

    /// Sets the latch before the first byte goes to the arm: if this run is killed, it stays.
    pub fn arm(&self) -> Result<(), String> {
        self.write(&format!(
            "running: pid {} started {}",
            std::process::id(),
            now_utc()
        ))
    }

    /// The run ended: `fault` = its fault reason word (the latch keeps it), `None` = a clean
    /// end (the latch is removed).
    pub fn finish(&self, fault: Option<&str>) -> Result<(), String> {
        match fault {
            Some(reason) => self.write(&format!(
                "fault: reason {reason} at {} (pid {})",
                now_utc(),
                std::process::id()
            )),
            None => self.remove(),
        }
    }

    /// `servo-tools arm jog`, before its first move: the arm will not be at
    /// `control.start_pose_deg`, where the next run dead-reckons from. Sets the latch, or
    /// leaves a set one as it is (it already stops the start, and keeps its reason); returns
    /// what a set one held.
    pub fn jogged(&self) -> Result<Option<String>, String> {
        if let Some(held) = self.read()? {
            return Ok(Some(held));
        }
        self.write(&format!(
            "jog: the arm was moved by hand (servo-tools arm jog, pid {}, from {}): check its \
             pose",
            std::process::id(),
            now_utc()
        ))?;
        Ok(None)
    }

    /// `servo --clear-fault`: removes the latch; returns what it held (None: it was clear).
    /// A file that is not a latch is left as it is (an error).
    pub fn clear(&self) -> Result<Option<String>, String> {
        let held = self.read()?;
        if held.is_some() {
            self.remove()?;
        }
        Ok(held)
    }

    fn remove(&self) -> Result<(), String> {
        match fs::remove_file(&self.path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(format!(
                "safety.fault_latch {}: cannot remove: {e}",
                self.path.display()
            )),
        }
    }

    /// A missing directory is made (mode 0750 less the umask: the servo user and its group
    /// read it); one that cannot be made is an error that says what to run. The unit's
    /// StateDirectory=servo makes /var/lib/servo, but only when the service first starts:
    /// the workbench runs (`arm jog`, `--step`) come before that.
    fn make_directory(&self, dir: &Path) -> Result<(), String> {
        use std::os::unix::fs::DirBuilderExt;
        if dir.is_dir() {
            return Ok(());
        }
        fs::DirBuilder::new()
            .recursive(true)
            .mode(0o750)
            .create(dir)
            .map_err(|e| {
                format!(
                    "safety.fault_latch {}: its directory {} does not exist and cannot be made \
                     ({e}): make it for the user servo runs as, e.g. `sudo install -d -o servo \
                     -g servo {}` (the unit's StateDirectory=servo makes /var/lib/servo when \
                     the service first starts)",
                    self.path.display(),
                    dir.display(),
                    dir.display()
                )
            })
    }

    fn write(&self, line: &str) -> Result<(), String> {
        let err = |what: &str, e: io::Error| {
            format!("safety.fault_latch {}: {what}: {e}", self.path.display())
        };
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        self.make_directory(&dir)?;
        let tmp = self.path.with_extension("tmp");
        let mut f = File::create(&tmp).map_err(|e| err("cannot create", e))?;
        f.write_all(line.as_bytes())
            .and_then(|()| f.write_all(b"\n"))
            .and_then(|()| f.sync_all())
            .map_err(|e| err("cannot write", e))?;
        fs::rename(&tmp, &self.path).map_err(|e| err("cannot rename into place", e))?;
        // The rename is durable once the directory is synced.
        File::open(&dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| err("cannot sync its directory", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The line holds a UTC date-time (`Tue, 22 Dec 2026 12:43:22 GMT`) of about now, no Unix
    /// time.
    fn assert_utc_date_time(line: &str) {
        let end = line.find(" GMT").map(|i| i + 4).expect("a GMT time");
        let date = &line[end.saturating_sub(29)..end];
        let at = httpdate::parse_http_date(date)
            .map_err(|e| format!("{date:?}: {e}"))
            .unwrap();
        let age = SystemTime::now()
            .duration_since(at)
            .expect("not in the future");
        assert!(age.as_secs() < 3600 && !line.contains("unix"), "{line}");
    }

    #[test]
    fn a_latch_is_set_by_arm_kept_by_a_fault_and_removed_by_a_clean_end_or_clear() {
        let dir = std::env::temp_dir().join(format!("servo-latch-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let l = Latch::new(&dir.join("latch"));
        assert_eq!(l.read(), Ok(None));
        assert_eq!(l.check(), Ok(()));
        l.arm().unwrap();
        let running = l.read().unwrap().unwrap();
        assert!(running.starts_with("running: pid"), "{running}");
        assert_utc_date_time(&running);
        assert!(l.check().unwrap_err().contains("--clear-fault"));
        l.finish(Some("reply_timeout")).unwrap();
        assert!(l
            .read()
            .unwrap()
            .unwrap()
            .starts_with("fault: reason reply_timeout"));
        let held = l.clear().unwrap().unwrap();
        assert!(held.starts_with("fault: reason reply_timeout"), "{held}");
        assert_utc_date_time(&held);
        assert_eq!(l.read(), Ok(None));
        l.arm().unwrap();
        l.finish(None).unwrap();
        assert_eq!(l.read(), Ok(None));
        assert_eq!(l.clear(), Ok(None));
        fs::remove_dir_all(&dir).unwrap();
    }

    /// The walkthrough's first jog or `--step` comes before the service first ran (whose
    /// StateDirectory makes /var/lib/servo): a missing directory is made; one that cannot
    /// be says what to run.
    #[test]
    fn a_missing_directory_is_made_or_named_with_the_fix() {
        let dir = tempfile::tempdir().unwrap();
        let l = Latch::new(&dir.path().join("var/lib/servo/fault-latch"));
        l.arm().unwrap();
        assert!(l.read().unwrap().is_some());
        // Under a regular file no directory can be made.
        let file = dir.path().join("file");
        fs::write(&file, "x").unwrap();
        let l = Latch::new(&file.join("servo/fault-latch"));
        let e = l.arm().unwrap_err();
        assert!(
            e.contains("does not exist and cannot be made")
                && e.contains(&format!(
                    "sudo install -d -o servo -g servo {}",
                    file.join("servo").display()
                )),
            "{e}"
        );
    }

    #[test]
    fn a_jog_sets_the_latch_or_keeps_the_one_that_is_set() {
        let dir = tempfile::tempdir().unwrap();
        let l = Latch::new(&dir.path().join("latch"));
        assert_eq!(l.jogged(), Ok(None));
        let held = l.read().unwrap().unwrap();
        assert!(held.starts_with("jog: the arm was moved by hand"), "{held}");
        assert_utc_date_time(&held);
        assert!(l.check().unwrap_err().contains("jogged by hand"));
        // A fault's reason is not overwritten by a later jog.
        l.finish(Some("reply_timeout")).unwrap();
        let kept = l.jogged().unwrap().unwrap();
        assert!(kept.starts_with("fault: reason reply_timeout"), "{kept}");
        assert_eq!(l.read().unwrap().unwrap(), kept);
        assert!(l.clear().unwrap().is_some());
        assert_eq!(l.read(), Ok(None));
    }

    #[test]
    fn a_file_that_is_not_a_latch_is_never_removed_nor_taken_as_clear() {
        let dir = tempfile::tempdir().unwrap();
        let notes = dir.path().join("notes.txt");
        for text in [
            "my lab notes\n",
            "",
            "fault: reason x at unix time 1 (pid 2)\nmore\n",
            "faulty: x\n",
        ] {
            fs::write(&notes, text).unwrap();
            let l = Latch::new(&notes);
            let e = l.clear().unwrap_err();
            assert!(
                e.contains("is not a fault latch") && e.contains("notes.txt"),
                "{e}"
            );
            assert!(l.check().unwrap_err().contains("is not a fault latch"));
            assert_eq!(fs::read_to_string(&notes).unwrap(), text, "left as it was");
        }
        // Not a regular file: refused without waiting (a FIFO has no writer) or removing.
        let fifo = dir.path().join("fifo");
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
        for path in [fifo.as_path(), dir.path(), Path::new("/dev/null")] {
            let l = Latch::new(path);
            let e = l.clear().unwrap_err();
            assert!(e.contains("not a regular file"), "{e}");
            assert!(l.check().unwrap_err().contains("refusing to start"));
            assert!(path.exists(), "{} left", path.display());
        }
    }
}
