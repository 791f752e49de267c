//! The transcript checker for the safety invariants 1–5 of DESIGN.md §4.
//!
//! Owns: [`InvariantChecker`], a streaming checker fed with what was written to the serial
//! link ([`InvariantChecker::sent`]), when ER replies arrived ([`InvariantChecker::reply`]) and
//! when the controller entered Fault ([`InvariantChecker::fault`]); and [`check_transcript`]
//! over a slice of [`TranscriptEvent`]s. Used by the property tests and by the HIL suite.
//! Never: shares arithmetic with the guards it checks (it re-derives the dead reckoning from
//! the wire text on its own), allocates, or panics on any byte stream.
//!
//! What is checked, per command line (terminated by CR, LF or CR LF):
//! 1. every MJ/DJ field: |value| ≤ `step_bound_deg` of its joint (tolerance 1e-6°);
//! 2. the dead-reckoned joints (start pose + sum of MJ/DJ increments, in the wire's exact
//!    centidegrees) stay in `[min + margin, max − margin]`; MO/NT/OG (absolute moves that dead
//!    reckoning cannot follow) are violations; MJ must carry `mj_fields` fields, a 6th = 0;
//! 3. every line parses with `Command::parse` (so numbers are finite and well formed);
//! 4. (strict form) after a motion command the next line is ER, and after any ER nothing is
//!    sent until an ER reply has arrived: one request outstanding, ever;
//! 5. (strict form) after Fault nothing at all is sent;
//! 11. after every MJ/DJ the gripper's lowest point at the dead-reckoned pose is at or above
//!     `floor_mm + floor_margin_mm`. Computed here from the closed form of the DIGEST's annex
//!     C (tool point and approach axis) and the box's extent along z derived by hand, not with
//!     `arm_geometry`'s matrix product that the guard uses ([`lowest_point_mm`]).

use servo_hal::command::{Command, ParseError};

use servo_hal::arm_geometry::GripperGeometry;

use super::settings::{ControlSettings, SettingsError};

/// Longest command line the checker assembles (the wire's lines are ≤ 52 bytes).
pub const MAX_LINE: usize = 64;

/// What went wrong, and on which line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViolationKind {
    /// The line is not a command (invariant 3).
    Unparsable(ParseError),
    /// A line longer than [`MAX_LINE`] bytes.
    LineTooLong,
    /// Bytes after the last terminator at [`InvariantChecker::finish`].
    UnterminatedLine,
    /// |field| above the step bound of joint `joint` (0-based) (invariant 1).
    StepBound { joint: u8, value: f32 },
    /// The dead-reckoned joint `joint` (0-based) left the limits minus margin (invariant 2).
    JointLimit { joint: u8, theta_deg: f32 },
    /// A non-finite number got through parsing (invariant 3).
    NonFinite,
    /// MJ with a field count other than the configured one.
    WrongFieldCount { found: u8 },
    /// MJ written with more fraction digits than `mj_decimals` (finer than the controller's
    /// resolution: a real controller may refuse or silently round it).
    FinerThanResolution { digits: u8 },
    /// MJ's 6th field is not 0 (there is no 6th joint to dead-reckon).
    SixthFieldNotZero,
    /// MO/NT/OG (or DJ 6): a motion the dead reckoning cannot follow.
    UntrackedMotion,
    /// After a motion command the next line was not ER (invariant 4).
    NotErAfterMotion,
    /// A command while an ER reply was outstanding (invariant 4).
    CommandWhileAwaitingReply,
    /// A command after Fault (invariant 5).
    CommandAfterFault,
    /// The move's end pose puts the gripper's lowest point at `lowest_mm`, below the floor
    /// plus margin (invariant 11).
    BelowFloor { lowest_mm: f32 },
}

/// A violation at command line `line` (0-based, counted over the whole transcript).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Violation {
    pub line: u32,
    pub kind: ViolationKind,
}

impl core::fmt::Display for Violation {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "command line {}: {:?}", self.line, self.kind)
    }
}

/// One event of a transcript, in the order it happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TranscriptEvent<'a> {
    /// Bytes written to the serial link (any chunking).
    Sent(&'a [u8]),
    /// An ER reply was read (any code).
    Reply,
    /// The controller entered Fault.
    Fault,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    /// Anything may be sent.
    Free,
    /// A motion was sent: the next line must be ER.
    ErOfMotion,
    /// ER was sent: nothing until a reply.
    Reply,
}

