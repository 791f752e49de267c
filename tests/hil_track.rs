//! HIL: track mode (`control.mode = "track"`, issue 14 item 5) — the real `servo` binary keeps
//! servoing on the simulated rig while the cube moves twice, and stops cleanly on SIGTERM.
//!
//! The scene (lockstep rig, so deterministic): the thesis cube B(390, 0, −126) (zone 2 from the
//! thesis start pose), a jump on frame 300 to (470, −60, −126) (θ1 ≈ −7°: zone 1) and a slide
//! over frames 700..820 to (380, 70, −126) (θ1 ≈ +10°: zone 3; the replan waits until it
//! rests). Both new places are off the
//! camera's side (y < 100 mm: the visibility work of issue 14 is not in this branch) and
//! converge from where the arm stood. The test waits for the firmware's third
//! `track: converged n=3` line on stdout (no sleep), then sends SIGTERM: `result: stopped
//! reason=signal … convergences=3`, exit 0, and the harness's checks (every safety invariant over the
//! controller-side transcript, 0 allocations per frame, both transcripts equal) held.
#![forbid(unsafe_code)]
mod common;

use std::time::Duration;

use common::{check, expect_ending, fail, run_watching, Run, Scenario};
use nix::sys::signal::{kill, Signal};
use servo::control::RunMode;
use servo_hal::sim::scene_events::SceneEvent;

/// Jump and slide of the module doc.
fn moved_twice(name: &str) -> Scenario {
    let mut s = Scenario::thesis(name);
    s.control.run.mode = RunMode::Track;
    s.rig.scene_events = vec![
        SceneEvent {
            frame: Some(300),
            cube: Some([470.0, -60.0, -126.0]),
            ..SceneEvent::default()
        },
        SceneEvent {
            from_frame: Some(700),
            to_frame: Some(820),
            to: Some([380.0, 70.0, -126.0]),
            ..SceneEvent::default()
        },
    ];
    s
}

/// Telemetry: the first frame whose `track.convergences` (or `replans`) reached `n`.
fn first_frame_with(r: &Run, key: &str, n: u64) -> u64 {
    r.telemetry
        .iter()
        .find(|t| t[key].as_u64().is_some_and(|c| c >= n))
        .and_then(|t| t["seq"].as_u64())
        .unwrap_or_else(|| fail(r, &format!("telemetry never shows {key} = {n}")))
}

/// The zones (0..=2) the approach ran in during episode `replans` (0 = the first).
fn zones_of_episode(r: &Run, replans: u64) -> Vec<u64> {
    let mut z: Vec<u64> = r
        .telemetry
        .iter()
        .filter(|t| t["replans"].as_u64() == Some(replans) && !t["sent_deg"].is_null())
        .filter_map(|t| t["zone"].as_u64())
        .collect();
    z.dedup();
    z
}

#[test]
fn track_mode_follows_the_cube_moved_twice_and_stops_on_sigterm() {
    let s = moved_twice("track: jump to zone 1, slide to zone 3");
    let mut third: Option<String> = None;
    let r = run_watching(&s, |_, pid, stdout| {
        third = stdout.wait_for(Duration::from_secs(100), |l| {
            l.starts_with("track: converged n=3 ")
        });
        if third.is_some() {
            kill(pid, Signal::SIGTERM).expect("SIGTERM to servo");
        }
    });
    check(
        &r,
        third.is_some(),
        "the firmware never said `track: converged n=3`",
    );
    expect_ending(&r, "signal", 0);
    check(
        &r,
        r.stdout.lines().last().is_some_and(|l| {
            l.starts_with("result: stopped reason=signal iterations=") && l.ends_with(" convergences=3")
        }),
        "the track result line: `result: stopped reason=signal iterations=N error_px=E error_uv=U,V frames=F convergences=3`",
    );

    // The events of the run, said once each, in order.
    let said: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("track: "))
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>())
        .map(|w| match (w[1], w[2]) {
            ("converged", "n=1") => "converged 1",
            ("converged", "n=2") => "converged 2",
            ("converged", "n=3") => "converged 3",
            ("moved", "n=1") => "moved 1",
            ("moved", "n=2") => "moved 2",
            _ => "other",
        })
        .collect();
    check(
        &r,
        said == [
            "converged 1",
            "moved 1",
            "converged 2",
            "moved 2",
            "converged 3",
        ],
        &format!("track lines in order: {said:?}"),
    );

    // Each convergence before the next event; the replans after them.
    let c = [1, 2, 3].map(|n| first_frame_with(&r, "convergences", n));
    let m = [1, 2].map(|n| first_frame_with(&r, "replans", n));
    check(
        &r,
        c[0] < 300 && (300..700).contains(&m[0]) && m[0] < c[1] && c[1] < 700,
        &format!(
            "first convergence {c:?} before the jump, the second before the slide (replans {m:?})"
        ),
    );
    check(
        &r,
        m[1] > 820 && m[1] < c[2],
        &format!("the slide is planned for once the cube rests: replan {m:?}, convergence {c:?}"),
    );
    // Across zones: the first episode in zone index 1, the jump's in 0, the slide's ends in 2.
    let zones = [0, 1, 2].map(|e| zones_of_episode(&r, e));
    check(
        &r,
        zones[0].last() == Some(&1) && zones[1].last() == Some(&0) && zones[2].last() == Some(&2),
        &format!("approach zones per episode: {zones:?}"),
    );

    // Watching moves nothing; one iteration line and one MJ per iteration; no fault.
    check(
        &r,
        r.telemetry
            .iter()
            .filter(|t| t["state"] == "watch")
            .all(|t| t["batch_len"] == 0),
        "nothing is sent while watching",
    );
    check(
        &r,
        r.telemetry_where("state", "fault").is_empty(),
        "no fault",
    );
    let iterations = r.result.iterations();
    check(
        &r,
        r.motions().len() == iterations as usize && r.iteration_lines.len() == iterations as usize,
        &format!(
            "{iterations} iterations: {} MJ received, {} iteration lines",
            r.motions().len(),
            r.iteration_lines.len()
        ),
    );
    check(
        &r,
        r.transcript.last().is_some_and(|e| e.line == "ER"),
        "the run ends on an answered ER (SIGTERM came while watching)",
    );
    eprintln!(
        "measured: convergences at frames {c:?}, replans at {m:?}, {iterations} iterations, {} motions checked, {} frames, zones {zones:?}",
        r.checked.motions,
        r.result.frames()
    );
}
