//! The safety guards between the controller's wishes and the wire (DESIGN.md §4, 1–3).
//!
//! Owns: the dead-reckoned joint vector (start pose + the sum of released increments, kept in
//! whole centidegrees, the wire's finest resolution, so that it is exact), the MJ resolution
//! (`mj_decimals`: 1°, 0.1° or 0.01°, i.e. 100, 10 or 1 cd), the per-step bound, the joint
//! limits minus margin, the refusal of non-finite values, and the encode → re-parse →
//! re-check of every line before release.
//! Never: releases a line that it has not re-parsed and checked, updates the dead reckoning
//! with anything but the re-parsed values (what the arm will actually do), or panics.
//!
//! Pipeline of [`Guards::guard_move`], per joint j:
//! 1. any non-finite increment → refused (nothing sent);
//! 2. clamp to ±`step_bound_deg[j]` (reported: `STEP_BOUND`);
//! 3. round half away from zero to the MJ resolution (the bound is itself rounded down to the
//!    resolution and applied first, so the wire value never exceeds it);
//! 4. clamp so that θ_j + increment stays in `[min+margin, max−margin]` (reported:
//!    `JOINT_LIMIT` and the joint), towards zero to a multiple of the resolution;
//! 5. the floor (invariant 11, [`FloorGuard`]): a move whose end or way puts the gripper below
//!    the floor plus margin is shrunk to the largest eighth of itself that clears it (reported:
//!    `FLOOR`), or to nothing;
//! 6. all zero → nothing to send (an increment below half the resolution rounds to zero; the
//!    controller decides what a move that rounds to nothing means); else encode `MJ` with
//!    `mj_decimals` fraction digits at most, re-parse it, and check field count, finite,
//!    resolution, bound, window, floor and agreement with steps 4–5 again; any disagreement →
//!    refused (`REPARSE`).

use servo_hal::command::{
    fraction_digits, Command, CommandLine, EncodeError, ParseError, MJ_MAX_FIELDS,
};

use super::floor::FloorGuard;
use super::settings::ControlSettings;
use super::telemetry::GuardReport;

/// Why the guards refused to release a command (nothing was sent, nothing changed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// Increment of joint `joint` (0-based) is NaN or infinite.
    NonFinite { joint: u8 },
    /// The command could not be encoded.
    Encode(EncodeError),
    /// The encoded line did not parse back.
    Reparse(ParseError),
    /// The re-parsed line is not the command that was meant (or breaks a bound/limit).
    Mismatch,
    /// A motion command other than MJ was offered to [`Guards::checked_line`].
    NotAllowed,
}

/// A line the guards released: write `line` to the link.
#[derive(Clone, Debug, PartialEq)]
pub struct Released {
    /// Encoded line, CR included.
    pub line: CommandLine,
    /// Re-parsed increments of joints 1..5, in centidegrees.
    pub sent_centideg: [i32; 5],
    /// Largest |increment|, in centidegrees (for the reply deadline).
    pub max_centideg: u32,
}

impl Released {
    pub fn sent_deg(&self) -> [f32; 5] {
        self.sent_centideg.map(centideg_to_deg)
    }
}

/// The guards and the dead-reckoned joint vector they protect.
#[derive(Clone, Copy, Debug)]
pub struct Guards {
    step_bound_deg: [f32; 5],
    step_bound_cd: [i32; 5],
    window_cd: [(i32, i32); 5],
    mj_fields: u8,
    mj_decimals: u8,
    /// The MJ resolution in centidegrees (100, 10 or 1).
    res_cd: i32,
    floor: FloorGuard,
    theta_cd: [i32; 5],
}

/// Centidegrees → degrees (exact for the magnitudes in use).
pub fn centideg_to_deg(cd: i32) -> f32 {
    (f64::from(cd) / 100.0) as f32
}

/// A wire value (already a multiple of 0.01 up to f32 rounding) → whole centidegrees.
fn wire_to_centideg(v: f32) -> i32 {
    // |v| ≤ 999.99 after a successful parse, so the cast cannot saturate.
    libm::round(f64::from(v) * 100.0) as i32
}

