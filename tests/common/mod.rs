//! The hardware-in-the-loop harness: the real `servo` binary against the simulated rig.
//!
//! Owns: starting the rig in-process (lockstep clock, faults from the scenario's
//! `RigConfig`), writing the `servo` config that points at the rig's PTY and camera socket
//! (every control setting written out, so the invariant checker and the firmware use the same
//! values), spawning the binary with a bound on its run time (kill and fail on a hang — a
//! bound, not a sync), collecting what both sides saw (the controller-side transcript with
//! simulated time and frame numbers, the firmware's exit code, stdout, stderr, telemetry and
//! its own transcript of bytes written, the arm's final joints), and the checks every
//! scenario gets: DESIGN.md §4 invariants 1–5 over the controller-side transcript through
//! the one shared checker (`servo::control::invariants::check_transcript`), invariant 6 from
//! the loop's allocation count, both sync points held, the firmware's transcript equal to
//! what the controller received, the reply frames the firmware saw equal to the frames the rig
//! delivered them on, and the rig's own view of the arm inside the limits.
//! Never: sleeps to synchronise (the sync points are the world's condvar and the child's exit,
//! read through a channel), or loosens a check for a scenario (faults change what is
//! expected, not what is checked).
#![allow(dead_code)] // Each test binary uses a part of the harness.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Stdio};
use std::sync::{mpsc, OnceLock};
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use servo::control::invariants::{
    check_transcript, CheckError, TranscriptEvent, TranscriptSummary,
};
use servo::control::{ControlSettings, PlaneNetVariant};
use servo_hal::sim::config::{ClockMode, RigConfig};
use servo_hal::sim::controller::{Outcome, TranscriptEntry};
use servo_hal::sim::kinematics::Joints;
use servo_hal::sim::rig::Rig;
use servo_hal::sim::world::{lock_world, World};
use toml::{Table, Value};

/// Longest a `servo` run may take before it is killed and the test fails. A run of a few
/// hundred frames takes about a second; this bounds a hang, it synchronises nothing.
pub const CHILD_BOUND: Duration = Duration::from_secs(120);
/// Longest wait for the rig to have received every byte the firmware wrote, after its exit.
pub const DRAIN_BOUND: Duration = Duration::from_secs(10);

/// One scenario: the rig (scene, faults), the firmware's control settings, and the run's
/// limits.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub rig: RigConfig,
    pub control: ControlSettings,
    /// `camera.timeout_ms` of the firmware (its camera watchdog, wall time).
    pub camera_timeout_ms: u32,
    /// `camera.width/height` of the firmware (default: the rig camera's).
    pub firmware_camera_size: Option<(u16, u16)>,
    /// `--max-frames`.
    pub max_frames: Option<u64>,
}

/// Control settings of the scenarios: the firmware's defaults, as `servo --print-config`
/// states them (the binary's config defaults, e.g. its step bound, are not the core's
/// `ControlSettings::default()`), read once per test binary.
pub fn scenario_control() -> ControlSettings {
    static DEFAULTS: OnceLock<ControlSettings> = OnceLock::new();
    *DEFAULTS.get_or_init(firmware_defaults)
}

