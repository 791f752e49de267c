//! HIL: a marker never seen (issue 14 item 6). `servo` with the cube outside the image (B(5000,
//! 0, −126)) says once a second of frame time what it waits for and, in once mode, ends after
//! `control.acquire_timeout_ms` (default 10 s) with `result: failed reason=acquire_timeout
//! missing=object …`, exit 1, having moved nothing.
#![forbid(unsafe_code)]
mod common;

use common::{check, expect_ending, run, Scenario};

#[test]
fn a_cube_outside_the_image_is_reported_each_second_then_times_out() {
    let s = Scenario::thesis("acquire timeout").with_cube([5000.0, 0.0, -126.0]);
    let r = run(&s);
    expect_ending(&r, "acquire_timeout", 1);
    check(
        &r,
        r.result.fields.get("missing").map(String::as_str) == Some("object"),
        "the result line names the missing marker: missing=object",
    );
    let waiting: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("waiting: "))
        .collect();
    let expected: Vec<String> = (1..=9)
        .map(|s| format!("waiting: acquire missing=object for_s={s} since_t_s="))
        .collect();
    check(
        &r,
        waiting.len() == expected.len()
            && waiting
                .iter()
                .zip(&expected)
                .all(|(l, e)| l.starts_with(e.as_str())),
        &format!("one waiting line per second of frame time, 1..9 s: {waiting:?}"),
    );
    check(
        &r,
        r.motions().is_empty() && r.iteration_lines.is_empty(),
        "nothing moved",
    );
    check(
        &r,
        r.stderr
            .contains("acquire_timeout: marker(s) object not found within")
            && r.stderr
                .contains("object never seen: check that it is in the camera's view")
            && r.stderr.contains("servo-tools camera grab")
            && !r.stderr.contains("WAS seen"),
        "the operator is told on stderr what to check",
    );
    // 10 s at 30 Hz after the start handshake's frames: the frame count, as measured.
    eprintln!(
        "measured: frames={} waiting lines={}",
        r.result.frames(),
        waiting.len()
    );
}
