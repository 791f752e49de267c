//! One closed-loop episode in-process: the core's runner (perception + controller + guards,
//! the firmware's own frame sequence) on the rig's in-process lockstep twin
//! (`servo_hal::sim::lockstep`, the rig's world and renderer without a PTY or socket).
//!
//! Owns: [`SimSetup`] (cube, start pose, camera, render settings, seed → the rig's
//! configuration), and [`run_episode`], the host of the runner for `sim` and `eval`: its
//! edges are the invariant checker (every byte written is checked against DESIGN.md §4, 1–5,
//! by the core's own `InvariantChecker`), the per-iteration records, the clamp counts and the
//! 3D miss that only the simulator can measure.
//! Never: uses a PTY, a socket, threads or the wall clock (same inputs → same bytes, same
//! result), keeps its own copy of the rig's timing (the world's lockstep rules apply), or lets
//! anything reach the fake controller that the core's guards did not release.

use servo::control::evidence::Judged;
use servo::control::{
    ApproachPolicy, ControlSettings, Controller, GuardReport, InvariantChecker, PlanePolicy, State,
    Violation,
};
use servo::perception::{Marker, Perception, PerceptionSettings};
use servo::runner::{
    BadFrameLimit, CameraLimits, Ending, Failure, RunOptions, RunResult, Runner, Seams, Step,
};
use servo_hal::sim::camera::Camera;
use servo_hal::sim::config::RigConfig;
use servo_hal::sim::contact::ContactRecord;
use servo_hal::sim::kinematics::{tool_point, Joints};
use servo_hal::sim::lockstep::{LockstepError, LockstepRig};
use servo_hal::sim::render::RenderSettings;
use servo_hal::sim::scene::Mounting;
use std::fmt;

/// The simulated work of one episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSetup {
    /// Cube centre, mm, arm base frame.
    pub cube: [f64; 3],
    /// Start pose W,S,E,P,R (degrees); rounded to the wire's 0.01°.
    pub start: Joints,
    /// Seed of the renderer's noise.
    pub seed: u64,
    pub camera: Camera,
    pub render: RenderSettings,
    /// Frame period, µs (the rig's default 30 Hz).
    pub frame_period_us: u64,
    /// Probability that the camera drops a frame (`faults.camera.drop_probability`).
    pub drop_probability: f64,
    /// The rig's solids stop the arm (`scene.contacts`): a contact ends in the controller's
    /// `ER 1`.
    pub contacts: bool,
    /// How the effector marker is mounted (`scene.effector.mounting`).
    pub mounting: Mounting,
}

/// Frame period of the rig's default 30 Hz camera.
pub const FRAME_PERIOD_US: u64 = 33_333;
/// The thesis cube of experiment (a), mm.
pub const THESIS_CUBE_A: [f64; 3] = [390.0, 0.0, -126.0];
/// The thesis cube of experiment (b), mm.
pub const THESIS_CUBE_B: [f64; 3] = [500.0, 0.0, -126.0];

impl SimSetup {
    /// The thesis scenario: start 0,30,90,0,0, cube at `cube`, rig defaults.
    pub fn thesis(cube: [f64; 3]) -> SimSetup {
        SimSetup {
            cube,
            start: servo_hal::sim::kinematics::START_POSE,
            seed: 1,
            camera: Camera::thesis(),
            render: RenderSettings::default(),
            frame_period_us: FRAME_PERIOD_US,
            drop_probability: 0.0,
            contacts: false,
            mounting: Mounting::Thesis,
        }
    }

    /// The start pose as the wire carries it (0.01°).
    pub fn start_rounded(&self) -> Joints {
        self.start.map(|v| (v * 100.0).round() / 100.0)
    }
}

impl SimSetup {
    /// The rig configuration of this setup: the rig's defaults with its cube, start pose,
    /// camera, render settings, seed and frame rate.
    pub fn rig_config(&self) -> RigConfig {
        let mut rig = RigConfig {
            seed: self.seed,
            frame_rate: 1e6 / self.frame_period_us.max(1) as f64,
            camera: self.camera,
            render: self.render,
            ..RigConfig::default()
        };
        rig.scene.object.centre = self.cube;
        rig.controller.start_pose = self.start_rounded();
        rig.faults.camera.drop_probability = self.drop_probability;
        rig.scene.contacts = self.contacts;
        rig.scene.effector.mounting = self.mounting;
        rig
    }

    /// The in-process lockstep rig of this setup.
    pub fn rig(&self) -> Result<LockstepRig, SimError> {
        Ok(LockstepRig::new(&self.rig_config())?)
    }
}

