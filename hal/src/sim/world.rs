//! The simulated world shared by the rig's threads: simulated clock, frame counter, the fake
//! controller, the serial byte counters and the controller's end of the pseudo-terminal.
//!
//! Owns: simulated time (it only moves when told: [`World::advance_frame`] in lockstep,
//! [`World::advance_to`] in realtime), delivery of controller replies to the PTY master (or,
//! for the in-process lockstep rig, to an in-memory queue), and
//! the two sync points of the team brief:
//! 1. [`wait_for_rx`]: wait (condvar, bounded) until the controller has received as many bytes
//!    as the client says it has written (`tx_total` of the frame request).
//! 2. [`World::advance_frame`]: replies that became ready because time advanced are written to
//!    the PTY master and the world waits (bounded) until they are readable on the slave side
//!    (FIONREAD on a slave fd it keeps open) before the frame is served.
//!
//! Never: reads the wall clock to decide simulated time, blocks on a full PTY (writes are
//! non-blocking; bytes a client never reads are dropped and counted, like a UART overrun), or
//! panics on a poisoned lock (the state machine is left consistent between calls).
//!
//! Linux PTY note (measured): bytes written to the master become visible to the slave's
//! FIONREAD asynchronously (a kernel work item), but `poll()`/`read()` on the slave flush that
//! work synchronously when the slave's input is empty. The world therefore polls its own slave
//! fd (zero timeout) after every write, then checks FIONREAD; a client that polls or reads
//! (serialport does both) sees every byte written before its call.

use crate::sim::contact::{ContactModel, ContactRecord};
use crate::sim::controller::{
    ControllerConfig, ControllerConfigError, FakeController, TranscriptEntry,
};
use crate::sim::kinematics::Joints;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, Write};
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use std::vec::Vec;

/// The world as shared by the rig's threads. Notify the condvar whenever `rx_total` changes
/// ([`receive_shared`] does).
pub type SharedWorld = Arc<(Mutex<World>, Condvar)>;

/// Bytes waiting in the input queue of the tty open on `fd` (ioctl FIONREAD).
fn fionread(fd: std::os::fd::BorrowedFd<'_>) -> io::Result<usize> {
    let mut n: nix::libc::c_int = 0;
    // SAFETY: FIONREAD writes one c_int through the pointer, which points at `n` and lives
    // for the call; `fd` is borrowed, so it is open for the call.
    let r = unsafe { nix::libc::ioctl(fd.as_raw_fd(), nix::libc::FIONREAD, &mut n) };
    if r < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(usize::try_from(n).unwrap_or(0))
}

/// Counters of the sync points (how often a bounded wait gave up, bytes dropped).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SyncStats {
    /// [`wait_for_rx`] timed out before the controller had the client's bytes.
    pub rx_sync_timeouts: u64,
    /// Replies written in `advance_frame` were not seen on the slave within the bound.
    pub landing_timeouts: u64,
    /// Reply bytes dropped because the PTY would block (client not reading) or was unplugged.
    pub tx_dropped: u64,
}

/// What one `advance_frame` did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameTick {
    /// Frame counter after the tick (frames served so far, this one included).
    pub frame: u32,
    /// Simulated time of this frame, µs.
    pub t_us: u64,
    /// Reply bytes written to the PTY because time advanced.
    pub reply_bytes: usize,
    /// True when those bytes were seen on the slave side within the bound (or there were none).
    pub landed: bool,
}

/// The controller's end of the PTY: a write handle on the master and a slave fd kept open.
#[derive(Debug)]
pub struct PtyEnds {
    /// Master, opened non-blocking (replies are written here).
    pub master: File,
    /// The slave, kept open by the rig for FIONREAD (and so that clients may come and go).
    pub slave: OwnedFd,
}

/// Simulated clock + frame counter + fake controller + serial byte counters + PTY ends.
#[derive(Debug)]
pub struct World {
    t_us: u64,
    frame: u32,
    controller: FakeController,
    rx_total: u64,
    tx_total: u64,
    pty: Option<PtyEnds>,
    /// The in-process reply queue ([`World::attach_memory`]): replies wait here instead of
    /// on a PTY.
    memory: Option<VecDeque<u8>>,
    landing_timeout: Duration,
    stats: SyncStats,
    scratch: Vec<u8>,
}

