//! The run's two hardware seams and the one reply intake, with the failure that ended them.
//!
//! Owns: the camera ([`FrameSource`]) and the serial link ([`ByteLink`]) of a run, its
//! [`ReplyIntake`] (from the start-up handshake to the last frame), the count of frames
//! pulled and the time of the last one, and the [`Failure`] behind a fault seen here. Every
//! call maps a driver error to the [`FaultReason`] the run ends with (camera timeout →
//! `frame_timeout`, other camera errors → `camera`, link errors and bad replies → `link`) and
//! keeps the first failure for the operator.
//! Camera habits: a bad frame ([`FrameSource::is_bad_frame`]: a flagged or short buffer) is
//! skipped and counted, and the run faults (`camera`) only when more than
//! [`BadFrameLimit::max`] of the last [`BadFrameLimit::window`] pulls were bad; a sequence gap
//! (`seq` jumping by more than one: frames the camera dropped) is counted, never a fault; the
//! first [`CameraLimits::startup_grace_frames`] frames of the seams each get the longer
//! first-frame timeout (a camera warming up, settling its exposure and bandwidth after
//! STREAMON), and the runner has the controller's frame watchdog excuse the gaps between
//! them. The counts are [`CameraCounts`]; the gap a host's pause makes (`--step`:
//! [`Seams::host_paused`]) is not among them.
//! Also the frame-paced request of a host that moves the arm outside the controller
//! ([`Seams::request`], used by `collect`): one guarded line + `ER`, frames pulled until the
//! reply under the [`Exchange`] rules (deadline, settle frames, the move's shortest time), as
//! the controller waits — but without the image's stop check (these frames are not passed to
//! perception), so with a controller that answers `ER` before the move ends, the shortest
//! move time (`control.motion_base_us` + `motion_us_per_degree`) is its margin.
//! Replies are counted per request: every `ER` line written through the seams asks for one
//! reply, and a reply beyond that count — a second one in the same read, a stray one read on
//! a later frame, one that was waiting before the request went out — is
//! `unexpected_reply`, whoever asked (the controller, the start-up handshake, `collect`),
//! however the bytes were split across reads. [`Seams::request`] looks at the link before it
//! writes, so a reply already waiting is not taken for the answer to what it sends.
//! Never: allocates, blocks except in the camera call or an explicit `wait_reply`, or sends
//! a byte it was not given (the guards decide what is sent; this only writes it).

use servo_hal::link::{ByteLink, Frame, FrameSource};
use servo_hal::reply::{ErReply, WhReply};

use crate::control::{Batch, Exchange, FaultReason, Phase, StopRule};

use super::ending::Failure;
use super::intake::{ReplyIntake, ReplyTrouble};

/// Good frames after a host's pause within which its sequence gap is expected (more than
/// the 32 buffers V4L2 queues at most, `VIDEO_MAX_FRAME`).
pub const PAUSE_FRAMES: u8 = 33;

/// Bytes of serial input read per call at most (replies are a few bytes).
pub const RX_CHUNK: usize = 256;

/// The `ER` line every request ends with.
pub const ER_LINE: &[u8] = b"ER\r";

/// The most bad frames tolerated in a sliding window of pulls: more than `max` bad frames in
/// the last `window` pulls (good and bad alike) is a camera fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadFrameLimit {
    /// Bad frames tolerated in the window (`max < window`).
    pub max: u16,
    /// Pulls the window spans, `1..=MAX_BAD_FRAME_WINDOW`.
    pub window: u16,
}

/// Largest [`BadFrameLimit::window`] (the window is a fixed bit set).
pub const MAX_BAD_FRAME_WINDOW: u16 = 256;

impl BadFrameLimit {
    /// No bad frame tolerated: the first one is a fault (the behaviour before bad frames
    /// were told apart).
    pub const NONE: BadFrameLimit = BadFrameLimit { max: 0, window: 1 };
    /// The firmware's default: up to 5 bad frames in any 100 pulls (a webcam flags one buffer
    /// now and then; a cable or sensor going bad flags most of them).
    pub const DEFAULT: BadFrameLimit = BadFrameLimit {
        max: 5,
        window: 100,
    };
}