impl Guards {
    /// Guards for validated settings; dead reckoning starts at `start_pose_deg`.
    pub fn new(settings: &ControlSettings) -> Self {
        Self {
            step_bound_deg: settings.step_bound_deg,
            step_bound_cd: settings.step_bound_centideg(),
            window_cd: settings.joint_window_centideg(),
            mj_fields: settings.mj_fields,
            mj_decimals: settings.mj_decimals,
            res_cd: settings.mj_resolution_centideg(),
            floor: FloorGuard::new(&settings.floor),
            theta_cd: settings
                .start_pose_deg
                .map(super::settings::deg_to_centideg_round),
        }
    }

    /// The dead-reckoned joint vector in centidegrees.
    pub fn theta_centideg(&self) -> [i32; 5] {
        self.theta_cd
    }

    /// The dead-reckoned joint vector in degrees.
    pub fn theta_deg(&self) -> [f32; 5] {
        self.theta_cd.map(centideg_to_deg)
    }

    /// The gripper's lowest point (mm, base frame) at the dead-reckoned pose.
    pub fn lowest_mm(&self) -> f64 {
        self.floor.lowest_mm(&self.theta_cd)
    }

    /// The allowed window of joint `j` (0-based), in centidegrees.
    pub fn window_centideg(&self, j: usize) -> (i32, i32) {
        self.window_cd.get(j).copied().unwrap_or((0, 0))
    }

    /// Guard one relative move of joints 1..5 (degrees). `Ok(None)`: nothing left to send
    /// after clamping. `Ok(Some)`: the line to write; the dead reckoning has been advanced by
    /// the re-parsed values. `Err`: refused, nothing changed. `report` records what fired.
    pub fn guard_move(
        &mut self,
        requested_deg: &[f32; 5],
        report: &mut GuardReport,
    ) -> Result<Option<Released>, Refusal> {
        if let Some(j) = requested_deg.iter().position(|v| !v.is_finite()) {
            report.flags |= GuardReport::NON_FINITE;
            return Err(Refusal::NonFinite { joint: j as u8 });
        }
        let mut inc_cd = [0i32; 5];
        for j in 0..5 {
            let bound = self.step_bound_cd[j];
            let mut cd = round_to_resolution(requested_deg[j], bound, self.res_cd);
            if requested_deg[j].abs() > self.step_bound_deg[j] {
                report.flags |= GuardReport::STEP_BOUND;
                report.step_bound_joints |= 1 << j;
            }
            let (lo, hi) = self.window_cd[j];
            let target = self.theta_cd[j] + cd; // both far below i32 range (validated)
            if target > hi {
                cd = towards_zero(hi - self.theta_cd[j], self.res_cd);
                report.flags |= GuardReport::JOINT_LIMIT;
                report.joint_limit_joints |= 1 << j;
            } else if target < lo {
                cd = towards_zero(lo - self.theta_cd[j], self.res_cd);
                report.flags |= GuardReport::JOINT_LIMIT;
                report.joint_limit_joints |= 1 << j;
            }
            inc_cd[j] = cd;
        }
        if inc_cd.iter().all(|&c| c == 0) {
            return Ok(None);
        }
        if !self.floor.clears(&self.theta_cd, &inc_cd) {
            report.flags |= GuardReport::FLOOR;
            // Half of the move or more as it was asked; else the move slid along the floor
            // (the gripper kept at its height: the way round to a goal beyond a dip); else the
            // largest small share; else nothing.
            let fitted = self
                .floor
                .shrink(&self.theta_cd, &inc_cd, self.res_cd, 4..=7)
                .or_else(|| self.slid(&inc_cd))
                .or_else(|| {
                    self.floor
                        .shrink(&self.theta_cd, &inc_cd, self.res_cd, 1..=3)
                });
            match fitted {
                Some(part) => inc_cd = part,
                None => return Ok(None),
            }
        }
        let mut deltas = [0.0f32; MJ_MAX_FIELDS];
        for (d, &c) in deltas.iter_mut().zip(inc_cd.iter()) {
            *d = centideg_to_deg(c);
        }
        let cmd = Command::MoveJoints {
            deltas,
            fields: self.mj_fields,
        };
        let released = match self.encode_and_recheck(&cmd, &inc_cd) {
            Ok(r) => r,
            Err(e) => {
                report.flags |= GuardReport::REPARSE;
                return Err(e);
            }
        };
        for (t, &c) in self.theta_cd.iter_mut().zip(released.sent_centideg.iter()) {
            *t += c;
        }
        Ok(Some(released))
    }