impl World {
    /// A world at t = 0, frame 0, with a controller built from `cfg`, no PTY attached.
    pub fn new(cfg: ControllerConfig) -> Result<World, ControllerConfigError> {
        Ok(World {
            t_us: 0,
            frame: 0,
            controller: FakeController::new(cfg)?,
            rx_total: 0,
            tx_total: 0,
            pty: None,
            memory: None,
            landing_timeout: Duration::from_secs(2),
            stats: SyncStats::default(),
            scratch: Vec::with_capacity(256),
        })
    }

    /// Wrap into the shared form used by the rig's threads.
    pub fn into_shared(self) -> SharedWorld {
        Arc::new((Mutex::new(self), Condvar::new()))
    }

    /// Attach the PTY ends (done by `serial_server`); replies are written there from now on.
    pub fn attach_pty(&mut self, pty: PtyEnds) {
        self.pty = Some(pty);
    }

    /// Detach (and close) the PTY ends held by the world; replies are dropped from now on.
    pub fn detach_pty(&mut self) -> Option<PtyEnds> {
        self.pty.take()
    }

    /// Deliver replies to an in-process queue instead of a PTY (the lockstep rig of the
    /// tools): read them with [`World::take_replies`]. A reply in the queue is readable at
    /// once, so it has landed as soon as it is written.
    pub fn attach_memory(&mut self) {
        self.memory.get_or_insert_with(VecDeque::new);
    }

    /// Moves up to `buf.len()` queued reply bytes into `buf` (in-process queue only).
    pub fn take_replies(&mut self, buf: &mut [u8]) -> usize {
        let Some(q) = &mut self.memory else { return 0 };
        let n = buf.len().min(q.len());
        for (slot, b) in buf.iter_mut().zip(q.drain(..n)) {
            *slot = b;
        }
        n
    }

    /// True while a PTY is attached.
    pub fn has_pty(&self) -> bool {
        self.pty.is_some()
    }

    /// Bound of the landing wait of `advance_frame` (default 2 s).
    pub fn set_landing_timeout(&mut self, d: Duration) {
        self.landing_timeout = d;
    }

    /// Simulated time, µs.
    pub fn t_us(&self) -> u64 {
        self.t_us
    }

    /// Frames served so far.
    pub fn frame(&self) -> u32 {
        self.frame
    }

    /// The fake controller.
    pub fn controller(&self) -> &FakeController {
        &self.controller
    }

    /// Joint angles now (interpolated during a motion).
    pub fn joints(&self) -> Joints {
        self.controller.joints_at(self.t_us)
    }

    /// Gripper closed now (an object is held at the tool point).
    pub fn gripper_closed(&self) -> bool {
        self.controller.gripper_closed_at(self.t_us)
    }

    /// Makes the scene's solids stop the arm (`ContactModel::from_scene`; `None`: off).
    pub fn set_contacts(&mut self, model: Option<ContactModel>) {
        self.controller.set_contacts(model);
    }

    /// The contacts so far (each stopped a motion and latched `ER 1`).
    pub fn contacts(&self) -> &[ContactRecord] {
        self.controller.contacts()
    }

    /// Every command received so far.
    pub fn transcript(&self) -> &[TranscriptEntry] {
        self.controller.transcript()
    }

    /// Bytes the controller has received from the client.
    pub fn rx_total(&self) -> u64 {
        self.rx_total
    }

    /// Reply bytes written to the PTY master.
    pub fn tx_total(&self) -> u64 {
        self.tx_total
    }

    /// Sync counters.
    pub fn stats(&self) -> SyncStats {
        self.stats
    }

    /// Feed bytes received from the client at the current simulated time; replies that are
    /// ready now are written to the PTY at once. Call through [`receive_shared`] so that the
    /// condvar is notified.
    pub fn receive(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.rx_total = self.rx_total.saturating_add(bytes.len() as u64);
        let mut out = core::mem::take(&mut self.scratch);
        out.clear();
        self.controller
            .receive(bytes, self.t_us, self.frame, &mut out);
        let r = self.write_replies(&out);
        if r.is_ok() && !out.is_empty() {
            // Make the reply visible to FIONREAD on the slave (see the module doc).
            self.flush_to_slave();
        }
        self.scratch = out;
        r
    }

