//! The run's two hardware seams and the one reply intake, with the failure that ended them.
//!
//! Owns: the camera ([`FrameSource`]) and the serial link ([`ByteLink`]) of a run, its
//! [`ReplyIntake`] (from the start-up handshake to the last frame), the count of frames
//! pulled and the time of the last one, and the [`Failure`] behind a fault seen here. Every
//! call maps a driver error to the [`FaultReason`] the run ends with (camera timeout →
//! `frame_timeout`, other camera errors → `camera`, link errors and bad replies → `link`) and
//! keeps the first failure for the operator.
//! Also the frame-paced request of a host that moves the arm outside the controller
//! ([`Seams::request`], used by `collect`): one guarded line + `ER`, frames pulled until the
//! reply under the [`Exchange`] rules (deadline, settle frames, the move's shortest time), as
//! the controller waits — but without the image's stop check (these frames are not passed to
//! perception), so with a controller that answers `ER` before the move ends, the shortest
//! move time (`control.motion_base_us` + `motion_us_per_degree`) is its margin.
//! Never: allocates, blocks except in the camera call or an explicit `wait_reply`, or sends
//! a byte it was not given (the guards decide what is sent; this only writes it).

use servo_hal::link::{ByteLink, Frame, FrameSource};
use servo_hal::reply::{ErReply, WhReply};

use crate::control::{Batch, Exchange, FaultReason, Phase, StopRule};

use super::ending::Failure;
use super::intake::ReplyIntake;

/// Bytes of serial input read per call at most (replies are a few bytes).
pub const RX_CHUNK: usize = 256;

/// The `ER` line every request ends with.
pub const ER_LINE: &[u8] = b"ER\r";

/// The failure type of a run on `F` and `L`.
pub type SeamFailure<F, L> = Failure<<F as FrameSource>::Error, <L as ByteLink>::Error>;

/// Camera + link + reply intake of one run (see the module doc).
pub struct Seams<F: FrameSource, L: ByteLink> {
    camera: F,
    link: L,
    intake: ReplyIntake,
    rx: [u8; RX_CHUNK],
    frames: u64,
    last_t_us: Option<u64>,
    failure: Option<SeamFailure<F, L>>,
}

impl<F: FrameSource, L: ByteLink> Seams<F, L> {
    pub fn new(camera: F, link: L) -> Self {
        Seams {
            camera,
            link,
            intake: ReplyIntake::new(),
            rx: [0; RX_CHUNK],
            frames: 0,
            last_t_us: None,
            failure: None,
        }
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

    /// The next frame, waiting up to `timeout_us` (the camera watchdog).
    pub fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, FaultReason> {
        match self.camera.next_frame(timeout_us) {
            Ok(frame) => {
                self.frames += 1;
                self.last_t_us = Some(frame.t_us);
                Ok(frame)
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

    /// Writes `bytes` (already released by the guards).
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), FaultReason> {
        match self.link.write_all(bytes) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.link_failed(e)),
        }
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
        self.write(&batch)?;
        let mut exchange = Exchange::new();
        let mut sent_at: Option<u64> = self.last_t_us;
        if let Some(t) = sent_at {
            exchange.sent(t, span_us, min_motion_us);
        }
        loop {
            let t_us = self.next_frame(frame_timeout_us)?.t_us;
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

    fn intake_bytes(&mut self, n: usize) -> Result<Option<ErReply>, FaultReason> {
        match self.intake.take(&self.rx[..n.min(RX_CHUNK)]) {
            Ok(r) => Ok(r),
            Err(trouble) => {
                self.record(Failure::Reply(trouble));
                Err(FaultReason::Link)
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
