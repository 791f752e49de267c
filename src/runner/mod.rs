//! The look-and-move runner: the one per-frame sequence, for every host.
//!
//! Owns: [`Runner::step`] — next frame (the only blocking call; its timeout is the camera
//! watchdog) → perception → the replies read since the last frame (one [`ReplyIntake`] for the
//! whole run) → [`Controller::step`] → the guarded batch written to the link — and the end of
//! a run ([`Ending`], [`RunResult`] with the result line, the [`Failure`] behind a fault). A
//! camera, frame, link or reply failure puts the controller in Fault, so nothing is sent
//! again. A bad frame (a flagged or short buffer) is skipped before perception and counted;
//! too many in a window are a camera failure ([`CameraLimits`], kept by the seams). Hosts add only their edges, through [`Edges`] (which may hold a batch back:
//! [`Release`]) and the [`FrameReport`] each step
//! returns: the firmware its pacing, latency clock, telemetry queue, signals and systemd;
//! `servo-tools sim`/`eval` the invariant checker and episode records; `collect` its babbling
//! moves through [`Seams::request`] under the same handshake rules.
//! Never: allocates, reads a clock, or writes a byte the controller did not release.
//!
//! The same run on the same inputs gives the same bytes: a recorded run can be replayed.

pub mod ending;
pub mod intake;
pub mod seams;

pub use ending::{Ending, Failure, RunResult, StopReason};
pub use intake::{ReplyIntake, ReplyTrouble};
pub use seams::{BadFrameLimit, CameraCounts, CameraLimits, Seams, ER_LINE, MAX_BAD_FRAME_WINDOW};

use servo_hal::link::{ByteLink, Frame, FrameSource};
use servo_hal::reply::ErReply;

use crate::control::{
    ApproachPolicy, Batch, Controller, FaultReason, LearnedApproach, LearnedPlane, PlanePolicy,
    State, Telemetry,
};
use crate::perception::{Features, FrameError, Gate, Perception};

/// Frame → features: the firmware's [`Perception`], or a replay's recorded features (a
/// recording made without frames: `servo-tools replay`). Everything else in the sequence is
/// the same code whichever is used.
pub trait Perceive {
    fn perceive(&mut self, frame: &Frame<'_>) -> Result<Features, FrameError>;
    /// Where the controller says the effector's marker can be on the next frames (issue 24;
    /// recorded features were chosen under it already: nothing to do for them).
    fn set_effector_gate(&mut self, gate: Option<Gate>) {
        let _ = gate;
    }
}

impl Perceive for Perception {
    fn perceive(&mut self, frame: &Frame<'_>) -> Result<Features, FrameError> {
        self.process(frame)
    }
    fn set_effector_gate(&mut self, gate: Option<Gate>) {
        Perception::set_effector_gate(self, gate);
    }
}

/// What a host's [`Edges::release`] lets happen to a batch the controller released.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Release {
    /// Write it (the default).
    Send,
    /// Write it; the host blocked for a while before saying so (an operator's confirmation),
    /// during which frame time may have run on (a live camera): the next frame's gap is not
    /// taken for a camera fault, and the move's reply deadline and shortest time count from
    /// that frame instead of the decision frame.
    SendAfterPause,
    /// Do not write it: the run ends here with [`Ending::Stopped`] with this reason and
    /// nothing is sent again (a dry run's first batch, an operator's `q` at a step-by-step
    /// confirmation).
    Stop(StopReason),
}

/// A host's hooks inside the frame sequence (all default to nothing: every batch is sent).
pub trait Edges {
    /// The camera call returned `frame`; perception has not run yet (pacing, the latency
    /// clock's start).
    fn frame_arrived(&mut self, frame: &Frame<'_>) {
        let _ = frame;
    }
    /// The controller released `batch` (guarded, about to be written) with its record of the
    /// frame (the decision: `telemetry.sent_deg` is set for a motion): the host may hold it
    /// back ([`Release::Stop`]); it may block (an operator's confirmation). Called for every
    /// non-empty batch, before the write.
    fn release(&mut self, batch: &[u8], telemetry: &Telemetry) -> Release {
        let _ = (batch, telemetry);
        Release::Send
    }
    /// The frame's batch was written: the write call returned (the latency clock's stop).
    fn batch_written(&mut self) {}
}

/// No edges.
impl Edges for () {}

/// Limits a host sets on a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// Longest wait for a frame (µs, the camera watchdog); 0 = do not wait.
    pub camera_timeout_us: u32,
    /// End with [`Ending::MaxFrames`] after this many frames.
    pub max_frames: Option<u64>,
    /// Bad frames tolerated and the first frame's timeout, given to the seams when the run
    /// is built ([`Seams::set_camera_limits`]; the first-frame timeout applies only if no
    /// frame was pulled through the seams yet).
    pub camera: CameraLimits,
}

