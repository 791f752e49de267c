//! The controller's settings: gains, tolerances, safety limits and watchdog timeouts.
//!
//! Owns: [`ControlSettings`] (a plain `Copy` struct whose `Default` is a safe configuration
//! for the thesis rig), its validation, and [`SettingsError`], which names the offending
//! field the way the binary's config file spells it.
//! Never: reads files or parses text (the binary does), or lets an invalid configuration
//! reach the controller: [`crate::control::Controller`] construction validates first.

use servo_hal::command::Command;

use super::mlp::MlpBuildError;

mod run;
pub use run::{RunMode, RunSettings, ACQUIRE_TIMEOUT_MAX_MS};
mod evidence;
mod floor;
mod reach;
pub use evidence::EvidenceSettings;
pub use floor::{FloorSettings, FLOOR_MAX_ABS_MM};
pub use reach::ReachSettings;

/// Which joint-1 ("plane") network the controller uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlaneNetVariant {
    /// Thesis variant: blob-area ratio object / fixed mark → θ1.
    #[default]
    Ratio,
    /// Image variant: (u_obj, v_obj, ratio) → θ1.
    Image,
}

/// Deadline for the ER reply after a batch: `base_us + per_degree_us × (largest |increment|
/// in degrees)`, counted in frame time from the frame on which the batch was emitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReplyTimeout {
    /// Serial round trip and command processing (also the whole deadline of a non-motion ER).
    pub base_us: u64,
    /// Motion time per degree of the largest joint increment at the configured speed.
    pub per_degree_us: u64,
}

impl ReplyTimeout {
    /// The deadline span for a batch whose largest increment is `max_centideg` (0.01°).
    pub fn span_us(&self, max_centideg: u32) -> u64 {
        self.base_us
            .saturating_add(self.per_degree_us.saturating_mul(u64::from(max_centideg)) / 100)
    }
}

/// Every tunable of the controller. Angles in degrees (controller convention W,S,E,P,R),
/// image quantities in pixels, times in microseconds of frame time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlSettings {
    /// K of the control law: the wanted image displacement is `gain · e` (before clamping to
    /// the nets' trained range). Why 0.7 (was 0.5): with the finish stage's measured Jacobian
    /// and the depth moves from 100 px, `servo-tools eval --episodes 500 --seed 1`: iterations
    /// median / p90 13 / 18 → 12 / 15 (`learned-thesis`), 12 / 16 → 11 / 14 (`learned`),
    /// success and miss kept (0.5 with the same stages: 12 / 15 and 12 / 14, the thesis
    /// experiments of `learned` 13 and 11 iterations; issue 14).
    pub gain: f32,
    /// Done when `|e|` (Euclidean, px) is at most this ...
    pub tolerance_px: f32,
    /// ... on this many consecutive decision frames (≥ 1).
    pub done_frames: u16,
    /// Frames skipped after an ER reply before the next decision (the reply's own frame is
    /// never used either).
    pub settle_frames: u16,
    /// Zone thresholds on θ1 (low, high): zone 0 below low, 1 in [low, high], 2 above high.
    pub zone_thresholds_deg: (f32, f32),
    /// Largest |increment| per MJ field, per joint (invariant 1).
    pub step_bound_deg: [f32; 5],
    /// (min, max) of each joint; the dead-reckoned vector stays in [min+margin, max−margin].
    pub joint_limits_deg: [(f32, f32); 5],
    pub joint_margin_deg: f32,
    /// Known pose at start (the origin of dead reckoning).
    pub start_pose_deg: [f32; 5],
    /// Plane is reached when |θ1 target − θ1| is at most this (≥ 0.01, the wire resolution).
    pub plane_tolerance_deg: f32,
    /// Largest joint-1 step in Plane (the joint-1 step bound applies too).
    pub plane_step_bound_deg: f32,
    pub plane_net: PlaneNetVariant,
    /// Fields of an MJ command: 5 (W,S,E,P,R) or 6 (a 6th, always 0).
    pub mj_fields: u8,
    /// Fraction digits of MJ's angles, the resolution the controller takes: 0 (1°), 1 (0.1°)
    /// or 2 (0.01°). Every increment is rounded to it before it is sent. The RV-M1 manual
    /// gives 0.1° as MJ's least increment; no public source gives the E3J's.
    pub mj_decimals: u8,
    /// `SP n` sent once before anything else; `None` = leave the controller's speed alone.
    pub speed: Option<u8>,
    /// Largest gap between consecutive frame timestamps before Fault.
    pub frame_timeout_us: u64,
    pub reply_timeout: ReplyTimeout,
    /// How long a needed marker may stay lost (Hold) before Fault.
    pub marker_loss_timeout_us: u64,
    /// Look-and-move iterations allowed in one episode; one more is a Fault
    /// (`iteration_limit`): an episode that does not converge must not move forever.
    pub max_iterations: u32,
    /// The image must agree that a move has ended (no source says the controller holds `ER`
    /// until then): after the reply, the effector's centroid must have moved at most
    /// `stop_still_px` from where it was on the first of `stop_still_frames` frames in a row
    /// before a decision (0 frames = trust `ER` alone). Frames that do not show the effector
    /// cannot be judged and do not hold the decision back.
    pub stop_still_px: f32,
    pub stop_still_frames: u16,
    /// Shortest time a move can take, `motion_base_us + motion_us_per_degree × its largest
    /// increment (°)`, at the configured speed: no decision before it has passed since the
    /// move went out (both 0 = off). The base covers what the image cannot see: the start
    /// delay and acceleration out of rest, and a settling smaller than `stop_still_px`. With
    /// a real arm the config's default and floor is [`ControlSettings::HARDWARE_MOTION_BASE_US`].
    pub motion_base_us: u64,
    pub motion_us_per_degree: u64,
    /// Once or track, the track mode's move detection, the Acquire timeout ([`RunSettings`]).
    pub run: RunSettings,
    /// Visibility during the plane step, the undo of a move that lost a marker, the finish
    /// (issue 14; keys flat under `[control]`).
    pub reach: ReachSettings,
    /// The motion-evidence rule and the effector's gate (issue 24; keys flat under
    /// `[control]`).
    pub evidence: EvidenceSettings,
    /// The floor guard: the taught table height, the margin, the gripper's box (issue 23;
    /// keys flat under `[control]`).
    pub floor: FloorSettings,
}

