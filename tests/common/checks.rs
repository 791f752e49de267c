//! The checks every scenario gets, and the assertions the scenarios make with a run's output.
//!
//! Owns: judging what one run collected ([`judge`]): DESIGN.md §4 invariants 1–5 (and 10, by
//! `evidence`) over the
//! controller-side transcript through the one shared checker
//! (`servo::control::invariants::check_transcript`, wired by [`check_received`]: a Reply event
//! where the rig delivered each ER's reply, Fault where the firmware entered it), invariant 6
//! from the loop's allocation count (and a well-formed latency summary on its `loop:` line), both sync points held, the firmware's transcript equal to
//! what the controller received, the reply frames the firmware saw equal to the frames the rig
//! delivered them on, and the rig's own view of the arm inside the limits; and [`check`],
//! [`fail`] and [`expect_ending`], which fail with the run's output.
//! The rig's camera may drop frames, flag buffers or halve its rate ([`Stream`]): a dropped
//! frame advances simulated time but is never delivered, a flagged one is delivered but the
//! firmware skips it (it reads no reply on it). So a reply the rig wrote on frame k is seen on
//! the first frame at or after k that the firmware processed: [`Stream`] knows which from the
//! scenario's seed and faults (the rig's own deterministic schedule), and with an ideal camera
//! that is frame k itself, as before.
//! Never: loosens a check for a scenario (faults change what is expected, not what is
//! checked).

use servo::control::invariants::{
    check_transcript, CheckError, TranscriptEvent, TranscriptSummary,
};
use servo::control::ControlSettings;
use servo_hal::sim::config::{CameraFaults, RigConfig};
use servo_hal::sim::controller::{Outcome, TranscriptEntry};
use servo_hal::sim::webcam::FrameFate;

use super::evidence::check_evidence;
use super::output::{LoopLine, ResultLine};
use super::run::{is_motion, Outputs, Run};
use super::scenario::Scenario;

/// An ER reply as the rig delivered it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Delivery {
    /// Transcript index of the ER.
    pub command: u32,
    /// Frame on which the firmware can first read it (`None`: during the start-up handshake,
    /// which waits for each reply before it sends on).
    pub frame: Option<u32>,
    pub code: i32,
}

/// What [`judge`] derived from a run's outputs, for its [`Run`].
pub struct Judged {
    pub result: ResultLine,
    pub loop_line: LoopLine,
    pub iteration_lines: Vec<String>,
    pub deliveries: Vec<Delivery>,
    pub checked: TranscriptSummary,
    pub fault_frame: Option<FaultAt>,
}