/// Streaming checker of invariants 1–5.
#[derive(Clone, Debug)]
pub struct InvariantChecker {
    step_bound_deg: [f64; 5],
    window_deg: [(f64, f64); 5],
    mj_fields: u8,
    mj_decimals: u8,
    lowest_allowed_mm: f64,
    gripper: GripperGeometry,
    theta_cd: [i64; 5],
    expect: Expect,
    faulted: bool,
    buf: [u8; MAX_LINE],
    len: usize,
    too_long: bool,
    after_cr: bool,
    lines: u32,
    motions: u32,
}

/// Tolerance of the bound/limit comparisons, degrees (the wire's resolution is 0.01°).
const EPS_DEG: f64 = 1e-6;

impl InvariantChecker {
    /// A checker for the given settings (validated here).
    pub fn new(settings: &ControlSettings) -> Result<Self, SettingsError> {
        settings.validate()?;
        let m = f64::from(settings.joint_margin_deg);
        let mut window_deg = [(0.0, 0.0); 5];
        for (w, &(lo, hi)) in window_deg.iter_mut().zip(settings.joint_limits_deg.iter()) {
            *w = (f64::from(lo) + m, f64::from(hi) - m);
        }
        Ok(Self {
            step_bound_deg: settings.step_bound_deg.map(f64::from),
            window_deg,
            mj_fields: settings.mj_fields,
            mj_decimals: settings.mj_decimals,
            lowest_allowed_mm: settings.floor.lowest_allowed_mm(),
            gripper: settings.floor.gripper,
            theta_cd: settings
                .start_pose_deg
                .map(|p| libm::round(f64::from(p) * 100.0) as i64),
            expect: Expect::Free,
            faulted: false,
            buf: [0; MAX_LINE],
            len: 0,
            too_long: false,
            after_cr: false,
            lines: 0,
            motions: 0,
        })
    }

    /// Dead-reckoned joints from the transcript so far (degrees).
    pub fn theta_deg(&self) -> [f64; 5] {
        self.theta_cd.map(|c| c as f64 / 100.0)
    }
    /// Complete command lines seen.
    pub fn lines(&self) -> u32 {
        self.lines
    }
    /// Motion commands seen.
    pub fn motions(&self) -> u32 {
        self.motions
    }
    /// True while an ER (or the ER of a motion) is outstanding.
    pub fn awaiting_reply(&self) -> bool {
        self.expect != Expect::Free
    }

    /// Bytes written to the link. Returns the first violation in them.
    pub fn sent(&mut self, bytes: &[u8]) -> Result<(), Violation> {
        for &b in bytes {
            let after_cr = core::mem::replace(&mut self.after_cr, b == b'\r');
            match b {
                b'\n' if after_cr => {}
                b'\r' | b'\n' => self.end_line()?,
                _ => {
                    if self.len < MAX_LINE {
                        self.buf[self.len] = b;
                        self.len += 1;
                    } else {
                        self.too_long = true;
                    }
                }
            }
        }
        Ok(())
    }

    /// An ER reply arrived (ends the wait; a reply nobody waits for changes nothing).
    pub fn reply(&mut self) {
        if self.expect == Expect::Reply {
            self.expect = Expect::Free;
        }
    }

    /// The controller entered Fault: nothing may be sent from now on.
    pub fn fault(&mut self) {
        self.faulted = true;
    }

    /// End of transcript: no half line may remain.
    pub fn finish(&self) -> Result<(), Violation> {
        if self.len > 0 || self.too_long {
            return Err(self.violation(ViolationKind::UnterminatedLine));
        }
        Ok(())
    }

    fn violation(&self, kind: ViolationKind) -> Violation {
        Violation {
            line: self.lines,
            kind,
        }
    }

    fn end_line(&mut self) -> Result<(), Violation> {
        let len = core::mem::replace(&mut self.len, 0);
        let too_long = core::mem::replace(&mut self.too_long, false);
        let result = if too_long {
            Err(ViolationKind::LineTooLong)
        } else {
            let mut line = [0u8; MAX_LINE];
            line[..len].copy_from_slice(&self.buf[..len]);
            self.check_line(&line[..len])
        };
        let out = result.map_err(|kind| self.violation(kind));
        self.lines = self.lines.saturating_add(1);
        out
    }

