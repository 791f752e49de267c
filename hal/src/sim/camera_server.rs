//! The rig's camera: a Unix-socket server thread that answers frame requests with rendered
//! frames of the simulated world (protocol in `crate::camera_link`).
//!
//! Owns: the listening socket (one client at a time; a new one is accepted after a
//! disconnect), the frame buffer (allocated once), the per-request sequence — sync point 1
//! (wait until the controller has received the client's `tx_total` bytes), one frame period
//! of simulated time (`World::advance_frame`, which holds sync point 2), render at the arm's
//! joints at that time, send header + payload — and the camera faults (stall, truncated
//! frame, occlusion and lighting schedule).
//! Never: holds the world lock while rendering or writing, allocates per frame, blocks without
//! a way to be stopped (every wait polls a wake pipe), or removes a socket it did not bind.
//!
//! Clock modes: in lockstep each request advances the world one frame (seq = frames served,
//! t = seq · period). In realtime the rig's ticker moves simulated time with the wall clock;
//! a request is answered at the next frame boundary of the wall clock (frame k at epoch +
//! k · period; a client that falls behind skips frames, as a real camera drops them; dropped
//! frames are skipped the same way; the half rate applies in lockstep only).

use crate::camera_link::{decode_request, FrameHeader, FLAG_ERROR, REQUEST_LEN};
use crate::link::PixelFormat;
use crate::sim::config::{CameraFaults, ClockMode};
use crate::sim::lockstep::{exposure_joints, render_frame};
use crate::sim::render::Renderer;
use crate::sim::webcam::FrameFate;
use crate::sim::world::{lock_world, wait_for_rx, SharedWorld};
use nix::poll::{PollFd, PollFlags, PollTimeout};
use std::format;
use std::io::{self, Read, Write};
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::string::ToString;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use std::vec;

/// How the camera server runs.
#[derive(Clone, Debug)]
pub struct CameraServerOptions {
    /// Where to bind the socket (must not exist).
    pub path: PathBuf,
    /// Lockstep or realtime.
    pub clock: ClockMode,
    /// Wall-clock origin of simulated time (realtime: frame k is due at epoch + k · period).
    pub epoch: Instant,
    /// Frame period, µs of simulated time.
    pub frame_period_us: u64,
    /// Bound of sync point 1 (default 2 s); a timeout is counted in the world's stats.
    pub rx_sync_timeout: Duration,
    /// Camera-side faults.
    pub faults: CameraFaults,
    /// The rig's seed (the stream habits' drops and flags).
    pub seed: u64,
}

impl CameraServerOptions {
    /// Options with the defaults for everything but the path, clock and period.
    pub fn new(path: impl Into<PathBuf>, clock: ClockMode, frame_period_us: u64) -> Self {
        CameraServerOptions {
            path: path.into(),
            clock,
            epoch: Instant::now(),
            frame_period_us,
            rx_sync_timeout: Duration::from_secs(2),
            faults: CameraFaults::default(),
            seed: 1,
        }
    }
}

/// Counters of the camera server.
#[derive(Debug, Default)]
struct Counters {
    frames_served: AtomicU64,
    clients_accepted: AtomicU64,
    requests_unanswered: AtomicU64,
    bad_requests: AtomicU64,
    world_errors: AtomicU64,
    frames_dropped: AtomicU64,
    frames_flagged: AtomicU64,
}

/// A snapshot of the camera server's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CameraStats {
    /// Frames sent in full (counted as the payload is written).
    pub frames_served: u64,
    /// Connections accepted.
    pub clients_accepted: u64,
    /// Requests received while stalled (never answered).
    pub requests_unanswered: u64,
    /// Requests with a bad magic (the connection was closed).
    pub bad_requests: u64,
    /// `World::advance_frame` errors (PTY trouble); the frame was still served.
    pub world_errors: u64,
    /// Frames dropped (fault `drop_probability`): time passed, nothing was sent.
    pub frames_dropped: u64,
    /// Frames sent flagged bad (faults `flag_probability`, `flagged`).
    pub frames_flagged: u64,
}