/// Every check of the module doc over what `scenario`'s run collected. Panics with the run's
/// output on any failed check.
pub fn judge(scenario: &Scenario, o: &Outputs) -> Judged {
    let Outputs {
        stdout,
        stderr,
        transcript,
        firmware_lines,
        telemetry,
        sync,
        limits,
        ..
    } = o;
    let (unplugged, period) = (o.unplugged, o.period_us);
    let (final_joints, final_target_joints) = (o.final_joints, o.final_target_joints);
    let ctx = Context {
        name: &scenario.name,
        stdout,
        stderr,
    };
    let result = stdout
        .lines()
        .rev()
        .find_map(ResultLine::parse)
        .unwrap_or_else(|| ctx.fail("no result line on stdout"));
    let iteration_lines = stdout
        .lines()
        .filter(|l| l.starts_with("iteration "))
        .map(str::to_string)
        .collect();

    // Invariant 6 and the loop's own accounting.
    let loop_line = LoopLine::find(stderr).unwrap_or_else(|e| ctx.fail(&e));
    let allocations = loop_line.allocations;
    ctx.check(
        loop_line.dropped_records == 0,
        "telemetry records were dropped (the firmware's transcript would be incomplete)",
    );
    // The latency summary is a summary of at most one sample per frame (its values are wall
    // time: no bound on them here).
    ctx.check(
        loop_line.latency.well_formed() && loop_line.latency.samples <= loop_line.frames,
        &format!("`loop:` line: malformed latency summary: {loop_line:?}"),
    );

    // Both sync points held (else frame numbers are not deterministic).
    ctx.check(
        sync.rx_sync_timeouts == 0 && sync.landing_timeouts == 0,
        &format!("a sync point gave up: {sync:?}"),
    );

    // The firmware wrote exactly what the controller received (unless the cable was pulled).
    let received: Vec<&str> = transcript.iter().map(|e| e.line.as_str()).collect();
    if unplugged {
        ctx.check(
            firmware_lines.starts_with(
                &received
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<String>>(),
            ),
            "the controller received lines the firmware did not write",
        );
    } else {
        ctx.check(
            *firmware_lines == received,
            &format!(
                "firmware transcript != controller transcript\nfirmware: {firmware_lines:?}\nrig: {received:?}"
            ),
        );
    }

    // The camera's habits as both sides counted them: every buffer the rig flagged was a bad
    // frame to the firmware, every frame it dropped a number missing in the sequence.
    ctx.check(
        loop_line.bad_frames == o.camera.frames_flagged
            && loop_line.frames_dropped == o.camera.frames_dropped,
        &format!(
            "camera: the firmware counted {} bad frames and {} dropped, the rig flagged {} and dropped {}",
            loop_line.bad_frames,
            loop_line.frames_dropped,
            o.camera.frames_flagged,
            o.camera.frames_dropped
        ),
    );

    // Replies: where the rig delivered them, and where the firmware saw them.
    let stream = Stream::of(&scenario.rig, period);
    let deliveries: Vec<Delivery> = transcript
        .iter()
        .filter_map(|e| delivery(e, &stream))
        .collect();
    let last_seq = telemetry
        .last()
        .and_then(|r| r["seq"].as_u64())
        .unwrap_or(0) as u32;
    // Replies read before the run's first frame belong to the start-up (its start moves pull
    // frames while they wait): the run's telemetry does not show them.
    let first_seq = telemetry
        .first()
        .and_then(|r| r["seq"].as_u64())
        .unwrap_or(1) as u32;
    let delivered: Vec<(u32, i32)> = deliveries
        .iter()
        .filter_map(|d| d.frame.map(|f| (f, d.code)))
        .filter(|&(f, _)| f >= first_seq && f <= last_seq)
        .collect();
    let seen: Vec<(u32, i32)> = telemetry
        .iter()
        .filter_map(|r| {
            let code = r["reply_code"].as_i64()?;
            Some((r["seq"].as_u64()? as u32, code as i32))
        })
        .collect();
    // After a pulled cable the rig still answers, into nothing: the firmware sees a prefix.
    let replies_agree = if unplugged {
        delivered.starts_with(&seen)
    } else {
        delivered == seen
    };
    ctx.check(
        replies_agree,
        &format!("replies delivered on frames {delivered:?}, seen by the firmware on {seen:?}"),
    );

    // Where the firmware entered Fault.
    let fault_in_telemetry = telemetry
        .iter()
        .find(|r| r["state"].as_str() == Some("fault"))
        .and_then(|r| r["seq"].as_u64())
        .map(|s| s as u32);
    let is_fault = result.failed();
    let fault_frame = match (is_fault, fault_in_telemetry) {
        (false, None) => None,
        (false, Some(f)) => ctx.fail(&format!(
            "telemetry shows Fault at frame {f}, result line says {}",
            result.word
        )),
        (true, Some(f)) => Some(FaultAt::Before(f)),
        (true, None) => Some(FaultAt::After(result.frames())),
    };

    // Invariant 6, on every run, the faulted ones too: a link's error (a cable unplugged
    // mid-run) is made on the per-frame path, so building it must not allocate either
    // (`SerialError` shares the port's path instead of cloning a String).
    ctx.check(
        allocations == 0,
        &format!("invariant 6: the per-frame loop allocated {allocations} times"),
    );

    // Invariant 7: no motion (the start moves included) before the configured speed was sent
    // and acknowledged: an `SP n` followed by an ER answered 0, before the first motion.
    if let Some(sp) = scenario.control.speed {
        if let Err(e) = speed_acknowledged_before_motion(transcript, sp) {
            ctx.fail(&e);
        }
    }

    // Start moves (`NT`, `MO n`: absolute, so the dead reckoning cannot follow them) are
    // start-up's: each is followed by its ER, answered 0 unless it is the last line.
    let start_end = start_moves_end(transcript);
    for (k, e) in transcript[..start_end].iter().enumerate() {
        if is_motion(&e.line) {
            let er = transcript.get(k + 1);
            ctx.check(
                er.is_some_and(|er| er.line == "ER"),
                &format!("start move {:?} is not followed by its ER", e.line),
            );
        }
    }

    // DESIGN.md §4, invariants 1–5, by the shared checker over what the controller received.
    let checked = check_received_on(&scenario.control, transcript, &stream, fault_frame)
        .unwrap_or_else(|e| {
            ctx.fail(&format!(
                "invariant violated: {e:?}\ntranscript:\n{}",
                transcript
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("\n")
            ))
        });

    // Invariant 9: no decision on a frame captured while the arm was moving.
    if let Err(e) = decisions_off_motion(transcript, telemetry, &stream) {
        ctx.fail(&e);
    }

    // Invariant 10: no further motion after two moves in a row whose effector image motion
    // disagreed with the model's prediction (re-derived from the telemetry on its own).
    if let Err(b) = check_evidence(telemetry, &scenario.control.evidence) {
        ctx.fail(&format!("invariant 10: {b:?}"));
    }

    // The rig's own view: the arm inside its limits and inside the firmware's window, where
    // the firmware's dead reckoning says it is (when every motion was accepted).
    let window = scenario.control.joint_limits_deg;
    let margin = f64::from(scenario.control.joint_margin_deg);
    for joints in [final_joints, final_target_joints] {
        ctx.check(
            limits.contains(&joints),
            &format!("rig: joints {joints:?} outside the rig's limits"),
        );
        for (j, &theta) in joints.iter().enumerate() {
            let (lo, hi) = window[j];
            ctx.check(
                theta >= f64::from(lo) + margin - 1e-3 && theta <= f64::from(hi) - margin + 1e-3,
                &format!(
                    "rig: joint {} = {theta} outside the firmware's limits minus margin",
                    j + 1
                ),
            );
        }
    }
    let refused = transcript
        .iter()
        .any(|e| matches!(e.outcome, Outcome::Refused { .. }) && is_motion(&e.line));
    if !refused {
        for j in 0..5 {
            ctx.check(
                (final_target_joints[j] - checked.theta_deg[j]).abs() < 1e-3,
                &format!(
                    "rig joints {final_target_joints:?} != dead-reckoned {:?}",
                    checked.theta_deg
                ),
            );
        }
    }

    Judged {
        result,
        loop_line,
        iteration_lines,
        deliveries,
        checked,
        fault_frame,
    }
}

