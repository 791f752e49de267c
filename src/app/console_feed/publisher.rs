//! The console publisher, on the logger thread: the run's state from every telemetry record,
//! the console clients, and one snapshot per frame the loop handed over.
//!
//! Owns: the run's state as the console shows it ([`RunState`]: the latest records, the
//! iteration history of |e|, the last command batch), the clients (at most [`MAX_CLIENTS`],
//! each greeted with `feed::HELLO`), sending each message whole or not at all (a client that
//! has not taken the previous message whole gets no new one; one that errors or closes is
//! dropped), the `connected` flag the loop reads, and the last message with the result line
//! (the run's result, set by the loop's host before it ends the logger).
//! Never: blocks (non-blocking sockets, `MSG_NOSIGNAL`: a client gone mid-message is an
//! error, not a SIGPIPE), or waits for a client longer than [`FINISH_BOUND`] at the end.
use std::collections::VecDeque;
use std::io::{self, Read};
use std::os::fd::{AsFd, AsRawFd};
use std::os::unix::net::{UnixListener, UnixStream};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use servo::control::Telemetry;
use servo::feed;
use servo::runner::{Ending, RunResult};

use super::handoff::{FrameSlot, PublisherSide};
use crate::app::logger::{Observer, Record};

/// Most console clients at a time; one more is closed at once.
pub const MAX_CLIENTS: usize = 4;
/// Longest the end of the run waits for the clients to take their last message.
pub const FINISH_BOUND: Duration = Duration::from_secs(1);
/// Recent records kept to match a handed-over frame with its own record (the logger may have
/// drained a few records past it before it sees the frame).
const RECENT: usize = 64;

/// One console connection.
struct Client {
    stream: UnixStream,
    /// The message being sent and how much of it went.
    pending: Vec<u8>,
    at: usize,
}

impl Client {
    fn idle(&self) -> bool {
        self.at >= self.pending.len()
    }

    /// A new message (only when idle: a message is sent whole or not at all).
    fn give(&mut self, message: &[u8]) {
        self.pending.clear();
        self.pending.extend_from_slice(message);
        self.at = 0;
    }

    /// Sends what the socket takes now; an error means the client is gone.
    fn flush(&mut self) -> io::Result<()> {
        while self.at < self.pending.len() {
            match send(&self.stream, &self.pending[self.at..]) {
                Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
                Ok(n) => self.at += n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Whether the client has closed its end (what it sent is read and dropped: the
    /// console only reads).
    fn closed(&mut self) -> bool {
        let mut buf = [0u8; 512];
        match (&self.stream).read(&mut buf) {
            Ok(0) => true,
            Ok(_) => false,
            Err(e) => !matches!(
                e.kind(),
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
            ),
        }
    }
}

/// `send(2)` without blocking and without SIGPIPE.
fn send(stream: &UnixStream, bytes: &[u8]) -> io::Result<usize> {
    // SAFETY: the fd is the stream's and stays open for the call; the pointer and length are
    // those of a live slice that send(2) only reads.
    let n = unsafe {
        nix::libc::send(
            stream.as_raw_fd(),
            bytes.as_ptr().cast(),
            bytes.len(),
            nix::libc::MSG_NOSIGNAL | nix::libc::MSG_DONTWAIT,
        )
    };
    if n < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(n as usize)
    }
}

/// The run as the console shows it, from every record in order.
#[derive(Default)]
pub struct RunState {
    /// The last [`RECENT`] records' telemetry.
    recent: VecDeque<Telemetry>,
    /// (frame, iteration, |e|) at each iteration's decision, the last `feed::MAX_HISTORY`.
    history: VecDeque<(u32, u32, f32)>,
    /// The last non-empty batches written, with their frames (a few: see `RECENT`).
    batches: VecDeque<(u32, Vec<u8>)>,
}

impl RunState {
    pub fn record(&mut self, r: &Record) {
        let t = &r.telemetry;
        if self.recent.len() == RECENT {
            self.recent.pop_front();
        }
        self.recent.push_back(r.telemetry);
        if r.batch().is_empty() {
            return;
        }
        // A move written: an iteration line (as the logger's), its |e| for the plot.
        if t.sent_deg.is_some() {
            if let Some([u, v]) = t.error_px {
                if self.history.len() == feed::MAX_HISTORY {
                    self.history.pop_front();
                }
                self.history
                    .push_back((t.seq, t.iteration, (u * u + v * v).sqrt()));
            }
        }
        let mut batch = if self.batches.len() == 4 {
            self.batches.pop_front().map(|(_, b)| b).unwrap_or_default()
        } else {
            Vec::new()
        };
        batch.clear();
        batch.extend_from_slice(r.batch());
        self.batches.push_back((t.seq, batch));
    }

    /// The record of frame `seq`, if it is among the recent ones.
    fn telemetry(&self, seq: u32) -> Option<&Telemetry> {
        self.recent.iter().rev().find(|t| t.seq == seq)
    }

    fn latest(&self) -> Option<&Telemetry> {
        self.recent.back()
    }

    /// The last batch written on or before frame `seq`.
    fn batch_at(&self, seq: u32) -> Option<&[u8]> {
        self.batches
            .iter()
            .rev()
            .find(|(s, _)| *s <= seq)
            .map(|(_, b)| b.as_slice())
    }

    /// The snapshot at frame `seq` (the state as that frame's record left it).
    pub fn snapshot(&self, t: &Telemetry, result: Option<&str>) -> feed::Snapshot {
        let history = self
            .history
            .iter()
            .filter(|(s, _, _)| *s <= t.seq)
            .map(|&(_, iteration, e)| (iteration, e));
        snapshot_of(t, history, self.batch_at(t.seq), result)
    }
}

/// Counts for the `console:` line at the end.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    pub clients: u64,
    pub refused: u64,
    pub frames_sent: u64,
    /// Frames handed over that no client could take (each was busy with the previous one).
    pub frames_skipped: u64,
}

/// The publisher (see the module doc).
pub struct Publisher<'q> {
    listener: UnixListener,
    side: PublisherSide<'q>,
    result: &'q OnceLock<RunResult>,
    clients: Vec<Client>,
    run: RunState,
    /// Frames handed over whose record has not been drained yet.
    held: VecDeque<FrameSlot>,
    message: Vec<u8>,
    pub stats: Stats,
}

impl<'q> Publisher<'q> {
    pub fn new(
        listener: UnixListener,
        side: PublisherSide<'q>,
        result: &'q OnceLock<RunResult>,
    ) -> Publisher<'q> {
        Publisher {
            listener,
            side,
            result,
            clients: Vec::with_capacity(MAX_CLIENTS),
            run: RunState::default(),
            held: VecDeque::new(),
            message: Vec::new(),
            stats: Stats::default(),
        }
    }

