//! The arm session: an arm with a camera as the babbling protocol sees it ([`Arm`]), the
//! travel between poses, and the real one on a byte link ([`LinkArm`]).
//!
//! Owns: what one measurement saw ([`Observation`]), the split of a travel into steps no
//! larger than the step bound and its route clear of the floor ([`travel_to`]: straight, or
//! up through the start pose, or not at all), and [`LinkArm`]: every move through the core's
//! guards (step bound, joint limits minus margin, floor, re-parse), then the runner's request
//! (`Seams::request`: `ER`, its reply awaited frame by frame under the runner's deadline,
//! then the settle frames); image positions measured by the core's perception.
//! Never: sends a motion the guards did not release or changed, or anything after a
//! controller error; knows nothing of the plan or of the data file.

use super::config::MotionConfig;
use super::CollectError;
use servo::control::floor::FloorGuard;
use servo::control::{ControlSettings, GuardReport, Guards};
use servo::perception::{Blob, Features, Marker, Perception, PerceptionSettings};
use servo::runner::Seams;
use servo_hal::command::Command;
use servo_hal::link::{ByteLink, FrameSource};

/// What one measurement saw of the three markers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    pub effector: Option<Blob>,
    pub object: Option<Blob>,
    pub fixed: Option<Blob>,
}

impl From<&Features> for Observation {
    fn from(f: &Features) -> Observation {
        Observation {
            effector: f.get(Marker::Effector).copied(),
            object: f.get(Marker::Object).copied(),
            fixed: f.get(Marker::Fixed).copied(),
        }
    }
}

/// An arm with a camera as the protocol sees it.
pub trait Arm {
    /// Moves joints by `centideg` (W,S,E,P,R) and returns when the move is finished.
    fn move_by(&mut self, centideg: [i32; 5]) -> Result<(), CollectError>;
    /// Closes (true) or opens the gripper and waits until it is done.
    fn grip(&mut self, closed: bool) -> Result<(), CollectError>;
    /// Measures the markers on a fresh frame.
    fn observe(&mut self) -> Result<Observation, CollectError>;
    /// Measures the markers while the gripper holds the object (the joint-1 data).
    fn observe_held(&mut self) -> Result<Observation, CollectError> {
        self.observe()
    }
    /// Dead-reckoned joints (centidegrees).
    fn joints_centideg(&self) -> [i32; 5];
    /// Largest |increment| of one move, centidegrees (a multiple of the resolution).
    fn step_bound_centideg(&self) -> i32;
    /// The MJ resolution, centidegrees: 100, 10 or 1 (`mj_decimals` 0, 1, 2).
    fn resolution_centideg(&self) -> i32;
    /// True when the move `inc` from `from` (centidegrees) keeps the gripper above the floor
    /// plus margin (the guards' own floor check, asked before anything is sent).
    fn clears_floor(&self, from: [i32; 5], inc: [i32; 5]) -> bool;
    /// The start pose (centidegrees): the way up when a straight travel would cross the floor.
    fn home_centideg(&self) -> [i32; 5];
}

pub(super) fn to_centideg(v: f64) -> i32 {
    (v * 100.0).round() as i32
}

/// `cd` rounded half away from zero to a multiple of `res` centidegrees.
pub(super) fn on_grid(cd: i32, res: i32) -> i32 {
    let res = res.max(1);
    ((f64::from(cd) / f64::from(res)).round() as i32) * res
}

/// The steps of a straight travel from `start` to W,S,E,P = `target` (R unchanged), in
/// steps no larger than the step bound, on the arm's MJ resolution: the travel is rounded to
/// it (the arm ends at the reachable point nearest the target), and every intermediate target
/// is rounded to it from the start, so the arm ends exactly there. Counted in units of the
/// resolution, each step is at most the bound (rounded down to the resolution).
fn straight_steps(arm: &impl Arm, start: [i32; 5], target: [f64; 4]) -> Vec<[i32; 5]> {
    let res = arm.resolution_centideg().max(1);
    let travel_u: Vec<i32> = (0..4)
        .map(|j| on_grid(to_centideg(target[j]) - start[j], res) / res)
        .collect();
    let span_u = travel_u.iter().map(|t| t.abs()).max().unwrap_or(0);
    let bound_u = (arm.step_bound_centideg() / res).max(1);
    let steps = (span_u + bound_u - 1) / bound_u;
    let mut now = start;
    let mut out = Vec::new();
    for k in 1..=steps {
        let mut inc = [0i32; 5];
        for j in 0..4 {
            let at_k_u =
                ((i64::from(travel_u[j]) * i64::from(k)) as f64 / f64::from(steps)).round() as i32;
            inc[j] = start[j] + at_k_u * res - now[j];
            now[j] += inc[j];
        }
        out.push(inc);
    }
    out
}