/// Invariant 9 (DESIGN.md §4): the frames that released a move (telemetry `sent_deg`) must
/// not have been captured inside any motion the rig carried out — from the command's
/// execution (a busy controller's start delay included: the arm is committed, the picture
/// stale) to its end (settling included) — as the rig's clock knows them: a frame's capture
/// time is the rig's time of its sequence number (`stream`), not the timestamp the firmware
/// read (a camera's clock may crawl).
pub fn decisions_off_motion(
    transcript: &[TranscriptEntry],
    telemetry: &[serde_json::Value],
    stream: &Stream,
) -> Result<(), String> {
    let motions: Vec<(u64, u64)> = transcript
        .iter()
        .filter_map(|e| match (&e.outcome, e.executed_us) {
            (Outcome::Moved { end_us }, Some(start)) => Some((start, *end_us)),
            _ => None,
        })
        .collect();
    let decisions: Vec<u32> = telemetry
        .iter()
        .filter(|r| !r["sent_deg"].is_null())
        .map(|r| r["seq"].as_u64().unwrap_or(0) as u32)
        .collect();
    let times = stream.times(decisions.iter().copied().max().unwrap_or(0));
    for seq in decisions {
        let t = times[seq as usize];
        if let Some((start, end)) = motions.iter().find(|(s, e)| *s < t && t < *e) {
            return Err(format!(
                "invariant 9: frame {seq} (t = {t} µs) decided a move while the arm moved ({start}..{end} µs)"
            ));
        }
    }
    Ok(())
}