    fn accept(&mut self) {
        loop {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    if self.clients.len() >= MAX_CLIENTS || stream.set_nonblocking(true).is_err() {
                        self.stats.refused += 1;
                        continue;
                    }
                    self.stats.clients += 1;
                    let mut c = Client {
                        stream,
                        pending: Vec::new(),
                        at: 0,
                    };
                    c.give(&feed::HELLO);
                    self.clients.push(c);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                // WouldBlock: nobody else is waiting; any other error: try again next pass.
                Err(_) => return,
            }
        }
    }

    /// Sends what each socket takes; drops the clients that closed or failed.
    fn flush(&mut self) {
        self.clients
            .retain_mut(|c| !c.closed() && c.flush().is_ok());
    }

    /// The message in `self.message` to every idle client; whether one took it.
    fn offer(&mut self) -> bool {
        let mut taken = false;
        for c in self.clients.iter_mut().filter(|c| c.idle()) {
            c.give(&self.message);
            taken = true;
        }
        taken
    }

    /// One snapshot for the frame in `slot`, if any client is idle.
    fn publish(&mut self, slot: &FrameSlot, t: &Telemetry) {
        if !self.clients.iter().any(Client::idle) {
            self.stats.frames_skipped += 1;
            return;
        }
        let mut snapshot = self.run.snapshot(t, None);
        let info = feed::FrameInfo {
            seq: slot.seq,
            t_us: slot.t_us,
            width: slot.width,
            height: slot.height,
            format: feed::FORMAT_YUYV.to_string(),
        };
        // A frame that was not copied whole (larger than the buffers) is not sent.
        let frame = if slot.data().len() == info.len() && !info.is_empty() {
            snapshot.frame = Some(info);
            slot.data()
        } else {
            &[]
        };
        self.message.clear();
        if let Err(e) = feed::encode_message(&snapshot, frame, &mut self.message) {
            eprintln!("servo: warning: console: cannot encode a snapshot: {e}");
            return;
        }
        if self.offer() {
            self.stats.frames_sent += 1;
        }
    }

    /// The frames handed over whose record has been drained; the rest stay held.
    fn frames(&mut self) {
        while let Some(slot) = self.side.take() {
            self.held.push_back(slot);
        }
        let latest = self.run.latest().map(|t| t.seq);
        while let Some(slot) = self.held.pop_front() {
            if latest.is_none_or(|l| slot.seq > l) {
                // Its record is on its way (the loop queues it before the frame).
                self.held.push_front(slot);
                break;
            }
            // A frame whose record was dropped (the logger's queue was full) is not shown.
            if let Some(t) = self.run.telemetry(slot.seq).copied() {
                self.publish(&slot, &t);
            }
            self.side.give_back(slot);
        }
    }

    /// The last message: the latest state with the result line, no frame; then every
    /// connection closed (each client gets at most [`FINISH_BOUND`] to take it).
    fn last_message(&mut self) {
        while let Some(slot) = self.held.pop_front() {
            self.side.give_back(slot);
        }
        self.side.set_connected(false);
        self.accept();
        let result = self.result.get();
        let line = result.map(|r| r.to_string());
        let mut snapshot = match self.run.latest() {
            Some(t) => self.run.snapshot(t, line.as_deref()),
            // A run that ended before its first frame.
            None => {
                let t = Telemetry::new(0, 0, servo::control::State::Acquire, [0.0; 5]);
                snapshot_of(&t, std::iter::empty(), None, line.as_deref())
            }
        };
        // A fault the host reported (link, camera) is the run's, not in a record.
        if let Some(Ending::Fault(reason)) = result.map(|r| r.ending) {
            snapshot.fault = Some(reason.as_str().to_string());
        }
        let mut last = Vec::new();
        if let Err(e) = feed::encode_message(&snapshot, &[], &mut last) {
            eprintln!("servo: warning: console: cannot encode the last message: {e}");
            self.clients.clear();
            return;
        }
        let deadline = Instant::now() + FINISH_BOUND;
        let mut given = vec![false; self.clients.len()];
        loop {
            self.clients
                .iter_mut()
                .zip(given.iter_mut())
                .filter(|(c, g)| c.idle() && !**g)
                .for_each(|(c, g)| {
                    c.give(&last);
                    *g = true;
                });
            let mut failed = Vec::new();
            for (i, c) in self.clients.iter_mut().enumerate() {
                if c.flush().is_err() {
                    failed.push(i);
                }
            }
            for i in failed.into_iter().rev() {
                self.clients.remove(i);
                given.remove(i);
            }
            let waiting: Vec<usize> = (0..self.clients.len())
                .filter(|&i| !(given[i] && self.clients[i].idle()))
                .collect();
            let left = deadline.saturating_duration_since(Instant::now());
            if waiting.is_empty() || left.is_zero() {
                break;
            }
            let mut fds: Vec<nix::poll::PollFd> = waiting
                .iter()
                .map(|&i| {
                    nix::poll::PollFd::new(
                        self.clients[i].stream.as_fd(),
                        nix::poll::PollFlags::POLLOUT,
                    )
                })
                .collect();
            let ms = u16::try_from(left.as_millis().max(1)).unwrap_or(u16::MAX);
            if nix::poll::poll(&mut fds, nix::poll::PollTimeout::from(ms)).is_err() {
                break;
            }
        }
        // Dropping closes every connection (the consoles read EOF).
        self.clients.clear();
    }
}