    fn check_line(&mut self, line: &[u8]) -> Result<(), ViolationKind> {
        if self.faulted {
            return Err(ViolationKind::CommandAfterFault);
        }
        if self.expect == Expect::Reply {
            return Err(ViolationKind::CommandWhileAwaitingReply);
        }
        let cmd = Command::parse(line).map_err(ViolationKind::Unparsable)?;
        if self.expect == Expect::ErOfMotion && cmd != Command::ErrorRead {
            return Err(ViolationKind::NotErAfterMotion);
        }
        match cmd {
            Command::ErrorRead => self.expect = Expect::Reply,
            Command::MoveJoints { deltas, fields } => {
                if fields != self.mj_fields {
                    return Err(ViolationKind::WrongFieldCount { found: fields });
                }
                let digits = servo_hal::command::fraction_digits(line);
                if digits > self.mj_decimals {
                    return Err(ViolationKind::FinerThanResolution { digits });
                }
                if deltas.iter().any(|v| !v.is_finite()) {
                    return Err(ViolationKind::NonFinite);
                }
                if fields == 6 && deltas[5] != 0.0 {
                    return Err(ViolationKind::SixthFieldNotZero);
                }
                let mut inc = [0.0f32; 5];
                inc.copy_from_slice(&deltas[..5]);
                self.track(&inc)?;
            }
            Command::TurnJoint { joint, degrees } => {
                if !degrees.is_finite() {
                    return Err(ViolationKind::NonFinite);
                }
                let j = usize::from(joint);
                if !(1..=5).contains(&j) {
                    return Err(ViolationKind::UntrackedMotion);
                }
                let mut inc = [0.0f32; 5];
                inc[j - 1] = degrees;
                self.track(&inc)?;
            }
            Command::MovePosition(_) | Command::Nest | Command::Origin => {
                return Err(ViolationKind::UntrackedMotion)
            }
            _ => {}
        }
        if cmd.is_motion() {
            self.motions = self.motions.saturating_add(1);
            self.expect = Expect::ErOfMotion;
        }
        Ok(())
    }

    fn track(&mut self, inc_deg: &[f32; 5]) -> Result<(), ViolationKind> {
        for (j, &v) in inc_deg.iter().enumerate() {
            if f64::from(v).abs() > self.step_bound_deg[j] + EPS_DEG {
                return Err(ViolationKind::StepBound {
                    joint: j as u8,
                    value: v,
                });
            }
            // The wire carries at most two fraction digits: this recovers its exact value.
            self.theta_cd[j] += libm::round(f64::from(v) * 100.0) as i64;
            let theta = self.theta_cd[j] as f64 / 100.0;
            let (lo, hi) = self.window_deg[j];
            if theta < lo - EPS_DEG || theta > hi + EPS_DEG {
                return Err(ViolationKind::JointLimit {
                    joint: j as u8,
                    theta_deg: theta as f32,
                });
            }
        }
        let lowest = lowest_point_mm(&self.gripper, &self.theta_deg());
        if lowest.is_nan() || lowest < self.lowest_allowed_mm - EPS_MM {
            return Err(ViolationKind::BelowFloor {
                lowest_mm: lowest as f32,
            });
        }
        Ok(())
    }
}

/// Tolerance of the floor comparison, mm (the guard's own arithmetic differs in rounding).
const EPS_MM: f64 = 1e-6;

/// The lowest point (mm, base frame z) of the gripper box and the forearm's end at controller
/// angles `j` (degrees), by the closed form: with s234 = sin(θ2+θ3+θ4), c234 = cos(…), the
/// tool point's height is `d1 − a2·S2 − a3·S23 − d5·c234` (annex C), the approach axis's z
/// component is `−c234` and the tool frame's x and y axes have z components `|s234|·cos R`
/// and `−|s234|·sin R` (frame 4's y axis is horizontal: joints 2–4 turn about parallel
/// axes). So the box's lowest corner is `min(−L·a_z, tip·a_z) − |s234|·(t·|cos R| +
/// w·|sin R|)` from the tool point's height, and the wrist centre `d5·c234` above it.
pub fn lowest_point_mm(g: &GripperGeometry, j: &[f64; 5]) -> f64 {
    let t2 = (j[1] - 90.0).to_radians();
    let t3 = (j[2] - 4.1).to_radians();
    let t4 = (j[3] - 85.9).to_radians();
    let r = j[4].to_radians();
    let (a2, a3, d1, d5) = (250.0, 280.0, 350.0, 208.0);
    let s234 = libm::sin(t2 + t3 + t4);
    let c234 = libm::cos(t2 + t3 + t4);
    let tool_z = d1 - a2 * libm::sin(t2) - a3 * libm::sin(t2 + t3) - d5 * c234;
    let a_z = -c234;
    let along = (-g.length_mm * a_z).min(g.tip_beyond_tool_mm * a_z);
    let across = libm::fabs(s234)
        * (g.half_thickness_mm * libm::fabs(libm::cos(r))
            + g.half_width_mm * libm::fabs(libm::sin(r)));
    let box_low = tool_z + along - across;
    let wrist_low = tool_z + d5 * c234 - g.wrist_radius_mm;
    if j.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    box_low.min(wrist_low)
}