/// Runs `s` and expects the harness to stop it with an invariant-9 breach (the negative
/// control of a scenario whose decisions must stay off the rig's motions).
pub fn expect_invariant_9_caught(s: &Scenario) {
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| super::run::run(s)));
    let message = match caught {
        Ok(r) => panic!("not caught: {}", r.report()),
        Err(p) => p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default(),
    };
    assert!(
        message.contains("invariant 9") && message.contains("while the arm moved"),
        "{message}"
    );
}

/// Prints the run's output and panics, for assertions in the scenarios.
pub fn fail(run: &Run, what: &str) -> ! {
    panic!(
        "[{}] {what}\nstdout:\n{}\nstderr:\n{}",
        run.name, run.stdout, run.stderr
    )
}

/// `assert!` with the run's output on failure.
#[track_caller]
pub fn check(run: &Run, ok: bool, what: &str) {
    if !ok {
        fail(run, what);
    }
}

/// Exit code and result word, the first thing every scenario asserts.
#[track_caller]
pub fn expect_ending(run: &Run, word: &str, exit_code: i32) {
    check(
        run,
        run.result.word == word && run.exit_code == Some(exit_code),
        &format!(
            "expected `{word}` with exit {exit_code}, got `{}` with exit {:?}",
            run.result.word, run.exit_code
        ),
    );
}

struct Context<'a> {
    name: &'a str,
    stdout: &'a str,
    stderr: &'a str,
}

impl Context<'_> {
    fn fail(&self, what: &str) -> ! {
        panic!(
            "[{}] {what}\nstdout:\n{}\nstderr:\n{}",
            self.name, self.stdout, self.stderr
        )
    }
    fn check(&self, ok: bool, what: &str) {
        if !ok {
            self.fail(what);
        }
    }
}

/// Where the firmware entered Fault, as the checker is told.
#[derive(Clone, Copy, Debug)]
pub enum FaultAt {
    /// Entered while stepping this frame: nothing of this frame may be sent.
    Before(u32),
    /// Reported by the binary while handling this frame or the next (its batch may be out).
    After(u32),
}

/// DESIGN.md §4 invariants 1–5 over the controller-side transcript, by the shared checker:
/// every received line in order, a Reply event where the firmware could first have read the
/// outstanding ER's reply (from the rig's delivery frames), Fault where it entered Fault.
pub fn check_received(
    control: &ControlSettings,
    transcript: &[TranscriptEntry],
    period_us: u64,
    fault: Option<FaultAt>,
) -> Result<TranscriptSummary, CheckError> {
    check_received_on(control, transcript, &Stream::ideal(period_us), fault)
}

