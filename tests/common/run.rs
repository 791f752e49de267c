//! One HIL run: the rig started in-process, the real `servo` binary against it, and
//! everything both sides saw.
//!
//! Owns: starting the rig in-process (lockstep clock, faults from the scenario's
//! `RigConfig`), the run's temp dir with the config the scenario writes, spawning the binary
//! (through `child`, with a bound on its run time), collecting what both sides saw (the
//! controller-side transcript with simulated time and frame numbers, the firmware's exit code,
//! stdout, stderr, telemetry and its own transcript of bytes written, the arm's final joints)
//! and [`Run`], the checked result a scenario asserts on.
//! Never: judges a run itself (that is `checks`), or hands a scenario a run that has not been
//! checked.
use std::process::{Command as Process, ExitStatus};
use std::time::{Duration, Instant};

use nix::unistd::Pid;
use servo::control::invariants::TranscriptSummary;
use servo_hal::sim::camera_server::CameraStats;
use servo_hal::sim::config::ClockMode;
use servo_hal::sim::controller::TranscriptEntry;
use servo_hal::sim::kinematics::{JointLimits, Joints};
use servo_hal::sim::rig::Rig;
use servo_hal::sim::world::{lock_world, SyncStats};

use super::checks::{judge, Delivery, FaultAt};
use super::child::{spawn_watching, StdoutLines};
use super::output::{LoopLine, ResultLine};
use super::scenario::{config_toml, Paths, Scenario};
use super::sync::wait_drained;

/// Everything one run produced, already checked by [`run`].
#[derive(Debug)]
pub struct Run {
    pub name: String,
    pub exit_code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub result: ResultLine,
    /// The loop's own accounting on stderr (allocations, capture-to-write latency).
    pub loop_line: LoopLine,
    /// `iteration N: …` lines.
    pub iteration_lines: Vec<String>,
    /// What the fake controller received, with simulated time and frame numbers.
    pub transcript: Vec<TranscriptEntry>,
    /// Lines the firmware wrote (its `--transcript`).
    pub firmware_lines: Vec<String>,
    /// One JSON record per frame (`--telemetry`).
    pub telemetry: Vec<serde_json::Value>,
    /// ER replies the rig delivered (not garbage, not withheld).
    pub deliveries: Vec<Delivery>,
    /// The arm at the end (simulated time of the last frame), and the target of the last
    /// accepted motion.
    pub final_joints: Joints,
    pub final_target_joints: Joints,
    /// The invariant checker's summary (dead-reckoned joints, lines, motions).
    pub checked: TranscriptSummary,
    /// The frame the firmware entered Fault on (first telemetry record in Fault, or the
    /// result line's frame count for faults the binary reports itself).
    pub fault_frame: Option<u32>,
    pub frame_period_us: u64,
    pub unplugged: bool,
    pub wall: Duration,
}

impl Run {
    /// `(line, frame, t_us)` of every received command: what determinism compares.
    pub fn transcript_key(&self) -> Vec<(String, u32, u64)> {
        self.transcript
            .iter()
            .map(|e| (e.line.clone(), e.frame, e.t_us))
            .collect()
    }

    /// Indices of the motion commands received.
    pub fn motions(&self) -> Vec<&TranscriptEntry> {
        self.transcript
            .iter()
            .filter(|e| is_motion(&e.line))
            .collect()
    }

    /// Telemetry records whose `key` equals `value`.
    pub fn telemetry_where(&self, key: &str, value: &str) -> Vec<&serde_json::Value> {
        self.telemetry
            .iter()
            .filter(|r| r[key].as_str() == Some(value))
            .collect()
    }

    /// First frame whose telemetry state is `state`.
    pub fn first_frame_in(&self, state: &str) -> Option<u32> {
        self.telemetry_where("state", state)
            .first()
            .and_then(|r| r["seq"].as_u64())
            .map(|s| s as u32)
    }

    /// A short summary for the test log (`cargo test -- --nocapture`).
    pub fn report(&self) -> String {
        format!(
            "[{}] exit={:?} {} | lines={} motions={} fault_frame={:?} wall={:.2}s",
            self.name,
            self.exit_code,
            self.stdout.lines().last().unwrap_or(""),
            self.checked.lines,
            self.checked.motions,
            self.fault_frame,
            self.wall.as_secs_f64()
        )
    }
}

pub fn is_motion(line: &str) -> bool {
    servo_hal::command::Command::parse(line.as_bytes()).is_ok_and(|c| c.is_motion())
}

/// Runs `scenario` and checks it (see `checks`). Panics with the run's output on any
/// failed check.
pub fn run(scenario: &Scenario) -> Run {
    run_with(scenario, |_, _| {})
}