/// Parses the `[control]` table of `servo --print-config` into the core's settings, key for
/// key; a key the harness does not know, or one missing, fails (the harness must follow the
/// firmware's schema, else the checker would judge with other settings than the firmware's).
fn firmware_defaults() -> ControlSettings {
    let out = Process::new(env!("CARGO_BIN_EXE_servo"))
        .arg("--print-config")
        .output()
        .unwrap_or_else(|e| panic!("servo --print-config: {e}"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "servo --print-config failed: {text}");
    let doc: Table = toml::from_str(&text)
        .unwrap_or_else(|e| panic!("servo --print-config is not TOML: {e}\n{text}"));
    let control = doc
        .get("control")
        .and_then(Value::as_table)
        .unwrap_or_else(|| panic!("servo --print-config has no [control]:\n{text}"));
    let core = ControlSettings::default();
    let mut c = core;
    let num = |v: &Value| -> f64 {
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .unwrap_or_else(|| panic!("control value {v} is not a number"))
    };
    let int = |v: &Value| -> u64 {
        v.as_integer()
            .and_then(|i| u64::try_from(i).ok())
            .unwrap_or_else(|| panic!("control value {v} is not a count"))
    };
    let five = |v: &Value| -> [f32; 5] {
        let a = v
            .as_array()
            .unwrap_or_else(|| panic!("{v} is not an array"));
        assert_eq!(a.len(), 5, "{v}: 5 joints");
        std::array::from_fn(|j| num(&a[j]) as f32)
    };
    let mut speed_seen = false;
    let mut limits_seen = false;
    for (key, v) in control {
        match key.as_str() {
            "gain" => c.gain = num(v) as f32,
            "tolerance_px" => c.tolerance_px = num(v) as f32,
            "done_frames" => c.done_frames = int(v) as u16,
            "settle_frames" => c.settle_frames = int(v) as u16,
            "zone_thresholds_deg" => {
                let a = v.as_array().unwrap_or_else(|| panic!("{key}"));
                c.zone_thresholds_deg = (num(&a[0]) as f32, num(&a[1]) as f32);
            }
            "step_bound_deg" => c.step_bound_deg = five(v),
            "joint_limits_deg" => {
                limits_seen = true;
                let a = v.as_array().unwrap_or_else(|| panic!("{key}"));
                c.joint_limits_deg = std::array::from_fn(|j| {
                    let p = a[j].as_array().unwrap_or_else(|| panic!("{key}[{j}]"));
                    (num(&p[0]) as f32, num(&p[1]) as f32)
                });
            }
            "joint_margin_deg" => c.joint_margin_deg = num(v) as f32,
            "start_pose_deg" => c.start_pose_deg = five(v),
            "plane_tolerance_deg" => c.plane_tolerance_deg = num(v) as f32,
            "plane_step_bound_deg" => c.plane_step_bound_deg = num(v) as f32,
            "plane_net" => {
                c.plane_net = match v.as_str() {
                    Some("ratio") => PlaneNetVariant::Ratio,
                    Some("image") => PlaneNetVariant::Image,
                    other => panic!("plane_net {other:?}"),
                }
            }
            "mj_fields" => c.mj_fields = int(v) as u8,
            "speed" => {
                speed_seen = true;
                c.speed = Some(int(v) as u8);
            }
            "frame_timeout_us" => c.frame_timeout_us = int(v),
            "reply_timeout_base_us" => c.reply_timeout.base_us = int(v),
            "reply_timeout_per_degree_us" => c.reply_timeout.per_degree_us = int(v),
            "marker_loss_timeout_us" => c.marker_loss_timeout_us = int(v),
            "max_iterations" => c.max_iterations = int(v) as u32,
            other => panic!("servo --print-config: control.{other} is unknown to the HIL harness"),
        }
    }
    if !speed_seen {
        c.speed = None;
    }
    // No joint_limits_deg in the sim config: the firmware uses the core's defaults.
    if !limits_seen {
        c.joint_limits_deg = core.joint_limits_deg;
    }
    c
}

impl Scenario {
    /// The thesis scenario (start 0,30,90,0,0; cube at B(390, 0, −126)) in lockstep.
    pub fn thesis(name: &str) -> Scenario {
        Scenario {
            name: name.into(),
            rig: RigConfig {
                clock: ClockMode::Lockstep,
                ..RigConfig::default()
            },
            control: scenario_control(),
            camera_timeout_ms: 1000,
            firmware_camera_size: None,
            max_frames: None,
        }
    }

    /// The same with the cube centre at `c` (mm, base frame).
    pub fn with_cube(mut self, c: [f64; 3]) -> Scenario {
        self.rig.scene.object.centre = c;
        self
    }
}

/// `result: converged iterations=N error_px=E frames=F` or `result: failed reason=WORD …`.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultLine {
    /// `converged`, or the WORD of `reason=`.
    pub word: String,
    pub fields: BTreeMap<String, String>,
}

