//! The console's page in a real browser (headless Chromium, Debian's `chromium`): it loads
//! and shows the three markers found on a rig frame, a hue control changes the mask, a click
//! on the effector proposes a range that finds it, save writes a config `servo
//! --print-config` accepts with the rest of the file byte-identical, the run view follows a
//! feed to its result, the legend, labels kept apart, the pixel readout, zoom, a refused
//! click on another marker, and a recording's timeline. Screenshots of each view are kept under
//! `target/tmp/console_browser/` (see `SHOTS`).
//!
//! Run: `cargo test -p servo-tools --features browser-tests --test console_browser` (needs
//! /usr/bin/chromium, or CHROMIUM=PATH, and the `servo` binary built beside servo-tools:
//! `cargo build --bin servo`). `.ci/run` installs Chromium and runs it.
mod browser_page;
mod console_support;

use browser_page::*;
use console_support::feed::{error_at, FakeServo};
use console_support::{grab_rig_frame, start, TOOLS};
use headless_chrome::browser::tab::point::Point;
use headless_chrome::Tab;
use serde_json::json;
use std::path::Path;
use std::process::{Command, Stdio};

const HEAD: &str = "\
# Lab rig for the browser test: built-in simulation.
[camera]
backend = \"builtin\"   # no hardware

[markers.effector]
# the red disc
hue = [330.0, 30.0]   # wraps through 0
saturation = [0.46, 1.0]
value = [0.12, 1.0]
min_area = 20
";
const TAIL: &str = "
# keep the thesis gain
[control]
gain = 0.5  # as in chapter 5
";

