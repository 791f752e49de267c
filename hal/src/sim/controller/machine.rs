//! The state machine of the fake controller (behaviour in the [module doc](super)).
//!
//! Owns: [`FakeController`], its state (joints and the motion in progress, latched error,
//! speed, stored positions, gripper, the command queue and the transcript) and its reaction to
//! every received line in simulated time.
//! Never: does I/O, reads a clock, sleeps, or panics on received bytes.

use super::{
    wh_line, ControllerConfig, ControllerConfigError, Outcome, TranscriptEntry, ER_CODE_COMMAND,
    ER_CODE_RANGE, ER_CODE_RESOLUTION, GARBAGE_REPLY, MAX_LINE,
};
use crate::command::{fraction_digits, Command, ParseError};
use crate::reply::{LineAssembler, LineTooLong};
use crate::sim::kinematics::Joints;
use std::collections::BTreeMap;
use std::format;
use std::string::String;
use std::vec::Vec;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Motion {
    from: Joints,
    to: Joints,
    start_us: u64,
    end_us: u64,
    /// Largest joint travel (deg) and the speed setting it runs at (the profile's inputs).
    travel_deg: f64,
    speed: u8,
}

/// What a received line turned into, before execution.
#[derive(Clone, Copy, Debug)]
enum Received {
    /// A valid command, and the most fraction digits its numbers were written with.
    Command(Command, u8),
    Bad(BadLine),
}

#[derive(Clone, Copy, Debug)]
enum BadLine {
    Parse(ParseError),
    TooLong(LineTooLong),
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    entry: usize,
    received: Received,
    t_us: u64,
}

/// The fake controller. See the module doc for its behaviour.
#[derive(Clone, Debug)]
pub struct FakeController {
    cfg: ControllerConfig,
    assembler: LineAssembler<MAX_LINE>,
    /// Target of the last accepted motion (= current joints once it is finished).
    joints: Joints,
    motion: Option<Motion>,
    /// No command executes before this time (end of the current motion).
    busy_until_us: u64,
    error_code: i32,
    speed: u8,
    gripper_closed: bool,
    /// Gripper state before the last gripper motion, reported until it ends.
    gripper_before: Option<(bool, u64)>,
    positions: BTreeMap<u16, Joints>,
    /// `NT` has run since power-on (or the origin was known at power-on).
    origin_set: bool,
    queue: std::collections::VecDeque<Pending>,
    /// Reply bytes produced but not yet on the line, with the time they go out
    /// (`reply_delivery`; non-decreasing: the line keeps their order).
    outbox: std::collections::VecDeque<(u64, Vec<u8>)>,
    transcript: Vec<TranscriptEntry>,
    garbage_fault_used: bool,
    error_fault_used: bool,
    rx_bytes: u64,
}