impl Default for ControlSettings {
    /// [`ControlSettings::PROGRAM`].
    fn default() -> Self {
        Self::PROGRAM
    }
}

impl ControlSettings {
    /// The shortest move time's base with a real arm (`control.motion_base_us` with
    /// `camera.backend = "v4l"`: its default, and the least the config loader accepts).
    ///
    /// Not derived from a speed table: no public source gives the Movemaster controllers'
    /// motion times. The public command lists give speed levels only — the RV-E3J's `SP 1..30`
    /// "sets the operating speed, acceleration or deceleration time" (laniszew/E3J,
    /// `E3J/Resources/Commands.xml`), the RV-M1's `SP 0..9`, 0 the slowest
    /// (Springwald/Movemaster-RV-M1-Library, `MovemasterRobotArm.cs`; max-hans/movemaster-lib)
    /// — and the thesis only the arm's top speed (3500 mm/s resultant), which bounds nothing
    /// from below. So this is a chosen floor: 200 ms = 6 frames at 30 Hz, twice the start
    /// delay of the busy controller the rig rehearses (`controller.motion_start_delay_us` =
    /// 100 ms, answering `ER` at once), so that a move started that late is under way, and
    /// seen moving by the stop check, before the next decision; the MJ line alone takes
    /// ~40 ms at 9600 baud 8E2 (12 bits a character) before the controller has it. A lab that
    /// measures a longer start delay or acceleration sets more.
    pub const HARDWARE_MOTION_BASE_US: u64 = 200_000;

    /// The program's defaults, read by every host (the `servo` binary's config defaults,
    /// `servo-tools sim`/`eval`/`collect`) and by the tests: safe values for the thesis rig,
    /// generous margins, watchdogs armed. The step bound is 10°: the thesis scenario needs
    /// ~57° of shoulder travel, which at 5° per step alone takes 12 iterations (the thesis
    /// took 11 in all); the lab config states its own (tools/deploy/lab.toml).
    pub const PROGRAM: ControlSettings = ControlSettings {
        gain: 0.7,
        tolerance_px: 1.0,
        done_frames: 3,
        settle_frames: 2,
        zone_thresholds_deg: (-5.0, 5.0),
        step_bound_deg: [10.0; 5],
        joint_limits_deg: [
            (-160.0, 160.0),
            (-180.0, 180.0),
            (0.0, 135.0),
            (-120.0, 120.0),
            (-200.0, 200.0),
        ],
        joint_margin_deg: 5.0,
        start_pose_deg: [0.0, 30.0, 90.0, 0.0, 0.0],
        plane_tolerance_deg: 0.5,
        plane_step_bound_deg: 10.0,
        plane_net: PlaneNetVariant::Ratio,
        mj_fields: 5,
        mj_decimals: 1,
        speed: Some(4),
        frame_timeout_us: 250_000,
        reply_timeout: ReplyTimeout {
            base_us: 2_000_000,
            per_degree_us: 200_000,
        },
        marker_loss_timeout_us: 3_000_000,
        max_iterations: 200,
        stop_still_px: 0.5,
        stop_still_frames: 2,
        motion_base_us: 0,
        motion_us_per_degree: 0,
        run: RunSettings::PROGRAM,
        reach: ReachSettings::PROGRAM,
        evidence: EvidenceSettings::PROGRAM,
        floor: FloorSettings::PROGRAM,
    };
}

