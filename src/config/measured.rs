//! The values an installation must measure at its own arm before servo may move it.
//!
//! Owns: which keys those are — `control.joint_limits_deg` (the installation's limits),
//! `control.start_pose_deg` (the pose every run dead-reckons from) and a start pose check,
//! `serial.expected_wh` (what `WH` answers there) or `serial.start_position` (a taught
//! position servo moves to first), `control.floor_mm` (the table's height, taught with the
//! jog's `floor` step) — whether the file writes them, and the message that says
//! what to measure and how. A key left out takes a default nobody measured on this arm (the
//! thesis's pose, the controller's full ranges), so hardware mode (`camera.backend = "v4l"`)
//! refuses the file until each is written; the lab template ships them commented out.
//! `servo-tools arm probe|jog`, the tools that measure them, load the file without this
//! refusal ([`Unmeasured::warnings`] says what they assume instead).
//! Also [`StartPose`]: how far what `WH` answered is from `serial.expected_wh` (the one
//! comparison `servo`'s start-up and `servo-tools arm probe|jog` make).
//! Never: checks a value's range or finiteness (the core's validation and `Config::check`
//! do), or applies to the rig (`builtin`, `sim`: its arm is the simulation's, known exactly).
use std::prelude::rust_2021::*;

use super::{CameraBackend, Config};

/// What the file leaves out of the values measured at the arm (all empty off hardware).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Unmeasured {
    joint_limits: bool,
    start_pose: bool,
    /// Neither `serial.expected_wh` nor `serial.start_position`.
    pose_check: bool,
    /// `control.floor_mm` (the taught table height, issue 23).
    floor: bool,
}

/// How each value is measured: the tool and what to copy from its output.
const JOINT_LIMITS_HOW: &str = "control.joint_limits_deg = [[min, max], …] for W, S, E, P, R \
    in degrees: the controller's ranges narrowed by what is around this arm (table, camera, \
    walls, cables); jog each joint towards each obstacle with `servo-tools arm jog --config \
    FILE` and write the dead-reckoned angle it printed where the joint must stop";
const START_POSE_HOW: &str = "control.start_pose_deg = [W, S, E, P, R] in degrees: the joints \
    of the pose the arm is in when servo starts (the teaching box's joint display, or the \
    pose taught as serial.start_position)";
const FLOOR_HOW: &str = "control.floor_mm = Z in mm: the table's height, taught with \
    `servo-tools arm jog --config FILE` (jog the gripper down onto the table, type `floor`: it \
    reads WH and writes the key)";
const POSE_CHECK_HOW: &str = "serial.expected_wh = [X, Y, Z] in mm: put the arm at \
    control.start_pose_deg and copy the `serial.expected_wh = …` line `servo-tools arm probe \
    --config FILE` prints (a start from elsewhere is then refused), or serial.start_position \
    = n: a position taught at the start pose with HE n, which servo moves to (MO n) before \
    its first move (both: the move, then the check)";

impl Unmeasured {
    /// What `cfg` (parsed from `text`) leaves unmeasured: nothing unless it drives a real arm.
    pub fn of(cfg: &Config, text: &str) -> Unmeasured {
        if cfg.camera.backend != CameraBackend::V4l {
            return Unmeasured::default();
        }
        // The text parsed strictly already; as a plain table only to see what it writes.
        let table = text.parse::<toml::Table>().unwrap_or_default();
        let writes = |section: &str, key: &str| {
            table
                .get(section)
                .and_then(|s| s.as_table())
                .is_some_and(|s| s.contains_key(key))
        };
        Unmeasured {
            joint_limits: cfg.control.joint_limits_deg.is_none(),
            start_pose: !writes("control", "start_pose_deg"),
            pose_check: cfg.serial.expected_wh.is_none() && cfg.serial.start_position.is_none(),
            floor: cfg.control.floor_mm.is_none(),
        }
    }

    /// The floor is not taught yet.
    pub fn floor(&self) -> bool {
        self.floor
    }

    pub fn is_empty(&self) -> bool {
        *self == Unmeasured::default()
    }