impl ResultLine {
    pub fn parse(line: &str) -> Option<ResultLine> {
        let rest = line.strip_prefix("result: ")?;
        let mut parts = rest.split_whitespace();
        let head = parts.next()?;
        let fields: BTreeMap<String, String> = parts
            .filter_map(|p| p.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        let word = match head {
            "converged" => "converged".to_string(),
            "failed" => fields.get("reason")?.clone(),
            _ => return None,
        };
        Some(ResultLine { word, fields })
    }

    pub fn converged(&self) -> bool {
        self.word == "converged"
    }

    fn number<T: std::str::FromStr>(&self, key: &str) -> T {
        let v = self
            .fields
            .get(key)
            .unwrap_or_else(|| panic!("result line has no {key}=: {self:?}"));
        v.parse()
            .unwrap_or_else(|_| panic!("result line {key}={v} is not a number"))
    }

    pub fn iterations(&self) -> u32 {
        self.number("iterations")
    }
    pub fn error_px(&self) -> f32 {
        self.number("error_px")
    }
    pub fn frames(&self) -> u32 {
        self.number("frames")
    }
}

/// An ER reply as the rig delivered it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Delivery {
    /// Transcript index of the ER.
    pub command: u32,
    /// Frame on which the firmware can first read it (`None`: during the start-up handshake,
    /// which waits for each reply before it sends on).
    pub frame: Option<u32>,
    pub code: i32,
}

