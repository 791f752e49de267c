//! Fuzz check of the command language and of the fake controller that interprets it:
//! `servo_hal::command::Command::parse` / `encode`, and
//! `servo_hal::sim::controller::FakeController` fed an arbitrary byte stream.
//!
//! Owns: the decoding of one fuzz input into a timed byte stream, and the invariants it must
//! satisfy: no panic; every parsed command encodes, and `parse(encode(c)) == c` to 0.01 with
//! `encode` reproducing the same bytes; the controller's joints (interpolated and target)
//! stay inside its configured limits at every step, every reply it writes is a well-formed
//! ER or WH reply and matches its transcript, and once time runs out every received command
//! has been executed. Shared by the cargo-fuzz target `command_parser` (tests/fuzz) and the
//! regression replay in `cargo test` (hal/tests/fuzz_regressions.rs).
//! Never: reads files or keeps state between inputs; a violated invariant is a panic.
//!
//! # Input format (so that seeds stay readable)
//! The input is the byte stream the controller receives, with one escape: `0xFF k` ends the
//! current chunk (it is delivered at the current simulated time) and then advances simulated
//! time by `k · 10 ms` (`k = 0` or a trailing `0xFF`: by 10 s) and calls `advance`. The
//! command parser sees every CR/LF-separated line of the input (escapes included) and the
//! whole input as one line.

use servo_hal::command::{Command, MJ_MAX_FIELDS};
use servo_hal::reply::{parse_er, parse_wh};
use servo_hal::sim::controller::{
    split_replies, ControllerConfig, FakeController, Outcome, MAX_LINE,
};
use servo_hal::sim::kinematics::{JointLimits, START_POSE};

/// Escape byte of the input format (see the module doc).
pub const TIME_ESCAPE: u8 = 0xFF;
/// Frame period used to derive the frame number from the simulated time, µs.
const FRAME_US: u64 = 33_333;

/// Check one input; panics with a message naming the broken invariant.
pub fn check(data: &[u8]) {
    check_line(data);
    for line in data.split(|&b| b == b'\r' || b == b'\n') {
        check_line(line);
    }
    for cfg in controller_configs() {
        check_controller(cfg, data);
    }
}

/// The numeric arguments of a command, in wire order (unused slots 0).
fn numbers(c: &Command) -> [f32; MJ_MAX_FIELDS] {
    match *c {
        Command::MoveJoints { deltas, .. } => deltas,
        Command::TurnJoint { degrees, .. } => [degrees, 0.0, 0.0, 0.0, 0.0, 0.0],
        _ => [0.0; MJ_MAX_FIELDS],
    }
}

/// Equal apart from the numeric arguments.
fn same_shape(a: &Command, b: &Command) -> bool {
    match (a, b) {
        (Command::MoveJoints { fields: f, .. }, Command::MoveJoints { fields: g, .. }) => f == g,
        (Command::TurnJoint { joint: i, .. }, Command::TurnJoint { joint: j, .. }) => i == j,
        _ => a == b,
    }
}