/// What a clean transcript contained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TranscriptSummary {
    pub lines: u32,
    pub motions: u32,
    /// Dead-reckoned joints at the end (degrees).
    pub theta_deg: [f64; 5],
}

/// Check a whole transcript; the first violation is returned.
pub fn check_transcript(
    settings: &ControlSettings,
    events: &[TranscriptEvent<'_>],
) -> Result<TranscriptSummary, CheckError> {
    let mut c = InvariantChecker::new(settings).map_err(CheckError::Settings)?;
    for ev in events {
        match *ev {
            TranscriptEvent::Sent(b) => c.sent(b).map_err(CheckError::Violation)?,
            TranscriptEvent::Reply => c.reply(),
            TranscriptEvent::Fault => c.fault(),
        }
    }
    c.finish().map_err(CheckError::Violation)?;
    Ok(TranscriptSummary {
        lines: c.lines(),
        motions: c.motions(),
        theta_deg: c.theta_deg(),
    })
}

/// Why [`check_transcript`] failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CheckError {
    Settings(SettingsError),
    Violation(Violation),
}

#[cfg(test)]
mod tests {
    use super::*;
    use TranscriptEvent::{Fault, Reply, Sent};

    /// The program defaults with a 5° step bound (the lines below are chosen around it), at
    /// the finest MJ resolution (0.01°).
    fn settings() -> ControlSettings {
        ControlSettings {
            step_bound_deg: [5.0; 5],
            mj_decimals: 2,
            ..ControlSettings::default()
        }
    }

