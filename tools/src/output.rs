//! All-or-nothing output files: staged under temporary names, renamed into place at the end.
//!
//! Owns: the temporary naming (`.NAME.partial-PID.EXT` beside the final file, so the rename
//! stays on one file system and keeps the extension that encoders look at), the rename step,
//! and the clean-up of staged files when a run fails before committing.
//! Never: leaves a partial file under a final name; never writes outside the given paths.

use std::io;
use std::path::{Path, PathBuf};

/// Files written under temporary names, moved to their final names by [`Staged::commit`].
/// Dropping without committing removes the temporary files.
#[derive(Debug, Default)]
pub struct Staged {
    files: Vec<(PathBuf, PathBuf)>,
}

/// The temporary name used for `final_path`.
pub fn temporary_name(final_path: &Path) -> PathBuf {
    let stem = final_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = final_path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let name = format!(".{stem}.partial-{}{ext}", std::process::id());
    final_path.with_file_name(name)
}

impl Staged {
    pub fn new() -> Staged {
        Staged::default()
    }

    /// Writes `bytes` to the temporary name of `final_path` (creating its directory).
    pub fn stage(&mut self, final_path: &Path, bytes: &[u8]) -> io::Result<()> {
        self.stage_with(final_path, |tmp| std::fs::write(tmp, bytes))
    }

    /// Lets `write` create the temporary file of `final_path` (for encoders that want a path).
    pub fn stage_with<E>(
        &mut self,
        final_path: &Path,
        write: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<(), E>
    where
        E: From<io::Error>,
    {
        if let Some(dir) = final_path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = temporary_name(final_path);
        // Registered before writing: a failed write still gets cleaned up.
        self.files.push((tmp.clone(), final_path.to_path_buf()));
        write(&tmp)
    }

    /// Renames every staged file to its final name.
    pub fn commit(mut self) -> io::Result<()> {
        let files = std::mem::take(&mut self.files);
        for (i, (tmp, dest)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dest) {
                for (t, _) in &files[i..] {
                    let _ = std::fs::remove_file(t);
                }
                return Err(io::Error::new(
                    e.kind(),
                    format!("cannot move {} to {}: {e}", tmp.display(), dest.display()),
                ));
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_appears_until_commit_and_drop_cleans_up() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("sub/a.rs");
        let mut s = Staged::new();
        s.stage(&a, b"x").unwrap();
        assert!(!a.exists());
        assert!(temporary_name(&a).exists());
        drop(s);
        assert!(!temporary_name(&a).exists());
        let mut s = Staged::new();
        s.stage(&a, b"y").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"y");
        assert!(!temporary_name(&a).exists());
    }

    #[test]
    fn temporary_name_keeps_the_extension() {
        let t = temporary_name(Path::new("/x/training.png"));
        assert_eq!(t.extension().unwrap(), "png");
        assert!(t
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with(".training.partial-"));
    }
}
