//! `servo-tools console` over plain HTTP (no browser): the page and its policy, the live
//! view against `camera grab`'s numbers, tuning and its input checks, the click proposal,
//! the save (only to its own file, the rest byte-identical), the listen rule, and that the
//! console has no path to the serial port.
mod console_support;

use console_support::feed::{error_at, FakeServo};
use console_support::{get, grab_rig_frame, post, refused, request, start, wait_run};
use serde_json::{json, Value};
use std::path::Path;

/// A lab config with comments around and inside the markers.
const HEAD: &str = "\
# Lab rig: built-in simulation for the console tests.
[camera]
backend = \"builtin\"  # no hardware here

[markers.effector]
# red disc, hue wraps through 0
hue = [330.0, 30.0]   # keep wide: the window light
saturation = [0.46, 1.0]
value = [0.12, 1.0]
min_area = 20
";
const TAIL: &str = "
# the rest is the thesis's
[control]
gain = 0.5   # do not touch
";

fn marker<'a>(live: &'a Value, name: &str) -> &'a Value {
    &live["markers"][name]
}

#[test]
fn the_page_and_its_assets_are_served_under_a_strict_policy() {
    let c = start(&[]);
    let page = get(&c.addr, "/");
    assert_eq!(page.status, 200);
    assert!(page
        .header("Content-Type")
        .unwrap()
        .starts_with("text/html"));
    let html = String::from_utf8_lossy(&page.body);
    assert!(html.contains("<script src=\"/console.js\">"), "{html}");
    let csp = page.header("Content-Security-Policy").unwrap();
    assert!(
        csp.contains("default-src 'self'") && csp.contains("img-src 'self' data:"),
        "{csp}"
    );
    for asset in ["/console.js", "/console.css"] {
        let a = get(&c.addr, asset);
        assert_eq!(a.status, 200, "{asset}");
        assert!(!a.body.is_empty());
    }
    let missing = get(&c.addr, "/etc/passwd");
    assert_eq!(
        (missing.status, missing.json()["field"].as_str()),
        (404, Some("path"))
    );
    let wrong = post(&c, "/api/live", &json!({}));
    assert_eq!(wrong.status, 405);
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(state["config"], Value::Null);
    assert!(
        state["source"].as_str().unwrap().contains("built-in rig"),
        "{state}"
    );
    assert_eq!(
        state["tuning"]["markers"]["effector"]["hue"],
        json!([330.0, 30.0])
    );
}

#[test]
fn the_live_view_shows_the_three_markers_where_camera_grab_finds_them() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, grabbed) = grab_rig_frame(dir.path());
    assert_eq!(grabbed.len(), 3, "{grabbed:?}");
    let c = start(&["--frame", raw.to_str().unwrap()]);
    let live = get(&c.addr, "/api/live");
    assert_eq!(live.status, 200);
    let live = live.json();
    assert_eq!(
        (live["width"].as_u64(), live["height"].as_u64()),
        (Some(640), Some(480))
    );
    assert!(live["image"]
        .as_str()
        .unwrap()
        .starts_with("data:image/png;base64,"));
    for (name, x, y) in &grabbed {
        let m = marker(&live, name);
        assert_eq!(m["found"], json!(true), "{name}: {m}");
        let b = &m["blob"];
        assert!(
            (b["cx"].as_f64().unwrap() - x).abs() < 0.01,
            "{name}: {b} vs {x}"
        );
        assert!(
            (b["cy"].as_f64().unwrap() - y).abs() < 0.01,
            "{name}: {b} vs {y}"
        );
        // The mask is the class's pixels: at least the chosen blob's.
        let (area, mask) = (
            b["area"].as_u64().unwrap(),
            m["mask_pixels"].as_u64().unwrap(),
        );
        assert!(
            mask >= area && mask <= area + area / 10 + 20,
            "{name}: mask {mask}, area {area}"
        );
    }
}