/// Everything one run produced, already checked by [`run`].
#[derive(Debug)]
pub struct Run {
    pub name: String,
    pub exit_code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub result: ResultLine,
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

/// Runs `scenario` and checks it (see the module doc). Panics with the run's output on any
/// failed check.
pub fn run(scenario: &Scenario) -> Run {
    run_with(scenario, |_, _| {})
}

/// As [`run`], calling `during(&rig, child_pid)` on the test thread while the child runs.
pub fn run_with(scenario: &Scenario, during: impl FnOnce(&Rig, Pid)) -> Run {
    let started = Instant::now();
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
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("[{}] cannot spawn servo: {e}", scenario.name));
    let pid = Pid::from_raw(child.id() as i32);
    let stdout = reader(child.stdout.take());
    let stderr = reader(child.stderr.take());
    let (exited_tx, exited) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let status = child.wait();
        let _ = exited_tx.send(());
        status
    });

    during(&rig, pid);

    let hung = exited.recv_timeout(CHILD_BOUND).is_err();
    if hung {
        let _ = kill(pid, Signal::SIGKILL);
    }
    let status = waiter
        .join()
        .unwrap_or_else(|_| panic!("[{}] waiter thread panicked", scenario.name))
        .unwrap_or_else(|e| panic!("[{}] wait for servo: {e}", scenario.name));
    let stdout = stdout.join().unwrap_or_default();
    let stderr = stderr.join().unwrap_or_default();
    if hung {
        panic!(
            "[{}] servo did not finish within {CHILD_BOUND:?}: killed\nstdout:\n{stdout}\nstderr:\n{stderr}",
            scenario.name
        );
    }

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
    rig.shutdown();

    let telemetry: Vec<serde_json::Value> = std::fs::read_to_string(&paths.telemetry)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("[{}] telemetry line {l:?}: {e}", scenario.name))
        })
        .collect();
    let ctx = Context {
        name: &scenario.name,
        stdout: &stdout,
        stderr: &stderr,
    };
    let result = stdout
        .lines()
        .rev()
        .find_map(ResultLine::parse)
        .unwrap_or_else(|| ctx.fail("no result line on stdout"));
    let iteration_lines = stdout
        .lines()
        .filter(|l| l.starts_with("iteration "))
        .map(str::to_string)
        .collect();

    // Invariant 6 and the loop's own accounting.
    let loop_line = stderr
        .lines()
        .find(|l| l.starts_with("loop: "))
        .unwrap_or_else(|| ctx.fail("no `loop:` line on stderr"));
    let loop_fields: BTreeMap<&str, &str> = loop_line["loop: ".len()..]
        .split_whitespace()
        .filter_map(|p| p.split_once('='))
        .collect();
    let allocations: u64 = loop_fields
        .get("allocations")
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| ctx.fail("`loop:` line without allocations="));
    ctx.check(
        loop_fields.get("dropped_records") == Some(&"0"),
        "telemetry records were dropped (the firmware's transcript would be incomplete)",
    );

    // Both sync points held (else frame numbers are not deterministic).
    ctx.check(
        sync.rx_sync_timeouts == 0 && sync.landing_timeouts == 0,
        &format!("a sync point gave up: {sync:?}"),
    );

    // The firmware wrote exactly what the controller received (unless the cable was pulled).
    let received: Vec<&str> = transcript.iter().map(|e| e.line.as_str()).collect();
    if unplugged {
        ctx.check(
            firmware_lines.starts_with(
                &received
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<String>>(),
            ),
            "the controller received lines the firmware did not write",
        );
    } else {
        ctx.check(
            firmware_lines == received,
            &format!(
                "firmware transcript != controller transcript\nfirmware: {firmware_lines:?}\nrig: {received:?}"
            ),
        );
    }

    // Replies: where the rig delivered them, and where the firmware saw them.
    let deliveries: Vec<Delivery> = transcript
        .iter()
        .filter_map(|e| delivery(e, period))
        .collect();
    let last_seq = telemetry
        .last()
        .and_then(|r| r["seq"].as_u64())
        .unwrap_or(0) as u32;
    let delivered: Vec<(u32, i32)> = deliveries
        .iter()
        .filter_map(|d| d.frame.map(|f| (f, d.code)))
        .filter(|&(f, _)| f <= last_seq)
        .collect();
    let seen: Vec<(u32, i32)> = telemetry
        .iter()
        .filter_map(|r| {
            let code = r["reply_code"].as_i64()?;
            Some((r["seq"].as_u64()? as u32, code as i32))
        })
        .collect();
    // After a pulled cable the rig still answers, into nothing: the firmware sees a prefix.
    let replies_agree = if unplugged {
        delivered.starts_with(&seen)
    } else {
        delivered == seen
    };
    ctx.check(
        replies_agree,
        &format!("replies delivered on frames {delivered:?}, seen by the firmware on {seen:?}"),
    );

    // Where the firmware entered Fault.
    let fault_in_telemetry = telemetry
        .iter()
        .find(|r| r["state"].as_str() == Some("fault"))
        .and_then(|r| r["seq"].as_u64())
        .map(|s| s as u32);
    let is_fault = !matches!(result.word.as_str(), "converged" | "stopped" | "max_frames");
    let fault_frame = match (is_fault, fault_in_telemetry) {
        (false, None) => None,
        (false, Some(f)) => ctx.fail(&format!(
            "telemetry shows Fault at frame {f}, result line says {}",
            result.word
        )),
        (true, Some(f)) => Some(FaultAt::Before(f)),
        (true, None) => Some(FaultAt::After(result.frames())),
    };

    // Invariant 6. The one exception: when the binary ends the loop on an I/O error, the
    // error value it is handed was built (e.g. `SerialError::Disconnected` clones the port's
    // path) before the loop stops counting — one allocation on the way out, not per frame.
    let allowed = match fault_frame {
        Some(FaultAt::After(_)) => 1,
        _ => 0,
    };
    ctx.check(
        allocations <= allowed,
        &format!("invariant 6: the per-frame loop allocated {allocations} times"),
    );

    // DESIGN.md §4, invariants 1–5, by the shared checker over what the controller received.
    let checked = check_received(&scenario.control, &transcript, period, fault_frame)
        .unwrap_or_else(|e| {
            ctx.fail(&format!(
                "invariant violated: {e:?}\ntranscript:\n{}",
                transcript
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("\n")
            ))
        });

    // The rig's own view: the arm inside its limits and inside the firmware's window, where
    // the firmware's dead reckoning says it is (when every motion was accepted).
    let window = scenario.control.joint_limits_deg;
    let margin = f64::from(scenario.control.joint_margin_deg);
    for joints in [final_joints, final_target_joints] {
        ctx.check(
            limits.contains(&joints),
            &format!("rig: joints {joints:?} outside the rig's limits"),
        );
        for (j, &theta) in joints.iter().enumerate() {
            let (lo, hi) = window[j];
            ctx.check(
                theta >= f64::from(lo) + margin - 1e-3 && theta <= f64::from(hi) - margin + 1e-3,
                &format!(
                    "rig: joint {} = {theta} outside the firmware's limits minus margin",
                    j + 1
                ),
            );
        }
    }
    let refused = transcript
        .iter()
        .any(|e| matches!(e.outcome, Outcome::Refused { .. }) && is_motion(&e.line));
    if !refused {
        for j in 0..5 {
            ctx.check(
                (final_target_joints[j] - checked.theta_deg[j]).abs() < 1e-3,
                &format!(
                    "rig joints {final_target_joints:?} != dead-reckoned {:?}",
                    checked.theta_deg
                ),
            );
        }
    }

    let run = Run {
        name: scenario.name.clone(),
        exit_code: status.code(),
        stdout,
        stderr,
        result,
        iteration_lines,
        transcript,
        firmware_lines,
        telemetry,
        deliveries,
        final_joints,
        final_target_joints,
        checked,
        fault_frame: fault_frame.map(|f| match f {
            FaultAt::Before(f) | FaultAt::After(f) => f,
        }),
        frame_period_us: period,
        unplugged,
        wall: started.elapsed(),
    };
    eprintln!("{}", run.report());
    run
}

