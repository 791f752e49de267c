//! The browser side of the console's page tests: one headless Chromium at a time, the page's
//! state read and driven through JavaScript, screenshots.
//! Never: starts a servo or a console (the tests do), or waits on a clock where the page can
//! say it is ready.

use headless_chrome::protocol::cdp::Page::CaptureScreenshotFormatOption;
use headless_chrome::{Browser, LaunchOptions, Tab};
use serde_json::Value;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

/// Where the screenshots go.
pub const SHOTS: &str = concat!(env!("CARGO_TARGET_TMPDIR"), "/console_browser");
/// How long the page may take to reach a state it was asked for (a failure, never a pace).
pub const PAGE_TIMEOUT_MS: u64 = 20_000;

/// One browser at a time on a 2-core machine.
pub static ONE_BROWSER: Mutex<()> = Mutex::new(());

pub fn chromium() -> PathBuf {
    std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from)
}

pub fn browser() -> Browser {
    let path = chromium();
    assert!(
        path.exists(),
        "no Chromium at {} (apt-get install chromium, or set CHROMIUM)",
        path.display()
    );
    // As root Chromium needs --no-sandbox; the network flags keep it from reaching out of
    // this closed machine (the default arguments already switch background networking off).
    let args: Vec<&OsStr> = ["--disable-quic", "--disable-component-update"]
        .iter()
        .map(OsStr::new)
        .collect();
    let options = LaunchOptions::default_builder()
        .path(Some(path))
        .sandbox(false)
        .window_size(Some((1500, 760)))
        .idle_browser_timeout(Duration::from_secs(120))
        .args(args)
        .build()
        .expect("launch options");
    Browser::new(options).expect("start Chromium")
}

/// Evaluates `expr` (which may return a promise) and returns its JSON value.
pub fn eval(tab: &Tab, expr: &str) -> Value {
    let wrapped =
        format!("Promise.resolve({expr}).then((v) => JSON.stringify(v === undefined ? null : v))");
    let r = tab
        .evaluate(&wrapped, true)
        .unwrap_or_else(|e| panic!("{expr}: {e}"));
    let Some(text) = r
        .value
        .as_ref()
        .and_then(|v| v.as_str().map(str::to_string))
    else {
        // A rejected promise (a wait that never got there): keep what the page showed.
        let seen = shot(tab, "failure.png");
        let why = r.description.unwrap_or_else(|| format!("{expr}: no value"));
        panic!("{why}; the page as it was: {}", seen.display());
    };
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{expr}: {e}: {text}"))
}

/// Waits, inside the page, until `cond` (a JS expression) holds: the page's own state is the
/// sync point.
pub fn wait_for(tab: &Tab, cond: &str) {
    let js = format!(
        "new Promise((ok, fail) => {{ const t0 = performance.now(); (function check() {{ \
           let v = false; try {{ v = ({cond}); }} catch (e) {{}} \
           if (v) return ok(true); \
           if (performance.now() - t0 > {PAGE_TIMEOUT_MS}) return fail(new Error('the page never reached: ' + {cond:?})); \
           requestAnimationFrame(check); }})(); }})"
    );
    eval(tab, &js);
}

pub fn shot(tab: &Tab, name: &str) -> PathBuf {
    std::fs::create_dir_all(SHOTS).expect("screenshot dir");
    let png = tab
        .capture_screenshot(CaptureScreenshotFormatOption::Png, None, None, true)
        .expect("screenshot");
    let path = Path::new(SHOTS).join(name);
    std::fs::write(&path, png).expect("write screenshot");
    path
}

/// Pixels of `marker`'s mask as the page drew it (counted from the decoded mask image).
pub fn shown_mask_pixels(tab: &Tab, marker: &str) -> u64 {
    let js = format!(
        "(() => {{ const img = window.consoleView.masks['{marker}']; \
           const c = document.createElement('canvas'); c.width = img.width; c.height = img.height; \
           const g = c.getContext('2d'); g.drawImage(img, 0, 0); \
           const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0; \
           for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }})()"
    );
    eval(tab, &js).as_u64().expect("a count")
}

pub fn text(tab: &Tab, id: &str) -> String {
    eval(tab, &format!("document.getElementById('{id}').textContent"))
        .as_str()
        .unwrap_or_default()
        .to_string()
}

/// Sets a slider or number input and fires the event a person's hand would.
pub fn set_control(tab: &Tab, id: &str, value: f64, event: &str) {
    eval(
        tab,
        &format!(
            "(() => {{ const e = document.getElementById('{id}'); e.value = {value}; \
               e.dispatchEvent(new Event('{event}', {{ bubbles: true }})); return e.value; }})()"
        ),
    );
}

pub fn select_marker(tab: &Tab, marker: &str) {
    tab.find_element(&format!("input[name=marker][value={marker}]"))
        .expect("marker radio")
        .click()
        .expect("click the radio");
    wait_for(tab, &format!("window.consoleView.selected === '{marker}'"));
}

/// The live analysis the page shows, once its `marker`'s hue is `hue`.
pub fn wait_hue(tab: &Tab, marker: &str, hue: [f64; 2]) -> Value {
    wait_for(
        tab,
        &format!(
            "window.consoleView.live && window.consoleView.live.markers.{marker}.settings.hue[0] === {} && window.consoleView.live.markers.{marker}.settings.hue[1] === {}",
            hue[0], hue[1]
        ),
    );
    eval(tab, "window.consoleView.live")
}