#[test]
fn tuning_changes_the_mask_and_every_bad_input_names_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, _) = grab_rig_frame(dir.path());
    let c = start(&["--frame", raw.to_str().unwrap()]);
    let before = get(&c.addr, "/api/live").json();
    let object = marker(&before, "object").clone();
    let pixels = object["mask_pixels"].as_u64().unwrap();
    assert!(pixels > 200, "{object}");
    let mut t = object["settings"].clone();
    t["marker"] = json!("object");
    // A hue range beside the cube's (about 129°): no pixel of it is left.
    t["hue"] = json!([160, 200]);
    let narrow = post(&c, "/api/tuning", &t);
    assert_eq!(narrow.status, 200);
    let narrow = narrow.json();
    assert!(narrow["generation"].as_u64() > before["generation"].as_u64());
    assert_eq!(marker(&narrow, "object")["mask_pixels"], json!(0));
    assert_eq!(marker(&narrow, "object")["found"], json!(false));
    assert_eq!(
        marker(&narrow, "effector")["mask_pixels"],
        marker(&before, "effector")["mask_pixels"]
    );
    // Half the range: the cube is still found, with no more pixels than before.
    t["hue"] = json!([115, 145]);
    let half = post(&c, "/api/tuning", &t).json();
    let half_px = marker(&half, "object")["mask_pixels"].as_u64().unwrap();
    assert!(half_px > 0 && half_px <= pixels, "{half_px} of {pixels}");
    t["hue"] = object["settings"]["hue"].clone();
    let back = post(&c, "/api/tuning", &t).json();
    assert_eq!(
        marker(&back, "object")["mask_pixels"].as_u64(),
        Some(pixels)
    );

    for (patch, field) in [
        (json!({"hue": [10, 400]}), "markers.object.hue"),
        (
            json!({"saturation": [0.9, 0.1]}),
            "markers.object.saturation",
        ),
        (json!({"min_area": -3}), "markers.object.min_area"),
        (json!({"roi": [0, 0, 700, 100]}), "markers.object.roi"),
        (json!({"marker": "arm"}), "marker"),
        (json!({"speed": 10}), "speed"),
    ] {
        let mut bad = t.clone();
        for (k, v) in patch.as_object().unwrap() {
            bad[k] = v.clone();
        }
        let a = post(&c, "/api/tuning", &bad);
        assert_eq!(a.status, 400, "{patch}");
        let e = a.json();
        assert_eq!(e["field"], json!(field), "{e}");
        assert!(e["error"].as_str().unwrap().starts_with(field), "{e}");
    }
    let form = request(
        &c.addr,
        "POST",
        "/api/tuning",
        &[
            ("Content-Type", "application/x-www-form-urlencoded"),
            ("X-Console-Token", &c.token),
        ],
        b"a=1",
    );
    assert_eq!(form.status, 415);
    let cross = request(
        &c.addr,
        "POST",
        "/api/tuning",
        &[
            ("Content-Type", "application/json"),
            ("Origin", "http://evil.example"),
            ("X-Console-Token", &c.token),
        ],
        t.to_string().as_bytes(),
    );
    assert_eq!(
        (cross.status, cross.json()["field"].as_str()),
        (403, Some("Origin"))
    );
    let rebound = request(
        &c.addr,
        "GET",
        "/api/live",
        &[("Host", "evil.example:8090")],
        b"",
    );
    assert_eq!(
        (rebound.status, rebound.json()["field"].as_str()),
        (403, Some("Host"))
    );
    let big = vec![b' '; 70 * 1024];
    let huge = request(
        &c.addr,
        "POST",
        "/api/tuning",
        &[
            ("Content-Type", "application/json"),
            ("X-Console-Token", &c.token),
        ],
        &big,
    );
    assert_eq!(huge.status, 413);
    let broken = request(
        &c.addr,
        "POST",
        "/api/tuning",
        &[
            ("Content-Type", "application/json"),
            ("X-Console-Token", &c.token),
        ],
        b"{\"marker\":",
    );
    assert_eq!(
        (broken.status, broken.json()["field"].as_str()),
        (400, Some("body"))
    );
    // Nothing bad was taken: the tuning is the last good one.
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(
        state["tuning"]["markers"]["object"]["hue"],
        object["settings"]["hue"]
    );
}

