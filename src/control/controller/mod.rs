//! The look-and-move controller: one [`Controller::step`] per camera frame.
//!
//! Owns: the state machine of DESIGN.md §3 (Acquire, Plane, Approach, Done, Hold, Fault), the
//! motion handshake (`MJ …` + `ER` in one batch, wait for the ER reply, skip the reply's frame
//! and `settle_frames` more, decide on a later frame; the rules are [`Exchange`]'s, shared
//! with every other host that moves the arm), and the watchdogs (frame timestamps, ER reply
//! deadline, marker loss), all on frame time.
//! Never: has more than one request outstanding, sends anything that did not pass the
//! [`Guards`], sends anything at all after Fault (not even ER) or after Done, allocates, or
//! reads a clock.
//!
//! # One step
//! 1. Fault or Done: nothing happens (telemetry only).
//! 2. Frame watchdog: sequence and timestamp must increase; a timestamp gap above
//!    `frame_timeout_us` → Fault(`frame_timeout`) (not judged before a frame the host
//!    excuses: [`Controller::excuse_frame_gap`]); non-increasing → Fault(`frame_order`).
//! 3. Reply: an ER reply while one is outstanding ends the wait (code 0), or → Fault
//!    (`arm_error`); a reply while none is outstanding → Fault(`unexpected_reply`). No reply
//!    and the deadline (`reply_timeout.base_us + per_degree_us × largest |increment|`, from the
//!    frame the batch went out on) passed → Fault(`reply_timeout`). A reply on the same frame
//!    as the deadline wins.
//! 4. The reply's own frame and the next `settle_frames` frames are not decision frames, nor
//!    are the frames after them until the image agrees that the arm stopped (the effector
//!    still within `stop_still_px` on `stop_still_frames` frames in a row, where it is seen)
//!    and the move's shortest time (`motion_base_us` + `motion_us_per_degree`) has passed; not so by the
//!    move's reply deadline → Fault(`no_stop`).
//! 5. After [`Controller::request_stop`] there are no decision frames either.
//! 6. Decision, by state (transitions may chain on one frame, e.g. Acquire → Plane):
//!    - Acquire: the first decision frame sends the start handshake `[SP n\r]ER\r` (a link and
//!      arm-error check; its reply is waited for like any other). Then, when all three markers
//!      are seen → Plane.
//!    - Plane (needs object + fixed mark + effector): θ1* = plane policy (ratio object/fixed,
//!      or the image variant), clamped into joint 1's window. |θ1* − θ1| ≤
//!      `plane_tolerance_deg` → Approach; else `MJ d,0,0,0,0` with d = θ1* − θ1 clamped to
//!      ±`plane_step_bound_deg` and shortened so that the effector stays `border_margin_px`
//!      inside the image ([`super::visibility::PlaneMotion`]: image motion per degree measured
//!      on the previous joint-1 move; the first at most `plane_first_step_deg`). Shortened
//!      below 1° (and the effector not on the object): one approach move instead, pulling the
//!      effector towards the object, then the plane step again. The step that reaches θ1*
//!      (the image error above `fine_radius_px`) goes out with the first approach move in one
//!      `MJ d,dθ2,dθ3,dθ4,0` (the policy asked for gain·e less the step's measured image
//!      motion, the zone of θ1*): one iteration less than a joint-1 move and then the first
//!      approach move. Undone, it shortens the next joint-1 step and halves the next
//!      approach displacement.
//!    - Approach (needs effector + object): e = c_obj − c_g; |e| ≤ `tolerance_px` on
//!      `done_frames` consecutive decision frames → Done (no motion while counting). Else the
//!      zone from the dead-reckoned θ1, (du, dv) = gain·e clamped to the policy's range, and
//!      `MJ 0,dθ2,dθ3,dθ4,0` from the approach policy. Within `fine_radius_px`: fine_gain·e,
//!      and joints 2–3 (the wrist held) solved from the image Jacobian measured on the
//!      episode's moves ([`super::finish::LocalJacobian`]) once it predicts the move well
//!      enough; the policy is not asked then.
//!    - The object is taken as last seen clear of the effector while the effector's box
//!      overlaps it (the disc drawn over the cube bites its blob:
//!      [`super::visibility::ObjectMemory`]).
//!    - Depth ([`super::depth`], when the model has a goal fit and `depth_tolerance` > 0): the
//!      image goal is the learned effector position at the object (its centroid + offset),
//!      and within `depth_radius_px` an approach move also turns joint 1 by the part that
//!      cancels the depth error d (ln effector area against the area learned for the
//!      object's depth) and the depth change the move's image motion brings, from the depth
//!      response measured on the episode's moves (the local Jacobian's depth row; at most
//!      `depth_step_bound_deg`, a `depth_probe_deg` probe before joint 1 was measured,
//!      shortened like a plane step to keep the effector in view), with the image motion of
//!      that part taken off the approach's displacement (or the solved joints). Done then
//!      also needs |d| ≤ `depth_tolerance`, until `depth_max_moves` such moves were made
//!      (or the joint-1 part left is below 0.05°).
//!    - Undo: on the first decision frame after a move, the effector missing (the only marker
//!      that moves), last seen within 2·`border_margin_px` of the border and the other
//!      needed markers seen, means that move took it out of the image (missing elsewhere, it
//!      is occluded: the plain Hold): the exact negation of its re-parsed increments goes out
//!      (through the guards, an iteration like any move), at most `undo_limit` times per run;
//!      the next joint-1 step is then at most half as long, the next approach displacement
//!      halved. Lost again after an undo (or with the undos used up) → Hold, whose timeout is
//!      Fault(`marker_left_image`).
//!    - Hold (entered from Plane/Approach when a needed marker is missing): no motion; when the
//!      marker is seen again, back to the interrupted state on that frame; lost for longer than
//!      `marker_loss_timeout_us` (from the first frame it was missing) → Fault(`marker_lost`).
//!    - Non-finite target/increments → Fault(`non_finite`); a line the guards refuse after
//!      encoding → Fault(`guard`). A move clamped or rounded to all zeros (every increment
//!      below half the MJ resolution, or at a joint limit) sends nothing, and the next frame
//!      decides again; `max_iterations` such decisions in a row (nothing moved in between:
//!      the controller cannot get closer at this resolution or these limits) →
//!      Fault(`iteration_limit`), so a stalled episode ends instead of looking forever.
//!
//! Track mode and waiting (issue 14; `control.mode`, see `settings::RunSettings`):
//! - Acquire, on each decision frame after the start handshake without all three markers,
//!   reports what it waits for (telemetry `track.waiting`: the missing markers, since the
//!   first such frame); in once mode, waiting longer than `acquire_timeout_ms` →
//!   Fault(`acquire_timeout`, naming the missing markers). Track mode waits forever.
//! - Approach's convergence is Done in once mode; in track mode it is Watch (no motion, the
//!   convergence counted). Watch decides on every frame: the object moved (`track::MoveWatch`)
//!   → a replan, through Plane (which steps joint 1 only if θ1* left the plane tolerance, and
//!   chains to Approach otherwise), under the same handshake and guards as the first approach.
//!   Watch reports missing markers like Acquire, without a timeout (nothing moves).
//! - `max_iterations`, and the stall count, bound one episode: from the start or a replan to
//!   the convergence; [`Controller::iteration`] counts every MJ batch of the run.
//!
//! A marker counts as seen only if its blob has a positive area and finite centroid.
//! [`Controller::iteration`] counts look-and-move iterations = MJ batches released (plane
//! moves + approach moves); the start handshake is not an iteration.