    fn how(&self) -> impl Iterator<Item = &'static str> {
        [
            (self.joint_limits, JOINT_LIMITS_HOW),
            (self.start_pose, START_POSE_HOW),
            (self.pose_check, POSE_CHECK_HOW),
            (self.floor, FLOOR_HOW),
        ]
        .into_iter()
        .filter_map(|(missing, how)| missing.then_some(how))
    }

    /// The refusal of a run (one line): every value still to measure, and how.
    pub fn refusal(&self) -> Option<String> {
        if self.is_empty() {
            return None;
        }
        let how: Vec<&str> = self.how().collect();
        Some(format!(
            "with a real arm (camera.backend = \"v4l\") these values must be measured at the \
             arm and written (the lab template leaves them out; see tools/deploy/README.md): {}",
            how.join("; ")
        ))
    }

    /// For `servo-tools arm probe|jog`, which run before the values exist: what each missing
    /// one means for them.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.joint_limits {
            w.push(
                "control.joint_limits_deg is not written yet: the guards use the program's \
                 default ranges (the thesis's RV-E3J table: W ±160, S ±180, E 0..135, P ±120, \
                 R ±200 degrees), not this installation's"
                    .to_string(),
            );
        }
        if self.start_pose {
            w.push(
                "control.start_pose_deg is not written yet: dead reckoning starts at its \
                 default (the thesis's 0, 30, 90, 0, 0), not a pose measured on this arm"
                    .to_string(),
            );
        }
        if self.floor {
            w.push(
                "control.floor_mm is not taught yet: the floor guard is OFF; jog the gripper \
                 down onto the table and type `floor` to teach it"
                    .to_string(),
            );
        }
        if self.pose_check {
            w.push(
                "serial.expected_wh is not written yet: the start pose is not checked".to_string(),
            );
        }
        w
    }
}

/// What `WH` answered, against `serial.expected_wh`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartPose {
    /// X, Y, Z (mm) as `WH` answered.
    pub wh: [f64; 3],
    /// `serial.expected_wh`, when written.
    pub expected: Option<[f64; 3]>,
    /// `serial.expected_wh_tolerance_mm`.
    pub tolerance_mm: f64,
}

impl StartPose {
    /// `None`: `WH` answered fewer than 3 numbers.
    pub fn of(cfg: &Config, wh_values: &[f32]) -> Option<StartPose> {
        let [x, y, z, ..] = *wh_values else {
            return None;
        };
        Some(StartPose {
            wh: [x, y, z].map(f64::from),
            expected: cfg.serial.expected_wh,
            tolerance_mm: cfg.serial.expected_wh_tolerance_mm,
        })
    }

    /// The distance (mm) to `serial.expected_wh`, when written.
    pub fn miss_mm(&self) -> Option<f64> {
        let e = self.expected?;
        Some(
            (0..3)
                .map(|i| (self.wh[i] - e[i]).powi(2))
                .sum::<f64>()
                .sqrt(),
        )
    }

    /// Whether the arm is at the start pose, as far as `serial.expected_wh` tells.
    pub fn at_start(&self) -> Option<bool> {
        self.miss_mm().map(|m| m <= self.tolerance_mm)
    }