/// Prints the run's output and panics, for assertions in the scenarios.
pub fn fail(run: &Run, what: &str) -> ! {
    panic!(
        "[{}] {what}\nstdout:\n{}\nstderr:\n{}",
        run.name, run.stdout, run.stderr
    )
}

/// `assert!` with the run's output on failure.
#[track_caller]
pub fn check(run: &Run, ok: bool, what: &str) {
    if !ok {
        fail(run, what);
    }
}

/// Exit code and result word, the first thing every scenario asserts.
#[track_caller]
pub fn expect_ending(run: &Run, word: &str, exit_code: i32) {
    check(
        run,
        run.result.word == word && run.exit_code == Some(exit_code),
        &format!(
            "expected `{word}` with exit {exit_code}, got `{}` with exit {:?}",
            run.result.word, run.exit_code
        ),
    );
}

struct Context<'a> {
    name: &'a str,
    stdout: &'a str,
    stderr: &'a str,
}

impl Context<'_> {
    fn fail(&self, what: &str) -> ! {
        panic!(
            "[{}] {what}\nstdout:\n{}\nstderr:\n{}",
            self.name, self.stdout, self.stderr
        )
    }
    fn check(&self, ok: bool, what: &str) {
        if !ok {
            self.fail(what);
        }
    }
}

/// Where the firmware entered Fault, as the checker is told.
#[derive(Clone, Copy, Debug)]
pub enum FaultAt {
    /// Entered while stepping this frame: nothing of this frame may be sent.
    Before(u32),
    /// Reported by the binary while handling this frame or the next (its batch may be out).
    After(u32),
}

/// DESIGN.md §4 invariants 1–5 over the controller-side transcript, by the shared checker:
/// every received line in order, a Reply event where the firmware could first have read the
/// outstanding ER's reply (from the rig's delivery frames), Fault where it entered Fault.
pub fn check_received(
    control: &ControlSettings,
    transcript: &[TranscriptEntry],
    period_us: u64,
    fault: Option<FaultAt>,
) -> Result<TranscriptSummary, CheckError> {
    let deliveries: Vec<Delivery> = transcript
        .iter()
        .filter_map(|e| delivery(e, period_us))
        .collect();
    let bytes: Vec<Vec<u8>> = transcript
        .iter()
        .map(|e| {
            let mut b = e.line.clone().into_bytes();
            b.push(b'\r');
            b
        })
        .collect();
    check_transcript(control, &events(transcript, &bytes, &deliveries, fault))
}