use heapless::Vec;
use servo_hal::command::{Command, CommandLine};
use servo_hal::reply::ErReply;
use servo_models::{GoalFit, ServoModel};

use super::settings::RunMode;
use super::settings::{ControlSettings, Problem, SettingsError};
use super::telemetry::{
    BlobSummary, FaultReason, GuardReport, State, Telemetry, FLOOR_BLOCKED_DECISIONS,
};
use crate::control::depth;
use crate::control::evidence::{released_share, MotionEvidence, Prediction};
use crate::control::exchange::{Exchange, Phase, StopRule};
use crate::control::guards::{Guards, Refusal, Released};
use crate::control::policy::{
    ApproachContext, ApproachPolicy, LearnedApproach, LearnedPlane, PlaneContext, PlanePolicy,
};
use crate::perception::{Blob, Features, Gate, Marker};
use aim::Plan;
use keep::Keep;
use reach::{MoveKind, Reach, MIN_PLANE_STEP_DEG};

mod aim;
mod keep;
mod reach;
mod release;

/// Capacity of one step's batch (an MJ line is at most 52 bytes, ER 3, SP 6).
pub const BATCH_CAPACITY: usize = 128;
/// The bytes one step releases.
pub type Batch = Vec<u8, BATCH_CAPACITY>;