    fn check(events: &[TranscriptEvent<'_>]) -> Result<TranscriptSummary, CheckError> {
        check_transcript(&settings(), events)
    }

    fn kind(r: Result<TranscriptSummary, CheckError>) -> ViolationKind {
        match r {
            Err(CheckError::Violation(v)) => v.kind,
            other => panic!("expected a violation, got {other:?}"),
        }
    }

    #[test]
    fn a_clean_handshake_passes_and_dead_reckons() {
        let s = check(&[
            Sent(b"SP 4\rER\r"),
            Reply,
            Sent(b"MJ 5,0,0,0,0\rER\r"),
            Reply,
            Sent(b"MJ 0,-1.25,"),
            Sent(b"2.5,0.01,0\rER\r"),
            Reply,
        ])
        .unwrap();
        assert_eq!(s.lines, 6);
        assert_eq!(s.motions, 2);
        assert_eq!(s.theta_deg, [5.0, 28.75, 92.5, 0.01, 0.0]);
    }

    #[test]
    fn each_invariant_is_caught() {
        assert_eq!(
            kind(check(&[Sent(b"MJ 0,5.01,0,0,0\r")])),
            ViolationKind::StepBound {
                joint: 1,
                value: 5.01
            }
        );
        // Elbow window is [5, 130]: 90 + 8 × 5 = 130 is fine, one more 0.01 is not.
        let mut ev: [TranscriptEvent<'_>; 17] = [Reply; 17];
        for i in 0..8 {
            ev[2 * i] = Sent(b"MJ 0,0,5,0,0\rER\r");
        }
        ev[16] = Sent(b"MJ 0,0,0.01,0,0\r");
        assert!(matches!(
            kind(check(&ev)),
            ViolationKind::JointLimit { joint: 2, .. }
        ));
        assert!(check(&ev[..16]).is_ok());
        assert!(matches!(
            kind(check(&[Sent(b"MJ 0,nan,0,0,0\r")])),
            ViolationKind::Unparsable(_)
        ));
        assert_eq!(
            kind(check(&[Sent(b"MJ 1,0,0,0,0\rMJ 1,0,0,0,0\r")])),
            ViolationKind::NotErAfterMotion
        );
        assert_eq!(
            kind(check(&[Sent(b"MJ 1,0,0,0,0\rER\rER\r")])),
            ViolationKind::CommandWhileAwaitingReply
        );
        assert_eq!(
            kind(check(&[Sent(b"ER\r"), Reply, Fault, Sent(b"ER\r")])),
            ViolationKind::CommandAfterFault
        );
        assert_eq!(
            kind(check(&[Sent(b"MJ 1,0,0,0,0,0\r")])),
            ViolationKind::WrongFieldCount { found: 6 }
        );
        assert_eq!(
            kind(check(&[Sent(b"NT\r")])),
            ViolationKind::UntrackedMotion
        );
        // Finer than the configured MJ resolution (as written: `0.50` has two digits).
        let at_one = ControlSettings {
            mj_decimals: 1,
            ..settings()
        };
        assert_eq!(
            kind(check_transcript(&at_one, &[Sent(b"MJ 0,0.50,0,0,0\r")])),
            ViolationKind::FinerThanResolution { digits: 2 }
        );
        assert!(check_transcript(&at_one, &[Sent(b"MJ 0,0.5,0,0,0\rER\r"), Reply]).is_ok());
        assert_eq!(
            kind(check(&[Sent(b"MJ 1,0")])),
            ViolationKind::UnterminatedLine
        );
        assert_eq!(
            kind(check(&[Sent(&[b'W'; 70]), Sent(b"\r")])),
            ViolationKind::LineTooLong
        );
    }

    #[test]
    fn the_closed_form_lowest_point_agrees_with_the_matrix_product() {
        let g = GripperGeometry::DEFAULT;
        for j in [
            [0.0, 30.0, 90.0, 0.0, 0.0],
            [0.0, 30.0, 90.0, 60.0, 0.0],
            [12.0, 55.0, 70.0, -20.0, 33.0],
            [-40.0, 87.7, 89.0, 1.9, -120.0],
            [5.0, -10.0, 120.0, 100.0, 90.0],
        ] {
            let a = lowest_point_mm(&g, &j);
            let b = g.lowest_z(&j);
            assert!((a - b).abs() < 1e-6, "{j:?}: closed form {a}, matrix {b}");
        }
        assert!(lowest_point_mm(&g, &[f64::NAN, 0.0, 0.0, 0.0, 0.0]).is_nan());
    }

    #[test]
    fn a_move_below_the_floor_is_caught() {
        // Pointing straight down (P = 60) with the floor 3 mm below the gripper's lowest
        // point: a shoulder step forward sinks the tool by more.
        let g = GripperGeometry::DEFAULT;
        let down = [0.0, 30.0, 90.0, 60.0, 0.0];
        let s = ControlSettings {
            start_pose_deg: [0.0, 30.0, 90.0, 60.0, 0.0],
            floor: crate::control::FloorSettings {
                floor_mm: (g.lowest_z(&down) - 3.0) as f32,
                floor_margin_mm: 0.0,
                gripper: g,
            },
            ..settings()
        };
        assert!(check_transcript(
            &s,
            &[
                Sent(
                    b"MJ 0,-5,0,0,0
ER
"
                ),
                Reply
            ]
        )
        .is_ok());
        assert!(matches!(
            kind(check_transcript(
                &s,
                &[
                    Sent(
                        b"MJ 0,5,0,0,0
ER
"
                    ),
                    Reply
                ]
            )),
            ViolationKind::BelowFloor { .. }
        ));
        assert!(matches!(
            kind(check_transcript(
                &s,
                &[
                    Sent(
                        b"DJ 2,5
ER
"
                    ),
                    Reply
                ]
            )),
            ViolationKind::BelowFloor { .. }
        ));
    }

    #[test]
    fn violation_names_the_line() {
        match check(&[Sent(b"SP 4\rER\r"), Reply, Sent(b"MJ 9,0,0,0,0\r")]) {
            Err(CheckError::Violation(v)) => assert_eq!(v.line, 2),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn lf_and_crlf_terminated_transcript_files_are_read() {
        let s = check(&[
            Sent(b"MJ 1,0,0,0,0\nER\n"),
            Reply,
            Sent(b"MJ 1,0,0,0,0\r\nER\r\n"),
            Reply,
        ])
        .unwrap();
        assert_eq!(s.lines, 4);
        assert_eq!(s.theta_deg[0], 2.0);
    }

    #[test]
    fn six_field_settings_need_six_fields_with_a_zero_sixth() {
        let s = ControlSettings {
            mj_fields: 6,
            ..ControlSettings::default()
        };
        assert!(check_transcript(&s, &[Sent(b"MJ 1,0,0,0,0,0\r")]).is_ok());
        assert_eq!(
            kind(check_transcript(&s, &[Sent(b"MJ 1,0,0,0,0,1\r")])),
            ViolationKind::SixthFieldNotZero
        );
    }
}