fn check_line(line: &[u8]) {
    let c = match Command::parse(line) {
        Ok(c) => c,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    assert_eq!(
        c.mnemonic().as_bytes(),
        &line[..2],
        "{line:?} parsed as {c:?}"
    );
    for v in numbers(&c) {
        assert!(
            v.is_finite() && v.abs() <= 999.99,
            "{line:?} parsed to the out-of-range number {v}"
        );
    }
    if let Command::MoveJoints { deltas, fields } = c {
        assert!(fields == 5 || fields == 6, "{line:?}: {fields} fields");
        if fields == 5 {
            assert_eq!(deltas[5], 0.0, "{line:?}: unsent 6th field is not 0");
        }
    }
    let enc = match c.encode() {
        Ok(e) => e,
        Err(e) => panic!("{line:?} parsed as {c:?}, which does not encode: {e}"),
    };
    let body = match enc.split_last() {
        Some((&b'\r', body)) => body,
        _ => panic!("encoding of {c:?} does not end in CR: {enc:?}"),
    };
    assert!(
        !body.iter().any(|&b| b == b'\r' || b == b'\n'),
        "encoding of {c:?} has a terminator inside: {enc:?}"
    );
    let back = match Command::parse(body) {
        Ok(b) => b,
        Err(e) => panic!("{c:?} encodes as {enc:?}, which does not parse: {e}"),
    };
    assert!(same_shape(&c, &back), "{c:?} → {enc:?} → {back:?}");
    for (a, b) in numbers(&c).iter().zip(numbers(&back).iter()) {
        assert!(
            (a - b).abs() <= 0.01,
            "{c:?} → {enc:?} → {back:?}: {a} vs {b}"
        );
    }
    let again = match back.encode() {
        Ok(e) => e,
        Err(e) => panic!("{back:?} (re-parsed) does not encode: {e}"),
    };
    assert_eq!(&again[..], &enc[..], "{c:?}: re-encoding changes the bytes");
}

/// The controllers every stream is played against: the default (thesis limits, 5 MJ fields,
/// SP 10) and one with narrower, lab-like limits, 6 MJ fields and SP 30.
fn controller_configs() -> [ControllerConfig; 2] {
    let lab = ControllerConfig {
        mj_fields: 6,
        speed: 30,
        joint_limits: JointLimits {
            min: [-150.0, -60.0, 0.0, -110.0, -180.0],
            max: [150.0, 100.0, 130.0, 110.0, 180.0],
        },
        start_pose: START_POSE,
        nest_pose: [0.0, 0.0, 0.0, 0.0, 0.0],
        origin_pose: START_POSE,
        ..ControllerConfig::default()
    };
    [ControllerConfig::default(), lab]
}

/// Feeds the decoded stream to a controller, checking after every step.
struct Player {
    c: FakeController,
    limits: JointLimits,
    t_us: u64,
    fed: u64,
    out: Vec<u8>,
}

impl Player {
    fn frame(&self) -> u32 {
        u32::try_from(self.t_us / FRAME_US).unwrap_or(u32::MAX)
    }

    fn receive(&mut self, chunk: &[u8]) {
        let frame = self.frame();
        self.c.receive(chunk, self.t_us, frame, &mut self.out);
        self.fed += chunk.len() as u64;
        assert_eq!(self.c.rx_bytes(), self.fed, "rx_bytes");
        self.check_joints(self.t_us);
    }

    fn advance_by(&mut self, dt_us: u64) {
        let before = self.t_us;
        self.t_us = self.t_us.saturating_add(dt_us);
        self.c.advance(self.t_us, &mut self.out);
        self.check_joints(before + (self.t_us - before) / 2);
        self.check_joints(self.t_us);
    }

    fn check_joints(&self, t_us: u64) {
        self.check_joints_at(t_us);
        // The end of the latest motion, where interpolation rounding would overshoot first.
        let last_end = self
            .c
            .transcript()
            .iter()
            .rev()
            .find_map(|e| match e.outcome {
                Outcome::Moved { end_us } => Some(end_us),
                _ => None,
            });
        if let Some(end) = last_end {
            self.check_joints_at(end.saturating_sub(1));
            self.check_joints_at(end.saturating_sub(2));
        }
    }

    fn check_joints_at(&self, t_us: u64) {
        let j = self.c.joints_at(t_us);
        assert!(
            self.limits.contains(&j),
            "joints at t={t_us} µs {j:?} outside the limits {:?}",
            self.limits
        );
        let target = self.c.target_joints();
        assert!(
            self.limits.contains(&target),
            "target joints {target:?} outside the limits {:?}",
            self.limits
        );
    }
}

fn check_controller(cfg: ControllerConfig, data: &[u8]) {
    let c = match FakeController::new(cfg) {
        Ok(c) => c,
        Err(e) => panic!("the fuzz controller config is invalid: {e}"),
    };
    let mut p = Player {
        c,
        limits: cfg.joint_limits,
        t_us: 0,
        fed: 0,
        out: Vec::new(),
    };
    let mut rest = data;
    while !rest.is_empty() {
        let end = rest
            .iter()
            .position(|&b| b == TIME_ESCAPE)
            .unwrap_or(rest.len());
        p.receive(&rest[..end]);
        rest = &rest[end..];
        if let [TIME_ESCAPE, tail @ ..] = rest {
            let (k, tail) = match tail {
                [k, tail @ ..] => (u64::from(*k), tail),
                [] => (0, tail),
            };
            p.advance_by(if k == 0 { 10_000_000 } else { k * 10_000 });
            rest = tail;
        }
    }
    // Let every queued command run.
    p.c.advance(u64::MAX, &mut p.out);
    assert_eq!(
        p.c.next_event_us(),
        None,
        "commands still queued at the end of time"
    );
    let end = p.c.joints_at(u64::MAX);
    assert!(
        p.limits.contains(&end),
        "final joints {end:?} outside the limits"
    );

    // Every reply is a well-formed ER or WH reply, and the replies are exactly the transcript's
    // answered commands, in order.
    let replies = split_replies(&p.out);
    let mut answered = Vec::new();
    for e in p.c.transcript() {
        assert!(
            e.line.len() <= MAX_LINE * 3,
            "transcript line longer than the assembler allows"
        );
        assert!(
            !e.line.contains(['\r', '\n']),
            "transcript line {:?}",
            e.line
        );
        let executed = match e.executed_us {
            Some(x) => x,
            None => panic!("command {e} never executed"),
        };
        assert!(executed >= e.t_us, "command {e} executed before it arrived");
        match &e.outcome {
            Outcome::Queued => panic!("command {e} still queued"),
            Outcome::Moved { end_us } => assert!(*end_us >= executed, "{e}"),
            Outcome::Replied { reply } => answered.push(reply.as_bytes().to_vec()),
            Outcome::NotAnswered | Outcome::GarbageReplied => {
                panic!("fault outcome {e} with faults off")
            }
            Outcome::Applied | Outcome::Refused { .. } => {}
        }
    }
    assert_eq!(replies, answered, "replies written vs transcript");
    for r in &replies {
        assert!(
            parse_er(r).is_ok() || parse_wh(r).is_ok(),
            "reply {r:?} is neither an ER nor a WH reply"
        );
    }
}