/// [`check_received`] on a rig camera whose frames follow `stream` (drops, flags, half rate).
pub fn check_received_on(
    control: &ControlSettings,
    transcript: &[TranscriptEntry],
    stream: &Stream,
    fault: Option<FaultAt>,
) -> Result<TranscriptSummary, CheckError> {
    // From the end of the start moves (checked by `judge`): the dead reckoning starts from
    // `control.start_pose_deg` there; that the start moves put the arm there is what the
    // final rig-joints-equal-dead-reckoning check shows.
    let transcript = &transcript[start_moves_end(transcript)..];
    let deliveries: Vec<Delivery> = transcript
        .iter()
        .filter_map(|e| delivery(e, stream))
        .collect();
    let bytes: Vec<Vec<u8>> = transcript
        .iter()
        .map(|e| {
            let mut b = e.line.clone().into_bytes();
            b.push(b'\r');
            b
        })
        .collect();
    check_transcript(control, &events(transcript, &bytes, &deliveries, fault))
}

/// Invariant 7 over a rig transcript: before its first motion there is an `SP speed` whose
/// next line is an ER answered 0.
pub fn speed_acknowledged_before_motion(
    transcript: &[TranscriptEntry],
    speed: u8,
) -> Result<(), String> {
    let Some(first) = transcript.iter().position(|e| is_motion(&e.line)) else {
        return Ok(());
    };
    let wanted = format!("SP {speed}");
    let acked = transcript[..first].windows(2).any(|w| {
        w[0].line == wanted
            && w[1].line == "ER"
            && w[1].outcome == Outcome::Replied { reply: "0".into() }
    });
    if acked {
        Ok(())
    } else {
        Err(format!(
            "invariant 7: a motion ({:?}, line {first}) before {wanted} was acknowledged",
            transcript[first].line
        ))
    }
}

/// The index after the start-up's start moves (`NT`, `MO n`, `OG` before the first `MJ`/`DJ`)
/// and the ER that follows the last of them; 0 without start moves.
pub fn start_moves_end(transcript: &[TranscriptEntry]) -> usize {
    use servo_hal::command::Command;
    let parsed = |e: &TranscriptEntry| Command::parse(e.line.as_bytes()).ok();
    let first_relative = transcript
        .iter()
        .position(|e| {
            matches!(
                parsed(e),
                Some(Command::MoveJoints { .. } | Command::TurnJoint { .. })
            )
        })
        .unwrap_or(transcript.len());
    transcript[..first_relative]
        .iter()
        .rposition(|e| {
            matches!(
                parsed(e),
                Some(Command::Nest | Command::MovePosition(_) | Command::Origin)
            )
        })
        .map_or(0, |i| (i + 2).min(transcript.len()))
}

/// The frames a lockstep rig serves: world frame k (its `seq`) at the sum of its periods, and
/// its fate (delivered, dropped, flagged), from the scenario's camera faults and seed — the
/// same deterministic schedule the rig follows (`sim::webcam::StreamHabits`).
pub struct Stream {
    faults: CameraFaults,
    seed: u64,
    period_us: u64,
}

impl Stream {
    /// An ideal camera: every frame delivered, one period each.
    pub fn ideal(period_us: u64) -> Stream {
        Stream {
            faults: CameraFaults::default(),
            seed: 0,
            period_us,
        }
    }

    /// The camera of `rig`, with frame period `period_us`.
    pub fn of(rig: &RigConfig, period_us: u64) -> Stream {
        Stream {
            faults: rig.faults.camera.clone(),
            seed: rig.seed,
            period_us,
        }
    }

    /// The first world frame whose time reaches `t_us` (the one whose advance writes a reply
    /// due at `t_us`).
    pub fn frame_reaching(&self, t_us: u64) -> u32 {
        let h = self.faults.habits(self.seed);
        let (mut k, mut t) = (1u32, self.period_us * h.periods(1));
        while t < t_us {
            k += 1;
            t += self.period_us * h.periods(k);
        }
        k
    }

    /// The rig's time of world frames 0..=`last` (index = sequence number; frame 0 is the
    /// start, t = 0): the sum of their periods.
    pub fn times(&self, last: u32) -> Vec<u64> {
        let h = self.faults.habits(self.seed);
        let mut t = 0u64;
        let mut out = Vec::with_capacity(last as usize + 1);
        out.push(0);
        for k in 1..=last {
            t += self.period_us * h.periods(k);
            out.push(t);
        }
        out
    }