    /// Realtime mode: let simulated time reach `t_us` (never backwards) and write the replies
    /// that became ready. No frame is counted and no landing wait is done.
    pub fn advance_to(&mut self, t_us: u64) -> io::Result<usize> {
        self.t_us = self.t_us.max(t_us);
        let mut out = core::mem::take(&mut self.scratch);
        out.clear();
        self.controller.advance(self.t_us, &mut out);
        let r = self.write_replies(&out);
        if r.is_ok() && !out.is_empty() {
            self.flush_to_slave();
        }
        self.scratch = out;
        r
    }

    /// Lockstep mode: serve one frame. Advances time by `frame_period_us`, counts the frame,
    /// writes the replies that became ready, and waits (bounded) until they are readable on
    /// the slave side. The caller sends the frame after this returns. Frame n (1-based) is at
    /// t = n·period for a constant period.
    pub fn advance_frame(&mut self, frame_period_us: u64) -> io::Result<FrameTick> {
        self.t_us = self.t_us.saturating_add(frame_period_us);
        self.frame = self.frame.wrapping_add(1);
        let baseline = self.readable_on_slave()?;
        let mut out = core::mem::take(&mut self.scratch);
        out.clear();
        self.controller.advance(self.t_us, &mut out);
        let written = self.write_replies(&out);
        let n = out.len();
        self.scratch = out;
        let written = written?;
        let landed = if written == 0 || self.memory.is_some() {
            true
        } else {
            self.wait_landed(baseline + written)?
        };
        Ok(FrameTick {
            frame: self.frame,
            t_us: self.t_us,
            reply_bytes: n,
            landed,
        })
    }

    /// Bytes readable on the slave now (0 without a PTY).
    fn readable_on_slave(&mut self) -> io::Result<usize> {
        self.flush_to_slave();
        let Some(pty) = &self.pty else { return Ok(0) };
        fionread(pty.slave.as_fd())
    }

    /// Zero-timeout poll on the slave: makes the kernel move pending PTY bytes into the
    /// slave's input queue when that queue is empty (see the module doc).
    fn flush_to_slave(&self) {
        if let Some(pty) = &self.pty {
            let mut fds = [PollFd::new(pty.slave.as_fd(), PollFlags::POLLIN)];
            // Only the side effect matters; an error here shows up in FIONREAD instead.
            let _ = nix::poll::poll(&mut fds, PollTimeout::ZERO);
        }
    }

    fn wait_landed(&mut self, want: usize) -> io::Result<bool> {
        let deadline = Instant::now() + self.landing_timeout;
        loop {
            if self.readable_on_slave()? >= want {
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline || self.pty.is_none() {
                self.stats.landing_timeouts += 1;
                return Ok(false);
            }
            // No event exists for "FIONREAD grew" while the queue is non-empty: wait in short
            // steps, bounded by the deadline.
            std::thread::sleep((deadline - now).min(Duration::from_micros(100)));
        }
    }

    /// Write replies non-blocking; what the PTY does not take is dropped and counted.
    fn write_replies(&mut self, bytes: &[u8]) -> io::Result<usize> {
        if bytes.is_empty() {
            return Ok(0);
        }
        if let Some(q) = &mut self.memory {
            q.extend(bytes);
            self.tx_total += bytes.len() as u64;
            return Ok(bytes.len());
        }
        let Some(pty) = &mut self.pty else {
            self.stats.tx_dropped += bytes.len() as u64;
            return Ok(0);
        };
        let mut written = 0;
        while written < bytes.len() {
            match pty.master.write(&bytes[written..]) {
                Ok(0) => break,
                Ok(n) => written += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) => {
                    self.stats.tx_dropped += (bytes.len() - written) as u64;
                    self.tx_total += written as u64;
                    return Err(e);
                }
            }
        }
        self.stats.tx_dropped += (bytes.len() - written) as u64;
        self.tx_total += written as u64;
        Ok(written)
    }
}

fn lock(shared: &SharedWorld) -> MutexGuard<'_, World> {
    shared
        .0
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Lock the shared world.
pub fn lock_world(shared: &SharedWorld) -> MutexGuard<'_, World> {
    lock(shared)
}

/// Feed client bytes into the shared world and notify every waiter (sync point 1).
pub fn receive_shared(shared: &SharedWorld, bytes: &[u8]) -> io::Result<usize> {
    let r = lock(shared).receive(bytes);
    shared.1.notify_all();
    r
}