/// True when every step of `steps` from `start` clears the floor.
fn clear_way(arm: &impl Arm, start: [i32; 5], steps: &[[i32; 5]]) -> bool {
    let mut at = start;
    steps.iter().all(|inc| {
        let ok = arm.clears_floor(at, *inc);
        for (a, i) in at.iter_mut().zip(inc) {
            *a += i;
        }
        ok
    })
}

/// The steps of a travel to W,S,E,P = `target` that keep the gripper above the floor: the
/// straight way when it clears, else up to the start pose and from there; `None` when
/// neither clears (the target itself may be below the floor).
pub fn route_to(arm: &impl Arm, target: [f64; 4]) -> Option<Vec<[i32; 5]>> {
    let start = arm.joints_centideg();
    let direct = straight_steps(arm, start, target);
    if clear_way(arm, start, &direct) {
        return Some(direct);
    }
    let home = arm.home_centideg();
    let home_deg = [0, 1, 2, 3].map(|j| f64::from(home[j]) / 100.0);
    let mut up = straight_steps(arm, start, home_deg);
    let mut at_home = start;
    for inc in &up {
        for (a, i) in at_home.iter_mut().zip(inc) {
            *a += i;
        }
    }
    let down = straight_steps(arm, at_home, target);
    if clear_way(arm, start, &up) && clear_way(arm, at_home, &down) {
        up.extend(down);
        return Some(up);
    }
    None
}

/// Moves to W,S,E,P = `target` (R unchanged) along [`route_to`]'s way. `Ok(false)`: no way
/// clears the floor, nothing was sent.
pub fn travel_to(arm: &mut impl Arm, target: [f64; 4]) -> Result<bool, CollectError> {
    let Some(steps) = route_to(arm, target) else {
        return Ok(false);
    };
    for inc in steps {
        arm.move_by(inc)?;
    }
    Ok(true)
}

/// The real path: an arm controller on a byte link, a camera, the core's perception and
/// guards.
pub struct LinkArm<L: ByteLink, F: FrameSource> {
    /// Camera + link + the run's one reply intake; every request goes through
    /// [`Seams::request`] (the runner's deadline and settle rules).
    seams: Seams<F, L>,
    perception: Box<Perception>,
    guards: Guards,
    floor: FloorGuard,
    settings: ControlSettings,
    step_bound_cd: i32,
    frame_timeout_us: u32,
}

impl<L: ByteLink, F: FrameSource> LinkArm<L, F> {
    pub fn new(
        link: L,
        frames: F,
        perception: &PerceptionSettings,
        control: &ControlSettings,
        motion: &MotionConfig,
    ) -> Result<Self, CollectError> {
        let perception =
            servo_hal::boxed::new_in_place(|slot| Perception::init_in_place(slot, perception))
                .map_err(|e| CollectError::Config(format!("perception: {e}")))?;
        let mut arm = LinkArm {
            seams: Seams::new(frames, link),
            perception,
            guards: Guards::new(control),
            floor: FloorGuard::new(&control.floor),
            settings: *control,
            step_bound_cd: control.step_bound_centideg()[0],
            frame_timeout_us: motion.frame_timeout_ms.saturating_mul(1000),
        };
        if let Some(sp) = control.speed {
            arm.command_and_wait(&Command::Speed(sp))?;
        }
        Ok(arm)
    }

    /// Writes `line` then `ER` and waits, frame by frame, for the reply and the settle frames
    /// (the runner's request: its intake, deadline and settle rules).
    fn send_and_wait(
        &mut self,
        line: &[u8],
        max_centideg: u32,
        what: &str,
    ) -> Result<(), CollectError> {
        let span_us = self.settings.reply_timeout.span_us(max_centideg);
        self.seams
            .request(
                line,
                span_us,
                self.settings.settle_frames,
                self.settings.shortest_motion_us(max_centideg),
                self.frame_timeout_us,
            )
            .map_err(|reason| {
                let why = self
                    .seams
                    .failure()
                    .map_or_else(|| reason.as_str().to_string(), |f| f.to_string());
                CollectError::run(format!("after {what}: {why}: stopped (send RS to reset)"))
            })
    }

    fn command_and_wait(&mut self, cmd: &Command) -> Result<(), CollectError> {
        let line = match cmd {
            // Gripper motions are not joint moves: the guards encode only non-motion
            // commands, so these are encoded and re-parsed here.
            Command::GripClose | Command::GripOpen => {
                let l = cmd
                    .encode()
                    .map_err(|e| CollectError::run(format!("{cmd:?}: {e}")))?;
                let body = l.strip_suffix(b"\r").unwrap_or(&l);
                if Command::parse(body).ok() != Some(*cmd) {
                    return Err(CollectError::run(format!("{cmd:?} does not re-parse")));
                }
                l
            }
            _ => self
                .guards
                .checked_line(cmd)
                .map_err(|e| CollectError::run(format!("guards refused {cmd:?}: {e:?}")))?,
        };
        self.send_and_wait(&line, 0, &format!("{cmd:?}"))
    }
}