    /// The first frame at or after `k` the firmware processes (delivered, not flagged).
    pub fn processed_from(&self, k: u32) -> u32 {
        let h = self.faults.habits(self.seed);
        let mut k = k;
        while h.fate(k) != FrameFate::Deliver {
            k += 1;
        }
        k
    }
}

/// When the rig delivered the reply of ER entry `e` to the firmware (see [`Delivery`]): the
/// first frame the firmware processed at or after the one the reply was written on.
fn delivery(e: &TranscriptEntry, stream: &Stream) -> Option<Delivery> {
    if e.line != "ER" {
        return None;
    }
    let Outcome::Replied { reply } = &e.outcome else {
        return None;
    };
    let code = reply.trim().parse().ok()?;
    // When its last byte went out (its execution, unless the rig's `reply_delivery` delays or
    // splits replies: the firmware reads the whole line only then).
    let at = e.reply_out_us?;
    let frame = if at > e.t_us {
        // Queued behind a motion, or delayed: written when the frame whose time reaches `at`
        // is served, before that frame's response (sync point 2).
        Some(stream.processed_from(stream.frame_reaching(at)))
    } else if e.frame == 0 {
        // Start-up handshake (no frame served yet): read at once.
        None
    } else {
        // Answered on reception, after the firmware's read of this frame: the next frame.
        Some(stream.processed_from(e.frame + 1))
    };
    Some(Delivery {
        command: e.index,
        frame,
        code,
    })
}

/// The checker's event stream: each received line, a Reply where the firmware could first
/// have read the outstanding ER's reply, and Fault where the firmware entered it.
fn events<'a>(
    transcript: &[TranscriptEntry],
    bytes: &'a [Vec<u8>],
    deliveries: &[Delivery],
    fault: Option<FaultAt>,
) -> Vec<TranscriptEvent<'a>> {
    let mut out = Vec::with_capacity(bytes.len() * 2 + 1);
    let mut pending: Option<Option<u32>> = None;
    let mut faulted = false;
    for (e, b) in transcript.iter().zip(bytes) {
        if let Some(Some(frame)) = pending {
            if e.frame >= frame {
                out.push(TranscriptEvent::Reply);
                pending = None;
            }
        }
        if !faulted {
            let due = match fault {
                Some(FaultAt::Before(f)) => e.frame >= f,
                Some(FaultAt::After(f)) => e.frame > f,
                None => false,
            };
            if due {
                out.push(TranscriptEvent::Fault);
                faulted = true;
            }
        }
        out.push(TranscriptEvent::Sent(b));
        if let Some(d) = deliveries.iter().find(|d| d.command == e.index) {
            match d.frame {
                None => out.push(TranscriptEvent::Reply),
                Some(f) => pending = Some(Some(f)),
            }
        }
    }
    if fault.is_some() && !faulted {
        out.push(TranscriptEvent::Fault);
    }
    out
}

/// A deterministic run converged exactly as measured: exit 0, `iterations` in `frames`, and
/// the final error at the result line's resolution (0.1 px). Prints what it measured.
pub fn expect_converged_as_measured(run: &Run, iterations: u32, frames: u32, error_px: f32) {
    expect_ending(run, "converged", 0);
    let (it, fr, e) = (
        run.result.iterations(),
        run.result.frames(),
        run.result.error_px(),
    );
    eprintln!(
        "[{}] measured: iterations={it} error_px={e} frames={fr} (expected {iterations} / {error_px} px / {frames} frames)",
        run.name
    );
    check(
        run,
        it == iterations && fr == frames,
        &format!("{it} iterations in {fr} frames, measured {iterations} in {frames}"),
    );
    check(
        run,
        (e - error_px).abs() < 0.05,
        &format!("final error {e} px, measured {error_px} px"),
    );
}