/// Why the in-process rig could not go on.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// The setup is unusable (names the part).
    Setup(String),
    Rig(LockstepError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Setup(m) => write!(f, "sim setup: {m}"),
            SimError::Rig(e) => write!(f, "sim rig: {e}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<LockstepError> for SimError {
    fn from(e: LockstepError) -> Self {
        SimError::Rig(e)
    }
}

/// Limits of one episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeLimits {
    /// Look-and-move iterations (plane + approach moves): one more is the controller's Fault
    /// `iteration_limit` (its `max_iterations` setting), on a decision frame, at rest.
    pub max_iterations: u32,
    /// Frames before the episode is stopped (`max_frames`).
    pub max_frames: u32,
}

impl Default for EpisodeLimits {
    fn default() -> Self {
        EpisodeLimits {
            max_iterations: 80,
            max_frames: 6000,
        }
    }
}

/// One look-and-move iteration: what the controller saw on its decision frame and the move
/// it released.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationRecord {
    /// 1-based, as `Controller::iteration` counts.
    pub iteration: u32,
    /// `plane` (a joint-1 step, alone or carrying the first approach move) or `approach`.
    pub phase: State,
    pub frame: u32,
    pub effector_px: Option<[f32; 2]>,
    pub object_px: Option<[f32; 2]>,
    /// e = c_obj − c_g, px.
    pub error_px: Option<[f32; 2]>,
    /// Zone of the approach move.
    pub zone: Option<u8>,
    /// The depth stage's error on the decision frame (`control::depth`), if measured.
    pub depth_error: Option<f32>,
    /// Increments asked for by the policy (W..R, degrees), before the guards.
    pub requested_deg: [f32; 5],
    /// Increments released on the wire (re-parsed), degrees.
    pub sent_deg: [f32; 5],
    pub guards: GuardReport,
}

/// Everything one episode produced.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeResult {
    /// The runner's result: ending, iterations, frames, final image error.
    pub run: RunResult,
    pub records: Vec<IterationRecord>,
    /// Effector position on the frame of `run.error_px`, px.
    pub final_effector_px: Option<[f32; 2]>,
    /// Object position on that frame, px.
    pub object_px: Option<[f32; 2]>,
    /// Moves of which the guards clamped at least one joint at its limit minus margin.
    pub joint_limit_clamps: u32,
    /// Moves of which the guards clamped at least one increment to the step bound.
    pub step_bound_clamps: u32,
    /// The arm's joints at the end.
    pub final_joints: Joints,
    /// Distance from the tool point to the cube centre at the end, mm.
    pub miss_mm: f64,
    /// Simulated time at the end, µs.
    pub t_us: u64,
    /// Every command line the fake controller received, in order.
    pub transcript: Vec<String>,
    /// The first breach of the safety invariants in what was sent (none expected).
    pub violation: Option<Violation>,
    /// Every move the motion-evidence rule judged (issue 24), in order.
    pub evidence: Vec<Judged>,
    /// The contacts of the arm with the rig's solids (`SimSetup::contacts`), in order.
    pub contacts: Vec<ContactRecord>,
}

impl EpisodeResult {
    pub fn converged(&self) -> bool {
        self.run.ending == Ending::Converged
    }

    pub fn ending(&self) -> Ending {
        self.run.ending
    }

    pub fn iterations(&self) -> u32 {
        self.run.iterations
    }

    /// e = c_obj − c_g on the last decision frame that saw both markers, px.
    pub fn final_error_px(&self) -> Option<[f32; 2]> {
        self.run.error_px
    }

    /// |e| at the end, px.
    pub fn final_error_norm(&self) -> Option<f32> {
        self.run.error_norm_px()
    }

    /// The runner's `result:` line (DESIGN.md §6), with the 3D miss only the sim knows.
    pub fn result_line(&self) -> String {
        format!("{} miss_mm={:.1}", self.run, self.miss_mm)
    }
}

/// The `servo` program's default per-step bound: the core's program defaults.
pub const PROGRAM_STEP_BOUND_DEG: f32 = ControlSettings::PROGRAM.step_bound_deg[0];

/// The control settings of an episode: the program's defaults with the setup's start pose,
/// `step_bound_deg` on every joint and the episode's iteration limit.
pub fn control_settings(setup: &SimSetup, step_bound_deg: f32) -> ControlSettings {
    ControlSettings {
        start_pose_deg: setup.start_rounded().map(|v| v as f32),
        step_bound_deg: [step_bound_deg; 5],
        ..ControlSettings::PROGRAM
    }
}