/// Sync point 1: wait until the controller has received at least `rx_total` bytes, at most
/// `timeout`. Returns the locked world and whether the count was reached (a timeout is
/// counted in [`SyncStats::rx_sync_timeouts`]). Call `advance_frame` on the guard next.
pub fn wait_for_rx(
    shared: &SharedWorld,
    rx_total: u64,
    timeout: Duration,
) -> (MutexGuard<'_, World>, bool) {
    let deadline = Instant::now() + timeout;
    let mut world = lock(shared);
    while world.rx_total < rx_total {
        let now = Instant::now();
        if now >= deadline {
            world.stats.rx_sync_timeouts += 1;
            return (world, false);
        }
        world = match shared.1.wait_timeout(world, deadline - now) {
            Ok((w, _)) => w,
            Err(poisoned) => poisoned.into_inner().0,
        };
    }
    (world, true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::controller::split_replies;
    use std::thread;

    fn world() -> World {
        match World::new(ControllerConfig::default()) {
            Ok(w) => w,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn frames_advance_time_and_deliver_er_after_the_move() {
        let mut w = world();
        assert_eq!(w.receive(b"SP 30\rMJ 0,0,5,0,0\rER\r").ok(), Some(0));
        // 5° at 180 deg/s = 27.8 ms + 1 ms: done within the first 33.3 ms frame.
        let tick = w.advance_frame(33_333);
        assert_eq!(
            tick.ok(),
            Some(FrameTick {
                frame: 1,
                t_us: 33_333,
                reply_bytes: 2,
                landed: true
            })
        );
        // No PTY attached: the reply is dropped and counted.
        assert_eq!(w.stats().tx_dropped, 2);
        assert_eq!(w.joints(), [0.0, 30.0, 95.0, 0.0, 0.0]);
        assert_eq!(w.transcript()[2].frame, 0);
        assert_eq!(w.rx_total(), 22);
    }

    #[test]
    fn realtime_advance_never_goes_back() {
        let mut w = world();
        assert!(w.advance_to(1000).is_ok());
        assert!(w.advance_to(10).is_ok());
        assert_eq!(w.t_us(), 1000);
        assert_eq!(w.frame(), 0);
    }

    #[test]
    fn wait_for_rx_wakes_on_receive_and_times_out_otherwise() {
        let shared = world().into_shared();
        let (w, reached) = wait_for_rx(&shared, 0, Duration::from_millis(1));
        assert!(reached);
        drop(w);
        let (w, reached) = wait_for_rx(&shared, 3, Duration::from_millis(20));
        assert!(!reached);
        assert_eq!(w.stats().rx_sync_timeouts, 1);
        drop(w);
        let other = shared.clone();
        let sender = thread::spawn(move || receive_shared(&other, b"ER\r").is_ok());
        let (w, reached) = wait_for_rx(&shared, 3, Duration::from_secs(5));
        assert!(reached);
        assert_eq!(w.rx_total(), 3);
        drop(w);
        assert!(sender.join().unwrap_or(false));
    }

    #[test]
    fn replies_land_on_the_slave_before_advance_frame_returns() {
        let pty = match nix::pty::openpty(None, None) {
            Ok(p) => p,
            Err(e) => panic!("openpty: {e}"),
        };
        let mut t = match nix::sys::termios::tcgetattr(&pty.slave) {
            Ok(t) => t,
            Err(e) => panic!("{e}"),
        };
        nix::sys::termios::cfmakeraw(&mut t);
        assert!(
            nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &t)
                .is_ok()
        );
        let client = match pty.slave.try_clone() {
            Ok(fd) => File::from(fd),
            Err(e) => panic!("{e}"),
        };
        let mut w = world();
        w.attach_pty(PtyEnds {
            master: File::from(pty.master),
            slave: pty.slave,
        });
        for k in 0..50u64 {
            assert_eq!(w.receive(b"MJ 0,0,0,0,0\rER\r").ok(), Some(0));
            let tick = match w.advance_frame(33_333) {
                Ok(t) => t,
                Err(e) => panic!("{e}"),
            };
            assert!(tick.landed, "frame {k}");
            assert_eq!(tick.reply_bytes, 2);
            assert_eq!(fionread(client.as_fd()).ok(), Some(2), "frame {k}");
            let mut buf = [0u8; 8];
            let got = io::Read::read(&mut &client, &mut buf).unwrap_or(0);
            assert_eq!(split_replies(&buf[..got]), std::vec![b"0".to_vec()]);
        }
        assert_eq!(w.stats().landing_timeouts, 0);
    }
}