    /// One line for the workbench: where the arm is against the start pose, or the line to
    /// write into the config when `serial.expected_wh` is not written yet.
    pub fn verdict(&self) -> String {
        let [x, y, z] = self.wh;
        let (Some(e), Some(miss)) = (self.expected, self.miss_mm()) else {
            return format!(
                "start pose: serial.expected_wh is not written; with the arm at \
                 control.start_pose_deg, write it as: serial.expected_wh = [{x:.2}, {y:.2}, \
                 {z:.2}]"
            );
        };
        let verdict = if miss <= self.tolerance_mm {
            "the arm is at the start pose".to_string()
        } else {
            "the arm is NOT at the start pose: servo refuses to start from here (exit 2); put \
             it at control.start_pose_deg"
                .to_string()
        };
        format!(
            "start pose: WH X,Y,Z = {x:.2},{y:.2},{z:.2} mm is {miss:.1} mm from \
             serial.expected_wh = {:.2},{:.2},{:.2} (tolerance {} mm): {verdict}",
            e[0], e[1], e[2], self.tolerance_mm
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse_for_measuring;
    use std::prelude::rust_2021::*;
    use std::{format, panic};

    /// The lab template, as shipped, with the hardware keys it leaves for the lab.
    const TEMPLATE: &str = include_str!("../../tools/deploy/lab.toml");

    /// The template with the measured values written where it asks for them (the placeholder
    /// lines `# KEY = MEASURE …`).
    fn edited(skip: &str) -> String {
        let values = [
            (
                "joint_limits_deg",
                "[[-120.0, 120.0], [-40.0, 95.0], [5.0, 125.0], [-100.0, 100.0], [-170.0, 170.0]]",
            ),
            ("start_pose_deg", "[0.0, 30.0, 90.0, 0.0, 0.0]"),
            ("expected_wh", "[657.01, 0.0, 340.2]"),
            ("floor_mm", "-146.0"),
        ];
        let mut text = TEMPLATE.to_string();
        for (key, value) in values {
            let placeholder = format!("# {key} = MEASURE");
            let line = text
                .lines()
                .find(|l| l.starts_with(&placeholder))
                .unwrap_or_else(|| panic!("the template asks for {key}"))
                .to_string();
            let written = if key == skip {
                String::new()
            } else {
                format!("{key} = {value}")
            };
            text = text.replace(&line, &written);
        }
        text
    }

    #[test]
    fn the_start_pose_verdict_says_where_the_arm_is_or_what_to_write() {
        let (mut cfg, _) = parse_for_measuring("", "t").unwrap();
        let wh = [657.01, 0.0, 340.2, -30.0, 0.0];
        let unset = super::StartPose::of(&cfg, &wh).unwrap();
        assert_eq!((unset.miss_mm(), unset.at_start()), (None, None));
        assert!(
            unset
                .verdict()
                .ends_with("write it as: serial.expected_wh = [657.01, 0.00, 340.20]"),
            "{}",
            unset.verdict()
        );
        cfg.serial.expected_wh = Some([657.01, 3.0, 338.2]);
        let near = super::StartPose::of(&cfg, &wh).unwrap();
        assert!((near.miss_mm().unwrap() - 13f64.sqrt()).abs() < 1e-3);
        assert_eq!(near.at_start(), Some(true));
        assert!(near
            .verdict()
            .contains("3.6 mm from serial.expected_wh = 657.01,3.00,338.20"));
        assert!(near.verdict().ends_with("the arm is at the start pose"));
        cfg.serial.expected_wh = Some([600.0, 0.0, 340.2]);
        let far = super::StartPose::of(&cfg, &wh).unwrap();
        assert_eq!(far.at_start(), Some(false));
        assert!(
            far.verdict().contains("NOT at the start pose"),
            "{}",
            far.verdict()
        );
        assert_eq!(super::StartPose::of(&cfg, &wh[..2]), None);
    }

    #[test]
    fn the_shipped_template_is_refused_naming_what_to_measure_and_how() {
        let e = parse_for_measuring(TEMPLATE, "lab.toml")
            .map(|(_, u)| u.refusal())
            .expect("the template parses");
        let e = e.expect("refused: nothing measured yet");
        for want in [
            "control.joint_limits_deg",
            "servo-tools arm jog",
            "control.start_pose_deg",
            "serial.expected_wh",
            "servo-tools arm probe",
            "serial.start_position",
            "control.floor_mm",
        ] {
            assert!(e.contains(want), "{want}: {e}");
        }
        // `parse` (what servo runs with) refuses it; the tools' load does not.
        let run = super::super::parse(TEMPLATE, "lab.toml").unwrap_err().0;
        assert!(run.starts_with("config lab.toml: with a real arm"), "{run}");
    }

    #[test]
    fn the_edited_template_loads_and_each_value_left_out_is_refused() {
        super::super::parse(&edited(""), "lab.toml").expect("edited: loads");
        for key in [
            "joint_limits_deg",
            "start_pose_deg",
            "expected_wh",
            "floor_mm",
        ] {
            let e = super::super::parse(&edited(key), "lab.toml").unwrap_err().0;
            assert!(e.contains(&format!(".{key} = ")), "{key}: {e}");
            let others = [
                "joint_limits_deg",
                "start_pose_deg",
                "expected_wh",
                "floor_mm",
            ]
            .into_iter()
            .filter(|k| *k != key);
            for other in others {
                assert!(!e.contains(&format!(".{other} = ")), "{key}: {e}");
            }
        }
        // A taught start position stands in for the WH check.
        let taught = edited("expected_wh").replace("# start_position = 1", "start_position = 1");
        super::super::parse(&taught, "lab.toml").expect("start_position instead of WH");
        // Off hardware nothing is asked: the rig's arm is the simulation's.
        let rig = TEMPLATE.replace(
            "backend = \"v4l\"",
            "backend = \"sim\"\nsocket = \"/tmp/c\"",
        );
        let (_, u) = parse_for_measuring(&rig, "rig.toml").unwrap();
        assert!(u.is_empty(), "{u:?}");
    }
}