    /// [`FloorGuard::slide`] of `inc_cd`, scaled down to the step bound and kept in the joint
    /// windows, if what is left clears the floor.
    fn slid(&self, inc_cd: &[i32; 5]) -> Option<[i32; 5]> {
        let raw = self.floor.slide(&self.theta_cd, inc_cd, self.res_cd)?;
        // The same direction, shortened so that no joint passes its bound.
        let over = (0..5)
            .map(|j| f64::from(raw[j].abs()) / f64::from(self.step_bound_cd[j].max(1)))
            .fold(1.0f64, f64::max);
        let mut out = [0i32; 5];
        for j in 0..5 {
            let v = libm::trunc(f64::from(raw[j]) / over) as i32;
            out[j] = towards_zero(v, self.res_cd);
            let (lo, hi) = self.window_cd[j];
            let target = self.theta_cd[j] + out[j];
            if target < lo || target > hi {
                return None;
            }
        }
        (out.iter().any(|&c| c != 0) && self.floor.clears(&self.theta_cd, &out)).then_some(out)
    }

    fn encode_and_recheck(&self, cmd: &Command, meant_cd: &[i32; 5]) -> Result<Released, Refusal> {
        let line = cmd.encode_with(self.mj_decimals).map_err(Refusal::Encode)?;
        let body = match line.split_last() {
            Some((b'\r', body)) => body,
            _ => return Err(Refusal::Mismatch),
        };
        if fraction_digits(body) > self.mj_decimals {
            return Err(Refusal::Mismatch);
        }
        let parsed = Command::parse(body).map_err(Refusal::Reparse)?;
        let Command::MoveJoints { deltas, fields } = parsed else {
            return Err(Refusal::Mismatch);
        };
        if fields != self.mj_fields || deltas.iter().any(|v| !v.is_finite()) {
            return Err(Refusal::Mismatch);
        }
        if fields == 6 && deltas[5] != 0.0 {
            return Err(Refusal::Mismatch);
        }
        let mut sent = [0i32; 5];
        let mut max_cd = 0u32;
        for j in 0..5 {
            let cd = wire_to_centideg(deltas[j]);
            let (lo, hi) = self.window_cd[j];
            let target = self.theta_cd[j] + cd;
            if cd != meant_cd[j]
                || cd % self.res_cd != 0
                || cd.abs() > self.step_bound_cd[j]
                || target < lo
                || target > hi
            {
                return Err(Refusal::Mismatch);
            }
            sent[j] = cd;
            max_cd = max_cd.max(cd.unsigned_abs());
        }
        if !self.floor.clears(&self.theta_cd, &sent) {
            return Err(Refusal::Mismatch);
        }
        Ok(Released {
            line,
            sent_centideg: sent,
            max_centideg: max_cd,
        })
    }

    /// Encode a non-motion command (ER, SP, ...), re-parse it and check it is the same
    /// command. Motion commands are refused here: they go through [`Guards::guard_move`].
    pub fn checked_line(&self, cmd: &Command) -> Result<CommandLine, Refusal> {
        if cmd.is_motion() {
            return Err(Refusal::NotAllowed);
        }
        let line = cmd.encode().map_err(Refusal::Encode)?;
        let body = match line.split_last() {
            Some((b'\r', body)) => body,
            _ => return Err(Refusal::Mismatch),
        };
        match Command::parse(body) {
            Ok(parsed) if parsed == *cmd => Ok(line),
            Ok(_) => Err(Refusal::Mismatch),
            Err(e) => Err(Refusal::Reparse(e)),
        }
    }
}

/// Clamp `deg` to ±`bound_cd` centidegrees, then round half away from zero to a multiple of
/// `res_cd` centidegrees. `bound_cd` is a multiple of `res_cd`, so rounding a clamped value
/// never passes it.
fn round_to_resolution(deg: f32, bound_cd: i32, res_cd: i32) -> i32 {
    let x = f64::from(deg) * 100.0;
    let b = f64::from(bound_cd);
    let clamped = if x > b {
        b
    } else if x < -b {
        -b
    } else {
        x
    };
    let r = f64::from(res_cd);
    (libm::round(clamped / r) * r) as i32
}

