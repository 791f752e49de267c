//! `arm jog`'s `floor` step: the table's height taught with the gripper resting on it, and
//! written into the config as `control.floor_mm` (issue 23 item 3).
//!
//! Owns: the arithmetic of the teach — the table lies where the gripper's lowest point is, at
//! the pose the jog dead-reckons (`WH`'s Z for the tool point, minus how far the gripper's box
//! reaches below the tool point at that pose by the arm's published kinematics) — the check
//! that `WH` agrees with the dead-reckoned pose (else the teach would be wrong: refused), and
//! the comment-keeping write of the one key.
//! Never: moves the arm, writes anything but `control.floor_mm`, or writes a file the
//! firmware's loader would refuse.

use servo::control::FloorSettings;
use servo_hal::arm_geometry::{tool_point, Joints};
use std::path::Path;
use toml_edit::DocumentMut;

/// Largest distance (mm) between `WH`'s tool point and the dead-reckoned one for a teach.
pub const WH_AGREEMENT_MM: f64 = 10.0;

/// What a teach found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Taught {
    /// The table's height, mm (the value of `control.floor_mm`).
    pub floor_mm: f64,
    /// How far the gripper reaches below the tool point at this pose, mm.
    pub below_tool_mm: f64,
}

/// The floor for the arm at dead-reckoned `joints` whose `WH` answered `wh_xyz` (mm), with
/// the gripper of `floor` resting on the table.
pub fn teach(joints: &Joints, wh_xyz: [f64; 3], floor: &FloorSettings) -> Result<Taught, String> {
    let kin = tool_point(joints);
    let off = ((kin[0] - wh_xyz[0]).powi(2)
        + (kin[1] - wh_xyz[1]).powi(2)
        + (kin[2] - wh_xyz[2]).powi(2))
    .sqrt();
    if off.is_nan() || off > WH_AGREEMENT_MM {
        return Err(format!(
            "WH says the tool point is at ({:.1}, {:.1}, {:.1}) mm, the dead-reckoned pose \
             {joints:?} puts it at ({:.1}, {:.1}, {:.1}) mm ({off:.1} mm apart, more than \
             {WH_AGREEMENT_MM} mm): the jog does not know where the arm is (was it at \
             control.start_pose_deg when the jog began?) — nothing taught",
            wh_xyz[0], wh_xyz[1], wh_xyz[2], kin[0], kin[1], kin[2]
        ));
    }
    let below_tool_mm = kin[2] - floor.gripper.lowest_z(joints);
    Ok(Taught {
        floor_mm: wh_xyz[2] - below_tool_mm,
        below_tool_mm,
    })
}

/// Sets `control.floor_mm` in the config file at `path` to `floor_mm` (one decimal), keeping
/// every other byte; the result must load with the firmware's loader, else nothing is written.
pub fn write_floor(path: &Path, floor_mm: f64) -> Result<(), String> {
    let text = servo::files::read_text(path, servo::files::CONFIG)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| format!("{}: not TOML: {e}", path.display()))?;
    let rounded = (floor_mm * 10.0).round() / 10.0;
    let control = doc
        .entry("control")
        .or_insert(toml_edit::table())
        .as_table_like_mut()
        .ok_or_else(|| format!("{}: [control] is not a table", path.display()))?;
    match control.get_mut("floor_mm").and_then(|i| i.as_value_mut()) {
        Some(v) => {
            let decor = v.decor().clone();
            *v = toml_edit::Value::from(rounded);
            *v.decor_mut() = decor;
        }
        None => {
            control.insert("floor_mm", toml_edit::value(rounded));
        }
    }
    let out = doc.to_string();
    let loaded = servo::config::parse(&out, &path.display().to_string())
        .map_err(|e| format!("the config with control.floor_mm = {rounded} would not load: {e}"))?;
    if loaded.control.floor_mm.map(f64::from) != Some(rounded as f32 as f64) {
        return Err("control.floor_mm did not read back as written: nothing written".into());
    }
    crate::console::save::write_atomically(path, out.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo_hal::arm_geometry::GripperGeometry;

    #[test]
    fn the_floor_is_the_gripper_s_lowest_point_where_wh_says_the_tool_is() {
        let j = [0.0, 87.7, 89.0, 1.9, 0.0];
        let kin = tool_point(&j);
        let s = FloorSettings::PROGRAM;
        let t = teach(&j, [kin[0], kin[1], kin[2] + 2.0], &s).unwrap();
        let below = kin[2] - GripperGeometry::DEFAULT.lowest_z(&j);
        assert!((t.below_tool_mm - below).abs() < 1e-9);
        assert!((t.floor_mm - (kin[2] + 2.0 - below)).abs() < 1e-9);
        assert!(
            t.below_tool_mm > 9.0,
            "pointing down: the fingertips, 10 mm"
        );
    }

    #[test]
    fn a_wh_far_from_the_dead_reckoned_pose_teaches_nothing() {
        let j = [0.0, 30.0, 90.0, 0.0, 0.0];
        let kin = tool_point(&j);
        let e = teach(&j, [kin[0] + 30.0, kin[1], kin[2]], &FloorSettings::PROGRAM).unwrap_err();
        assert!(e.contains("nothing taught"), "{e}");
    }

    #[test]
    fn the_write_keeps_the_file_and_sets_one_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("servo.toml");
        let text =
            "# the lab's config\n[control]\n# taught by jog\nfloor_mm = -1.0 # old\ngain = 0.7\n";
        std::fs::write(&path, text).unwrap();
        write_floor(&path, -146.04).unwrap();
        let out = std::fs::read_to_string(&path).unwrap();
        assert_eq!(out, text.replace("-1.0", "-146.0"));
        // A config without the key gets it.
        std::fs::write(&path, "[control]\ngain = 0.7\n").unwrap();
        write_floor(&path, -120.0).unwrap();
        let cfg = servo::config::load(&path).unwrap();
        assert_eq!(cfg.control.floor_mm, Some(-120.0));
        // A value the loader refuses is not written.
        std::fs::write(&path, "[control]\ngain = 0.7\n").unwrap();
        assert!(write_floor(&path, 1e9).is_err());
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "[control]\ngain = 0.7\n"
        );
    }
}
