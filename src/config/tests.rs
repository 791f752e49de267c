//! Tests of the config loader (moved out of mod.rs: it was past 700 lines).
use super::*;
use servo_hal::camera_controls::ControlRequest;

fn controls(text: &str) -> Result<Vec<ControlRequest>, String> {
    let cfg = parse(text, "t.toml").map_err(|e| e.0)?;
    cfg.camera.controls.requests()
}

#[test]
fn camera_controls_are_required_unless_marked_optional() {
    let r = controls(
        "[camera.controls]\nexposure_auto = 1\nGain = { value = 4, optional = true }\n\
         white_balance_automatic = false\n",
    )
    .expect("valid");
    let by = |n: &str| r.iter().find(|c| c.name == n).expect(n).clone();
    assert_eq!(
        (by("exposure_auto").value, by("exposure_auto").optional),
        (1, false)
    );
    assert_eq!((by("Gain").value, by("Gain").optional), (4, true));
    assert_eq!(by("white_balance_automatic").value, 0);
    assert!(controls("").expect("none").is_empty());
}

#[test]
fn bad_camera_controls_are_named() {
    for (text, needle) in [
        (
            "exposure_absolute = 3000000000",
            "camera.controls.exposure_absolute: 3000000000 is outside",
        ),
        (
            "\"exposure (absolute)\" = 3",
            "camera.controls.exposure (absolute): a control name has only",
        ),
        (
            "gain = \"high\"",
            "camera.controls.gain: expected an integer",
        ),
        (
            "gain = { value = 1, optinal = true }",
            "unknown key `optinal`",
        ),
        (
            "gain = { value = 1, optional = 1 }",
            "camera.controls.gain.optional",
        ),
        (
            "gain = { optional = true }",
            "camera.controls.gain: `value` missing",
        ),
        ("gain = { value = { x = 1 } }", "got a TOML table"),
        ("gain = [1, 2]", "got a TOML array"),
        ("\"a\\nb\" = 1", "camera.controls.a\\nb: a control name"),
        (
            "auto_exposure = 1\nexposure_auto = 1",
            "the same control as camera.controls.auto_exposure",
        ),
    ] {
        let e = controls(&format!("[camera.controls]\n{text}\n")).unwrap_err();
        assert!(e.contains(needle), "{text}: {e}");
        assert!(e.starts_with("config t.toml: "), "{e}");
        assert!(!e.contains('\n'), "one line: {e:?}");
    }
}