#[test]
fn a_click_on_the_effector_proposes_a_range_that_finds_it() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, grabbed) = grab_rig_frame(dir.path());
    let (_, x, y) = grabbed.iter().find(|g| g.0 == "effector").unwrap().clone();
    let c = start(&["--frame", raw.to_str().unwrap()]);
    let p = post(
        &c,
        "/api/propose",
        &json!({"marker": "effector", "x": x, "y": y}),
    );
    assert_eq!(p.status, 200);
    let p = p.json();
    assert_eq!(p["finds"]["at_click"], json!(true), "{p}");
    let b = &p["finds"]["blob"];
    assert!((b["cx"].as_f64().unwrap() - x).abs() < 1.0, "{p}");
    let hue = p["proposal"]["hue"].as_array().unwrap();
    assert!(
        hue[0].as_f64().unwrap() > hue[1].as_f64().unwrap(),
        "red wraps: {p}"
    );
    // A proposal is only a proposal: the tuning is unchanged until the page applies it.
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(
        state["tuning"]["markers"]["effector"]["hue"],
        json!([330.0, 30.0])
    );
    let grey = post(
        &c,
        "/api/propose",
        &json!({"marker": "effector", "x": 5, "y": 5}),
    );
    assert_eq!(grey.status, 400);
    assert!(grey.json()["error"].as_str().unwrap().contains("grey"));
    let out = post(
        &c,
        "/api/propose",
        &json!({"marker": "effector", "x": 640, "y": 5}),
    );
    assert_eq!((out.status, out.json()["field"].as_str()), (400, Some("x")));
}

fn write_config(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("lab.toml");
    std::fs::write(&path, format!("{HEAD}{TAIL}")).unwrap();
    path
}

#[test]
fn save_writes_the_markers_into_its_own_config_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_config(dir.path());
    let other = dir.path().join("other.toml");
    std::fs::write(&other, "# someone else's\n").unwrap();
    let c = start(&["--config", path.to_str().unwrap()]);
    let t = json!({"marker": "effector", "hue": [335, 25], "saturation": [0.5, 1], "value": [0.12, 1], "min_area": 25, "roi": null});
    assert_eq!(post(&c, "/api/tuning", &t).status, 200);
    let refused = post(&c, "/api/save", &json!({"path": other.to_str().unwrap()}));
    assert_eq!(refused.status, 403);
    assert!(refused.json()["error"]
        .as_str()
        .unwrap()
        .contains("not the config"));
    assert_eq!(
        std::fs::read_to_string(&other).unwrap(),
        "# someone else's\n"
    );
    let saved = post(&c, "/api/save", &json!({"path": path.to_str().unwrap()}));
    assert_eq!(
        saved.status,
        200,
        "{}",
        String::from_utf8_lossy(&saved.body)
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let expected = HEAD
        .replace("hue = [330.0, 30.0]   #", "hue = [335.0, 25.0]   #")
        .replace("saturation = [0.46, 1.0]", "saturation = [0.5, 1.0]")
        .replace("min_area = 20", "min_area = 25");
    assert_eq!(text, format!("{expected}{TAIL}"));
    // The firmware's loader (what `servo --config FILE --print-config` runs) takes it.
    let cfg = servo::config::load(&path).expect("the saved config loads");
    assert_eq!(cfg.markers.effector.hue, [335.0, 25.0]);
    assert_eq!(cfg.markers.effector.min_area, 25);
    assert_eq!(cfg.control.gain, 0.5);

    let without = start(&[]);
    let no = post(&without, "/api/save", &json!({}));
    assert_eq!(no.status, 403);
    assert!(no.json()["error"].as_str().unwrap().contains("--config"));
}