/// Runs one episode: the core's runner on the in-process rig until Done, Fault or a limit,
/// every byte it writes checked by the invariant checker. `perception` is reused (its table
/// is built once per thread).
pub fn run_episode<A: ApproachPolicy, P: PlanePolicy>(
    setup: &SimSetup,
    settings: &ControlSettings,
    limits: &EpisodeLimits,
    perception: &mut Perception,
    approach: A,
    plane: P,
    goal: Option<servo_models::GoalFit>,
) -> Result<EpisodeResult, SimError> {
    let settings = ControlSettings {
        max_iterations: limits.max_iterations,
        ..*settings
    };
    let controller = Controller::with_policies(&settings, approach, plane)
        .map_err(|e| SimError::Setup(format!("control.{e}")))?
        .with_goal(goal);
    let mut checker =
        InvariantChecker::new(&settings).map_err(|e| SimError::Setup(format!("control.{e}")))?;
    let mut violation: Option<Violation> = None;
    let LockstepRig { link, camera } = setup.rig()?;
    let mut runner = Runner::new(
        Seams::new(camera, link),
        perception,
        controller,
        RunOptions {
            camera_timeout_us: 0,
            max_frames: Some(u64::from(limits.max_frames)),
            // The rig's webcam habits may flag a buffer now and then: the firmware's default.
            camera: CameraLimits {
                bad_frames: BadFrameLimit::DEFAULT,
                ..CameraLimits::STRICT
            },
        },
    );
    let mut records = Vec::new();
    let mut evidence = Vec::new();
    let mut final_px: Option<([f32; 2], [f32; 2])> = None;
    let (mut joint_limit_clamps, mut step_bound_clamps) = (0u32, 0u32);
    let mut phase = runner.controller().state();
    while let Step::Frame(report) = runner.step() {
        let tel = report.telemetry;
        evidence.extend(tel.evidence);
        if report.reply.is_some() {
            checker.reply();
        }
        if !report.written.is_empty() {
            if let Err(v) = checker.sent(&report.written) {
                violation.get_or_insert(v);
            }
        }
        if tel.state == State::Fault {
            checker.fault();
        }
        let px = |m: Marker| tel.markers[m as usize].map(|b| [b.cx, b.cy]);
        if tel.error_px.is_some() {
            if let (Some(g), Some(o)) = (px(Marker::Effector), px(Marker::Object)) {
                final_px = Some((g, o));
            }
        }
        if let Some(sent) = tel.sent_deg {
            if tel.guards.fired(GuardReport::JOINT_LIMIT) {
                joint_limit_clamps += 1;
            }
            if tel.guards.fired(GuardReport::STEP_BOUND) {
                step_bound_clamps += 1;
            }
            records.push(IterationRecord {
                iteration: tel.iteration,
                // In Plane, an approach move that pulls the effector back into view has a
                // zone and no joint-1 part; the plane step that carries the first approach
                // move has both.
                phase: if phase == State::Approach || (tel.zone.is_some() && sent[0] == 0.0) {
                    State::Approach
                } else {
                    State::Plane
                },
                frame: tel.seq,
                effector_px: px(Marker::Effector),
                object_px: px(Marker::Object),
                error_px: tel.error_px,
                zone: tel.zone,
                depth_error: tel.depth_error,
                requested_deg: tel.requested_deg.unwrap_or([0.0; 5]),
                sent_deg: sent,
                guards: tel.guards,
            });
        }
        phase = tel.state;
    }
    if let Some(failure) = runner.failure() {
        if !matches!(failure, Failure::Reply(_) | Failure::Arm { .. }) {
            // The in-process rig itself failed (render, frame, link): not an episode outcome.
            // A reply the firmware cannot place is one (fault `link`, as on the arm), and so
            // is an arm alarm (`ER` non-zero: with `contacts`, the arm ran into something).
            return Err(SimError::Setup(failure.to_string()));
        }
    }
    let run = runner.result();
    let (seams, _, _) = runner.into_parts();
    let (camera, _) = seams.into_parts();
    let final_joints = camera.joints();
    let tp = tool_point(&final_joints);
    let miss_mm = libm::sqrt(
        (0..3)
            .map(|i| (tp[i] - setup.cube[i]) * (tp[i] - setup.cube[i]))
            .sum::<f64>(),
    );
    let t_us = camera.t_us();
    if let Err(v) = checker.finish() {
        violation.get_or_insert(v);
    }
    Ok(EpisodeResult {
        run,
        records,
        final_effector_px: final_px.map(|(g, _)| g),
        object_px: final_px.map(|(_, o)| o),
        joint_limit_clamps,
        step_bound_clamps,
        final_joints,
        miss_mm,
        t_us,
        transcript: camera.transcript().into_iter().map(|e| e.line).collect(),
        violation,
        evidence,
        contacts: camera.contacts(),
    })
}