/// The running camera server; `shutdown` (or drop) stops it and removes the socket.
#[derive(Debug)]
pub struct CameraServer {
    path: PathBuf,
    wake: Option<OwnedFd>,
    thread: Option<JoinHandle<()>>,
    counters: Arc<Counters>,
}

impl CameraServer {
    /// Binds `options.path` and starts serving frames of `world` rendered by `renderer`.
    pub fn start(
        world: SharedWorld,
        renderer: Renderer,
        options: CameraServerOptions,
    ) -> io::Result<CameraServer> {
        let listener = UnixListener::bind(&options.path).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("cannot bind camera socket {}: {e}", options.path.display()),
            )
        })?;
        let (wake_rx, wake_tx) = nix::unistd::pipe()
            .map_err(|e| io::Error::new(io::Error::from(e).kind(), format!("pipe: {e}")))?;
        let counters = Arc::new(Counters::default());
        let path = options.path.clone();
        let thread = {
            let counters = counters.clone();
            std::thread::Builder::new()
                .name("sim-camera".into())
                .spawn(move || {
                    let mut server = Serving {
                        world,
                        renderer,
                        options,
                        wake: wake_rx,
                        counters,
                        frame: vec![],
                        last_realtime_frame: None,
                    };
                    server.run(listener);
                })
        };
        let thread = match thread {
            Ok(t) => t,
            Err(e) => {
                let _ = std::fs::remove_file(&path);
                return Err(e);
            }
        };
        Ok(CameraServer {
            path,
            wake: Some(wake_tx),
            thread: Some(thread),
            counters,
        })
    }

    /// The socket path clients connect to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The counters so far.
    pub fn stats(&self) -> CameraStats {
        let c = &self.counters;
        CameraStats {
            frames_served: c.frames_served.load(Ordering::SeqCst),
            clients_accepted: c.clients_accepted.load(Ordering::SeqCst),
            requests_unanswered: c.requests_unanswered.load(Ordering::SeqCst),
            bad_requests: c.bad_requests.load(Ordering::SeqCst),
            world_errors: c.world_errors.load(Ordering::SeqCst),
            frames_dropped: c.frames_dropped.load(Ordering::SeqCst),
            frames_flagged: c.frames_flagged.load(Ordering::SeqCst),
        }
    }

    /// Stops the thread (wakes it from any wait), closes the connection and removes the
    /// socket file. Idempotent.
    pub fn shutdown(&mut self) {
        if let Some(wake) = self.wake.take() {
            // Closing the write end makes the read end readable (EOF) for every poll.
            drop(wake);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl Drop for CameraServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// What a wait ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wake {
    /// The watched fd is readable (or hung up).
    Ready,
    /// The timeout passed.
    Timeout,
    /// The server is being stopped.
    Stop,
}

/// Waits until `fd` is readable, the timeout passes (`None` = forever) or the wake pipe
/// closes.
fn wait_readable(
    fd: Option<BorrowedFd<'_>>,
    wake: BorrowedFd<'_>,
    timeout: Option<Duration>,
) -> Wake {
    let deadline = timeout.map(|t| Instant::now() + t);
    loop {
        let remaining = deadline.map(|d| d.saturating_duration_since(Instant::now()));
        let poll_timeout = match remaining {
            None => PollTimeout::NONE,
            // Round up to whole milliseconds so that a short wait does not spin.
            Some(r) => {
                let ms = r.as_micros().div_ceil(1000).min(60_000) as u16;
                PollTimeout::from(ms)
            }
        };
        let mut fds = [
            PollFd::new(wake, PollFlags::POLLIN),
            PollFd::new(fd.unwrap_or(wake), PollFlags::POLLIN),
        ];
        let n = if fd.is_some() { 2 } else { 1 };
        match nix::poll::poll(&mut fds[..n], poll_timeout) {
            Ok(_) => {}
            Err(nix::errno::Errno::EINTR) => continue,
            // A poll failure on our own fds: treat as a stop rather than spin.
            Err(_) => return Wake::Stop,
        }
        if fds[0].revents().is_some_and(|r| !r.is_empty()) {
            return Wake::Stop;
        }
        if n == 2 && fds[1].revents().is_some_and(|r| !r.is_empty()) {
            return Wake::Ready;
        }
        if remaining.is_some_and(|r| r.is_zero()) || deadline.is_some_and(|d| Instant::now() >= d) {
            return Wake::Timeout;
        }
    }
}

/// The server thread's state.
struct Serving {
    world: SharedWorld,
    renderer: Renderer,
    options: CameraServerOptions,
    wake: OwnedFd,
    counters: Arc<Counters>,
    /// The frame buffer (allocated on the first frame, reused).
    frame: std::vec::Vec<u8>,
    /// Realtime: the last frame index served.
    last_realtime_frame: Option<u64>,
}

/// Why a client's session ended.
enum SessionEnd {
    /// Client gone or misbehaving: accept the next one.
    Client,
    /// Server stopping.
    Stop,
}

impl Serving {
    fn run(&mut self, listener: UnixListener) {
        if listener.set_nonblocking(true).is_err() {
            return;
        }
        self.frame = vec![0u8; self.renderer.frame_len()];
        loop {
            match wait_readable(Some(listener.as_fd()), self.wake.as_fd(), None) {
                Wake::Stop => return,
                Wake::Timeout => continue,
                Wake::Ready => {}
            }
            let stream = match listener.accept() {
                Ok((s, _)) => s,
                // Spurious wake-up or a client that gave up before accept.
                Err(_) => continue,
            };
            self.counters
                .clients_accepted
                .fetch_add(1, Ordering::SeqCst);
            if stream.set_nonblocking(false).is_err() {
                continue;
            }
            // A request is 12 bytes written at once; never hang on a client that stops
            // half-way.
            let _ = stream.set_read_timeout(Some(Duration::from_secs(2)));
            if let SessionEnd::Stop = self.session(stream) {
                return;
            }
        }
    }

    fn session(&mut self, mut stream: UnixStream) -> SessionEnd {
        let mut request = [0u8; REQUEST_LEN];
        loop {
            match wait_readable(Some(stream.as_fd()), self.wake.as_fd(), None) {
                Wake::Stop => return SessionEnd::Stop,
                Wake::Timeout => continue,
                Wake::Ready => {}
            }
            if stream.read_exact(&mut request).is_err() {
                return SessionEnd::Client;
            }
            let tx_total = match decode_request(&request) {
                Ok(t) => t,
                Err(_) => {
                    self.counters.bad_requests.fetch_add(1, Ordering::SeqCst);
                    return SessionEnd::Client;
                }
            };
            match self.answer(&mut stream, tx_total) {
                Ok(Answer::Sent) => {}
                Ok(Answer::Stalled) => {
                    self.counters
                        .requests_unanswered
                        .fetch_add(1, Ordering::SeqCst);
                }
                Ok(Answer::Truncated) | Err(_) => return SessionEnd::Client,
                Ok(Answer::Stop) => return SessionEnd::Stop,
            }
        }
    }

    /// The sequence number the next frame would get.
    fn next_seq(&self) -> u64 {
        match self.options.clock {
            ClockMode::Lockstep => u64::from(lock_world(&self.world).frame()) + 1,
            ClockMode::Realtime => self.next_realtime_frame(),
        }
    }

    fn next_realtime_frame(&self) -> u64 {
        let period = self.options.frame_period_us.max(1);
        let elapsed = self.options.epoch.elapsed().as_micros();
        let current = u64::try_from(elapsed / u128::from(period)).unwrap_or(u64::MAX);
        match self.last_realtime_frame {
            // The newest frame not served yet: the next boundary if the client keeps up,
            // else the one being exposed now (frames in between are dropped).
            Some(last) => (last + 1).max(current),
            None => current.max(1),
        }
    }

    fn answer(&mut self, stream: &mut UnixStream, tx_total: u64) -> io::Result<Answer> {
        let next = self.next_seq();
        if self
            .options
            .faults
            .stall_at_frame
            .is_some_and(|s| next >= u64::from(s))
        {
            return Ok(Answer::Stalled);
        }
        let period = self.options.frame_period_us;
        let seed = self.options.seed;
        let (seq, t_us, exposure, gripper_closed) = match self.options.clock {
            ClockMode::Lockstep => {
                // Sync point 1, then one frame period (sync point 2 is inside advance_frame).
                let (mut world, _reached) =
                    wait_for_rx(&self.world, tx_total, self.options.rx_sync_timeout);
                let habits = self.options.faults.habits(seed);
                loop {
                    let next = world.frame().saturating_add(1);
                    if world.advance_frame(period * habits.periods(next)).is_err() {
                        self.counters.world_errors.fetch_add(1, Ordering::SeqCst);
                    }
                    // A dropped frame passes time (its replies are written) and is never sent.
                    if habits.fate(next) != FrameFate::Drop {
                        break;
                    }
                    self.counters.frames_dropped.fetch_add(1, Ordering::SeqCst);
                    let stalls = self
                        .options
                        .faults
                        .stall_at_frame
                        .is_some_and(|s| u64::from(next) + 1 >= u64::from(s));
                    if stalls {
                        return Ok(Answer::Stalled);
                    }
                }
                let t = world.t_us();
                let exposure = exposure_joints(self.renderer.settings(), t, |t| {
                    world.controller().joints_at(t)
                });
                (
                    u64::from(world.frame()),
                    t,
                    exposure,
                    world.gripper_closed(),
                )
            }
            ClockMode::Realtime => {
                drop(wait_for_rx(
                    &self.world,
                    tx_total,
                    self.options.rx_sync_timeout,
                ));
                let habits = self.options.faults.habits(seed);
                let mut k = next;
                while habits.fate(u32::try_from(k).unwrap_or(u32::MAX)) == FrameFate::Drop {
                    self.counters.frames_dropped.fetch_add(1, Ordering::SeqCst);
                    k += 1;
                }
                let due = self.options.epoch + Duration::from_micros(k.saturating_mul(period));
                let wait = due.saturating_duration_since(Instant::now());
                if !wait.is_zero()
                    && wait_readable(None, self.wake.as_fd(), Some(wait)) == Wake::Stop
                {
                    return Ok(Answer::Stop);
                }
                let t = k.saturating_mul(period);
                let mut world = lock_world(&self.world);
                if world.advance_to(t).is_err() {
                    self.counters.world_errors.fetch_add(1, Ordering::SeqCst);
                }
                let exposure = exposure_joints(self.renderer.settings(), t, |t| {
                    world.controller().joints_at(t)
                });
                let gripper_closed = world.controller().gripper_closed_at(t);
                drop(world);
                self.last_realtime_frame = Some(k);
                (k, t, exposure, gripper_closed)
            }
        };
        let seq32 = u32::try_from(seq).unwrap_or(u32::MAX);
        let flagged = self.options.faults.habits(seed).fate(seq32) == FrameFate::Flag;
        render_frame(
            &mut self.renderer,
            &self.options.faults,
            seq32,
            t_us,
            &exposure,
            gripper_closed,
            &mut self.frame,
        )
        .map_err(|e| io::Error::other(e.to_string()))?;
        let cam = self.renderer.scene().camera;
        let stamp = self.options.faults.stamp_us(seq32, t_us);
        let header = FrameHeader::new(seq32, stamp, cam.width, cam.height, PixelFormat::Yuyv)
            .with_flags(if flagged { FLAG_ERROR } else { 0 });
        if flagged {
            self.counters.frames_flagged.fetch_add(1, Ordering::SeqCst);
        }
        stream.write_all(&header.encode())?;
        if self.options.faults.truncated_frame_at == Some(seq32) {
            stream.write_all(&self.frame[..self.frame.len() / 2])?;
            let _ = stream.shutdown(std::net::Shutdown::Both);
            return Ok(Answer::Truncated);
        }
        // Counted before the last write so that a client holding the frame sees the count.
        self.counters.frames_served.fetch_add(1, Ordering::SeqCst);
        stream.write_all(&self.frame)?;
        Ok(Answer::Sent)
    }
}

/// What became of one request.
enum Answer {
    Sent,
    Stalled,
    Truncated,
    Stop,
}