/// What is wrong with a setting (or a network of the model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Problem {
    NotFinite,
    /// Must be > 0.
    NotPositive,
    /// Outside the range stated in the field's documentation.
    OutOfRange,
    /// A (min, max) pair with min ≥ max.
    MinNotBelowMax,
    /// The margin leaves no room between min+margin and max−margin.
    NoRoomInsideMargin,
    /// The start pose lies outside the joint limits minus margin.
    OutsideLimits,
    /// The command it implies cannot be encoded on the wire.
    Unencodable,
    /// Not 0, 1 or 2 (fraction digits of an MJ angle).
    NotADecimalCount,
    /// Below the MJ resolution (`mj_decimals`): such a move would round to nothing.
    BelowResolution,
    /// A network's weights cannot be used.
    Model(MlpBuildError),
    /// The shortest move time it implies is not below the reply deadline (`reply_timeout`)
    /// for some move the step bounds allow: every such move would end in `no_stop`.
    NotBelowReplyDeadline,
    /// The pose puts the gripper's lowest point below `floor_mm` + `floor_margin_mm`.
    BelowFloor,
}

impl core::fmt::Display for Problem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotFinite => f.write_str("must be a finite number"),
            Self::NotPositive => f.write_str("must be greater than zero"),
            Self::OutOfRange => f.write_str("is out of its allowed range"),
            Self::MinNotBelowMax => f.write_str("min must be below max"),
            Self::NoRoomInsideMargin => {
                f.write_str("leaves no room between min+margin and max-margin")
            }
            Self::OutsideLimits => f.write_str("lies outside the joint limits minus margin"),
            Self::Unencodable => f.write_str("cannot be encoded as a command"),
            Self::NotADecimalCount => {
                f.write_str("must be 0, 1 or 2 (fraction digits of an MJ angle: 1°, 0.1° or 0.01°)")
            }
            Self::BelowResolution => f.write_str(
                "is below the MJ resolution (control.mj_decimals): such a move rounds to nothing",
            ),
            Self::Model(e) => write!(f, "{e}"),
            Self::BelowFloor => f.write_str(
                "puts the gripper's lowest point below the floor (control.floor_mm + \
                 control.floor_margin_mm)",
            ),
            Self::NotBelowReplyDeadline => f.write_str(
                "makes the shortest move time reach the reply deadline (reply_timeout) for the \
                 largest allowed step: every such move would end in no_stop",
            ),
        }
    }
}

/// A rejected setting: the field (as spelled in the config, with an index for arrays) and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SettingsError {
    pub field: &'static str,
    pub problem: Problem,
}

impl core::fmt::Display for SettingsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

/// Largest magnitude the wire format carries (hal::command: |value| ≤ 999.99).
pub const WIRE_MAX_DEG: f32 = 999.99;
/// Joint limits beyond this are refused (keeps all centidegree arithmetic far from overflow).
pub const LIMIT_MAX_ABS_DEG: f32 = 3600.0;

const STEP_BOUND: [&str; 5] = [
    "step_bound_deg[0]",
    "step_bound_deg[1]",
    "step_bound_deg[2]",
    "step_bound_deg[3]",
    "step_bound_deg[4]",
];
const JOINT_LIMITS: [&str; 5] = [
    "joint_limits_deg[0]",
    "joint_limits_deg[1]",
    "joint_limits_deg[2]",
    "joint_limits_deg[3]",
    "joint_limits_deg[4]",
];
const START_POSE: [&str; 5] = [
    "start_pose_deg[0]",
    "start_pose_deg[1]",
    "start_pose_deg[2]",
    "start_pose_deg[3]",
    "start_pose_deg[4]",
];

fn err(field: &'static str, problem: Problem) -> SettingsError {
    SettingsError { field, problem }
}

fn finite(field: &'static str, v: f32) -> Result<(), SettingsError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(err(field, Problem::NotFinite))
    }
}

fn positive(field: &'static str, v: f32) -> Result<(), SettingsError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(err(field, Problem::NotPositive))
    }
}

