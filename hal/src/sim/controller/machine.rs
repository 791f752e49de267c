//! The state machine of the fake controller (behaviour in the [module doc](super)).
//!
//! Owns: [`FakeController`], its state (joints and the motion in progress, latched error,
//! speed, stored positions, gripper, the command queue and the transcript) and its reaction to
//! every received line in simulated time.
//! Never: does I/O, reads a clock, sleeps, or panics on received bytes.

use super::{
    wh_line, ControllerConfig, ControllerConfigError, Outcome, TranscriptEntry, ER_CODE_COMMAND,
    ER_CODE_CONTACT, ER_CODE_RANGE, ER_CODE_RESOLUTION, GARBAGE_REPLY, MAX_LINE,
};
use crate::command::{fraction_digits, Command, ParseError};
use crate::reply::{LineAssembler, LineTooLong};
use crate::sim::contact::{ContactModel, ContactRecord};
use crate::sim::kinematics::Joints;
use std::collections::BTreeMap;
use std::format;
use std::string::String;
use std::vec::Vec;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Motion {
    from: Joints,
    /// The target the profile runs towards (the arm may stop short of it: `end_us`).
    to: Joints,
    /// When the command was executed (the controller took it on); the arm starts moving
    /// `motion_start_delay_us` later, at `start_us`.
    accepted_us: u64,
    start_us: u64,
    /// When the arm stands still again: the profile's end, or the contact's time.
    end_us: u64,
    /// When the speed profile would have ended (its time base).
    profile_end_us: u64,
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
    duplicate_fault_used: bool,
    error_fault_used: bool,
    rx_bytes: u64,
    /// The rig's solids (`scene.contacts`), `None` when off.
    contact_model: Option<ContactModel>,
    /// A contact the motion in progress will run into: it latches `ER_CODE_CONTACT` and is
    /// recorded when simulated time reaches it.
    pending_contact: Option<ContactRecord>,
    contacts: Vec<ContactRecord>,
    /// Transcript index of the command being executed.
    executing: u32,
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
            duplicate_fault_used: false,
            error_fault_used: false,
            origin_set: cfg.origin_set_at_power_on,
            rx_bytes: 0,
            contact_model: None,
            pending_contact: None,
            contacts: Vec::new(),
            executing: 0,
        })
    }

    /// Makes the rig's solids stop motions (`None`: no contacts, the default).
    pub fn set_contacts(&mut self, model: Option<ContactModel>) {
        self.contact_model = model;
    }

    /// The contacts so far, in order (each stopped a motion and latched `ER 1`).
    pub fn contacts(&self) -> &[ContactRecord] {
        &self.contacts
    }

    /// A pending contact whose time has come (`t_us`) latches its error and is recorded.
    fn settle_contact(&mut self, t_us: u64) {
        if let Some(c) = self.pending_contact {
            if c.t_us <= t_us {
                self.pending_contact = None;
                self.latch(ER_CODE_CONTACT);
                self.contacts.push(c);
            }
        }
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
                    // received, or when the motion it waited behind was taken on (a busy
                    // controller's move may start later: `motion_start_delay_us`), whichever
                    // is later.
                    self.queue.pop_front();
                    let accepted = self.motion.map_or(p.t_us, |m| m.accepted_us);
                    self.execute(p, p.t_us.max(accepted));
                    continue;
                }
                break;
            }
            self.queue.pop_front();
            let at = p.t_us.max(self.busy_until_us);
            self.settle_contact(at);
            self.execute(p, at);
        }
        self.settle_contact(t_us);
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
                    m.profile_end_us - m.start_us,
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

    /// A motion taken on at `at`: the arm starts `motion_start_delay_us` later (a busy
    /// controller) and moves for `duration_us`; the controller is busy until then.
    /// With contacts on, a motion that runs into a solid stops there (`contact`).
    fn start_motion(&mut self, to: Joints, at: u64, duration_us: u64) -> Outcome {
        let start_us = at.saturating_add(self.cfg.motion_start_delay_us);
        let profile_end_us = start_us.saturating_add(duration_us);
        let travel_deg = (0..5)
            .map(|i| (to[i] - self.joints[i]).abs())
            .fold(0.0, f64::max);
        let mut motion = Motion {
            from: self.joints,
            to,
            accepted_us: at,
            start_us,
            end_us: profile_end_us,
            profile_end_us,
            travel_deg,
            speed: self.speed,
        };
        let mut rest = to;
        let hit = self
            .contact_model
            .and_then(|m| m.first_contact(&self.joints, &to, self.gripper_closed));
        if let Some((s, contact)) = hit {
            rest = core::array::from_fn(|i| motion.from[i] + (to[i] - motion.from[i]) * s);
            motion.end_us = self.time_at_fraction(&motion, s);
            self.pending_contact = Some(ContactModel::record(
                contact,
                rest,
                motion.end_us,
                self.executing,
            ));
        }
        self.motion = Some(motion);
        self.joints = rest;
        self.busy_until_us = motion.end_us;
        Outcome::Moved {
            end_us: motion.end_us,
        }
    }

    /// The first time at which `m`'s profile has done the fraction `s` of its travel.
    fn time_at_fraction(&self, m: &Motion, s: f64) -> u64 {
        let total = m.profile_end_us - m.start_us;
        let frac = |e: u64| {
            self.cfg
                .speed_model
                .fraction(e, total, m.travel_deg, m.speed)
        };
        let (mut lo, mut hi) = (0u64, total);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if frac(mid) >= s {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        m.start_us.saturating_add(lo)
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
        self.executing = index;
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
                let ends = at
                    .saturating_add(self.cfg.motion_start_delay_us)
                    .saturating_add(duration);
                self.gripper_before = Some((self.gripper_closed, ends));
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
                let outcome = self.reply(index, line, at);
                let duplicate = self.cfg.faults.duplicate_reply_at_command;
                if !self.duplicate_fault_used && duplicate.is_some_and(|n| index >= n) {
                    self.duplicate_fault_used = true;
                    if let Outcome::Replied { reply } = &outcome {
                        let mut bytes = reply.clone().into_bytes();
                        bytes.extend_from_slice(self.cfg.reply_terminator.bytes());
                        self.send_reply(bytes, at);
                    }
                }
                outcome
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
#[path = "machine_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "contact_tests.rs"]
mod contact_tests;