/// As [`run`], calling `during(&rig, child_pid)` on the test thread while the child runs.
pub fn run_with(scenario: &Scenario, during: impl FnOnce(&Rig, Pid)) -> Run {
    run_watching(scenario, |rig, pid, _| during(rig, pid))
}

/// As [`run_with`], with the firmware's stdout lines handed to `during` as they come (to
/// wait for a line before acting: a signal after track mode's third convergence).
pub fn run_watching(scenario: &Scenario, during: impl FnOnce(&Rig, Pid, &StdoutLines)) -> Run {
    let started = Instant::now();
    let o = collect(scenario, during);
    let judged = judge(scenario, &o);
    let run = Run {
        name: scenario.name.clone(),
        exit_code: o.status.code(),
        stdout: o.stdout,
        stderr: o.stderr,
        result: judged.result,
        loop_line: judged.loop_line,
        iteration_lines: judged.iteration_lines,
        transcript: o.transcript,
        firmware_lines: o.firmware_lines,
        telemetry: o.telemetry,
        deliveries: judged.deliveries,
        final_joints: o.final_joints,
        final_target_joints: o.final_target_joints,
        checked: judged.checked,
        fault_frame: judged.fault_frame.map(|f| match f {
            FaultAt::Before(f) | FaultAt::After(f) => f,
        }),
        frame_period_us: o.period_us,
        unplugged: o.unplugged,
        wall: started.elapsed(),
    };
    eprintln!("{}", run.report());
    run
}

/// What both sides saw in one run, before any check.
pub struct Outputs {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
    /// What the fake controller received, with simulated time and frame numbers.
    pub transcript: Vec<TranscriptEntry>,
    /// Lines the firmware wrote (its `--transcript`).
    pub firmware_lines: Vec<String>,
    /// One JSON record per frame (`--telemetry`).
    pub telemetry: Vec<serde_json::Value>,
    pub final_joints: Joints,
    pub final_target_joints: Joints,
    /// The rig's sync-point counters.
    pub sync: SyncStats,
    /// The rig's joint limits.
    pub limits: JointLimits,
    /// The cable had been pulled when the firmware exited.
    pub unplugged: bool,
    pub period_us: u64,
    /// The rig camera's counters (frames served, dropped, flagged).
    pub camera: CameraStats,
}

/// Starts the rig, runs the firmware against it and collects what both sides saw.
fn collect(scenario: &Scenario, during: impl FnOnce(&Rig, Pid, &StdoutLines)) -> Outputs {
    let dir = tempfile::Builder::new()
        .prefix("servo-hil-")
        .tempdir()
        .unwrap_or_else(|e| panic!("[{}] temp dir: {e}", scenario.name));
    let mut rig_cfg = scenario.rig.clone();
    rig_cfg.clock = ClockMode::Lockstep;
    let mut rig = Rig::start(rig_cfg)
        .unwrap_or_else(|e| panic!("[{}] rig does not start: {e}", scenario.name));
    let period = rig.config().frame_period_us();

    let paths = Paths::new(dir.path());
    let config = config_toml(scenario, &rig, &paths);
    std::fs::write(&paths.config, &config)
        .unwrap_or_else(|e| panic!("[{}] write config: {e}", scenario.name));

    let mut cmd = Process::new(env!("CARGO_BIN_EXE_servo"));
    cmd.arg("--config").arg(&paths.config);
    if let Some(n) = scenario.max_frames {
        cmd.arg("--max-frames").arg(n.to_string());
    }
    let exited = spawn_watching(&scenario.name, cmd, |pid, lines| during(&rig, pid, lines));

    let firmware_lines: Vec<String> = std::fs::read_to_string(&paths.transcript)
        .unwrap_or_default()
        .lines()
        .map(str::to_string)
        .collect();
    let unplugged = wait_drained(&rig, firmware_lines.len());
    let (transcript, final_joints, final_target_joints, sync) = {
        let w = lock_world(rig.world());
        (
            w.transcript().to_vec(),
            w.joints(),
            w.controller().target_joints(),
            w.stats(),
        )
    };
    let limits = rig.config().controller.joint_limits;
    let camera = rig.camera_stats();
    rig.shutdown();

    let telemetry: Vec<serde_json::Value> = std::fs::read_to_string(&paths.telemetry)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("[{}] telemetry line {l:?}: {e}", scenario.name))
        })
        .collect();
    Outputs {
        status: exited.status,
        stdout: exited.stdout,
        stderr: exited.stderr,
        transcript,
        firmware_lines,
        telemetry,
        final_joints,
        final_target_joints,
        sync,
        limits,
        unplugged,
        period_us: period,
        camera,
    }
}