/// What one frame did.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameReport {
    /// Perception's output for the frame.
    pub features: Features,
    /// The ER reply read with the frame.
    pub reply: Option<ErReply>,
    /// The bytes written to the link on this frame (empty if none, or if the write failed).
    pub written: Batch,
    /// The controller's record of the frame.
    pub telemetry: Telemetry,
    /// The run ended on this frame.
    pub ending: Option<Ending>,
}

/// What [`Runner::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step<'r> {
    /// A frame went through the sequence (the run may have ended on it: see its `ending`).
    /// The report lives in the runner until the next step.
    Frame(&'r FrameReport),
    /// The run had ended, or ended before a frame went through (stop, frame limit, camera or
    /// perception failure).
    Ended(Ending),
}

/// One run: the seams, the perception and the controller (see the module doc).
pub struct Runner<
    'p,
    F: FrameSource,
    L: ByteLink,
    A = LearnedApproach,
    P = LearnedPlane,
    V = Perception,
> {
    seams: Seams<F, L>,
    perception: &'p mut V,
    controller: Controller<A, P>,
    options: RunOptions,
    error_px: Option<[f32; 2]>,
    ending: Option<Ending>,
    /// Why the host asked the run to stop (its first request).
    stop_reason: Option<StopReason>,
    /// Iterations the controller counted for a motion batch the host held back (never sent).
    withheld_iterations: u32,
    /// The last frame's report (built in place: no copy of it per frame).
    report: FrameReport,
}

impl<'p, F: FrameSource, L: ByteLink, A: ApproachPolicy, P: PlanePolicy> Runner<'p, F, L, A, P> {
    /// A run on `seams` (whose intake may already hold the start-up handshake's state).
    pub fn new(
        seams: Seams<F, L>,
        perception: &'p mut Perception,
        controller: Controller<A, P>,
        options: RunOptions,
    ) -> Self {
        Runner::with_perceive(seams, perception, controller, options)
    }
}