/// What one step produced: the bytes to write (already guarded) and the frame's record.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    pub batch: Batch,
    pub telemetry: Telemetry,
}

/// The look-and-move controller. `A`/`P` are the decision seams; the defaults run the
/// compiled-in networks.
#[derive(Clone)]
pub struct Controller<A = LearnedApproach, P = LearnedPlane> {
    settings: ControlSettings,
    guards: Guards,
    approach: A,
    plane: P,
    state: State,
    /// State to return to from Hold.
    resume: State,
    hold_since_us: u64,
    handshake_sent: bool,
    /// The outstanding request and the settle count (the handshake's rules).
    exchange: Exchange,
    last_frame: Option<(u32, u64)>,
    /// The host blocked after the last decision ([`Controller::host_paused`]).
    paused: bool,
    /// The gap before the next frame is the camera's start-up ([`Controller::excuse_frame_gap`]).
    gap_excused: bool,
    done_count: u16,
    iteration: u32,
    /// Decisions in a row whose move the guards left nothing of (see the module doc).
    stalled_decisions: u32,
    /// Decisions in a row whose move the floor guard dropped.
    floor_blocked: u8,
    fault: Option<FaultReason>,
    stop_requested: bool,
    last_sent_approach: Option<[f32; 3]>,
    er_line: CommandLine,
    start_batch: Batch,
    /// Track mode and waiting (see the module doc).
    keep: Keep,
    /// Visibility and undo (issue 14): see [`Reach`].
    reach: Reach,
    /// The model's depth goal (issue 14 item 2), if it has one.
    goal: Option<GoalFit>,
    /// The motion-evidence rule and the effector's gate (issue 24).
    evidence: MotionEvidence,
    /// Hold saw only refused (implausible) candidates for the effector: its timeout says so.
    hold_refused: bool,
}

impl Controller<LearnedApproach, LearnedPlane> {
    /// The thesis controller with the networks of `model` (checked here; a bad net is a
    /// `SettingsError` naming it, e.g. `model.approach[1][2]`). Any lifetime of `model` is
    /// accepted (the nets are copied into fixed-size matrices once).
    pub fn new(settings: &ControlSettings, model: &ServoModel) -> Result<Self, SettingsError> {
        settings.validate()?;
        let approach = LearnedApproach::new(model)?;
        let plane = LearnedPlane::new(model, settings.plane_net)?;
        Ok(Self::with_policies(settings, approach, plane)?.with_goal(model.goal))
    }
}

fn usable(b: Option<&Blob>) -> Option<&Blob> {
    b.filter(|b| b.area > 0 && b.cx.is_finite() && b.cy.is_finite())
}

