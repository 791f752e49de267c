use super::*;
use servo::perception::{Marker, Roi};

/// A config as a technician writes one: comments everywhere, sections before and after the
/// markers, a marker table with a trailing comment on a key.
const BEFORE: &str = "\
# Lab rig, camera on the tripod by the window.
[camera]
backend = \"builtin\"   # the simulated rig
width = 640
height = 480

[markers.effector]
# the red disc: hue wraps through 0
hue = [330.0, 30.0]    # widened after the March lighting change
saturation = [0.46, 1.0]
value = [0.12, 1.0]
min_area = 20
";
const AFTER: &str = "
# Control: leave the gain alone.
[control]
gain = 0.5  # thesis value
";

fn settings_of(text: &str) -> PerceptionSettings {
    servo::config::parse(text, "test")
        .expect("loads")
        .perception_settings()
}

#[test]
fn only_the_changed_keys_change_and_the_rest_is_byte_identical() {
    let text = format!("{BEFORE}{AFTER}");
    let mut s = settings_of(&text);
    s.markers[Marker::Effector as usize].hsv.h_min = 340.0;
    s.markers[Marker::Effector as usize].hsv.h_max = 18.5;
    s.markers[Marker::Object as usize].min_area = 35;
    let (out, changed) = edit(&text, "test", &s).unwrap();
    let hue = "hue = [340.0, 18.5]    # widened after the March lighting change\n";
    let expected_head = BEFORE.replace(
        "hue = [330.0, 30.0]    # widened after the March lighting change\n",
        hue,
    );
    assert!(out.starts_with(&expected_head), "{out}");
    assert!(out.ends_with(AFTER), "{out}");
    // The object had no table: it is added beside the effector's, with every key it needs.
    let added = &out[expected_head.len()..out.len() - AFTER.len()];
    assert!(added.starts_with("\n[markers.object]\n"), "{added:?}");
    assert!(added.contains("[markers.object]"), "{added}");
    assert!(added.contains("min_area = 35"), "{added}");
    assert!(added.contains("hue = [80.0, 160.0]"), "{added}");
    assert_eq!(
        changed,
        [
            "markers.effector.hue",
            "markers.object.hue",
            "markers.object.saturation",
            "markers.object.value",
            "markers.object.min_area"
        ]
    );
    assert_eq!(settings_of(&out).markers, s.markers);
}

#[test]
fn nothing_tuned_nothing_changed() {
    let text = format!("{BEFORE}{AFTER}");
    let (out, changed) = edit(&text, "test", &settings_of(&text)).unwrap();
    assert_eq!(out, text);
    assert!(changed.is_empty());
}

#[test]
fn a_roi_is_added_and_removed_and_inline_tables_are_edited_in_place() {
    let text = "[markers]\nfixed = { hue = [200, 260], saturation = [0.47, 1.0], value = [0.12, 1.0], min_area = 20 }\n# end\n";
    let mut s = settings_of(text);
    let roi = Roi {
        x0: 10,
        y0: 20,
        x1: 300,
        y1: 200,
    };
    s.markers[Marker::Fixed as usize].roi = Some(roi);
    let (out, changed) = edit(text, "test", &s).unwrap();
    assert_eq!(changed, ["markers.fixed.roi"]);
    assert!(out.starts_with("[markers]\nfixed = { hue = [200, 260], saturation = [0.47, 1.0], value = [0.12, 1.0], min_area = 20"), "{out}");
    assert!(
        out.ends_with("roi = [10, 20, 300, 200] }\n# end\n"),
        "{out}"
    );
    assert_eq!(settings_of(&out).markers, s.markers);
    s.markers[Marker::Fixed as usize].roi = None;
    let (back, changed) = edit(&out, "test", &s).unwrap();
    assert_eq!(changed, ["markers.fixed.roi"]);
    assert_eq!(settings_of(&back).markers, s.markers);
    assert!(!back.contains("roi"), "{back}");
}

#[test]
fn a_config_that_does_not_load_is_not_saved() {
    let s = PerceptionSettings::default();
    let e = edit("[camera]\nwidth = \"wide\"\n", "lab.toml", &s).unwrap_err();
    assert!(e.contains("does not load") && e.contains("width"), "{e}");
    // Tuned settings the loader would refuse (two markers, one range, no ROIs).
    let mut bad = s;
    bad.markers[2].hsv = bad.markers[0].hsv;
    let e = edit("", "lab.toml", &bad).unwrap_err();
    assert!(
        e.contains("would not load") && e.contains("markers.fixed.roi"),
        "{e}"
    );
}

#[test]
fn saves_go_only_to_the_console_s_own_file_atomically_with_its_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lab.toml");
    let other = dir.path().join("other.toml");
    std::fs::write(&path, format!("{BEFORE}{AFTER}")).unwrap();
    std::fs::write(&other, "").unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();

    let none = check_target(None, None).unwrap_err();
    assert!(
        none.forbidden && none.message.contains("--config"),
        "{none:?}"
    );
    let wrong = check_target(Some(&path), Some(&other)).unwrap_err();
    assert!(
        wrong.forbidden && wrong.message.contains("other.toml"),
        "{wrong:?}"
    );
    let missing = check_target(Some(&path), Some(&dir.path().join("nope.toml")));
    assert!(missing.unwrap_err().forbidden);
    // The same file spelled another way is the same file.
    let spelled = dir.path().join(".").join("lab.toml");
    let target = check_target(Some(&path), Some(&spelled)).unwrap();

    let mut s = settings_of(&std::fs::read_to_string(&path).unwrap());
    s.markers[0].min_area = 44;
    let saved = save(&target, &s).unwrap();
    assert_eq!(saved.changed, ["markers.effector.min_area"]);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text,
        format!("{BEFORE}{AFTER}").replace("min_area = 20", "min_area = 44")
    );
    let mode = std::fs::metadata(&path).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o640);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "no temporary file left: {names:?}");
    assert_eq!(std::fs::read_to_string(&other).unwrap(), "");
}