fn positive_us(field: &'static str, v: u64) -> Result<(), SettingsError> {
    if v > 0 {
        Ok(())
    } else {
        Err(err(field, Problem::NotPositive))
    }
}

impl ControlSettings {
    /// Checks every field; the first problem found is returned, naming the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        positive("gain", self.gain)?;
        positive("tolerance_px", self.tolerance_px)?;
        if self.done_frames == 0 {
            return Err(err("done_frames", Problem::NotPositive));
        }
        let (z_lo, z_hi) = self.zone_thresholds_deg;
        finite("zone_thresholds_deg", z_lo)?;
        finite("zone_thresholds_deg", z_hi)?;
        if z_lo > z_hi {
            return Err(err("zone_thresholds_deg", Problem::MinNotBelowMax));
        }
        for (j, &b) in self.step_bound_deg.iter().enumerate() {
            positive(STEP_BOUND[j], b)?;
            if b > WIRE_MAX_DEG {
                return Err(err(STEP_BOUND[j], Problem::OutOfRange));
            }
        }
        finite("joint_margin_deg", self.joint_margin_deg)?;
        if self.joint_margin_deg < 0.0 {
            return Err(err("joint_margin_deg", Problem::OutOfRange));
        }
        for (j, &(lo, hi)) in self.joint_limits_deg.iter().enumerate() {
            finite(JOINT_LIMITS[j], lo)?;
            finite(JOINT_LIMITS[j], hi)?;
            if lo.abs() > LIMIT_MAX_ABS_DEG || hi.abs() > LIMIT_MAX_ABS_DEG {
                return Err(err(JOINT_LIMITS[j], Problem::OutOfRange));
            }
            if lo >= hi {
                return Err(err(JOINT_LIMITS[j], Problem::MinNotBelowMax));
            }
        }
        let window = self.joint_window_centideg();
        if window.iter().any(|&(lo, hi)| lo >= hi) {
            return Err(err("joint_margin_deg", Problem::NoRoomInsideMargin));
        }
        for (j, &p) in self.start_pose_deg.iter().enumerate() {
            finite(START_POSE[j], p)?;
            let p_cd = deg_to_centideg_round(p);
            let (lo, hi) = window[j];
            if p.abs() > LIMIT_MAX_ABS_DEG || p_cd < lo || p_cd > hi {
                return Err(err(START_POSE[j], Problem::OutsideLimits));
            }
        }
        positive("plane_tolerance_deg", self.plane_tolerance_deg)?;
        if self.plane_tolerance_deg < 0.01 {
            return Err(err("plane_tolerance_deg", Problem::OutOfRange));
        }
        positive("plane_step_bound_deg", self.plane_step_bound_deg)?;
        if self.plane_step_bound_deg > WIRE_MAX_DEG {
            return Err(err("plane_step_bound_deg", Problem::OutOfRange));
        }
        if self.mj_fields != 5 && self.mj_fields != 6 {
            return Err(err("mj_fields", Problem::OutOfRange));
        }
        if self.mj_decimals > servo_hal::command::MAX_DECIMALS {
            return Err(err("mj_decimals", Problem::NotADecimalCount));
        }
        // A bound below the resolution rounds down to no move at all; a plane tolerance below
        // half of it leaves plane errors that round to no move (the controller would stall).
        let res_deg = self.mj_resolution_centideg() as f32 / 100.0;
        for (j, &b) in self.step_bound_deg.iter().enumerate() {
            if b < res_deg {
                return Err(err(STEP_BOUND[j], Problem::BelowResolution));
            }
        }
        if self.plane_step_bound_deg < res_deg {
            return Err(err("plane_step_bound_deg", Problem::BelowResolution));
        }
        if self.plane_tolerance_deg < res_deg / 2.0 {
            return Err(err("plane_tolerance_deg", Problem::BelowResolution));
        }
        if let Some(n) = self.speed {
            if Command::Speed(n).encode().is_err() {
                return Err(err("speed", Problem::Unencodable));
            }
        }
        positive_us("frame_timeout_us", self.frame_timeout_us)?;
        positive_us("reply_timeout.base_us", self.reply_timeout.base_us)?;
        positive_us("marker_loss_timeout_us", self.marker_loss_timeout_us)?;
        positive_us("max_iterations", u64::from(self.max_iterations))?;
        positive("stop_still_px", self.stop_still_px)?;
        self.check_shortest_motion()?;
        self.run.validate()?;
        self.reach.validate()?;
        self.evidence.validate()?;
        self.floor.validate()?;
        let start = self.start_pose_deg.map(f64::from);
        let lowest = self.floor.gripper.lowest_z(&start);
        if lowest.is_nan() || lowest < self.floor.lowest_allowed_mm() {
            return Err(err("start_pose_deg", Problem::BelowFloor));
        }
        let res_deg = self.mj_resolution_centideg() as f32 / 100.0;
        if self.reach.plane_first_step_deg < res_deg {
            return Err(err("plane_first_step_deg", Problem::BelowResolution));
        }
        Ok(())
    }

    /// The shortest move time ([`ControlSettings::shortest_motion_us`]) must stay below the
    /// reply deadline for every move the step bounds allow, and for a start move (`NT`,
    /// `MO n`: any travel up to the widest joint range). Both are linear in the travel, so
    /// checking no travel and the largest one suffices.
    fn check_shortest_motion(&self) -> Result<(), SettingsError> {
        let largest_cd = self
            .step_bound_centideg()
            .iter()
            .map(|&b| b.unsigned_abs())
            .chain(core::iter::once(
                libm::floor(f64::from(self.plane_step_bound_deg) * 100.0) as u32,
            ))
            .chain(core::iter::once(self.widest_range_centideg()))
            .max()
            .unwrap_or(0);
        for (cd, field) in [(0, "motion_base_us"), (largest_cd, "motion_us_per_degree")] {
            if self.shortest_motion_us(cd) >= self.reply_timeout.span_us(cd) {
                return Err(err(field, Problem::NotBelowReplyDeadline));
            }
        }
        Ok(())
    }

    /// The widest joint range (max − min), in whole centidegrees: the largest travel of a move
    /// whose target the firmware does not know (`NT`, `MO n`).
    pub fn widest_range_centideg(&self) -> u32 {
        self.joint_limits_deg
            .iter()
            .map(|&(lo, hi)| libm::floor((f64::from(hi) - f64::from(lo)) * 100.0).max(0.0) as u32)
            .max()
            .unwrap_or(0)
    }

    /// The shortest time a move whose largest increment is `max_centideg` (0.01°) can take:
    /// `motion_base_us + motion_us_per_degree × increment`.
    pub fn shortest_motion_us(&self, max_centideg: u32) -> u64 {
        self.motion_base_us.saturating_add(
            self.motion_us_per_degree
                .saturating_mul(u64::from(max_centideg))
                / 100,
        )
    }

    /// The allowed window of each joint, `[min+margin, max−margin]`, in whole centidegrees
    /// (0.01°, the wire resolution), rounded inwards. Meaningful only for validated settings.
    pub fn joint_window_centideg(&self) -> [(i32, i32); 5] {
        let m = f64::from(self.joint_margin_deg);
        let mut w = [(0i32, 0i32); 5];
        for (out, &(lo, hi)) in w.iter_mut().zip(self.joint_limits_deg.iter()) {
            let lo_cd = libm::ceil((f64::from(lo) + m) * 100.0 - 1e-6);
            let hi_cd = libm::floor((f64::from(hi) - m) * 100.0 + 1e-6);
            *out = (clamp_to_i32(lo_cd), clamp_to_i32(hi_cd));
        }
        w
    }

    /// The per-joint step bound in centidegrees, rounded down to the MJ resolution.
    pub fn step_bound_centideg(&self) -> [i32; 5] {
        let res = self.mj_resolution_centideg();
        let mut b = [0i32; 5];
        for (out, &deg) in b.iter_mut().zip(self.step_bound_deg.iter()) {
            let cd = clamp_to_i32(libm::floor(f64::from(deg) * 100.0 + 1e-6));
            *out = cd - cd.rem_euclid(res);
        }
        b
    }

    /// The MJ resolution in centidegrees: 100 (0 decimals), 10 (1) or 1 (2). Meaningful only
    /// for validated settings (anything above 2 decimals counts as 2).
    pub fn mj_resolution_centideg(&self) -> i32 {
        match self.mj_decimals {
            0 => 100,
            1 => 10,
            _ => 1,
        }
    }
}

/// Degrees → nearest whole centidegree (saturating; NaN → 0, callers check finiteness first).
pub(crate) fn deg_to_centideg_round(deg: f32) -> i32 {
    clamp_to_i32(libm::round(f64::from(deg) * 100.0))
}

fn clamp_to_i32(x: f64) -> i32 {
    if x.is_nan() {
        0
    } else if x >= f64::from(i32::MAX) {
        i32::MAX
    } else if x <= f64::from(i32::MIN) {
        i32::MIN
    } else {
        x as i32
    }
}

#[cfg(test)]
mod tests;