/// The camera's habits counted over the seams' life. A bad frame is taken to have used one
/// sequence number (a flagged V4L2 buffer has its own): the numbers the bad frames since the
/// last good one used are not counted as dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CameraCounts {
    /// Bad frames skipped ([`FrameSource::is_bad_frame`]).
    pub bad_frames: u64,
    /// Sequence gaps: a frame whose `seq` is more than one past the previous frame's.
    pub gaps: u64,
    /// Frames missing in those gaps (the camera dropped them).
    pub dropped: u64,
}

/// What the seams allow the camera (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CameraLimits {
    /// The sliding window of bad frames.
    pub bad_frames: BadFrameLimit,
    /// Timeout of each pull (µs) until `startup_grace_frames` frames have come; later pulls
    /// use the caller's timeout. Taken only when it is longer than the caller's.
    pub first_frame_timeout_us: u32,
    /// The camera's start-up: the first this many frames of the seams (≥ 1) may each take
    /// up to `first_frame_timeout_us`, and the gaps between them are not judged by the frame
    /// watchdog (`control.frame_timeout_us`); the normal watchdogs from the next frame on.
    pub startup_grace_frames: u16,
}

impl CameraLimits {
    /// No bad frame tolerated, no longer first-frame timeout, no start-up grace.
    pub const STRICT: CameraLimits = CameraLimits {
        bad_frames: BadFrameLimit::NONE,
        first_frame_timeout_us: 0,
        startup_grace_frames: 1,
    };

    /// The firmware's default start-up grace: 5 frames (a sixth of a second at 30 Hz once
    /// the camera runs; a webcam settling after STREAMON delivers its first few frames late:
    /// 367 ms between the first two was seen).
    pub const DEFAULT_STARTUP_GRACE_FRAMES: u16 = 5;
}

/// The last [`MAX_BAD_FRAME_WINDOW`] pulls, one bit each (1 = bad).
#[derive(Clone, Copy, Debug, Default)]
struct PullWindow {
    bits: [u64; (MAX_BAD_FRAME_WINDOW / 64) as usize],
    /// Pulls recorded (the next bit to write is `pulls % window`).
    pulls: u64,
}

impl PullWindow {
    /// Records one pull; returns the bad pulls among the last `window`.
    fn record(&mut self, bad: bool, window: u16) -> u16 {
        let window = u64::from(window.clamp(1, MAX_BAD_FRAME_WINDOW));
        let at = (self.pulls % window) as usize;
        let (word, bit) = (at / 64, at % 64);
        if bad {
            self.bits[word] |= 1 << bit;
        } else {
            self.bits[word] &= !(1 << bit);
        }
        self.pulls += 1;
        let live = self.pulls.min(window) as usize;
        let mut n = 0u32;
        for (k, w) in self.bits.iter().enumerate() {
            let lo = k * 64;
            if lo >= live {
                break;
            }
            let span = (live - lo).min(64);
            let mask = if span == 64 {
                u64::MAX
            } else {
                (1u64 << span) - 1
            };
            n += (w & mask).count_ones();
        }
        n as u16
    }
}

/// The failure type of a run on `F` and `L`.
pub type SeamFailure<F, L> = Failure<<F as FrameSource>::Error, <L as ByteLink>::Error>;

/// Camera + link + reply intake of one run (see the module doc).
pub struct Seams<F: FrameSource, L: ByteLink> {
    camera: F,
    link: L,
    intake: ReplyIntake,
    /// `ER` requests written and not answered yet (one outstanding at most, by the
    /// controller's and the hosts' rules; counted, not assumed).
    asked: u32,
    rx: [u8; RX_CHUNK],
    frames: u64,
    last_t_us: Option<u64>,
    last_seq: Option<u32>,
    /// Bad frames pulled since the last good one (each had a sequence number of its own).
    bad_since_good: u32,
    /// Good frames still to come after the host's pause ([`Seams::host_paused`]) within
    /// which the first sequence gap is the pause's, not the camera's.
    pause_frames_left: u8,
    limits: CameraLimits,
    window: PullWindow,
    counts: CameraCounts,
    failure: Option<SeamFailure<F, L>>,
}

