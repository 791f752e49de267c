//! The console's checks over plain HTTP: a click on another marker is not "found" for the
//! one selected, a save refuses overlapping marker ranges and (unless asked to save anyway)
//! a tuning under which a marker is not seen, and says when the values apply; the pixel
//! readout; a recording's timeline (pause, seek).
mod console_support;

use console_support::{get, grab_rig_frame, post, start};
use serde_json::{json, Value};
use std::path::Path;

const CONFIG: &str = "\
[camera]
backend = \"builtin\"
";

fn frame_console(dir: &Path) -> (console_support::Console, Vec<(String, f64, f64)>) {
    let (raw, grabbed) = grab_rig_frame(dir);
    let config = dir.join("lab.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let c = start(&[
        "--frame",
        raw.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    (c, grabbed)
}

fn at(grabbed: &[(String, f64, f64)], name: &str) -> (u16, u16) {
    let g = grabbed.iter().find(|g| g.0 == name).unwrap();
    (g.1.round() as u16, g.2.round() as u16)
}

#[test]
fn a_click_on_the_effector_with_object_selected_is_not_found_nor_applied() {
    let dir = tempfile::tempdir().unwrap();
    let (c, grabbed) = frame_console(dir.path());
    let (x, y) = at(&grabbed, "effector");
    let p = post(
        &c,
        "/api/propose",
        &json!({"marker": "object", "x": x, "y": y}),
    );
    assert_eq!(p.status, 200);
    let p = p.json();
    assert_eq!(p["apply"], json!(false), "{p}");
    assert_eq!(p["taken_by"], json!("effector"), "{p}");
    let msg = p["message"].as_str().unwrap();
    assert!(
        msg.starts_with("not applied: the pixel at") && msg.contains("is on the effector"),
        "{msg}"
    );
    // The same click for the effector itself is applied.
    let p = post(
        &c,
        "/api/propose",
        &json!({"marker": "effector", "x": x, "y": y}),
    )
    .json();
    assert_eq!(
        (p["apply"].clone(), p["taken_by"].clone()),
        (json!(true), Value::Null),
        "{p}"
    );
}

fn tune(c: &console_support::Console, marker: &str, hue: [f64; 2]) -> Value {
    let (s, v) = match marker {
        "object" => ([0.4, 1.0], [0.12, 1.0]),
        _ => ([0.46, 1.0], [0.12, 1.0]),
    };
    let t = json!({"marker": marker, "hue": hue, "saturation": s, "value": v, "min_area": 20, "roi": null});
    let r = post(c, "/api/tuning", &t);
    assert_eq!(r.status, 200, "{:?}", String::from_utf8_lossy(&r.body));
    r.json()
}

#[test]
fn save_refuses_overlapping_ranges_and_a_lost_marker_unless_anyway_and_says_when_it_applies() {
    let dir = tempfile::tempdir().unwrap();
    let (c, _) = frame_console(dir.path());
    let config = dir.path().join("lab.toml");
    // A red object range: it shares colours with the red effector.
    let live = tune(&c, "object", [345.0, 15.0]);
    let overlaps = live["overlaps"].as_array().unwrap();
    assert_eq!(overlaps.len(), 1, "{live}");
    let r = post(&c, "/api/save", &json!({}));
    let e = r.json();
    assert_eq!(
        (r.status, e["field"].as_str()),
        (409, Some("markers")),
        "{e}"
    );
    let msg = e["error"].as_str().unwrap();
    assert!(
        msg.starts_with("not saved: markers.object (hue 345–15°")
            && msg.contains("shares colours with markers.effector"),
        "{msg}"
    );
    assert_eq!(std::fs::read_to_string(&config).unwrap(), CONFIG);
    // A green range apart from the others that finds no cube: "seen: no" is refused …
    let live = tune(&c, "object", [165.0, 195.0]);
    assert_eq!(live["markers"]["object"]["found"], json!(false));
    assert_eq!(live["overlaps"], json!([]));
    let r = post(&c, "/api/save", &json!({}));
    let e = r.json();
    assert_eq!(
        (r.status, e["field"].as_str()),
        (409, Some("anyway")),
        "{e}"
    );
    let msg = e["error"].as_str().unwrap();
    assert!(
        msg.contains("the current frame shows no object (seen: no)") && msg.contains("save anyway"),
        "{msg}"
    );
    assert_eq!(std::fs::read_to_string(&config).unwrap(), CONFIG);
    // … unless the operator saves anyway.
    let r = post(&c, "/api/save", &json!({"anyway": true}));
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let msg = r.json()["message"].as_str().unwrap().to_string();
    assert!(
        msg.contains("saved anyway: with these settings the current frame shows no object")
            && msg.contains("servo reads it when it next starts"),
        "{msg}"
    );
    assert!(std::fs::read_to_string(&config)
        .unwrap()
        .contains("[markers.object]"));
    // Every marker seen: saved, and said so.
    tune(&c, "object", [80.0, 160.0]);
    let r = post(&c, "/api/save", &json!({}));
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let msg = r.json()["message"].as_str().unwrap().to_string();
    assert!(
        msg.contains("every marker is seen in the current frame")
            && msg.contains("a running servo keeps the markers it started with"),
        "{msg}"
    );
    let bad = post(&c, "/api/save", &json!({"anyway": "yes"}));
    assert_eq!(
        (bad.status, bad.json()["field"].as_str()),
        (400, Some("anyway"))
    );
}

#[test]
fn the_pixel_readout_gives_hsv_class_and_ranges_as_perception_sees_them() {
    let dir = tempfile::tempdir().unwrap();
    let (c, grabbed) = frame_console(dir.path());
    let (x, y) = at(&grabbed, "effector");
    let p = get(&c.addr, &format!("/api/pixel?x={x}&y={y}"));
    assert_eq!(p.status, 200);
    let p = p.json();
    assert_eq!(p["markers"], json!(["effector"]), "{p}");
    assert_eq!(p["in_range"], json!(["effector"]), "{p}");
    let h = p["hsv"][0].as_f64().unwrap();
    assert!(!(30.0..330.0).contains(&h), "red: {p}");
    let (ox, oy) = at(&grabbed, "object");
    let p = get(&c.addr, &format!("/api/pixel?x={ox}&y={oy}")).json();
    assert_eq!(p["markers"], json!(["object"]), "{p}");
    // The background: no class, in no range.
    let p = get(&c.addr, "/api/pixel?x=2&y=2").json();
    assert_eq!(
        (p["markers"].clone(), p["in_range"].clone()),
        (json!([]), json!([])),
        "{p}"
    );
    for (q, field) in [
        ("x=640&y=2", "x"),
        ("x=2", "y"),
        ("x=a&y=2", "x"),
        ("x=1&y=1&z=1", "z"),
    ] {
        let r = get(&c.addr, &format!("/api/pixel?{q}"));
        assert_eq!(
            (r.status, r.json()["field"].as_str()),
            (400, Some(field)),
            "{q}"
        );
    }
    // A frame is no recording: no timeline.
    assert_eq!(get(&c.addr, "/api/state").json()["playback"], Value::Null);
    assert_eq!(
        post(&c, "/api/playback", &json!({"playing": false})).status,
        404
    );
}

/// Asks /api/live until its frame is at `position` of the recording.
fn live_at(c: &console_support::Console, position: u64) -> Value {
    loop {
        let live = get(&c.addr, "/api/live").json();
        if live["position"].as_u64() == Some(position) {
            return live;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

#[test]
fn a_recording_pauses_and_seeks_and_a_paused_frame_stays() {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/recordings/frames_small");
    let config = dir.join("made_with.toml");
    // The file itself, not only its directory.
    let file = dir.join("run.srec");
    let c = start(&[
        "--recording",
        file.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(state["playback"]["frames"], json!(12), "{state}");
    let r = post(
        &c,
        "/api/playback",
        &json!({"playing": false, "position": 5}),
    );
    assert_eq!(r.status, 200);
    assert_eq!(
        r.json(),
        json!({"frames": 12, "playing": false, "position": 5})
    );
    let five = live_at(&c, 5);
    // Paused: the next frame the source puts is the one sought, and only that one.
    post(&c, "/api/playback", &json!({"position": 7}));
    let seven = live_at(&c, 7);
    assert_eq!(
        seven["frame"].as_u64().unwrap(),
        five["frame"].as_u64().unwrap() + 1,
        "paused, a frame was put besides the one sought"
    );
    assert_ne!(seven["seq"], five["seq"]);
    // Playing again: it moves on from there.
    post(&c, "/api/playback", &json!({"playing": true}));
    live_at(&c, 8);
    for (body, field) in [
        (json!({"position": 12}), "position"),
        (json!({"playing": 1}), "playing"),
        (json!({"rate": 2}), "rate"),
    ] {
        let r = post(&c, "/api/playback", &body);
        assert_eq!(
            (r.status, r.json()["field"].as_str()),
            (400, Some(field)),
            "{body}"
        );
    }
}