/// `cd` rounded towards zero to a multiple of `res_cd` (a clamp at a limit stays inside it).
fn towards_zero(cd: i32, res_cd: i32) -> i32 {
    cd - cd % res_cd
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tests' settings: the program defaults with a 5° step bound (the numbers below are
    /// chosen around it) at the finest resolution, 0.01° (the other resolutions have their
    /// own tests).
    fn settings() -> ControlSettings {
        ControlSettings {
            step_bound_deg: [5.0; 5],
            mj_decimals: 2,
            ..ControlSettings::default()
        }
    }

    fn guards() -> Guards {
        Guards::new(&settings())
    }

    fn line_str(r: &Released) -> &str {
        core::str::from_utf8(&r.line).unwrap()
    }

    #[test]
    fn small_move_passes_unchanged_and_dead_reckons() {
        let mut g = guards();
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[0.0, 1.5, -0.25, 2.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,1.5,-0.25,2,0\r");
        assert!(rep.is_empty());
        assert_eq!(g.theta_centideg(), [0, 3150, 8975, 200, 0]);
        assert_eq!(r.max_centideg, 200);
    }

    #[test]
    fn step_bound_clamps_and_reports_the_joint() {
        let mut g = guards();
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[0.0, 9.0, -1e30, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,5,-5,0,0\r");
        assert!(rep.fired(GuardReport::STEP_BOUND));
        assert_eq!(rep.step_bound_joints, 0b0110);
        assert!(!rep.fired(GuardReport::JOINT_LIMIT));
    }

    #[test]
    fn rounding_never_passes_the_bound() {
        let mut s = settings();
        s.step_bound_deg = ControlSettings::default().step_bound_deg;
        s.step_bound_deg[1] = 2.345; // 234 whole centidegrees
        let mut g = Guards::new(&s);
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[0.0, 2.3449, 0.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,2.34,0,0,0\r");
        assert!(
            rep.is_empty(),
            "within the configured bound: only quantised"
        );
        let r = g
            .guard_move(&[0.0, -2.346, 0.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,-2.34,0,0,0\r");
        assert!(rep.fired(GuardReport::STEP_BOUND));
        let r = g
            .guard_move(&[0.0, 0.29, 0.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,0.29,0,0,0\r");
        // A net output a hair below a hundredth is not truncated away.
        let r = g
            .guard_move(&[0.0, 1.999_999_3, 0.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,2,0,0,0\r");
    }

    #[test]
    fn coarser_resolutions_round_bound_and_dead_reckon_exactly() {
        let at = |d: u8| {
            Guards::new(&ControlSettings {
                step_bound_deg: [2.345; 5],
                mj_decimals: d,
                ..ControlSettings::default()
            })
        };
        // One decimal: half away from zero, the bound rounded down to 2.3 and applied first.
        let mut g = at(1);
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[0.05, -0.05, 0.04, 2.3449, -9.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0.1,-0.1,0,2.3,-2.3\r");
        assert_eq!(r.sent_centideg, [10, -10, 0, 230, -230]);
        assert_eq!(rep.step_bound_joints, 0b10000);
        assert_eq!(g.theta_centideg(), [10, 2990, 9000, 230, -230]);
        // Whole degrees: no '.', 2.345 → bound 2°, 1.5 → 2, 0.49 → 0.
        let mut g = at(0);
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[1.5, -0.49, 2.345, -1.5, 0.5], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 2,0,2,-2,1\r");
        assert!(!r.line.contains(&b'.'));
        assert_eq!(g.theta_centideg(), [200, 3000, 9200, -200, 100]);
        // Everything below half the resolution: nothing to send, nothing changes.
        let mut rep = GuardReport::default();
        assert_eq!(
            g.guard_move(&[0.49, -0.3, 0.0, 0.1, -0.49], &mut rep),
            Ok(None)
        );
        assert_eq!(g.theta_centideg(), [200, 3000, 9200, -200, 100]);
    }

    #[test]
    fn a_clamp_at_the_limit_stays_on_the_resolution_and_inside() {
        // Start at 129.75 (not on the 1° grid); the window ends at 130: at whole degrees no
        // step fits (0.25° would be needed), at 0.1° 0.2° does.
        let s = |d: u8| ControlSettings {
            step_bound_deg: [5.0; 5],
            start_pose_deg: [0.0, 30.0, 129.75, 0.0, 0.0],
            mj_decimals: d,
            ..ControlSettings::default()
        };
        let mut g = Guards::new(&s(0));
        let mut rep = GuardReport::default();
        assert_eq!(g.guard_move(&[0.0, 0.0, 3.0, 0.0, 0.0], &mut rep), Ok(None));
        assert_eq!(rep.joint_limit_joints, 0b100);
        let mut g = Guards::new(&s(1));
        let r = g
            .guard_move(&[0.0, 0.0, 3.0, 0.0, 0.0], &mut GuardReport::default())
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 0,0,0.2,0,0\r");
        assert_eq!(g.theta_centideg()[2], 12995);
    }

    #[test]
    fn joint_limit_minus_margin_clamps_to_the_limit_and_reports() {
        // Elbow starts at 90; window is [5, 130]. Walk it up in 5° steps.
        let mut g = guards();
        for _ in 0..8 {
            let mut rep = GuardReport::default();
            g.guard_move(&[0.0, 0.0, 5.0, 0.0, 0.0], &mut rep)
                .unwrap()
                .unwrap();
            assert!(rep.is_empty());
        }
        assert_eq!(g.theta_centideg()[2], 13000);
        let mut rep = GuardReport::default();
        assert_eq!(g.guard_move(&[0.0, 0.0, 5.0, 0.0, 0.0], &mut rep), Ok(None));
        assert!(rep.fired(GuardReport::JOINT_LIMIT));
        assert_eq!(rep.joint_limit_joints, 0b100);
        // Partially clamped: from 127.5 a 5° step stops at 130.
        let mut g = guards();
        let mut rep = GuardReport::default();
        for _ in 0..7 {
            g.guard_move(&[0.0, 0.0, 5.0, 0.0, 0.0], &mut rep).unwrap();
        }
        g.guard_move(&[0.0, 0.0, 2.5, 0.0, 0.0], &mut rep).unwrap();
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[1.0, 0.0, 5.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ 1,0,2.5,0,0\r");
        assert_eq!(rep.joint_limit_joints, 0b100);
        assert_eq!(g.theta_centideg()[2], 13000);
    }

    #[test]
    fn non_finite_is_refused_and_nothing_changes() {
        let mut g = guards();
        let before = g.theta_centideg();
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut rep = GuardReport::default();
            assert_eq!(
                g.guard_move(&[0.0, 1.0, bad, 0.0, 0.0], &mut rep),
                Err(Refusal::NonFinite { joint: 2 })
            );
            assert!(rep.fired(GuardReport::NON_FINITE));
        }
        assert_eq!(g.theta_centideg(), before);
    }

    #[test]
    fn six_field_mj_carries_a_zero_sixth_field() {
        let s = ControlSettings {
            mj_fields: 6,
            ..settings()
        };
        let mut g = Guards::new(&s);
        let mut rep = GuardReport::default();
        let r = g
            .guard_move(&[-1.0, 0.0, 0.0, 0.0, 0.0], &mut rep)
            .unwrap()
            .unwrap();
        assert_eq!(line_str(&r), "MJ -1,0,0,0,0,0\r");
    }

    #[test]
    fn checked_line_allows_non_motion_only() {
        let g = guards();
        assert_eq!(
            g.checked_line(&Command::ErrorRead).unwrap().as_slice(),
            b"ER\r"
        );
        assert_eq!(
            g.checked_line(&Command::Speed(4)).unwrap().as_slice(),
            b"SP 4\r"
        );
        assert_eq!(g.checked_line(&Command::Nest), Err(Refusal::NotAllowed));
        assert!(matches!(
            g.checked_line(&Command::Speed(200)),
            Err(Refusal::Encode(_))
        ));
    }
}