impl<F: FrameSource, L: ByteLink> Seams<F, L> {
    pub fn new(camera: F, link: L) -> Self {
        Seams {
            camera,
            link,
            intake: ReplyIntake::new(),
            asked: 0,
            rx: [0; RX_CHUNK],
            frames: 0,
            last_t_us: None,
            last_seq: None,
            bad_since_good: 0,
            pause_frames_left: 0,
            limits: CameraLimits::STRICT,
            window: PullWindow::default(),
            counts: CameraCounts::default(),
            failure: None,
        }
    }

    /// What the camera is allowed from now on (bad frames, first-frame timeout).
    pub fn set_camera_limits(&mut self, limits: CameraLimits) {
        self.limits = limits;
        self.window = PullWindow::default();
    }

    /// The limits in force.
    pub fn camera_limits(&self) -> CameraLimits {
        self.limits
    }

    /// The host held the loop (an operator's confirmation in `--step`): a live camera went
    /// on capturing, its driver queued what its buffers held and had nowhere to put the
    /// rest. The first sequence gap within the next [`PAUSE_FRAMES`] good frames (the queued
    /// ones come first; V4L2 queues at most 32 buffers) is the pause's and is not counted as
    /// dropped frames.
    pub fn host_paused(&mut self) {
        self.pause_frames_left = PAUSE_FRAMES;
    }

    /// Bad frames, sequence gaps and dropped frames so far.
    pub fn camera_counts(&self) -> CameraCounts {
        self.counts
    }

