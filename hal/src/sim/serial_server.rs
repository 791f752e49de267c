//! The fake controller's serial port: a pseudo-terminal opened raw, and a thread that reads
//! the master side and feeds the shared [`World`](crate::sim::world::World).
//!
//! Owns: creating the PTY pair (nix `openpty`, `cfmakeraw` on the slave termios, 9600 baud and
//! 2 stop bits and even parity requested — a Linux PTY keeps baud and stop bits but forces 8
//! data bits and no parity, so clients asking for 8E2 still open fine), the reader thread, the
//! slave path clients open, "unplugging" (closing every master fd, so the client sees a
//! hang-up), and a clean stop.
//! Never: interprets the bytes itself (the controller does), blocks without a timeout (the
//! reader polls with a short timeout so that it can stop), or closes the rig's own slave fd
//! while running (clients may close and reopen the slave).

use crate::sim::world::{lock_world, receive_shared, PtyEnds, SharedWorld};
use nix::errno::Errno;
use nix::fcntl::{fcntl, FcntlArg, FdFlag, OFlag};
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::termios::{self, BaudRate, ControlFlags, SetArg};
use std::fs::File;
use std::io;
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use std::{format, vec};

/// Options of the serial server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SerialServerOptions {
    /// How often the reader thread wakes to check for stop/unplug.
    pub poll_interval: Duration,
    /// Fault `unplug_at_command`: the reader pulls the cable itself in the same critical
    /// section (world lock) as the receipt of the command with this transcript index, so no
    /// frame is served and nothing more is received before the client sees the hang-up.
    pub unplug_at_command: Option<u32>,
}

impl Default for SerialServerOptions {
    fn default() -> Self {
        SerialServerOptions {
            poll_interval: Duration::from_millis(20),
            unplug_at_command: None,
        }
    }
}

/// The running PTY server. Drop stops it (like [`SerialServer::shutdown`]).
#[derive(Debug)]
pub struct SerialServer {
    slave_path: PathBuf,
    world: SharedWorld,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<io::Result<()>>>,
}

fn errno_to_io(what: &str, e: Errno) -> io::Error {
    io::Error::new(io::Error::from(e).kind(), format!("{what}: {e}"))
}

impl SerialServer {
    /// Create the PTY, attach its ends to `world`, and start the reader thread.
    pub fn start(world: SharedWorld, options: SerialServerOptions) -> io::Result<SerialServer> {
        let pty = nix::pty::openpty(None, None).map_err(|e| errno_to_io("openpty", e))?;
        // openpty does not set close-on-exec: without it a process spawned while the rig runs
        // (the firmware under test) inherits the master, and "unplugging" never hangs up.
        for fd in [pty.master.as_raw_fd(), pty.slave.as_raw_fd()] {
            fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC))
                .map_err(|e| errno_to_io("fcntl FD_CLOEXEC", e))?;
        }
        let mut t = termios::tcgetattr(&pty.slave).map_err(|e| errno_to_io("tcgetattr", e))?;
        termios::cfmakeraw(&mut t);
        termios::cfsetspeed(&mut t, BaudRate::B9600).map_err(|e| errno_to_io("cfsetspeed", e))?;
        t.control_flags |= ControlFlags::CSTOPB
            | ControlFlags::PARENB
            | ControlFlags::CREAD
            | ControlFlags::CLOCAL;
        termios::tcsetattr(&pty.slave, SetArg::TCSANOW, &t)
            .map_err(|e| errno_to_io("tcsetattr", e))?;
        let slave_path = nix::unistd::ttyname(&pty.slave).map_err(|e| errno_to_io("ttyname", e))?;
        let reader: OwnedFd = pty.master;
        let writer = reader.try_clone()?;
        // Non-blocking for both (they share the open file description): a client that never
        // reads must not block the world's writes.
        let flags =
            fcntl(reader.as_raw_fd(), FcntlArg::F_GETFL).map_err(|e| errno_to_io("fcntl", e))?;
        fcntl(
            reader.as_raw_fd(),
            FcntlArg::F_SETFL(OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK),
        )
        .map_err(|e| errno_to_io("fcntl", e))?;
        lock_world(&world).attach_pty(PtyEnds {
            master: File::from(writer),
            slave: pty.slave,
        });
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let world = world.clone();
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("sim-serial".into())
                .spawn(move || read_master(reader, world, stop, options))?
        };
        Ok(SerialServer {
            slave_path,
            world,
            stop,
            thread: Some(thread),
        })
    }

    /// The path clients open (the PTY slave, e.g. `/dev/pts/7`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// True while the reader thread runs (false after unplug/shutdown or a read error).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Simulate an unplugged cable: stop the reader and close every master fd. The client's
    /// reads then report a hang-up; replies are dropped (counted). Idempotent.
    pub fn unplug(&mut self) -> io::Result<()> {
        let r = self.stop_thread();
        // Dropping the ends closes the world's master write handle and the rig's slave fd.
        drop(lock_world(&self.world).detach_pty());
        self.world.1.notify_all();
        r
    }

    /// Stop the reader thread and close the PTY. Returns the reader's error, if it had one.
    pub fn shutdown(mut self) -> io::Result<()> {
        self.unplug()
    }

    fn stop_thread(&mut self) -> io::Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or_else(|_| Err(io::Error::other("serial reader thread panicked"))),
            None => Ok(()),
        }
    }
}

impl Drop for SerialServer {
    fn drop(&mut self) {
        let _ = self.unplug();
    }
}

fn read_master(
    master: OwnedFd,
    world: SharedWorld,
    stop: Arc<AtomicBool>,
    options: SerialServerOptions,
) -> io::Result<()> {
    let interval = options.poll_interval;
    let timeout = PollTimeout::try_from(interval).unwrap_or(PollTimeout::from(20u16));
    let mut buf = vec![0u8; 4096];
    while !stop.load(Ordering::SeqCst) {
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        match nix::poll::poll(&mut fds, timeout) {
            Ok(0) | Err(Errno::EINTR) => continue,
            Ok(_) => {}
            Err(e) => return Err(errno_to_io("poll PTY master", e)),
        }
        let revents = fds[0].revents().unwrap_or(PollFlags::empty());
        if !revents.contains(PollFlags::POLLIN) {
            // Hang-up without data (no slave open: cannot happen while the world keeps its
            // slave fd) — wait for the stop flag rather than spinning.
            std::thread::park_timeout(interval);
            continue;
        }
        match nix::unistd::read(master.as_raw_fd(), &mut buf) {
            Ok(0) => std::thread::park_timeout(interval),
            Ok(n) => match options.unplug_at_command {
                None => {
                    receive_shared(&world, &buf[..n])?;
                }
                Some(k) => {
                    let mut w = lock_world(&world);
                    let r = w.receive(&buf[..n]);
                    if w.transcript().len() > k as usize {
                        // Every master fd is closed before the lock is released (the world's
                        // write handle, then ours): the hang-up precedes the next frame.
                        drop(w.detach_pty());
                        drop(master);
                        drop(w);
                        world.1.notify_all();
                        return r.map(|_| ());
                    }
                    drop(w);
                    world.1.notify_all();
                    r?;
                }
            },
            Err(Errno::EAGAIN) | Err(Errno::EINTR) => {}
            Err(Errno::EIO) => std::thread::park_timeout(interval),
            Err(e) => return Err(errno_to_io("read PTY master", e)),
        }
    }
    Ok(())
}