#[test]
fn only_loopback_unless_allowed_and_bad_sources_are_named() {
    let (code, err) = refused(&["--listen", "0.0.0.0:0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--allow-remote") && err.contains("loopback"),
        "{err}"
    );
    // Allowed, it needs --allow-host and warns: `console_access.rs`.
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.yuyv");
    std::fs::write(&short, [0u8; 100]).unwrap();
    let (code, err) = refused(&["--frame", short.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--frame") && err.contains("614400"), "{err}");
    let (code, err) = refused(&["--recording", dir.path().to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("run.srec"), "{err}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[markers.effector]\nhue = [330.0, 30.0]\n").unwrap();
    let (code, err) = refused(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("bad.toml"), "{err}");
}

/// The console never reaches the arm: none of its sources names the serial port, the byte
/// link to the arm, or the rig's PTY.
#[test]
fn the_console_has_no_path_to_the_serial_port() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/console");
    let mut files = vec![dir.clone()];
    let mut checked = 0;
    while let Some(p) = files.pop() {
        if p.is_dir() {
            files.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
            continue;
        }
        if p.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let code: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        for word in [
            "serialport",
            "servo_hal::serial",
            "ByteLink",
            "LockstepLink",
            "rig::Rig",
            "Rig::start",
            "serial_path",
            "openpty",
            "TTYPort",
        ] {
            assert!(!code.contains(word), "{} names {word:?}", p.display());
        }
        checked += 1;
    }
    assert!(
        checked >= 10,
        "only {checked} files under {}",
        dir.display()
    );
}

#[test]
fn the_run_view_follows_a_feed_says_when_no_servo_runs_and_picks_up_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, _) = grab_rig_frame(dir.path());
    let frame = std::fs::read(&raw).unwrap();
    let socket = dir.path().join("feed.sock");
    let c = start(&["--feed", socket.to_str().unwrap()]);
    let r = get(&c.addr, "/api/run").json();
    assert_eq!(r["connected"], json!(false));
    assert!(
        r["status"].as_str().unwrap().contains("no servo running"),
        "{r}"
    );
    assert_eq!(r["snapshot"], Value::Null);

    let mut servo = FakeServo::listen(&socket, frame.clone(), 640, 480);
    for i in 1..=3u32 {
        servo.publish_iteration(i);
        let r = wait_run(&c.addr, |r| r["snapshot"]["iteration"] == json!(i));
        assert_eq!(r["connected"], json!(true), "{r}");
        let h = r["history"].as_array().unwrap();
        assert_eq!(h.len(), i as usize, "{r}");
        let last = h.last().unwrap()[1].as_f64().unwrap();
        assert!((last - f64::from(error_at(i))).abs() < 1e-3, "{r}");
        let s = &r["snapshot"];
        assert!(s["image"]
            .as_str()
            .unwrap()
            .starts_with("data:image/png;base64,"));
        assert_eq!(s["markers"]["effector"]["found"], json!(true));
        assert!((s["error_px"].as_f64().unwrap() - f64::from(error_at(i))).abs() < 1e-3);
        assert_eq!(
            s["command"],
            json!(format!("MJ +0.00,+{i}.00,+0.00,+0.00,+0.00; ER"))
        );
    }
    servo.publish_result("result: converged iterations=3 error_px=8.9 frames=103");
    let r = wait_run(&c.addr, |r| r["connected"] == json!(false));
    assert_eq!(
        r["result"],
        json!("result: converged iterations=3 error_px=8.9 frames=103")
    );
    assert!(
        r["status"].as_str().unwrap().starts_with("servo ended"),
        "{r}"
    );
    // Issue 25: the page colours the status by this (a converged run is not an error).
    assert_eq!(r["outcome"], json!("converged"), "{r}");
    // The last message had no frame: the last frame stays on show.
    assert!(r["snapshot"]["image"].is_string(), "{r}");
    drop(servo);

    // servo restarted: a new run, its history from the start.
    let mut again = FakeServo::listen(&socket, frame, 640, 480);
    again.publish_iteration(1);
    let r = wait_run(&c.addr, |r| {
        r["connected"] == json!(true) && r["snapshot"]["iteration"] == json!(1)
    });
    assert_eq!(r["history"].as_array().unwrap().len(), 1);
    assert_eq!(r["result"], Value::Null);
    drop(again);
    let r = wait_run(&c.addr, |r| r["connected"] == json!(false));
    assert!(
        r["status"]
            .as_str()
            .unwrap()
            .contains("servo stopped publishing"),
        "{r}"
    );

    // Something else on the socket is named as such; a bad query names its field.
    std::fs::remove_file(&socket).ok();
    let other = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    let (mut s, _) = other.accept().unwrap();
    std::io::Write::write_all(&mut s, b"HTTP/1.1 200 OK\r\n").unwrap();
    drop(s);
    let r = wait_run(&c.addr, |r| {
        r["status"].as_str().unwrap().contains("not a servo feed")
    });
    assert_eq!(r["connected"], json!(false));
    let bad = get(&c.addr, "/api/run?after=soon");
    assert_eq!(
        (bad.status, bad.json()["field"].as_str()),
        (400, Some("after"))
    );
}

