//! The console socket's file: bound at start-up, removed when servo exits.
//!
//! Owns: [`bind`] (the checks of `console.socket` against what is on disk: a missing
//! directory, a file that is not a socket and a socket another servo answers on are refused,
//! exit 2; a stale socket file nobody answers on is removed and bound again) and
//! [`SocketFile`], which removes the bound file when dropped (every exit path of `app::run`:
//! converged, fault, SIGTERM's stop, a start-up refusal after the bind).
//! Never: removes a file it did not bind, or replaces anything but a dead socket.
use std::io;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};

/// The bound socket's path; removed on drop.
#[derive(Debug)]
pub struct SocketFile {
    path: PathBuf,
}

impl SocketFile {
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for SocketFile {
    fn drop(&mut self) {
        if let Err(e) = std::fs::remove_file(&self.path) {
            if e.kind() != io::ErrorKind::NotFound {
                eprintln!(
                    "servo: warning: console.socket: cannot remove {}: {e}",
                    self.path.display()
                );
            }
        }
    }
}

/// The socket's directory, when it does not exist.
pub fn missing_directory(path: &Path) -> Option<&Path> {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.is_dir())
}

/// Binds a non-blocking Unix stream listener at `path` (see the module doc); the socket is
/// made group-writable (0660) so that a console run by a member of servo's group may connect.
pub fn bind(path: &Path) -> Result<(UnixListener, SocketFile), String> {
    let shown = path.display();
    let named = |what: String| format!("console.socket: {shown}: {what}");
    if let Some(dir) = missing_directory(path) {
        return Err(named(format!(
            "the directory {} does not exist (servo does not create it; systemd's \
             RuntimeDirectory=servo makes /run/servo)",
            dir.display()
        )));
    }
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_socket() => {
            return Err(named(
                "exists and is not a socket: servo does not replace it".to_string(),
            ));
        }
        Ok(_) => match UnixStream::connect(path) {
            Ok(_) => {
                return Err(named(
                    "in use: something answers on it (another servo?)".to_string(),
                ));
            }
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => {
                // A socket file left by a run that was killed: nobody listens on it.
                std::fs::remove_file(path)
                    .map_err(|e| named(format!("cannot remove the stale socket: {e}")))?;
            }
            Err(e) => return Err(named(format!("cannot check whether it is in use: {e}"))),
        },
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(named(format!("cannot inspect: {e}"))),
    }
    let listener = UnixListener::bind(path).map_err(|e| named(format!("cannot bind: {e}")))?;
    let file = SocketFile {
        path: path.to_path_buf(),
    };
    listener
        .set_nonblocking(true)
        .map_err(|e| named(format!("cannot make it non-blocking: {e}")))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o660))
        .map_err(|e| named(format!("cannot set its mode: {e}")))?;
    Ok((listener, file))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stale_socket_is_replaced_and_a_live_one_or_a_file_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.sock");
        let (listener, file) = bind(&path).unwrap();
        // Someone answers on it: refused.
        let e = bind(&path).unwrap_err();
        assert!(
            e.starts_with("console.socket: ") && e.contains("in use"),
            "{e}"
        );
        // The listener closed without removing the file: stale, bound again.
        drop(listener);
        std::mem::forget(file);
        assert!(path.exists());
        let (_l, file) = bind(&path).unwrap();
        drop(file);
        assert!(!path.exists(), "removed on drop");
        std::fs::write(&path, b"x").unwrap();
        let e = bind(&path).unwrap_err();
        assert!(e.contains("not a socket"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"x", "left as it was");
        let e = bind(&dir.path().join("none/c.sock")).unwrap_err();
        assert!(e.contains("does not exist"), "{e}");
    }
}