fn clamp_range(v: f32, (lo, hi): (f32, f32)) -> f32 {
    // Never panics (unlike f32::clamp with lo > hi or NaN bounds).
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

impl<A: ApproachPolicy, P: PlanePolicy> Controller<A, P> {
    /// A controller with any policies (alternative controllers, tests).
    pub fn with_policies(
        settings: &ControlSettings,
        approach: A,
        plane: P,
    ) -> Result<Self, SettingsError> {
        settings.validate()?;
        let guards = Guards::new(settings);
        let er_line = guards
            .checked_line(&Command::ErrorRead)
            .map_err(|_| SettingsError {
                field: "ER",
                problem: Problem::Unencodable,
            })?;
        let mut start_batch = Batch::new();
        if let Some(n) = settings.speed {
            let sp = guards
                .checked_line(&Command::Speed(n))
                .map_err(|_| SettingsError {
                    field: "speed",
                    problem: Problem::Unencodable,
                })?;
            start_batch
                .extend_from_slice(&sp)
                .map_err(|_| SettingsError {
                    field: "speed",
                    problem: Problem::Unencodable,
                })?;
        }
        start_batch
            .extend_from_slice(&er_line)
            .map_err(|_| SettingsError {
                field: "ER",
                problem: Problem::Unencodable,
            })?;
        Ok(Self {
            settings: *settings,
            guards,
            approach,
            plane,
            state: State::Acquire,
            resume: State::Acquire,
            hold_since_us: 0,
            handshake_sent: false,
            exchange: Exchange::new(),
            last_frame: None,
            paused: false,
            gap_excused: false,
            done_count: 0,
            iteration: 0,
            stalled_decisions: 0,
            floor_blocked: 0,
            fault: None,
            stop_requested: false,
            last_sent_approach: None,
            er_line,
            start_batch,
            keep: Keep::default(),
            reach: Reach::new(settings),
            goal: None,
            evidence: MotionEvidence::default(),
            hold_refused: false,
        })
    }

    pub fn state(&self) -> State {
        self.state
    }
    pub fn fault_reason(&self) -> Option<FaultReason> {
        self.fault
    }
    /// Look-and-move iterations: MJ batches released (plane moves + approach moves).
    pub fn iteration(&self) -> u32 {
        self.iteration
    }
    /// Convergences so far (track mode counts each; once mode 0 or 1).
    pub fn convergences(&self) -> u32 {
        self.keep.convergences
    }
    /// Dead-reckoned joint vector (degrees).
    pub fn theta_deg(&self) -> [f32; 5] {
        self.guards.theta_deg()
    }
    pub fn settings(&self) -> &ControlSettings {
        &self.settings
    }
    /// No reply is awaited (or the controller has faulted, so none will be waited for).
    pub fn is_idle(&self) -> bool {
        self.exchange.is_idle()
    }
    /// The deadline (frame time) of the outstanding reply, if any.
    pub fn reply_deadline_us(&self) -> Option<u64> {
        self.exchange.deadline_us()
    }
    /// Where the effector's marker can be on the next frame (perception holds its candidates
    /// to it; `None` before it was first trusted, or once nothing will move again).
    pub fn effector_gate(&self) -> Option<Gate> {
        if matches!(self.state, State::Fault | State::Done) {
            return None;
        }
        self.evidence.gate(&self.settings.evidence)
    }
    pub fn stop_requested(&self) -> bool {
        self.stop_requested
    }
    /// Stop (SIGTERM): no new command from now on. Keep stepping: [`is_idle`](Self::is_idle)
    /// turns true when the outstanding ER reply has arrived, or its deadline passed (Fault
    /// `reply_timeout`).
    pub fn request_stop(&mut self) {
        self.stop_requested = true;
    }

    /// The host blocked between this frame's decision and its write (an operator's
    /// confirmation) for a time the controller cannot know: on the next frame the frame
    /// watchdog does not judge the gap (the order is still checked), and the outstanding
    /// request's deadline and shortest move time count from that frame.
    pub fn host_paused(&mut self) {
        self.paused = true;
    }

    /// The next frame is one of the camera's start-up frames (`camera.startup_grace_frames`,
    /// a webcam settling after STREAMON): the frame watchdog does not judge the gap before it
    /// (the order is still checked; the host bounds the wait for it). Nothing else changes.
    pub fn excuse_frame_gap(&mut self) {
        self.gap_excused = true;
    }
    pub fn approach_policy(&self) -> &A {
        &self.approach
    }
    pub fn plane_policy(&self) -> &P {
        &self.plane
    }

    /// Enter Fault from outside (link or camera failure seen by the binary). Nothing is ever
    /// sent again. The first reason is kept.
    pub fn fault(&mut self, reason: FaultReason) {
        if self.fault.is_none() {
            self.fault = Some(reason);
        }
        self.state = State::Fault;
        self.exchange.abandon();
    }

    /// One frame: features of the frame, and the ER reply read from the link since the last
    /// step (if any). Returns the bytes to write (possibly none) and the telemetry record.
    pub fn step(&mut self, features: &Features, er: Option<ErReply>) -> StepOutput {
        let mut tel = Telemetry::new(features.seq, features.t_us, self.state, self.theta_deg());
        tel.reply_code = er.map(|r| r.code);
        tel.effector_candidates = features.effector;
        let features = &self.evidence.trusted(features);
        for (slot, b) in tel.markers.iter_mut().zip(features.markers.iter()) {
            *slot = usable(b.as_ref()).map(|b| BlobSummary {
                cx: b.cx,
                cy: b.cy,
                area: b.area,
            });
        }
        let mut batch = Batch::new();
        self.run(features, er, &mut tel, &mut batch);
        if self.state == State::Fault {
            // Belt and braces: a step that ends in Fault releases nothing.
            batch.clear();
        }
        tel.state = self.state;
        tel.theta_deg = self.theta_deg();
        tel.awaiting_reply = !self.exchange.is_idle();
        tel.settle_left = self.exchange.settle_left();
        tel.done_count = self.done_count;
        tel.iteration = self.iteration;
        tel.fault = self.fault;
        tel.stop_requested = self.stop_requested;
        tel.batch_len = batch.len() as u8;
        tel.track.convergences = self.keep.convergences;
        tel.track.replans = self.keep.replans;
        tel.track.episode_iteration = self.iteration.saturating_sub(self.keep.episode_start);
        StepOutput {
            batch,
            telemetry: tel,
        }
    }

    fn run(&mut self, f: &Features, er: Option<ErReply>, tel: &mut Telemetry, batch: &mut Batch) {
        if matches!(self.state, State::Fault | State::Done) {
            return;
        }
        // Frame watchdog.
        let excused = core::mem::take(&mut self.gap_excused);
        if let Some((seq, t)) = self.last_frame {
            if f.seq <= seq || f.t_us <= t {
                return self.fault(FaultReason::FrameOrder);
            }
            if !self.paused && !excused && f.t_us - t > self.settings.frame_timeout_us {
                return self.fault(FaultReason::FrameTimeout);
            }
        }
        self.last_frame = Some((f.seq, f.t_us));
        if core::mem::take(&mut self.paused) {
            self.exchange.rebase(f.t_us);
        }

        // Reply handling, reply watchdog and settle frames: the handshake's rules.
        let effector = usable(f.get(Marker::Effector)).map(|b| [b.cx, b.cy]);
        if let Some(g) = usable(f.get(Marker::Effector)) {
            self.reach.last_effector_px = effector;
            self.evidence.seen(g, self.settings.reach.image_size_px);
        } else if f.effector.refused > 0 || f.effector.seen > 1 {
            self.hold_refused = true;
        }
        let rule = StopRule {
            settle_frames: self.settings.settle_frames,
            still_px: self.settings.stop_still_px,
            still_frames: self.settings.stop_still_frames,
        };
        match self.exchange.frame(f.t_us, er, effector, &rule) {
            Err(reason) => return self.fault(reason),
            Ok(Phase::Awaiting | Phase::Replied | Phase::Settling) => return,
            Ok(Phase::Ready) => {}
        }
        if self.stop_requested {
            return;
        }
        self.decide(f, tel, batch);
    }

    fn decide(&mut self, f: &Features, tel: &mut Telemetry, batch: &mut Batch) {
        let effector = usable(f.get(Marker::Effector));
        // As seen: what Watch compares (a cube that moves a little under the disc changes
        // its seen centroid, never the remembered one).
        let seen_object = usable(f.get(Marker::Object));
        // The object as last seen clear of the effector while the disc covers it.
        let object_blob = self.reach.object_memory.object(seen_object, effector);
        let object = object_blob.as_ref();
        let fixed = usable(f.get(Marker::Fixed));
        if let (Some(g), Some(o)) = (effector, object) {
            tel.error_px = Some(self.image_error(g, o));
        }
        // The verdict on the last move (invariant 10): two in a row against the model, and
        // the marker is no evidence of the arm: nothing moves again.
        tel.evidence = match effector {
            Some(g) => self.evidence.decide([g.cx, g.cy], &self.settings.evidence),
            None if f.effector.refused > 0 => self.evidence.refused(),
            None => None,
        };
        if self.evidence.exhausted() {
            return self.fault(FaultReason::MarkerImplausible);
        }
        // A candidate of the effector's colour refused by its gate: the effector may be
        // anywhere, so no move (not even an undo) is made on this frame.
        let refused = f.effector.refused > 0 && effector.is_none();
        if !refused && self.undo_if_lost(effector, object, fixed, f.t_us, tel, batch) {
            return;
        }
        // At most Acquire → Plane → Approach → (Done) on one frame; Hold → resume → ...
        for _ in 0..4 {
            match self.state {
                State::Acquire => {
                    if !self.handshake_sent {
                        self.handshake_sent = true;
                        return self.send_start(f.t_us, batch);
                    }
                    if effector.is_some() && object.is_some() && fixed.is_some() {
                        self.keep.waiting_since_us = None;
                        self.state = State::Plane;
                        continue;
                    }
                    let missing = self.report_waiting([effector, object, fixed], f.t_us, tel);
                    if let Some(timeout) = self.settings.run.acquire_timeout_us() {
                        let since = self.keep.waiting_since_us.unwrap_or(f.t_us);
                        if f.t_us.saturating_sub(since) > timeout {
                            let effector_candidates = if effector.is_none() {
                                f.effector.seen
                            } else {
                                0
                            };
                            self.fault(FaultReason::AcquireTimeout {
                                missing,
                                effector_candidates,
                            });
                        }
                    }
                    return;
                }
                State::Watch => {
                    let seen = self.watch_frame([effector, seen_object, fixed], f.t_us, tel);
                    if !seen {
                        return;
                    }
                    continue;
                }
                State::Plane => {
                    let (Some(o), Some(m), Some(g)) = (object, fixed, effector) else {
                        return self.enter_hold(State::Plane, f.t_us);
                    };
                    self.reach.plane_motion.observe([g.cx, g.cy]);
                    let size = self.settings.reach.image_size_px;
                    self.reach.finish.observe([g.cx, g.cy], depth::ell(g, size));
                    let theta = self.guards.theta_deg();
                    let ctx = PlaneContext {
                        ratio: o.area as f32 / m.area as f32,
                        object_px: [o.cx, o.cy],
                        object_area: o.area,
                        fixed_area: m.area,
                        theta1_deg: theta[0],
                    };
                    let raw = self.plane.theta1_target(&ctx);
                    tel.theta1_target_deg = Some(raw);
                    if !raw.is_finite() {
                        tel.guards.flags |= GuardReport::NON_FINITE;
                        return self.fault(FaultReason::NonFinite);
                    }
                    let (lo, hi) = self.guards.window_centideg(0);
                    let window = (lo as f32 / 100.0, hi as f32 / 100.0);
                    let target = clamp_range(raw, window);
                    if target != raw {
                        tel.guards.flags |= GuardReport::JOINT_LIMIT;
                        tel.guards.joint_limit_joints |= 1;
                        tel.theta1_target_deg = Some(target);
                    }
                    let err = target - theta[0];
                    if err.abs() <= self.settings.plane_tolerance_deg {
                        self.state = State::Approach;
                        continue;
                    }
                    let b = self.settings.plane_step_bound_deg;
                    let want = clamp_range(err, (-b, b));
                    let d1 = self.reach.plane_motion.allowed_step(
                        [g.cx, g.cy],
                        want,
                        &self.settings.reach,
                    );
                    let e = self.image_error(g, o);
                    let far = libm::hypotf(e[0], e[1]) > self.settings.tolerance_px;
                    if d1.abs() < want.abs().min(MIN_PLANE_STEP_DEG)
                        && far
                        && !self.reach.pulled_back
                    {
                        // The border is near in the direction joint 1 would take the
                        // effector: pull it towards the object (inside the image) first.
                        self.reach.pulled_back = true;
                        let k = self.settings.gain * self.reach.approach_scale;
                        let plan = Plan {
                            x: [k * e[0], k * e[1]],
                            phi: 0.0,
                            joints23: None,
                            plane_step: false,
                        };
                        return self.approach_move(g, o, plan, f, tel, batch);
                    }
                    self.reach.pulled_back = false;
                    let reaches = (err - d1).abs() <= self.settings.plane_tolerance_deg;
                    if reaches && libm::hypotf(e[0], e[1]) > self.settings.reach.fine_radius_px {
                        // The step that reaches the plane rides on the first approach move
                        // (one iteration less); the policy is asked for gain·e less the
                        // step's image motion, where that was measured.
                        let k = self.settings.gain * self.reach.approach_scale;
                        let rate = self.reach.plane_motion.rate().unwrap_or([0.0, 0.0]);
                        let plan = Plan {
                            x: [k * e[0] - rate[0] * d1, k * e[1] - rate[1] * d1],
                            phi: d1,
                            joints23: None,
                            plane_step: true,
                        };
                        return self.approach_move(g, o, plan, f, tel, batch);
                    }
                    let requested = [d1, 0.0, 0.0, 0.0, 0.0];
                    let predicted = self
                        .reach
                        .plane_motion
                        .rate()
                        .map(|r| [r[0] * d1, r[1] * d1]);
                    self.release(requested, predicted, MoveKind::Plane, f.t_us, tel, batch);
                    if let Some(sent) = tel.sent_deg {
                        self.reach.plane_motion.sent([g.cx, g.cy], sent[0]);
                        let l = depth::ell(g, size);
                        self.reach.finish.sent([g.cx, g.cy], l, &sent);
                    }
                    return;
                }
                State::Approach => {
                    let (Some(g), Some(o)) = (effector, object) else {
                        return self.enter_hold(State::Approach, f.t_us);
                    };
                    let size = self.settings.reach.image_size_px;
                    self.reach.finish.observe([g.cx, g.cy], depth::ell(g, size));
                    let e = self.image_error(g, o);
                    let Some(plan) = self.plan(g, e, tel) else {
                        self.done_count = self.done_count.saturating_add(1);
                        if self.done_count >= self.settings.done_frames {
                            let at = seen_object.unwrap_or(o);
                            self.converged([at.cx, at.cy]);
                        }
                        return;
                    };
                    self.done_count = 0;
                    return self.approach_move(g, o, plan, f, tel, batch);
                }
                State::Hold => {
                    let seen = match self.resume {
                        State::Plane => object.is_some() && fixed.is_some() && effector.is_some(),
                        _ => effector.is_some() && object.is_some(),
                    };
                    if seen {
                        self.state = self.resume;
                        self.reach.lost_by_move = false;
                        continue;
                    }
                    if f.t_us.saturating_sub(self.hold_since_us)
                        > self.settings.marker_loss_timeout_us
                    {
                        self.fault(if self.hold_refused {
                            FaultReason::MarkerImplausible
                        } else if self.reach.lost_by_move {
                            FaultReason::MarkerLeftImage
                        } else {
                            FaultReason::MarkerLost
                        });
                    }
                    return;
                }
                State::Done | State::Fault => return,
            }
        }
    }

    fn enter_hold(&mut self, from: State, t_us: u64) {
        self.hold_refused = false;
        self.state = State::Hold;
        self.resume = from;
        self.hold_since_us = t_us;
        self.done_count = 0;
    }

    fn send_start(&mut self, t_us: u64, batch: &mut Batch) {
        if batch.extend_from_slice(&self.start_batch).is_err() {
            batch.clear();
            return self.fault(FaultReason::Guard);
        }
        self.exchange
            .sent(t_us, self.settings.reply_timeout.span_us(0), 0);
    }
}