#[test]
fn a_recording_s_frames_are_shown_at_its_size() {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/recordings/frames_small");
    let (rec, config) = (dir.to_str().unwrap(), dir.join("made_with.toml"));
    let c = start(&["--recording", rec, "--config", config.to_str().unwrap()]);
    let state = get(&c.addr, "/api/state").json();
    assert!(
        state["source"].as_str().unwrap().ends_with("(12 frames)"),
        "{state}"
    );
    let live = get(&c.addr, "/api/live").json();
    assert_eq!(
        (live["width"].as_u64(), live["height"].as_u64()),
        (Some(160), Some(120))
    );
    assert!(live["frame"].as_u64().unwrap() >= 1);
    // The cube and the fixed mark stand still in every frame (the effector disc, ~14 px at
    // this size, may fall under the default 20 px minimum area).
    for m in ["object", "fixed"] {
        assert_eq!(marker(&live, m)["found"], json!(true), "{m}");
    }
    // With the default 640x480 camera the recording's frames do not fit: said so, by key.
    let (code, err) = refused(&["--recording", rec]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("160x120") && err.contains("camera.width"),
        "{err}"
    );
}

#[test]
fn run_only_opens_no_camera_and_still_follows_the_feed() {
    // The lab case: servo streams from the V4L2 camera (one streamer at a time), the
    // console watches its run without touching the camera.
    let dir = tempfile::tempdir().unwrap();
    let (raw, _) = grab_rig_frame(dir.path());
    let frame = std::fs::read(&raw).unwrap();
    let socket = dir.path().join("feed.sock");
    let c = start(&["--run-only", "--feed", socket.to_str().unwrap()]);
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(state["source"], json!("none (--run-only)"), "{state}");
    let live = get(&c.addr, "/api/live");
    assert_eq!(live.status, 503);
    let why = live.json()["error"].as_str().unwrap().to_string();
    assert!(why.contains("--run-only"), "{why}");

    let mut servo = FakeServo::listen(&socket, frame, 640, 480);
    servo.publish_iteration(1);
    let r = wait_run(&c.addr, |r| r["snapshot"]["iteration"] == json!(1));
    assert_eq!(r["connected"], json!(true), "{r}");

    let (code, err) = refused(&["--run-only", "--frame", raw.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--run-only") && err.contains("--frame"),
        "{err}"
    );
}