/// The perception the firmware uses by default, built in place on the heap (about 300 KiB:
/// never on a worker's stack).
pub fn default_perception() -> Result<Box<Perception>, SimError> {
    servo_hal::boxed::new_in_place(|slot| {
        Perception::init_in_place(slot, &PerceptionSettings::default())
    })
    .map_err(|e| SimError::Setup(format!("perception: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo::control::{LearnedApproach, LearnedPlane};

    fn thesis_policies(settings: &ControlSettings) -> (LearnedApproach, LearnedPlane) {
        (
            LearnedApproach::new(&servo_models::DEFAULT).unwrap(),
            LearnedPlane::new(&servo_models::DEFAULT, settings.plane_net).unwrap(),
        )
    }

    #[test]
    fn same_setup_same_episode() {
        let setup = SimSetup::thesis(THESIS_CUBE_A);
        let settings = control_settings(&setup, PROGRAM_STEP_BOUND_DEG);
        let limits = EpisodeLimits {
            max_iterations: 6,
            max_frames: 400,
        };
        let mut perception = default_perception().unwrap();
        let mut run = || {
            let (a, p) = thesis_policies(&settings);
            let goal = servo_models::DEFAULT.goal;
            run_episode(&setup, &settings, &limits, &mut perception, a, p, goal).unwrap()
        };
        let r1 = run();
        let r2 = run();
        assert_eq!(r1, r2);
        assert_eq!(r1.violation, None);
        // Start handshake, then one MJ + ER per iteration.
        assert_eq!(r1.transcript[..2], ["SP 4", "ER"]);
        assert_eq!(r1.transcript.len(), 2 + 2 * 6);
        assert!(r1.transcript[2].starts_with("MJ "), "{:?}", r1.transcript);
        // The 7th decision frame is the controller's iteration limit (at rest, nothing sent).
        assert_eq!(
            r1.ending(),
            Ending::Fault(servo::control::FaultReason::IterationLimit)
        );
        assert_eq!(r1.iterations(), 6);
        assert_eq!(r1.records.len(), 6);
        assert_eq!(r1.records[0].phase, State::Plane);
        assert_eq!(r1.records[5].phase, State::Approach);
        // The error shrinks over the first approach moves.
        let e = |r: &IterationRecord| {
            let e = r.error_px.unwrap();
            libm::hypotf(e[0], e[1])
        };
        assert!(e(&r1.records[5]) < e(&r1.records[1]), "{:?}", r1.records);
    }

    #[test]
    fn a_contact_ends_the_episode_as_an_arm_error_and_is_recorded() {
        // An episode of `eval --episodes 100 --seed 1` whose approach, with the rig's solids
        // on, runs a finger into the cube at iteration 12 (without them the finger passes
        // through it unseen and the episode converges).
        let mut setup = SimSetup {
            start: [-0.78, 19.58, 104.99, 8.26, 0.0],
            contacts: true,
            ..SimSetup::thesis([295.55, -125.0, -126.0])
        };
        let settings = control_settings(&setup, PROGRAM_STEP_BOUND_DEG);
        let limits = EpisodeLimits::default();
        let mut perception = default_perception().unwrap();
        let mut run = |setup: &SimSetup| {
            let (a, p) = thesis_policies(&settings);
            let goal = servo_models::DEFAULT.goal;
            run_episode(setup, &settings, &limits, &mut perception, a, p, goal).unwrap()
        };
        let hit = run(&setup);
        assert_eq!(hit.contacts.len(), 1, "{:?}", hit.contacts);
        let c = hit.contacts[0];
        assert_eq!(
            (c.kind, c.part),
            (
                servo_hal::sim::contact::ContactKind::Cube,
                servo_hal::sim::scene::ArmPart::Finger
            )
        );
        assert_eq!(hit.ending().word(), "arm_error", "{}", hit.result_line());
        assert_eq!(hit.final_joints, c.joints, "the arm stays where it stopped");
        setup.contacts = false;
        let through = run(&setup);
        assert!(through.contacts.is_empty());
        assert!(through.converged(), "{}", through.result_line());
    }
}