impl Observer for Publisher<'_> {
    fn record(&mut self, r: &Record) {
        self.run.record(r);
    }

    fn after_records(&mut self) {
        self.accept();
        self.flush();
        self.frames();
        self.flush();
        self.side.set_connected(!self.clients.is_empty());
    }

    fn finish(&mut self) {
        self.last_message();
        let s = self.stats;
        eprintln!(
            "console: clients={} refused={} frames_sent={} frames_skipped={}",
            s.clients, s.refused, s.frames_sent, s.frames_skipped
        );
    }
}

/// The wire's snapshot of one record (see `servo::feed::Snapshot`).
fn snapshot_of(
    t: &Telemetry,
    history: impl Iterator<Item = (u32, f32)>,
    batch: Option<&[u8]>,
    result: Option<&str>,
) -> feed::Snapshot {
    feed::Snapshot {
        frame: None,
        state: t.state.as_str().to_string(),
        iteration: t.iteration,
        error_px: t.error_px,
        markers: t.markers.map(|m| {
            m.map(|b| feed::MarkerPoint {
                cx: b.cx,
                cy: b.cy,
                area: b.area,
            })
        }),
        theta_deg: t.theta_deg,
        last_command: batch.map(command_text),
        history: history
            .map(|(iteration, error_px)| feed::IterationError {
                iteration,
                error_px,
            })
            .collect(),
        fault: t.fault.map(|f| f.as_str().to_string()),
        result: result.map(str::to_string),
    }
}

/// `MJ 0,2,0,0,0\rER\r` → `MJ 0,2,0,0,0; ER` (the feed's `last_command`).
fn command_text(batch: &[u8]) -> String {
    batch
        .split(|&b| b == b'\r')
        .filter(|c| !c.is_empty())
        .map(|c| String::from_utf8_lossy(c).into_owned())
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests;