/// When the rig delivered the reply of ER entry `e` to the firmware (see [`Delivery`]).
fn delivery(e: &TranscriptEntry, period_us: u64) -> Option<Delivery> {
    if e.line != "ER" {
        return None;
    }
    let Outcome::Replied { reply } = &e.outcome else {
        return None;
    };
    let code = reply.trim().parse().ok()?;
    let at = e.executed_us?;
    let frame = if at > e.t_us {
        // Queued behind a motion: written when the frame whose time reaches `at` is served,
        // before that frame's response (sync point 2).
        Some(at.div_ceil(period_us) as u32)
    } else if e.frame == 0 {
        // Start-up handshake (no frame served yet): read at once.
        None
    } else {
        // Answered on reception, after the firmware's read of this frame: the next frame.
        Some(e.frame + 1)
    };
    Some(Delivery {
        command: e.index,
        frame,
        code,
    })
}

/// The checker's event stream: each received line, a Reply where the firmware could first
/// have read the outstanding ER's reply, and Fault where the firmware entered it.
fn events<'a>(
    transcript: &[TranscriptEntry],
    bytes: &'a [Vec<u8>],
    deliveries: &[Delivery],
    fault: Option<FaultAt>,
) -> Vec<TranscriptEvent<'a>> {
    let mut out = Vec::with_capacity(bytes.len() * 2 + 1);
    let mut pending: Option<Option<u32>> = None;
    let mut faulted = false;
    for (e, b) in transcript.iter().zip(bytes) {
        if let Some(Some(frame)) = pending {
            if e.frame >= frame {
                out.push(TranscriptEvent::Reply);
                pending = None;
            }
        }
        if !faulted {
            let due = match fault {
                Some(FaultAt::Before(f)) => e.frame >= f,
                Some(FaultAt::After(f)) => e.frame > f,
                None => false,
            };
            if due {
                out.push(TranscriptEvent::Fault);
                faulted = true;
            }
        }
        out.push(TranscriptEvent::Sent(b));
        if let Some(d) = deliveries.iter().find(|d| d.command == e.index) {
            match d.frame {
                None => out.push(TranscriptEvent::Reply),
                Some(f) => pending = Some(Some(f)),
            }
        }
    }
    if fault.is_some() && !faulted {
        out.push(TranscriptEvent::Fault);
    }
    out
}

/// After the firmware's exit: wait (condvar, bounded) until the controller has received the
/// `lines` lines the firmware wrote. Returns true when the cable had been pulled (then fewer
/// may ever arrive).
fn wait_drained(rig: &Rig, lines: usize) -> bool {
    let deadline = Instant::now() + DRAIN_BOUND;
    let cv = &rig.world().1;
    let mut w = lock_world(rig.world());
    loop {
        if !w.has_pty() {
            return true;
        }
        if w.transcript().len() >= lines {
            return false;
        }
        let now = Instant::now();
        if now >= deadline {
            return false;
        }
        w = match cv.wait_timeout(w, deadline - now) {
            Ok((g, _)) => g,
            Err(p) => p.into_inner().0,
        };
    }
}

/// Waits (condvar, bounded by `bound`) until `pred` holds on the controller's transcript;
/// then runs `then` on the world, still locked (the rig cannot serve a frame or receive a
/// byte meanwhile). Returns `None` when the bound passed.
pub fn when_transcript<T>(
    rig: &Rig,
    bound: Duration,
    pred: impl Fn(&[TranscriptEntry]) -> bool,
    then: impl FnOnce(&World) -> T,
) -> Option<T> {
    let deadline = Instant::now() + bound;
    let cv = &rig.world().1;
    let mut w = lock_world(rig.world());
    loop {
        if pred(w.transcript()) {
            return Some(then(&w));
        }
        let now = Instant::now();
        if now >= deadline {
            return None;
        }
        w = match cv.wait_timeout(w, deadline - now) {
            Ok((g, _)) => g,
            Err(p) => p.into_inner().0,
        };
    }
}

fn reader<R: Read + Send + 'static>(r: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut r) = r {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            s = String::from_utf8_lossy(&b).into_owned();
        }
        s
    })
}

struct Paths {
    config: PathBuf,
    telemetry: PathBuf,
    transcript: PathBuf,
}

impl Paths {
    fn new(dir: &Path) -> Paths {
        Paths {
            config: dir.join("servo.toml"),
            telemetry: dir.join("telemetry.jsonl"),
            transcript: dir.join("transcript.txt"),
        }
    }
}