    pub fn camera(&self) -> &F {
        &self.camera
    }
    pub fn camera_mut(&mut self) -> &mut F {
        &mut self.camera
    }
    pub fn link(&self) -> &L {
        &self.link
    }
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }
    /// Both seams back, for a host that is done with the run.
    pub fn into_parts(self) -> (F, L) {
        (self.camera, self.link)
    }

    /// Frames pulled so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Timestamp of the last frame pulled.
    pub fn last_frame_t_us(&self) -> Option<u64> {
        self.last_t_us
    }

    /// The next frame is one of the camera's start-up frames after its first (the 2nd to
    /// the `startup_grace_frames`-th): the gap before it is the camera's warm-up.
    pub fn next_in_startup_grace(&self) -> bool {
        self.frames >= 1 && self.frames < u64::from(self.limits.startup_grace_frames)
    }

    /// The first failure seen (none while all went well).
    pub fn failure(&self) -> Option<&SeamFailure<F, L>> {
        self.failure.as_ref()
    }

    /// Keep `failure` unless an earlier one is kept already.
    pub fn record(&mut self, failure: SeamFailure<F, L>) {
        if self.failure.is_none() {
            self.failure = Some(failure);
        }
    }

    /// The next frame, waiting up to `timeout_us` (the camera watchdog; until the start-up
    /// grace's frames have come, up to the longer first-frame timeout). `Ok(None)`: the camera
    /// gave a bad frame, skipped and counted (pull again); `Err`: the run must end (a timeout,
    /// a broken camera, or more bad frames in the window than the limit allows).
    pub fn next_frame(&mut self, timeout_us: u32) -> Result<Option<Frame<'_>>, FaultReason> {
        let timeout_us = if self.frames < u64::from(self.limits.startup_grace_frames.max(1)) {
            timeout_us.max(self.limits.first_frame_timeout_us)
        } else {
            timeout_us
        };
        let limit = self.limits.bad_frames;
        match self.camera.next_frame(timeout_us) {
            Ok(frame) => {
                self.window.record(false, limit.window);
                self.frames += 1;
                self.last_t_us = Some(frame.t_us);
                if let Some(last) = self.last_seq {
                    let step = frame.seq.wrapping_sub(last);
                    // Each bad frame pulled since `last` took one number; a step back (a
                    // restarted stream) is not a gap.
                    let missing = step.saturating_sub(1 + self.bad_since_good);
                    if step < 1 << 31 && missing > 0 {
                        if self.pause_frames_left > 0 {
                            // The frames a driver had no free buffer for while the host held
                            // the loop (the operator's pause): not the camera's drop.
                            self.pause_frames_left = 0;
                        } else {
                            self.counts.gaps += 1;
                            self.counts.dropped += u64::from(missing);
                        }
                    }
                }
                self.pause_frames_left = self.pause_frames_left.saturating_sub(1);
                self.last_seq = Some(frame.seq);
                self.bad_since_good = 0;
                Ok(Some(frame))
            }
            Err(e) if F::is_bad_frame(&e) => {
                self.counts.bad_frames += 1;
                self.bad_since_good = self.bad_since_good.saturating_add(1);
                let bad = self.window.record(true, limit.window);
                if bad > limit.max {
                    // Fields only: `frame` of the other arm still borrows the camera.
                    if self.failure.is_none() {
                        self.failure = Some(Failure::BadFrames {
                            bad,
                            window: limit.window,
                            max: limit.max,
                            last: e,
                        });
                    }
                    return Err(FaultReason::Camera);
                }
                Ok(None)
            }
            Err(e) => {
                let reason = if F::is_timeout(&e) {
                    FaultReason::FrameTimeout
                } else {
                    FaultReason::Camera
                };
                if self.failure.is_none() {
                    self.failure = Some(Failure::Camera(e));
                }
                Err(reason)
            }
        }
    }

    /// The reply completed by the bytes already received (never blocks).
    pub fn poll_reply(&mut self) -> Result<Option<ErReply>, FaultReason> {
        let n = match self.link.read_available(&mut self.rx) {
            Ok(n) => n,
            Err(e) => return Err(self.link_failed(e)),
        };
        self.intake_bytes(n)
    }

    /// Waits up to `timeout_us` for reply bytes (one read call; the host owns any wall-clock
    /// deadline over several calls). `Ok(None)` when no complete reply came.
    pub fn wait_reply(&mut self, timeout_us: u32) -> Result<Option<ErReply>, FaultReason> {
        let n = match self.link.read_timeout(&mut self.rx, timeout_us) {
            Ok(n) => n,
            Err(e) => return Err(self.link_failed(e)),
        };
        self.intake_bytes(n)
    }

    /// Waits up to `timeout_us` for the reply to an outstanding `WH` (one read call, like
    /// [`Seams::wait_reply`]). `Ok(None)` when no complete reply came.
    pub fn wait_wh(&mut self, timeout_us: u32) -> Result<Option<WhReply>, FaultReason> {
        let n = match self.link.read_timeout(&mut self.rx, timeout_us) {
            Ok(n) => n,
            Err(e) => return Err(self.link_failed(e)),
        };
        match self.intake.take_wh(&self.rx[..n.min(RX_CHUNK)]) {
            Ok(r) => Ok(r),
            Err(trouble) => {
                self.record(Failure::Reply(trouble));
                Err(FaultReason::Link)
            }
        }
    }

    /// The bytes of a reply line received but not yet terminated (for messages).
    pub fn pending_reply(&self) -> &[u8] {
        self.intake.pending()
    }

    /// Writes `bytes` (already released by the guards); each `ER` line in them asks for one
    /// reply.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), FaultReason> {
        match self.link.write_all(bytes) {
            Ok(()) => {
                self.asked = self.asked.saturating_add(er_lines(bytes));
                Ok(())
            }
            Err(e) => Err(self.link_failed(e)),
        }
    }

    /// `ER` requests written and not answered yet.
    pub fn replies_due(&self) -> u32 {
        self.asked
    }

    /// A request outside the controller: writes `line` (a guarded command line, or empty for
    /// a bare `ER`) followed by `ER` in one write, then pulls frames until the reply arrived
    /// and `settle_frames` more have passed ([`Exchange`] rules; the deadline is `span_us` of
    /// frame time from the last frame pulled before the write), and at least `min_motion_us`
    /// of frame time since the write (the move's shortest time: a controller that answers
    /// `ER` at once is not trusted before it; not so by the deadline → `no_stop`). The next
    /// frame pulled is the first one the host may measure on. A non-zero code is a fault
    /// (`arm_error`, the code kept in the failure); a line that does not fit one batch is
    /// `guard`.
    pub fn request(
        &mut self,
        line: &[u8],
        span_us: u64,
        settle_frames: u16,
        min_motion_us: u64,
        frame_timeout_us: u32,
    ) -> Result<(), FaultReason> {
        let mut batch: Batch = Batch::new();
        if batch.extend_from_slice(line).is_err() || batch.extend_from_slice(ER_LINE).is_err() {
            return Err(FaultReason::Guard);
        }
        // A reply already waiting was asked by nobody: it must not pass for this one's.
        self.poll_reply()?;
        self.write(&batch)?;
        let mut exchange = Exchange::new();
        let mut sent_at: Option<u64> = self.last_t_us;
        if let Some(t) = sent_at {
            exchange.sent(t, span_us, min_motion_us);
        }
        loop {
            let Some(frame) = self.next_frame(frame_timeout_us)? else {
                continue;
            };
            let t_us = frame.t_us;
            if sent_at.is_none() {
                // No frame before the write: the deadline counts from the first one after.
                sent_at = Some(t_us);
                exchange.sent(t_us, span_us, min_motion_us);
            }
            let earliest = sent_at.unwrap_or(t_us).saturating_add(min_motion_us);
            let reply = self.poll_reply()?;
            // The frames are not looked at here: settle frames and the shortest move time
            // only (see the module doc).
            match exchange.frame(t_us, reply, None, &StopRule::settle(settle_frames)) {
                // The next frame the host pulls is the first decision frame.
                Ok(Phase::Replied | Phase::Settling)
                    if exchange.settle_left() == 0 && t_us >= earliest =>
                {
                    return Ok(())
                }
                Ok(Phase::Ready) => return Ok(()),
                Ok(_) => {}
                Err(reason) => {
                    match (reason, reply) {
                        (FaultReason::ArmError, Some(r)) => {
                            self.record(Failure::Arm { code: r.code })
                        }
                        (FaultReason::ReplyTimeout, _) => self.record(Failure::NoReply {
                            waited_us: t_us.saturating_sub(sent_at.unwrap_or(t_us)),
                        }),
                        _ => {}
                    }
                    return Err(reason);
                }
            }
        }
    }

    /// The bytes of one read through the intake, and the reply they completed counted
    /// against the requests written (see the module doc).
    fn intake_bytes(&mut self, n: usize) -> Result<Option<ErReply>, FaultReason> {
        match self.intake.take(&self.rx[..n.min(RX_CHUNK)]) {
            Ok(Some(r)) if self.asked == 0 => {
                self.record(Failure::Reply(ReplyTrouble::Unasked { code: r.code }));
                Err(FaultReason::UnexpectedReply)
            }
            Ok(Some(r)) => {
                self.asked -= 1;
                Ok(Some(r))
            }
            Ok(None) => Ok(None),
            Err(trouble) => {
                self.record(Failure::Reply(trouble));
                Err(match trouble {
                    // One request outstanding at most: the second reply was asked by nobody.
                    ReplyTrouble::SecondReply { .. } => FaultReason::UnexpectedReply,
                    _ => FaultReason::Link,
                })
            }
        }
    }

    fn link_failed(&mut self, e: L::Error) -> FaultReason {
        if self.failure.is_none() {
            self.failure = Some(Failure::Link(e));
        }
        FaultReason::Link
    }
}

/// The `ER` lines in bytes written (whole lines, CR-terminated, as the guards and the
/// start-up encode them).
fn er_lines(bytes: &[u8]) -> u32 {
    let lines = bytes.split(|&b| b == b'\r' || b == b'\n');
    lines.filter(|l| l.trim_ascii() == b"ER").count() as u32
}