impl<'p, F: FrameSource, L: ByteLink, A: ApproachPolicy, P: PlanePolicy, V: Perceive>
    Runner<'p, F, L, A, P, V>
{
    /// [`Runner::new`] with another frame → features stage (a replay's recorded features).
    pub fn with_perceive(
        seams: Seams<F, L>,
        perception: &'p mut V,
        controller: Controller<A, P>,
        options: RunOptions,
    ) -> Self {
        let mut seams = seams;
        seams.set_camera_limits(options.camera);
        Runner {
            seams,
            perception,
            controller,
            options,
            error_px: None,
            ending: None,
            stop_reason: None,
            withheld_iterations: 0,
            report: FrameReport {
                features: Features::default(),
                reply: None,
                written: Batch::new(),
                telemetry: Telemetry::new(0, 0, State::Acquire, [0.0; 5]),
                ending: None,
            },
        }
    }

    pub fn controller(&self) -> &Controller<A, P> {
        &self.controller
    }
    pub fn seams(&self) -> &Seams<F, L> {
        &self.seams
    }
    pub fn seams_mut(&mut self) -> &mut Seams<F, L> {
        &mut self.seams
    }
    /// The seams, the perception and the controller back (to inspect them, or to start
    /// another run on the same seams).
    pub fn into_parts(self) -> (Seams<F, L>, &'p mut V, Controller<A, P>) {
        (self.seams, self.perception, self.controller)
    }

    /// No new command from now on; the run ends ([`Ending::Stopped`] with `why`) once the
    /// outstanding reply has arrived (or faults if its deadline passes). The first request's
    /// reason is the one kept.
    pub fn request_stop(&mut self, why: StopReason) {
        self.stop_reason.get_or_insert(why);
        self.controller.request_stop();
    }

    /// The run's ending, once it has one.
    pub fn ending(&self) -> Option<Ending> {
        self.ending
    }

    /// The numbers of the run so far (its result once it has ended).
    pub fn result(&self) -> RunResult {
        RunResult {
            ending: self.ending.unwrap_or(Ending::Stopped(StopReason::NotEnded)),
            iterations: self
                .controller
                .iteration()
                .saturating_sub(self.withheld_iterations),
            frames: self.seams.frames(),
            error_px: self.error_px,
            convergences: (self.controller.settings().run.mode == crate::control::RunMode::Track)
                .then(|| self.controller.convergences()),
        }
    }

    /// Bad frames skipped, sequence gaps and frames dropped in them, so far.
    pub fn camera_counts(&self) -> CameraCounts {
        self.seams.camera_counts()
    }

    /// The failure behind a camera, frame, link or reply fault.
    pub fn failure(&self) -> Option<&seams::SeamFailure<F, L>> {
        self.seams.failure()
    }

    /// One frame through the sequence, without edges.
    pub fn step(&mut self) -> Step<'_> {
        self.step_with(&mut ())
    }

    /// Steps until the run ends; returns its result.
    pub fn run_to_end(&mut self) -> RunResult {
        while !matches!(self.step(), Step::Ended(_)) {}
        self.result()
    }

    /// One frame through the sequence (see the module doc), calling the host's `edges`.
    pub fn step_with(&mut self, edges: &mut impl Edges) -> Step<'_> {
        if let Some(e) = self.ending {
            return Step::Ended(e);
        }
        let c = &self.controller;
        if c.stop_requested() && c.is_idle() && c.state() != State::Fault {
            let why = self.stop_reason.unwrap_or(StopReason::Signal);
            return self.end(Ending::Stopped(why));
        }
        if self
            .options
            .max_frames
            .is_some_and(|max| self.seams.frames() >= max)
        {
            return self.end(Ending::MaxFrames);
        }

        // 1. The next frame (bad frames skipped and counted by the seams), 2. perception,
        // the effector's candidates held to where the controller says it can be.
        self.perception
            .set_effector_gate(self.controller.effector_gate());
        let features = loop {
            if self.seams.next_in_startup_grace() {
                // The camera's start-up (see `CameraLimits`): the gap before this frame is
                // its warm-up, bounded by the first-frame timeout of the wait.
                self.controller.excuse_frame_gap();
            }
            let frame = match self.seams.next_frame(self.options.camera_timeout_us) {
                Ok(Some(f)) => f,
                Ok(None) => continue,
                Err(reason) => return self.fault_before_frame(reason),
            };
            edges.frame_arrived(&frame);
            match self.perception.perceive(&frame) {
                Ok(f) => break f,
                Err(error) => {
                    let seq = frame.seq;
                    self.seams.record(Failure::Frame { seq, error });
                    return self.fault_before_frame(FaultReason::Camera);
                }
            }
        };
        // 3. The replies that arrived since the last frame (never blocks).
        let reply = match self.seams.poll_reply() {
            Ok(r) => r,
            Err(reason) => return self.fault_before_frame(reason),
        };
        // 4. The controller decides; 5. its guarded bytes go to the wire.
        let iterations_before = self.controller.iteration();
        let out = self.controller.step(&features, reply);
        if let (Some(r), Some(FaultReason::ArmError)) = (reply, self.controller.fault_reason()) {
            // The operator needs the code, not only "arm_error".
            self.seams.record(Failure::Arm { code: r.code });
        }
        let mut written = out.batch;
        let mut ending = None;
        let release = if written.is_empty() {
            Release::Send
        } else {
            edges.release(&written, &out.telemetry)
        };
        if release == Release::SendAfterPause {
            self.controller.host_paused();
            self.seams.host_paused();
        }
        if let Release::Stop(why) = release {
            // Held back by the host: nothing is written, and nothing will be (the controller
            // still waits for the reply of a batch that never went out: the run ends here).
            self.controller.request_stop();
            self.withheld_iterations = self.controller.iteration() - iterations_before;
            written.clear();
            self.stop_reason.get_or_insert(why);
            ending = Some(Ending::Stopped(why));
        } else if !written.is_empty() {
            match self.seams.write(&written) {
                Ok(()) => edges.batch_written(),
                Err(reason) => {
                    self.controller.fault(reason);
                    written.clear();
                    ending = Some(Ending::Fault(reason));
                }
            }
        }
        if let Some(e) = out.telemetry.error_px {
            self.error_px = Some(e);
        }
        if ending.is_none() {
            ending = match self.controller.state() {
                State::Done => Some(Ending::Converged),
                State::Fault => Some(Ending::Fault(
                    self.controller.fault_reason().unwrap_or(FaultReason::Guard),
                )),
                _ => None,
            };
        }
        self.ending = ending;
        self.report = FrameReport {
            features,
            reply,
            written,
            telemetry: out.telemetry,
            ending,
        };
        Step::Frame(&self.report)
    }

    fn fault_before_frame(&mut self, reason: FaultReason) -> Step<'static> {
        self.controller.fault(reason);
        self.end(Ending::Fault(reason))
    }

    fn end(&mut self, ending: Ending) -> Step<'static> {
        self.ending = Some(ending);
        Step::Ended(ending)
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod timing_tests;