impl FakeController {
    /// A controller at power-on with `cfg` (validated).
    pub fn new(cfg: ControllerConfig) -> Result<FakeController, ControllerConfigError> {
        cfg.validate()?;
        Ok(FakeController {
            cfg,
            assembler: LineAssembler::new(),
            joints: cfg.start_pose,
            motion: None,
            busy_until_us: 0,
            error_code: 0,
            speed: cfg.speed,
            gripper_closed: cfg.gripper_closed,
            gripper_before: None,
            positions: cfg
                .taught
                .map(|t| (t.number, t.joints))
                .into_iter()
                .collect(),
            queue: std::collections::VecDeque::new(),
            outbox: std::collections::VecDeque::new(),
            transcript: Vec::new(),
            garbage_fault_used: false,
            error_fault_used: false,
            origin_set: cfg.origin_set_at_power_on,
            rx_bytes: 0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// Feed received bytes at simulated time `t_us`, frame `frame`; replies that are ready
    /// at `t_us` are appended to `out`.
    pub fn receive(&mut self, bytes: &[u8], t_us: u64, frame: u32, out: &mut Vec<u8>) {
        self.rx_bytes = self.rx_bytes.saturating_add(bytes.len() as u64);
        let mut lines: Vec<(Vec<u8>, Received)> = Vec::new();
        self.assembler.feed(bytes, |r| match r {
            Ok([]) => {}
            Ok(line) => {
                let received = match Command::parse(line) {
                    Ok(c) => Received::Command(c, fraction_digits(line)),
                    Err(e) => Received::Bad(BadLine::Parse(e)),
                };
                lines.push((line.to_vec(), received));
            }
            Err(e) => lines.push((Vec::new(), Received::Bad(BadLine::TooLong(e)))),
        });
        for (line, received) in lines {
            let index = u32::try_from(self.transcript.len()).unwrap_or(u32::MAX);
            self.transcript.push(TranscriptEntry {
                index,
                t_us,
                frame,
                line: String::from_utf8_lossy(&line).into_owned(),
                executed_us: None,
                reply_out_us: None,
                outcome: Outcome::Queued,
            });
            self.queue.push_back(Pending {
                entry: self.transcript.len() - 1,
                received,
                t_us,
            });
        }
        self.advance(t_us, out);
    }

    /// Let simulated time reach `t_us`: execute queued commands whose turn has come and append
    /// the replies that became ready to `out`.
    pub fn advance(&mut self, t_us: u64, out: &mut Vec<u8>) {
        while let Some(p) = self.queue.front().copied() {
            if self.busy_until_us > t_us {
                let er = matches!(p.received, Received::Command(Command::ErrorRead, _));
                if self.cfg.er_answers_at_once && er {
                    // Answered while the arm still moves (`er_answers_at_once`): when it was
                    // received, or when the motion it waited behind started, whichever is later.
                    self.queue.pop_front();
                    let started = self.motion.map_or(p.t_us, |m| m.start_us);
                    self.execute(p, p.t_us.max(started));
                    continue;
                }
                break;
            }
            self.queue.pop_front();
            let at = p.t_us.max(self.busy_until_us);
            self.execute(p, at);
        }
        while let Some((ready, bytes)) = self.outbox.front() {
            if *ready > t_us {
                break;
            }
            out.extend_from_slice(bytes);
            self.outbox.pop_front();
        }
        if let Some(m) = self.motion {
            if m.end_us <= t_us {
                self.motion = None;
            }
        }
        if let Some((_, end)) = self.gripper_before {
            if end <= t_us {
                self.gripper_before = None;
            }
        }
    }

    /// When the next queued command will execute (its reply, if any, becomes ready then), or
    /// the next reply bytes go out, whichever is sooner.
    pub fn next_event_us(&self) -> Option<u64> {
        let command = self.queue.front().map(|p| p.t_us.max(self.busy_until_us));
        let reply = self.outbox.front().map(|(t, _)| *t);
        match (command, reply) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Joint angles at simulated time `t_us` (interpolated during a motion).
    pub fn joints_at(&self, t_us: u64) -> Joints {
        match self.motion {
            Some(m) if t_us < m.end_us => {
                let s = self.cfg.speed_model.fraction(
                    t_us.saturating_sub(m.start_us),
                    m.end_us - m.start_us,
                    m.travel_deg,
                    m.speed,
                );
                let mut j = m.from;
                for (ji, to) in j.iter_mut().zip(m.to.iter()) {
                    *ji += (to - *ji) * s;
                }
                j
            }
            _ => self.joints,
        }
    }

    /// Joint angles once the accepted motions are finished.
    pub fn target_joints(&self) -> Joints {
        self.joints
    }

    /// True while a motion is in progress at `t_us`.
    pub fn is_moving(&self, t_us: u64) -> bool {
        self.motion.is_some_and(|m| t_us < m.end_us)
    }

    /// The latched error code (0 = none).
    pub fn error_code(&self) -> i32 {
        self.error_code
    }

    /// The current `SP` setting.
    pub fn speed(&self) -> u8 {
        self.speed
    }

    /// Gripper state as last commanded (true = closed: an object is held at the tool point).
    pub fn gripper_closed(&self) -> bool {
        self.gripper_closed
    }

    /// Gripper state at `t_us` (changes when the gripper motion ends).
    pub fn gripper_closed_at(&self, t_us: u64) -> bool {
        match self.gripper_before {
            Some((before, end)) if t_us < end => before,
            _ => self.gripper_closed,
        }
    }

    /// Position `n` stored by `HE n`.
    pub fn stored_position(&self, n: u16) -> Option<Joints> {
        self.positions.get(&n).copied()
    }

    /// Every received command so far, in order.
    pub fn transcript(&self) -> &[TranscriptEntry] {
        &self.transcript
    }

    /// Total bytes received.
    pub fn rx_bytes(&self) -> u64 {
        self.rx_bytes
    }

    /// Bytes of a line received but not yet terminated.
    pub fn pending_line(&self) -> &[u8] {
        self.assembler.pending()
    }

    fn latch(&mut self, code: i32) -> i32 {
        if self.error_code == 0 {
            self.error_code = code;
        }
        self.error_code
    }

    fn refuse(&mut self, code: i32, reason: String) -> Outcome {
        let code = self.latch(code);
        Outcome::Refused { code, reason }
    }

    fn reply(&mut self, index: u32, line: String, at: u64) -> Outcome {
        let garbage = self.cfg.faults.garbage_reply_at_command;
        if !self.garbage_fault_used && garbage.is_some_and(|n| index >= n) {
            self.garbage_fault_used = true;
            self.send_reply(GARBAGE_REPLY.to_vec(), at);
            return Outcome::GarbageReplied;
        }
        let mut bytes = line.clone().into_bytes();
        bytes.extend_from_slice(self.cfg.reply_terminator.bytes());
        self.send_reply(bytes, at);
        Outcome::Replied { reply: line }
    }

    /// Puts a reply produced at `at` in the outbox, as `reply_delivery` says it goes out.
    /// At `at = 0` (before the simulated clock has started: a lockstep rig's start-up
    /// handshake, before the first frame) it goes out at once and whole: there is no time to
    /// delay it in, and the firmware's start-up waits for it on the wall clock.
    fn send_reply(&mut self, mut bytes: Vec<u8>, at: u64) {
        let d = if at == 0 {
            super::ReplyDelivery::default()
        } else {
            self.cfg.reply_delivery
        };
        let last = self.outbox.back().map_or(0, |(t, _)| *t);
        let first_at = at.saturating_add(d.latency_us).max(last);
        let split = usize::from(d.split_after_bytes);
        if split > 0 && bytes.len() > split {
            let rest = bytes.split_off(split);
            self.outbox.push_back((first_at, bytes));
            self.outbox
                .push_back((first_at.saturating_add(d.split_delay_us), rest));
        } else {
            self.outbox.push_back((first_at, bytes));
        }
    }

    fn start_motion(&mut self, to: Joints, at: u64, duration_us: u64) -> Outcome {
        let end_us = at.saturating_add(duration_us);
        let travel_deg = (0..5)
            .map(|i| (to[i] - self.joints[i]).abs())
            .fold(0.0, f64::max);
        self.motion = Some(Motion {
            from: self.joints,
            to,
            start_us: at,
            end_us,
            travel_deg,
            speed: self.speed,
        });
        self.joints = to;
        self.busy_until_us = end_us;
        Outcome::Moved { end_us }
    }

    fn move_to(&mut self, to: Joints, at: u64) -> Outcome {
        if let Some(i) = self.cfg.joint_limits.first_violation(&to) {
            return self.refuse(
                ER_CODE_RANGE,
                format!(
                    "joint {} would reach {:.2}, outside {}..{}",
                    i + 1,
                    to[i],
                    self.cfg.joint_limits.min[i],
                    self.cfg.joint_limits.max[i]
                ),
            );
        }
        let travel = (0..5)
            .map(|i| (to[i] - self.joints[i]).abs())
            .fold(0.0, f64::max);
        let duration = self.cfg.speed_model.motion_time_us(travel, self.speed);
        self.start_motion(to, at, duration)
    }

    fn execute(&mut self, p: Pending, at: u64) {
        let index = u32::try_from(p.entry).unwrap_or(u32::MAX);
        if let Some((n, code)) = self.cfg.faults.er_error_code_at_command {
            if !self.error_fault_used && index >= n {
                self.error_fault_used = true;
                self.latch(code);
            }
        }
        let outcome = match p.received {
            Received::Bad(BadLine::Parse(e)) => self.refuse(ER_CODE_COMMAND, format!("{e}")),
            Received::Bad(BadLine::TooLong(e)) => self.refuse(ER_CODE_COMMAND, format!("{e}")),
            Received::Command(c, digits) => self.execute_command(c, digits, index, at),
        };
        // A reply was just put at the back of the outbox (nothing leaves it before the end of
        // `advance`).
        let reply_out_us = match outcome {
            Outcome::Replied { .. } | Outcome::GarbageReplied => {
                self.outbox.back().map(|(t, _)| *t)
            }
            _ => None,
        };
        if let Some(e) = self.transcript.get_mut(p.entry) {
            e.executed_us = Some(at);
            e.reply_out_us = reply_out_us;
            e.outcome = outcome;
        }
    }

    fn execute_command(&mut self, c: Command, digits: u8, index: u32, at: u64) -> Outcome {
        if c.is_motion() && self.error_code != 0 {
            let code = self.error_code;
            return Outcome::Refused {
                code,
                reason: "error state latched; RS first".into(),
            };
        }
        let joint_move = matches!(
            c,
            Command::MoveJoints { .. }
                | Command::TurnJoint { .. }
                | Command::MovePosition(_)
                | Command::Origin
        );
        if joint_move && !self.origin_set {
            return self.refuse(
                ER_CODE_COMMAND,
                "origin not set since power-on: NT first".into(),
            );
        }
        match c {
            Command::MoveJoints { deltas, fields } => {
                if fields != self.cfg.mj_fields {
                    return self.refuse(
                        ER_CODE_COMMAND,
                        format!(
                            "MJ with {fields} fields, this controller takes {}",
                            self.cfg.mj_fields
                        ),
                    );
                }
                if digits > self.cfg.mj_decimals {
                    return self.refuse(
                        ER_CODE_RESOLUTION,
                        format!(
                            "MJ written with {digits} fraction digits, this controller takes {}",
                            self.cfg.mj_decimals
                        ),
                    );
                }
                let mut to = self.joints;
                for i in 0..5 {
                    to[i] += exact_deg(deltas[i]);
                }
                self.move_to(to, at)
            }
            Command::TurnJoint { joint, degrees } => {
                if !(1..=5).contains(&joint) {
                    return self
                        .refuse(ER_CODE_COMMAND, format!("no joint {joint} on a 5-axis arm"));
                }
                let mut to = self.joints;
                to[usize::from(joint - 1)] += exact_deg(degrees);
                self.move_to(to, at)
            }
            Command::MovePosition(n) => match self.positions.get(&n).copied() {
                Some(to) => self.move_to(to, at),
                None => self.refuse(ER_CODE_COMMAND, format!("position {n} is not defined")),
            },
            Command::Nest => {
                self.origin_set = true;
                self.move_to(self.cfg.nest_pose, at)
            }
            Command::Origin => self.move_to(self.cfg.origin_pose, at),
            Command::GripOpen | Command::GripClose => {
                let closed = c == Command::GripClose;
                let duration = self.cfg.speed_model.gripper_time_us;
                self.gripper_before = Some((self.gripper_closed, at.saturating_add(duration)));
                self.gripper_closed = closed;
                let to = self.joints;
                self.start_motion(to, at, duration)
            }
            Command::Here(n) => {
                self.positions.insert(n, self.joints);
                Outcome::Applied
            }
            Command::Speed(s) => {
                self.speed = s;
                Outcome::Applied
            }
            Command::Reset => {
                self.error_code = 0;
                Outcome::Applied
            }
            Command::ErrorRead => {
                if self
                    .cfg
                    .faults
                    .ignore_er_after_command
                    .is_some_and(|n| index >= n)
                {
                    return Outcome::NotAnswered;
                }
                let line = format!("{}", self.error_code);
                self.reply(index, line, at)
            }
            Command::WhereRead => {
                let line = wh_line(&self.joints, self.gripper_closed);
                self.reply(index, line, at)
            }
        }
    }
}

/// The decimal a parsed wire number stands for, as the nearest f64 (the parser's f32 is
/// only the nearest f32 of it: `29.9` would arrive as 29.899999998509884).
fn exact_deg(v: f32) -> f64 {
    crate::command::to_hundredths(v).map_or(f64::from(v), |h| f64::from(h) / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reply::{parse_er, parse_wh};
    use crate::sim::controller::{split_replies, ControllerFaults};
    use crate::sim::kinematics::START_POSE;
    use std::vec;

    const FRAME_US: u64 = 33_333;

    fn ctl(cfg: ControllerConfig) -> FakeController {
        match FakeController::new(cfg) {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        }
    }

    /// Send `bytes` at `t`, return the replies written at once.
    fn send(c: &mut FakeController, bytes: &[u8], t: u64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        c.receive(bytes, t, (t / FRAME_US) as u32, &mut out);
        split_replies(&out)
    }

    fn adv(c: &mut FakeController, t: u64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        c.advance(t, &mut out);
        split_replies(&out)
    }

    fn er_code(line: &[u8]) -> i32 {
        match parse_er(line) {
            Ok(r) => r.code,
            Err(e) => panic!("bad ER reply {line:?}: {e}"),
        }
    }

    #[test]
    fn er_is_answered_only_when_the_move_is_finished() {
        let mut c = ctl(ControllerConfig::default());
        assert!(send(&mut c, b"MJ 10,0,0,0,0\rER\r", 0).is_empty());
        // 10° at SP 10 (63.33 deg/s): 157.9 ms + 1 ms.
        let end = c.config().speed_model.motion_time_us(10.0, 10);
        assert_eq!(end, 158_895);
        assert!(c.is_moving(end - 1));
        let mid = c.joints_at(end / 2);
        assert!(mid[0] > 4.0 && mid[0] < 6.0, "{mid:?}");
        assert!(adv(&mut c, end - 1).is_empty());
        assert_eq!(adv(&mut c, end), vec![b"0".to_vec()]);
        assert_eq!(c.joints_at(end + 1), [10.0, 30.0, 90.0, 0.0, 0.0]);
        assert!(!c.is_moving(end));
        let t = c.transcript();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].line, "MJ 10,0,0,0,0");
        assert_eq!(t[0].outcome, Outcome::Moved { end_us: end });
        assert_eq!(t[1].executed_us, Some(end));
        assert_eq!(t[1].outcome, Outcome::Replied { reply: "0".into() });
    }

    #[test]
    fn er_when_idle_is_answered_at_once() {
        let mut c = ctl(ControllerConfig::default());
        assert_eq!(send(&mut c, b"ER\r", 5), vec![b"0".to_vec()]);
        assert_eq!(c.next_event_us(), None);
    }

    #[test]
    fn zero_move_still_defers_er() {
        let mut c = ctl(ControllerConfig::default());
        assert!(send(&mut c, b"MJ 0,0,0,0,0\rER\r", 100).is_empty());
        assert_eq!(c.next_event_us(), Some(1_100));
        assert_eq!(adv(&mut c, 1_100), vec![b"0".to_vec()]);
    }

    #[test]
    fn out_of_range_move_is_refused_until_reset() {
        let mut c = ctl(ControllerConfig::default());
        // E would reach 140 > 135.
        assert_eq!(
            send(&mut c, b"MJ 0,0,50,0,0\rER\r", 0)
                .iter()
                .map(|l| er_code(l))
                .collect::<Vec<_>>(),
            vec![ER_CODE_RANGE]
        );
        assert_eq!(c.target_joints(), START_POSE);
        // Motion refused while latched; ER keeps answering the code.
        assert_eq!(
            send(&mut c, b"MJ 1,0,0,0,0\rER\r", 10)
                .iter()
                .map(|l| er_code(l))
                .collect::<Vec<_>>(),
            vec![ER_CODE_RANGE]
        );
        assert_eq!(c.target_joints(), START_POSE);
        assert!(matches!(
            c.transcript()[2].outcome,
            Outcome::Refused {
                code: ER_CODE_RANGE,
                ..
            }
        ));
        assert_eq!(send(&mut c, b"RS\rER\r", 20), vec![b"0".to_vec()]);
        assert!(send(&mut c, b"MJ 1,0,0,0,0\r", 30).is_empty());
        assert_eq!(c.target_joints()[0], 1.0);
    }

    #[test]
    fn garbage_lines_set_the_command_error() {
        let mut c = ctl(ControllerConfig::default());
        let replies = send(&mut c, b"hello\r\xff\xfe\rMJ 1,2\rER\r", 0);
        assert_eq!(replies.len(), 1);
        assert_eq!(er_code(&replies[0]), ER_CODE_COMMAND);
        let t = c.transcript();
        assert_eq!(t.len(), 4);
        for e in &t[..3] {
            assert!(
                matches!(
                    e.outcome,
                    Outcome::Refused {
                        code: ER_CODE_COMMAND,
                        ..
                    }
                ),
                "{e}"
            );
        }
        assert_eq!(t[1].line, "\u{fffd}\u{fffd}");
        // A line longer than MAX_LINE is one command error, and the stream resyncs.
        let mut c = ctl(ControllerConfig::default());
        let mut long = vec![b'A'; MAX_LINE + 10];
        long.extend_from_slice(b"\rER\r");
        assert_eq!(
            send(&mut c, &long, 0)
                .iter()
                .map(|l| er_code(l))
                .collect::<Vec<_>>(),
            vec![ER_CODE_COMMAND]
        );
        assert_eq!(c.transcript().len(), 2);
    }

    #[test]
    fn bytes_split_anywhere_give_the_same_result() {
        let stream = b"SP 30\r\nMJ 5,-5,5,0,0\rER\rWH\r";
        let mut whole = ctl(ControllerConfig::default());
        let mut out_whole = Vec::new();
        whole.receive(stream, 0, 0, &mut out_whole);
        whole.advance(10_000_000, &mut out_whole);
        for split in 0..stream.len() {
            let mut c = ctl(ControllerConfig::default());
            let mut out = Vec::new();
            c.receive(&stream[..split], 0, 0, &mut out);
            c.receive(&stream[split..], 0, 0, &mut out);
            c.advance(10_000_000, &mut out);
            assert_eq!(out, out_whole, "split at {split}");
            assert_eq!(c.transcript(), whole.transcript());
        }
    }

    #[test]
    fn wh_answers_the_kinematics() {
        let mut c = ctl(ControllerConfig::default());
        let r = send(&mut c, b"WH\r", 0);
        assert_eq!(
            r,
            vec![b"+657.01,+0.00,+340.20,-30.00,+0.00,R,A,O".to_vec()]
        );
        let wh = match parse_wh(&r[0]) {
            Ok(w) => w,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(wh.values.len(), 5);
        assert_eq!(&wh.flags[..], b"RAO");
    }

    #[test]
    fn sequential_moves_and_speed() {
        let mut c = ctl(ControllerConfig::default());
        assert!(send(&mut c, b"SP 30\rDJ 2,-9\rDJ 2,9\rER\r", 0).is_empty());
        let leg = c.config().speed_model.motion_time_us(9.0, 30);
        // The second DJ starts when the first ends.
        assert_eq!(c.transcript()[2].outcome, Outcome::Queued);
        assert!(adv(&mut c, leg).is_empty());
        assert_eq!(
            c.transcript()[2].outcome,
            Outcome::Moved { end_us: 2 * leg }
        );
        assert!((c.joints_at(leg)[1] - 21.0).abs() < 1e-9);
        assert_eq!(adv(&mut c, 2 * leg), vec![b"0".to_vec()]);
        assert_eq!(c.speed(), 30);
        assert!((c.joints_at(2 * leg)[1] - 30.0).abs() < 1e-9);
    }

    #[test]
    fn positions_nest_origin_and_gripper() {
        let mut c = ctl(ControllerConfig::default());
        send(&mut c, b"HE 5\rMJ 10,0,0,0,0\rNT\r", 0);
        adv(&mut c, 100_000_000);
        assert_eq!(c.target_joints(), [0.0; 5]);
        send(&mut c, b"MO 5\r", 100_000_000);
        assert_eq!(c.target_joints(), START_POSE);
        assert_eq!(c.stored_position(5), Some(START_POSE));
        send(&mut c, b"MO 6\rER\r", 200_000_000);
        assert_eq!(c.error_code(), ER_CODE_COMMAND);
        send(&mut c, b"RS\rGC\rER\r", 300_000_000);
        assert!(c.gripper_closed());
        assert!(!c.gripper_closed_at(300_000_001));
        let r = adv(&mut c, 300_300_000);
        assert_eq!(r, vec![b"0".to_vec()]);
        assert!(c.gripper_closed_at(300_300_000));
        send(&mut c, b"OG\rDJ 6,1\rER\r", 400_000_000);
        let r = adv(&mut c, 500_000_000);
        assert_eq!(
            r.iter().map(|l| er_code(l)).collect::<Vec<_>>(),
            vec![ER_CODE_COMMAND]
        );
    }

    #[test]
    fn six_field_mj_is_a_setting() {
        let mut c = ctl(ControllerConfig::default());
        send(&mut c, b"MJ 1,0,0,0,0,0\r", 0);
        assert_eq!(c.error_code(), ER_CODE_COMMAND);
        let mut c = ctl(ControllerConfig {
            mj_fields: 6,
            ..Default::default()
        });
        send(&mut c, b"MJ 1,0,0,0,0,9\r", 0);
        assert_eq!(c.error_code(), 0);
        assert_eq!(c.target_joints()[0], 1.0);
        send(&mut c, b"MJ 1,0,0,0,0\r", 10_000_000);
        assert_eq!(c.error_code(), ER_CODE_COMMAND);
    }

    #[test]
    fn mj_finer_than_the_resolution_is_refused_with_error_mode_ii() {
        let at = |d: u8| {
            ctl(ControllerConfig {
                mj_decimals: d,
                ..Default::default()
            })
        };
        // Default 1 decimal: 0.1° moves, hundredths refused (also `1.50`: digits as written).
        let mut c = ctl(ControllerConfig::default());
        assert_eq!(c.config().mj_decimals, 1);
        send(&mut c, b"MJ 1.5,-0.1,0,0,0\r", 0);
        assert_eq!(c.error_code(), 0);
        assert_eq!(c.target_joints(), [1.5, 29.9, 90.0, 0.0, 0.0]);
        for (i, line) in [&b"MJ 0,0.25,0,0,0\rER\r"[..], b"MJ 0,1.50,0,0,0\rER\r"]
            .iter()
            .enumerate()
        {
            let mut c = at(1);
            let r = adv_then(&mut c, line);
            assert_eq!(r, vec![ER_CODE_RESOLUTION], "case {i}");
            assert_eq!(ER_CODE_RESOLUTION, 2);
            assert_eq!(c.target_joints(), START_POSE, "the arm stays, case {i}");
            assert!(
                matches!(&c.transcript()[0].outcome, Outcome::Refused { code: 2, reason } if reason.contains("fraction digits")),
                "{}",
                c.transcript()[0]
            );
        }
        // Whole degrees only.
        let mut c = at(0);
        assert_eq!(adv_then(&mut c, b"MJ 0,0.5,0,0,0\rER\r"), vec![2]);
        let mut c = at(0);
        assert_eq!(adv_then(&mut c, b"MJ 0,5,0,0,0\rER\r"), vec![0]);
        // Two decimals: hundredths taken, exactly.
        let mut c = at(2);
        assert_eq!(adv_then(&mut c, b"MJ 0,0.25,0,-0.01,0\rER\r"), vec![0]);
        assert_eq!(c.target_joints(), [0.0, 30.25, 90.0, -0.01, 0.0]);
        // DJ is not MJ: its resolution is not this setting's.
        let mut c = at(0);
        assert_eq!(adv_then(&mut c, b"DJ 2,0.25\rER\r"), vec![0]);
    }

    /// Send `bytes` at 0, let every motion finish, return the ER codes answered.
    fn adv_then(c: &mut FakeController, bytes: &[u8]) -> Vec<i32> {
        let mut r = send(c, bytes, 0);
        r.extend(adv(c, 100_000_000));
        r.iter().map(|l| er_code(l)).collect()
    }

    #[test]
    fn fault_ignore_er() {
        let faults = ControllerFaults {
            ignore_er_after_command: Some(2),
            ..Default::default()
        };
        let mut c = ctl(ControllerConfig {
            faults,
            ..Default::default()
        });
        assert_eq!(send(&mut c, b"ER\rER\r", 0).len(), 2);
        assert!(send(&mut c, b"ER\rER\r", 10).is_empty());
        assert_eq!(c.transcript()[3].outcome, Outcome::NotAnswered);
    }

    #[test]
    fn fault_error_code() {
        let faults = ControllerFaults {
            er_error_code_at_command: Some((1, 7)),
            ..Default::default()
        };
        let mut c = ctl(ControllerConfig {
            faults,
            ..Default::default()
        });
        let r = send(&mut c, b"ER\rMJ 1,0,0,0,0\rER\rRS\rER\r", 0);
        assert_eq!(
            r.iter().map(|l| er_code(l)).collect::<Vec<_>>(),
            vec![0, 7, 0]
        );
        assert_eq!(c.target_joints(), START_POSE);
    }

    #[test]
    fn fault_garbage_reply() {
        let faults = ControllerFaults {
            garbage_reply_at_command: Some(1),
            ..Default::default()
        };
        let mut c = ctl(ControllerConfig {
            faults,
            ..Default::default()
        });
        let mut out = Vec::new();
        c.receive(b"RS\rER\rER\r", 0, 0, &mut out);
        let mut want = GARBAGE_REPLY.to_vec();
        want.extend_from_slice(b"0\r");
        assert_eq!(out, want);
        assert!(parse_er(&split_replies(GARBAGE_REPLY)[0]).is_err());
        assert_eq!(c.transcript()[1].outcome, Outcome::GarbageReplied);
    }

    mod props {
        use super::super::*;
        use crate::sim::kinematics::JointLimits;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn never_panics_and_joints_stay_in_range(
                chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 0..10),
                cmds in proptest::collection::vec("(MJ [-0-9.,]{1,30}|DJ [0-9],-?[0-9]{1,3}|SP [0-9]{1,2}|ER|WH|RS|GC|GO|NT|OG|HE 1|MO 1)\r", 0..20),
            ) {
                let mut c = match FakeController::new(ControllerConfig::default()) {
                    Ok(c) => c,
                    Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
                };
                let mut out = Vec::new();
                let mut t = 0u64;
                for (i, ch) in chunks.iter().enumerate() {
                    c.receive(ch, t, i as u32, &mut out);
                    t += 33_333;
                }
                for cmd in &cmds {
                    c.receive(cmd.as_bytes(), t, 0, &mut out);
                    t += 50_000;
                    c.advance(t, &mut out);
                    let j = c.joints_at(t);
                    prop_assert!(JointLimits::THESIS.contains(&j), "{:?}", j);
                }
            }
        }
    }

    #[test]
    fn without_an_origin_joint_moves_are_refused_until_nt() {
        let mut c = FakeController::new(ControllerConfig {
            origin_set_at_power_on: false,
            ..ControllerConfig::default()
        })
        .unwrap();
        assert_eq!(send(&mut c, b"MJ 1,0,0,0,0\rER\r", 0), vec![b"2".to_vec()]);
        assert_eq!(c.joints_at(0), START_POSE);
        assert_eq!(send(&mut c, b"RS\rNT\r", 10), Vec::<Vec<u8>>::new());
        assert_eq!(adv(&mut c, 100_000_000), Vec::<Vec<u8>>::new());
        assert_eq!(
            send(&mut c, b"MJ 1,0,0,0,0\rER\r", 100_000_001),
            Vec::<Vec<u8>>::new()
        );
        assert_eq!(adv(&mut c, 200_000_000), vec![b"0".to_vec()]);
        assert_eq!(c.joints_at(200_000_000), [1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn er_can_be_answered_while_the_arm_still_moves() {
        let mut c = FakeController::new(ControllerConfig {
            er_answers_at_once: true,
            ..ControllerConfig::default()
        })
        .unwrap();
        // 10° at SP 10 (63.3 °/s) takes 159 ms: ER is answered at once, WH waits.
        assert_eq!(
            send(&mut c, b"MJ 0,10,0,0,0\rER\rWH\r", 0),
            vec![b"0".to_vec()]
        );
        assert!(c.joints_at(50_000)[1] < 39.0, "still moving");
        assert_eq!(adv(&mut c, 100_000).len(), 0);
        assert_eq!(adv(&mut c, 200_000).len(), 1, "WH after the move");
    }

    /// `reply_delivery`: the reply leaves `latency_us` after it was produced, split after
    /// `split_after_bytes` with the rest `split_delay_us` later; the line keeps the order.
    #[test]
    fn replies_arrive_late_and_in_two_parts() {
        let mut c = ctl(ControllerConfig {
            reply_delivery: super::super::ReplyDelivery {
                latency_us: 3_000,
                split_after_bytes: 1,
                split_delay_us: 40_000,
            },
            ..ControllerConfig::default()
        });
        let raw = |c: &mut FakeController, t: u64| {
            let mut out = Vec::new();
            c.advance(t, &mut out);
            out
        };
        let mut out = Vec::new();
        // Before the clock started (t = 0): at once and whole.
        c.receive(b"ER\r", 0, 0, &mut out);
        assert_eq!(out, b"0\r");
        out.clear();
        c.receive(b"ER\r", 10, 0, &mut out);
        assert!(out.is_empty(), "nothing before the latency");
        assert_eq!(c.next_event_us(), Some(3_010));
        assert_eq!(raw(&mut c, 3_009), b"");
        assert_eq!(raw(&mut c, 3_010), b"0");
        assert_eq!(c.next_event_us(), Some(43_010));
        assert_eq!(raw(&mut c, 43_009), b"");
        assert_eq!(raw(&mut c, 43_010), b"\r");
        assert_eq!(c.next_event_us(), None);
        // Two replies in a row: the second never overtakes the first's rest (one line).
        c.receive(b"ER\rER\r", 50_000, 1, &mut out);
        assert_eq!(raw(&mut c, 53_000), b"0");
        assert_eq!(raw(&mut c, 93_000), b"\r0");
        assert_eq!(raw(&mut c, 133_000), b"\r");
    }
}