fn f(v: f32) -> Value {
    Value::Float(f64::from(v))
}
fn i(v: impl Into<i64>) -> Value {
    Value::Integer(v.into())
}
fn s(v: impl Into<String>) -> Value {
    Value::String(v.into())
}
fn arr(v: impl IntoIterator<Item = Value>) -> Value {
    Value::Array(v.into_iter().collect())
}
fn path(p: &Path) -> Value {
    s(p.to_string_lossy().into_owned())
}

/// The firmware's config: the rig's PTY and socket, fast pacing, the telemetry files, and
/// every control setting of the scenario.
fn config_toml(sc: &Scenario, rig: &Rig, paths: &Paths) -> String {
    let c = &sc.control;
    let (w, h) = sc
        .firmware_camera_size
        .unwrap_or((rig.config().camera.width, rig.config().camera.height));
    let mut camera = Table::new();
    camera.insert("backend".into(), s("sim"));
    camera.insert("socket".into(), path(rig.camera_path()));
    camera.insert("width".into(), i(w));
    camera.insert("height".into(), i(h));
    camera.insert("timeout_ms".into(), i(sc.camera_timeout_ms));
    let mut serial = Table::new();
    serial.insert("path".into(), path(rig.serial_path()));
    let mut control = Table::new();
    control.insert("gain".into(), f(c.gain));
    control.insert("tolerance_px".into(), f(c.tolerance_px));
    control.insert("done_frames".into(), i(c.done_frames));
    control.insert("settle_frames".into(), i(c.settle_frames));
    control.insert(
        "zone_thresholds_deg".into(),
        arr([f(c.zone_thresholds_deg.0), f(c.zone_thresholds_deg.1)]),
    );
    control.insert("step_bound_deg".into(), arr(c.step_bound_deg.map(f)));
    control.insert(
        "joint_limits_deg".into(),
        arr(c.joint_limits_deg.map(|(lo, hi)| arr([f(lo), f(hi)]))),
    );
    control.insert("joint_margin_deg".into(), f(c.joint_margin_deg));
    control.insert("start_pose_deg".into(), arr(c.start_pose_deg.map(f)));
    control.insert("plane_tolerance_deg".into(), f(c.plane_tolerance_deg));
    control.insert("plane_step_bound_deg".into(), f(c.plane_step_bound_deg));
    control.insert(
        "plane_net".into(),
        s(match c.plane_net {
            PlaneNetVariant::Ratio => "ratio",
            PlaneNetVariant::Image => "image",
        }),
    );
    control.insert("mj_fields".into(), i(c.mj_fields));
    if let Some(sp) = c.speed {
        control.insert("speed".into(), i(sp));
    }
    let us = |v: u64| i(i64::try_from(v).unwrap_or(i64::MAX));
    control.insert("frame_timeout_us".into(), us(c.frame_timeout_us));
    control.insert("reply_timeout_base_us".into(), us(c.reply_timeout.base_us));
    control.insert(
        "reply_timeout_per_degree_us".into(),
        us(c.reply_timeout.per_degree_us),
    );
    control.insert("max_iterations".into(), i(c.max_iterations));
    control.insert(
        "marker_loss_timeout_us".into(),
        us(c.marker_loss_timeout_us),
    );
    let mut telemetry = Table::new();
    telemetry.insert("iterations".into(), Value::Boolean(true));
    telemetry.insert("json".into(), path(&paths.telemetry));
    telemetry.insert("transcript".into(), path(&paths.transcript));
    let mut sim = Table::new();
    sim.insert("pace".into(), s("fast"));
    let mut doc = Table::new();
    doc.insert("camera".into(), Value::Table(camera));
    doc.insert("serial".into(), Value::Table(serial));
    doc.insert("control".into(), Value::Table(control));
    doc.insert("telemetry".into(), Value::Table(telemetry));
    doc.insert("sim".into(), Value::Table(sim));
    toml::to_string(&doc).unwrap_or_else(|e| panic!("[{}] config TOML: {e}", sc.name))
}