impl<L: ByteLink, F: FrameSource> Arm for LinkArm<L, F> {
    fn move_by(&mut self, centideg: [i32; 5]) -> Result<(), CollectError> {
        if centideg.iter().all(|&c| c == 0) {
            return Ok(());
        }
        let request = centideg.map(|c| (f64::from(c) / 100.0) as f32);
        let mut report = GuardReport::default();
        let released = self.guards.guard_move(&request, &mut report).map_err(|e| {
            CollectError::run(format!("guards refused the move {request:?}: {e:?}"))
        })?;
        let Some(released) = released else {
            return Err(CollectError::run(format!(
                "guards clamped the move {request:?} to nothing ({report:?})"
            )));
        };
        if released.sent_centideg != centideg || !report.is_empty() {
            return Err(CollectError::run(format!(
                "guards changed the move {request:?} to {:?} ({report:?}): stopped, the plan \
                 leaves the configured bound or limits",
                released.sent_deg()
            )));
        }
        let text = String::from_utf8_lossy(&released.line)
            .trim_end()
            .to_string();
        self.send_and_wait(&released.line, released.max_centideg, &text)
    }

    fn grip(&mut self, closed: bool) -> Result<(), CollectError> {
        let cmd = if closed {
            Command::GripClose
        } else {
            Command::GripOpen
        };
        self.command_and_wait(&cmd)
    }

    fn observe(&mut self) -> Result<Observation, CollectError> {
        // A bad frame (skipped and counted by the seams) is followed by the next one.
        let frame = loop {
            match self.seams.next_frame(self.frame_timeout_us) {
                Ok(Some(f)) => break f,
                Ok(None) => continue,
                Err(reason) => {
                    let why = self
                        .seams
                        .failure()
                        .map_or_else(|| reason.as_str().to_string(), |f| f.to_string());
                    return Err(CollectError::run(why));
                }
            }
        };
        let features = self
            .perception
            .process(&frame)
            .map_err(|e| CollectError::run(format!("perception refused a frame: {e}")))?;
        Ok(Observation::from(&features))
    }

    fn joints_centideg(&self) -> [i32; 5] {
        self.guards.theta_centideg()
    }

    fn step_bound_centideg(&self) -> i32 {
        self.step_bound_cd
    }

    fn resolution_centideg(&self) -> i32 {
        self.settings.mj_resolution_centideg()
    }

    fn clears_floor(&self, from: [i32; 5], inc: [i32; 5]) -> bool {
        self.floor.clears(&from, &inc)
    }

    fn home_centideg(&self) -> [i32; 5] {
        self.settings
            .start_pose_deg
            .map(|d| (f64::from(d) * 100.0).round() as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collect::test_arm::GeometryArm;

    #[test]
    fn travel_reaches_the_target_exactly_in_bounded_steps() {
        let mut arm = GeometryArm::new();
        assert!(travel_to(&mut arm, [-12.34, 65.0, 95.5, 7.77]).unwrap());
        assert_eq!(arm.joints_cd, [-1234, 6500, 9550, 777, 0]);
        assert_eq!(arm.moves, 4); // 35° of shoulder in steps of at most 10°
    }

    #[test]
    fn travel_stays_on_the_resolution() {
        for (res, want) in [
            (10, [-1230, 6500, 9550, 780, 0]),
            (100, [-1200, 6500, 9600, 800, 0]),
        ] {
            let mut arm = GeometryArm::new();
            arm.resolution_cd = res;
            assert!(travel_to(&mut arm, [-12.34, 65.0, 95.5, 7.77]).unwrap());
            assert_eq!(arm.joints_cd, want, "resolution {res} cd");
        }
    }

    /// The default collect grid's lowest pose (S 96°, E 96°: the tool point below the
    /// table, issue 23) is never travelled to; a travel that would dip on the straight way
    /// goes up through the start pose; every step sent clears the floor.
    #[test]
    fn travel_never_crosses_the_floor() {
        let mut arm = GeometryArm::new();
        let low = [0.0, 96.0, 96.0, 0.0];
        assert!(route_to(&arm, low).is_none(), "below the floor");
        assert!(!travel_to(&mut arm, low).unwrap());
        assert_eq!(arm.moves, 0, "nothing sent");
        // Two poses clear of the floor (gripper 118 and 124 mm below the base, the floor at
        // 146) whose straight way dips to 169 mm below: the travel goes up through the start.
        let a = [0.0, 90.0, 80.0, -20.0];
        let b = [0.0, 100.0, 90.0, 40.0];
        assert!(travel_to(&mut arm, a).unwrap());
        let before = arm.moves;
        let start = arm.joints_cd;
        assert!(!clear_way(&arm, start, &straight_steps(&arm, start, b)));
        assert!(travel_to(&mut arm, b).unwrap());
        assert_eq!(arm.joints_cd, [0, 10000, 9000, 4000, 0]);
        assert!(
            arm.moves - before > 6,
            "the way round through the start pose"
        );
        assert!(arm.all_moves_cleared, "every move sent cleared the floor");
    }
}