#[test]
fn live_view_tuning_click_and_save_in_a_real_browser() {
    let _one = ONE_BROWSER.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (raw, grabbed) = grab_rig_frame(dir.path());
    let config = dir.path().join("lab.toml");
    std::fs::write(&config, format!("{HEAD}{TAIL}")).unwrap();
    let console = start(&[
        "--config",
        config.to_str().unwrap(),
        "--frame",
        raw.to_str().unwrap(),
    ]);
    let browser = browser();
    let tab = browser.new_tab().expect("tab");
    // Opened without the token the page shows, but no change is taken.
    tab.navigate_to(&format!("http://{}/", console.addr))
        .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    wait_for(&tab, "window.consoleView.live !== null");
    assert!(
        text(&tab, "about").contains("no token"),
        "{}",
        text(&tab, "about")
    );
    set_control(&tab, "h-min", 100.0, "input");
    wait_for(
        &tab,
        "document.getElementById('tune-msg').textContent.includes('token')",
    );
    assert_eq!(
        eval(&tab, "window.consoleView.live.generation"),
        json!(1),
        "a tuning was taken without the token"
    );

    // Opened at the address the console printed (`open: …?token=…`): the token leaves the
    // address bar and every change carries it.
    let open = format!("open: http://{}/?token={}", console.addr, console.token);
    assert!(console.banner.contains(&open), "{:?}", console.banner);
    tab.navigate_to(open.strip_prefix("open: ").unwrap())
        .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    // It loads and shows the three markers where `camera grab` found them.
    wait_for(
        &tab,
        "window.consoleView.live !== null && document.body.dataset.liveGeneration === '1'",
    );
    assert_eq!(eval(&tab, "location.search"), json!(""));
    for (name, x, y) in &grabbed {
        assert_eq!(text(&tab, &format!("{name}-found")), "yes", "{name}");
        assert_eq!(
            text(&tab, &format!("{name}-centroid")),
            format!("({x:.2}, {y:.2})"),
            "{name}"
        );
        let shown = shown_mask_pixels(&tab, name);
        assert_eq!(
            text(&tab, &format!("{name}-mask")),
            shown.to_string(),
            "{name}"
        );
        let area: u64 = text(&tab, &format!("{name}-area")).parse().unwrap();
        assert!(shown >= area, "{name}: mask {shown} < area {area}");
    }
    assert!(text(&tab, "about").contains("lab.toml"));
    shot(&tab, "console_live.png");

    // A hue control moves the mask: the cube's pixels leave it, come back in part, then all.
    select_marker(&tab, "object");
    let object_px = shown_mask_pixels(&tab, "object");
    assert!(object_px > 200, "{object_px}");
    set_control(&tab, "h-max", 200.0, "input");
    set_control(&tab, "h-min", 160.0, "input");
    let live = wait_hue(&tab, "object", [160.0, 200.0]);
    assert_eq!(live["markers"]["object"]["found"], json!(false));
    assert_eq!(shown_mask_pixels(&tab, "object"), 0);
    assert_eq!(text(&tab, "object-found"), "no");
    shot(&tab, "console_tuned_away.png");
    set_control(&tab, "h-min", 115.0, "input");
    set_control(&tab, "h-max", 145.0, "input");
    wait_hue(&tab, "object", [115.0, 145.0]);
    let part = shown_mask_pixels(&tab, "object");
    assert!(part > 0 && part <= object_px, "{part} of {object_px}");
    set_control(&tab, "h-min", 80.0, "input");
    set_control(&tab, "h-max", 160.0, "input");
    wait_hue(&tab, "object", [80.0, 160.0]);
    assert_eq!(shown_mask_pixels(&tab, "object"), object_px);

    // A click on the effector proposes a range that finds it (after its range was lost).
    let (_, ex, ey) = grabbed.iter().find(|g| g.0 == "effector").unwrap().clone();
    select_marker(&tab, "effector");
    set_control(&tab, "h-min", 60.0, "input");
    set_control(&tab, "h-max", 70.0, "input");
    wait_hue(&tab, "effector", [60.0, 70.0]);
    assert_eq!(text(&tab, "effector-found"), "no");
    // Where the effector's pixel is on the screen, scrolled into the middle of the view.
    tab.click_point(screen_point(&tab, ex.round(), ey.round()))
        .expect("click on the effector");
    wait_for(
        &tab,
        "document.body.dataset.proposals === '1' && window.consoleView.live.markers.effector.found && \
         window.consoleView.live.markers.effector.settings.hue[0] !== 60",
    );
    let msg = text(&tab, "propose-msg");
    assert!(msg.contains("it finds the effector"), "{msg}");
    let live = eval(&tab, "window.consoleView.live");
    let b = &live["markers"]["effector"]["blob"];
    assert!(
        (b["cx"].as_f64().unwrap() - ex).abs() < 1.0
            && (b["cy"].as_f64().unwrap() - ey).abs() < 1.0,
        "{b}"
    );
    let proposal = live["markers"]["effector"]["settings"].clone();
    shot(&tab, "console_proposed.png");

    // Save: the markers into lab.toml, the rest of it byte-identical, and servo accepts it.
    tab.find_element("#save")
        .expect("save button")
        .click()
        .expect("click save");
    wait_for(&tab, "document.body.dataset.saves === '1'");
    let saved_msg = text(&tab, "save-msg");
    assert!(saved_msg.starts_with("saved"), "{saved_msg}");
    let saved = std::fs::read_to_string(&config).unwrap();
    let head = HEAD.split_once("[markers.effector]\n").unwrap().0;
    assert!(
        saved.starts_with(&format!(
            "{head}[markers.effector]\n# the red disc\nhue = ["
        )),
        "{saved}"
    );
    assert!(saved.contains("]   # wraps through 0\n"), "{saved}");
    assert!(
        saved.ends_with(&format!("min_area = 20\n{TAIL}")),
        "{saved}"
    );
    assert_ne!(saved, format!("{HEAD}{TAIL}"));
    let servo = Path::new(TOOLS).with_file_name("servo");
    assert!(
        servo.exists(),
        "{} missing: cargo build --bin servo first",
        servo.display()
    );
    let printed = Command::new(&servo)
        .args(["--config"])
        .arg(&config)
        .arg("--print-config")
        .output()
        .expect("servo --print-config");
    let out = String::from_utf8_lossy(&printed.stdout);
    assert_eq!(
        printed.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    let printed: toml::Value = toml::from_str(&out).expect("print-config is TOML");
    let hue = &printed["markers"]["effector"]["hue"];
    let want = proposal["hue"].as_array().unwrap();
    for i in 0..2 {
        assert!(
            (hue[i].as_float().unwrap() - want[i].as_f64().unwrap()).abs() < 1e-6,
            "{hue:?} vs {want:?}"
        );
    }
    assert_eq!(printed["control"]["gain"].as_float(), Some(0.5));
    drop(tab);
    drop(browser);
    drop(console);
}

#[test]
fn the_run_view_follows_a_feed_to_its_result_in_a_real_browser() {
    let _one = ONE_BROWSER.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (raw, _) = grab_rig_frame(dir.path());
    let socket = dir.path().join("feed.sock");
    let console = start(&["--feed", socket.to_str().unwrap()]);
    let browser = browser();
    let tab = browser.new_tab().expect("tab");
    tab.navigate_to(&format!(
        "http://{}/?token={}#run",
        console.addr, console.token
    ))
    .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    wait_for(
        &tab,
        "document.getElementById('run-servo').textContent === 'not running'",
    );
    assert!(
        text(&tab, "run-status").contains("no servo running"),
        "{}",
        text(&tab, "run-status")
    );
    let mut servo = FakeServo::listen(&socket, std::fs::read(&raw).unwrap(), 640, 480);
    for i in 1..=5u32 {
        servo.publish_iteration(i);
        wait_for(
            &tab,
            &format!("document.getElementById('run-iteration').textContent === '{i}'"),
        );
        assert_eq!(text(&tab, "run-error"), format!("{:.2}", error_at(i)));
        assert_eq!(
            eval(&tab, "document.querySelectorAll('#run-plot circle').length"),
            json!(i)
        );
        if i == 3 {
            shot(&tab, "console_run.png");
        }
    }
    servo.publish_result("result: converged iterations=5 error_px=1.9 frames=105");
    wait_for(
        &tab,
        "document.getElementById('run-result').textContent.startsWith('result: converged')",
    );
    assert_eq!(text(&tab, "run-servo"), "not running");
    assert!(text(&tab, "run-status").starts_with("servo ended"));
    // Issue 25: a converged run is not shown as an error (it was red, class `bad`).
    assert_eq!(
        eval(&tab, "document.getElementById('run-status').className"),
        json!("msg ok")
    );
    shot(&tab, "console_run_result.png");
}

/// The issue's own case: `servo --console SOCK` runs the built-in episode, and the run view
/// shows its iteration advancing to the result line servo prints.
#[test]
fn the_run_view_of_a_live_built_in_episode_shows_the_iteration_advancing_to_the_result() {
    let _one = ONE_BROWSER.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("servo.sock");
    let console = start(&["--feed", socket.to_str().unwrap()]);
    let browser = browser();
    let tab = browser.new_tab().expect("tab");
    tab.navigate_to(&format!(
        "http://{}/?token={}#run",
        console.addr, console.token
    ))
    .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    wait_for(
        &tab,
        "document.getElementById('run-servo').textContent === 'not running'",
    );
    let servo = Path::new(TOOLS).with_file_name("servo");
    assert!(
        servo.exists(),
        "{} missing: cargo build --bin servo first",
        servo.display()
    );
    let run = Command::new(&servo)
        .arg("--console")
        .arg(&socket)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start servo");
    // Each wait ends when the page shows another iteration or the result: the page is the
    // sync point, whatever the episode's pace.
    let (mut seen, mut last) = (Vec::<u32>::new(), String::new());
    loop {
        wait_for(
            &tab,
            &format!(
                "document.getElementById('run-result').textContent.startsWith('result:') || \
                 (document.getElementById('run-iteration').textContent !== {last:?} && \
                  /^[0-9]+$/.test(document.getElementById('run-iteration').textContent))"
            ),
        );
        let it = text(&tab, "run-iteration");
        if it != last {
            if let Ok(n) = it.parse() {
                seen.push(n);
            }
            if seen.len() == 3 {
                shot(&tab, "console_run_live.png");
            }
            last = it;
        }
        if text(&tab, "run-result").starts_with("result:") {
            break;
        }
    }
    let out = run.wait_with_output().expect("servo ends");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result = stdout.lines().last().unwrap_or_default();
    assert!(result.starts_with("result: converged"), "{stdout}");
    assert_eq!(text(&tab, "run-result"), result);
    assert!(seen.len() >= 3, "the page saw iterations {seen:?}");
    assert!(
        seen.windows(2).all(|w| w[0] < w[1]),
        "not advancing: {seen:?}"
    );
    let iterations: u32 = result
        .split_whitespace()
        .find_map(|w| w.strip_prefix("iterations="))
        .and_then(|n| n.parse().ok())
        .expect("iterations= in the result line");
    assert_eq!(text(&tab, "run-iteration"), iterations.to_string());
    // One point per move the feed's history holds (a move with both markers seen).
    let points = eval(&tab, "document.querySelectorAll('#run-plot circle').length");
    let history = eval(&tab, "window.consoleView.run.history.length");
    assert_eq!(points, history);
    assert!(points.as_u64().unwrap() >= 3, "{points}");
    wait_for(&tab, "document.getElementById('run-status').textContent.startsWith('servo ended (result: converged')");
    shot(&tab, "console_run_live_result.png");
}

/// A 640×480 YUYV frame: grey, a green cube (300..340, 200..240) with the red effector disc
/// on its top right corner (the labels' worst case), a blue fixed mark far off.
fn effector_on_the_cube() -> Vec<u8> {
    let (w, h) = (640usize, 480usize);
    let colour = |x: f64, y: f64| -> [u8; 3] {
        if (x - 338.0).powi(2) + (y - 202.0).powi(2) <= 49.0 {
            [200, 40, 40]
        } else if (300.0..340.0).contains(&x) && (200.0..240.0).contains(&y) {
            [40, 170, 60]
        } else if (x - 150.0).powi(2) + (y - 130.0).powi(2) <= 100.0 {
            [40, 60, 200]
        } else {
            [160, 160, 160]
        }
    };
    let mut out = Vec::with_capacity(w * h * 2);
    for y in 0..h {
        for x in (0..w).step_by(2) {
            let a = servo_hal::sim::render::rgb_to_yuv(colour(x as f64, y as f64));
            let b = servo_hal::sim::render::rgb_to_yuv(colour(x as f64 + 1.0, y as f64));
            let u = ((u16::from(a[1]) + u16::from(b[1])) / 2) as u8;
            let v = ((u16::from(a[2]) + u16::from(b[2])) / 2) as u8;
            out.extend_from_slice(&[a[0], u, b[0], v]);
        }
    }
    out
}

/// Where image pixel (x, y) of the live canvas is on the screen, scrolled into view.
fn screen_point(tab: &Tab, x: f64, y: f64) -> Point {
    let at = eval(
        tab,
        &format!(
            "(() => {{ const c = document.getElementById('live-canvas'); \
               const at = () => {{ const r = c.getBoundingClientRect(); \
                 return [r.left + c.clientLeft + ({x} + 0.5) * c.clientWidth / c.width, \
                         r.top + c.clientTop + ({y} + 0.5) * c.clientHeight / c.height]; }}; \
               window.scrollBy(0, at()[1] - window.innerHeight / 2); return at(); }})()"
        ),
    );
    let v: Vec<f64> = at
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    Point { x: v[0], y: v[1] }
}

/// Whether a readout `(x, y) …` names a pixel within 1 of `want` (the pointer lands on a
/// CSS pixel's edge).
fn read_at(readout: &str, want: (i32, i32)) -> bool {
    let xy = readout
        .strip_prefix('(')
        .and_then(|r| r.split_once(')'))
        .and_then(|(xy, _)| xy.split_once(", "))
        .and_then(|(x, y)| Some((x.parse::<i32>().ok()?, y.parse::<i32>().ok()?)));
    xy.is_some_and(|(x, y)| (x - want.0).abs() <= 1 && (y - want.1).abs() <= 1)
}

#[test]
fn legend_apart_labels_pixel_readout_zoom_and_a_refused_click_in_a_real_browser() {
    let _one = ONE_BROWSER.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("on_cube.yuyv");
    std::fs::write(&raw, effector_on_the_cube()).unwrap();
    let console = start(&["--frame", raw.to_str().unwrap()]);
    let browser = browser();
    let tab = browser.new_tab().expect("tab");
    tab.navigate_to(&format!("http://{}/?token={}", console.addr, console.token))
        .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    wait_for(
        &tab,
        "window.consoleView.live !== null && window.consoleView.labels.length === 3",
    );
    for m in ["effector", "object", "fixed"] {
        assert_eq!(text(&tab, &format!("{m}-found")), "yes", "{m}");
    }
    // The labels do not cover each other, though the effector sits on the cube's corner.
    let labels = eval(&tab, "window.consoleView.labels");
    let r: Vec<[f64; 4]> = labels
        .as_array()
        .unwrap()
        .iter()
        .map(|l| ["x", "y", "w", "h"].map(|k| l[k].as_f64().unwrap()))
        .collect();
    for i in 0..r.len() {
        for j in i + 1..r.len() {
            let (a, b) = (r[i], r[j]);
            let apart = a[0] + a[2] <= b[0]
                || b[0] + b[2] <= a[0]
                || a[1] + a[3] <= b[1]
                || b[1] + b[3] <= a[1];
            assert!(apart, "labels overlap: {labels}");
        }
    }
    // A legend: which overlay colour is which marker, and the marker's own colour.
    let legend = eval(
        &tab,
        "[...document.querySelectorAll('#legend li')].map((li) => li.textContent)",
    );
    let legend: Vec<&str> = legend
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(legend.len(), 4, "{legend:?}");
    for (i, want) in [
        "effector (a red marker",
        "object (a green marker",
        "fixed (a blue marker",
    ]
    .iter()
    .enumerate()
    {
        assert!(legend[i].starts_with(want), "{legend:?}");
    }
    assert!(legend[3].starts_with("white boxes"), "{legend:?}");
    let swatch = eval(
        &tab,
        "getComputedStyle(document.querySelector('#legend li .swatch')).backgroundColor",
    );
    assert_eq!(
        swatch,
        json!("rgb(0, 255, 255)"),
        "the effector's overlay is cyan"
    );
    // The pixel under the pointer: its HSV and class.
    tab.move_mouse_to_point(screen_point(&tab, 338.0, 202.0))
        .expect("move the pointer");
    wait_for(
        &tab,
        "document.getElementById('pixel-readout').textContent.includes('class: effector')",
    );
    let readout = text(&tab, "pixel-readout");
    assert!(
        read_at(&readout, (338, 202)) && readout.contains("  H "),
        "{readout}"
    );
    assert!(readout.contains("in the range of: effector"), "{readout}");
    shot(&tab, "console_legend_labels_readout.png");
    // With the object selected, a click on the effector is refused, not "found".
    select_marker(&tab, "object");
    tab.click_point(screen_point(&tab, 338.0, 202.0))
        .expect("click on the effector");
    wait_for(&tab, "document.body.dataset.proposals === '1'");
    let msg = text(&tab, "propose-msg");
    assert!(msg.contains("is on the effector"), "{msg}");
    assert_eq!(
        eval(&tab, "document.getElementById('propose-msg').className"),
        json!("msg bad")
    );
    assert_eq!(
        eval(&tab, "window.consoleView.live.markers.object.settings.hue"),
        json!([80, 160]),
        "the refused proposal was applied"
    );
    // Zoom 3×: the canvas is three times as large, a pixel still reads as itself.
    eval(
        &tab,
        "(() => { const z = document.getElementById('zoom'); z.value = '3'; \
           z.dispatchEvent(new Event('change', { bubbles: true })); return z.value; })()",
    );
    wait_for(
        &tab,
        "document.getElementById('live-canvas').clientWidth === 1920",
    );
    eval(
        &tab,
        "document.getElementById('live-scroll').scrollTo(700, 450)",
    );
    tab.move_mouse_to_point(screen_point(&tab, 320.0, 220.0))
        .expect("move the pointer");
    wait_for(
        &tab,
        "document.getElementById('pixel-readout').textContent.includes('class: object')",
    );
    let readout = text(&tab, "pixel-readout");
    assert!(read_at(&readout, (320, 220)), "{readout}");
    shot(&tab, "console_zoom.png");
}

#[test]
fn a_recording_has_a_timeline_to_pause_and_seek_in_a_real_browser() {
    let _one = ONE_BROWSER.lock().unwrap_or_else(|p| p.into_inner());
    let rec =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/recordings/frames_small");
    let config = rec.join("made_with.toml");
    let console = start(&[
        "--recording",
        rec.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    let browser = browser();
    let tab = browser.new_tab().expect("tab");
    tab.navigate_to(&format!("http://{}/?token={}", console.addr, console.token))
        .expect("navigate");
    tab.wait_until_navigated().expect("page loaded");
    wait_for(
        &tab,
        "window.consoleView.live !== null && !document.getElementById('timeline').hidden",
    );
    assert_eq!(
        eval(&tab, "document.getElementById('seek').max"),
        json!("11")
    );
    tab.find_element("#play")
        .expect("play button")
        .click()
        .expect("pause");
    wait_for(&tab, "window.consoleView.playback.playing === false");
    assert_eq!(text(&tab, "play"), "play");
    set_control(&tab, "seek", 3.0, "change");
    wait_for(&tab, "window.consoleView.live.position === 3");
    wait_for(
        &tab,
        "document.getElementById('position-text').textContent === 'frame 4/12 (paused)'",
    );
    shot(&tab, "console_timeline.png");
}
