//! Property tests of the control core against the safety invariants 1–5 of DESIGN.md §4.
//!
//! For arbitrary policy outputs (finite, NaN, ±∞, huge), arbitrary feature sequences (markers
//! missing, unusable, moving; timestamps regular, stalled, jumping; sequence numbers
//! repeating) and arbitrary reply behaviour (prompt, delayed, missing, error codes, spurious),
//! every byte the controller releases is fed to `servo::control::invariants::InvariantChecker`
//! (the same checker the HIL suite uses), and the controller's own dead reckoning must agree
//! with the checker's, which it re-derives from the wire text alone.
#![forbid(unsafe_code)]

use proptest::prelude::*;
use servo::control::{
    ApproachContext, ApproachPolicy, ControlSettings, Controller, FaultReason, FloorSettings,
    InvariantChecker, PlaneContext, PlanePolicy, State, FLOOR_MAX_ABS_MM,
};

/// The floor out of the arm's reach: for the runs that look at the joint limits (the floor
/// guard would stop them first; `long_runs_into_the_floor_stay_above` looks at it).
const NO_FLOOR: FloorSettings = FloorSettings {
    floor_mm: -FLOOR_MAX_ABS_MM,
    ..FloorSettings::PROGRAM
};
use servo::perception::{Blob, Features};
use servo_hal::reply::ErReply;

/// Replays scripted outputs, cycling.
#[derive(Debug, Clone)]
struct ScriptedApproach {
    outputs: Vec<[f32; 3]>,
    range: [(f32, f32); 2],
    i: usize,
}

impl ApproachPolicy for ScriptedApproach {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        self.range
    }
    fn increments(&mut self, _ctx: &ApproachContext) -> [f32; 3] {
        let v = self.outputs[self.i % self.outputs.len()];
        self.i += 1;
        v
    }
    // The scripted frames do not follow the scripted moves: no prediction to judge them by
    // (the motion-evidence rule has its own tests in control::evidence and the HIL suite).
    fn expected_motion(&self, _ctx: &ApproachContext, _increments: &[f32; 3]) -> Option<[f32; 2]> {
        None
    }
}

#[derive(Debug, Clone)]
struct ScriptedPlane {
    targets: Vec<f32>,
    i: usize,
}

impl PlanePolicy for ScriptedPlane {
    fn theta1_target(&mut self, _ctx: &PlaneContext) -> f32 {
        let v = self.targets[self.i % self.targets.len()];
        self.i += 1;
        v
    }
}

/// Any f32 a broken network could produce, weighted towards ordinary values.
fn net_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -20.0f32..20.0,
        2 => -2.0f32..2.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => prop_oneof![Just(1e30f32), Just(-1e30f32), Just(f32::MAX), Just(f32::MIN)],
        1 => any::<f32>(),
    ]
}

/// Mostly finite, occasionally poisonous: for the runs that should move a lot.
fn mostly_finite() -> impl Strategy<Value = f32> {
    prop_oneof![
        30 => -50.0f32..50.0,
        1 => Just(f32::NAN),
        1 => Just(1e30f32),
    ]
}

fn settings() -> impl Strategy<Value = ControlSettings> {
    (
        prop::array::uniform5(0.05f32..8.0),
        0.0f32..20.0,
        0u16..4,
        1u16..4,
        prop_oneof![Just(5u8), Just(6u8)],
        prop_oneof![Just(None), (0u8..=30).prop_map(Some)],
        0.01f32..5.0,
        0.05f32..10.0,
        0.1f32..3.0,
        0u16..4,
        0u8..=2,
    )
        .prop_map(
            |(step, margin, settle, done, fields, speed, ptol, pstep, gain, still, decimals)| {
                ControlSettings {
                    step_bound_deg: step,
                    joint_margin_deg: margin,
                    settle_frames: settle,
                    done_frames: done,
                    mj_fields: fields,
                    speed,
                    plane_tolerance_deg: ptol,
                    plane_step_bound_deg: pstep,
                    gain,
                    // 0 = ER alone ends a move; else the stop check must see the effector still.
                    stop_still_frames: still,
                    // 0, 1 or 2 decimals (bounds below the resolution are filtered out).
                    mj_decimals: decimals,
                    ..ControlSettings::default()
                }
            },
        )
        .prop_filter("valid settings", |s| s.validate().is_ok())
}

#[derive(Debug, Clone, Copy)]
enum Reply {
    /// Nothing this frame.
    Wait,
    /// Answer the outstanding ER (if any) with this code.
    Answer(i32),
    /// A reply whether or not one is outstanding.
    Spurious(i32),
}

fn reply() -> impl Strategy<Value = Reply> {
    prop_oneof![
        6 => Just(Reply::Wait),
        6 => Just(Reply::Answer(0)),
        1 => (1i32..20).prop_map(Reply::Answer),
        1 => any::<i32>().prop_map(Reply::Answer),
        1 => prop_oneof![Just(0i32), any::<i32>()].prop_map(Reply::Spurious),
    ]
}

#[derive(Debug, Clone, Copy)]
struct FrameScript {
    seq_step: u32,
    dt_us: u64,
    markers: [Option<(f32, f32, u32)>; 3],
    reply: Reply,
}

fn marker() -> impl Strategy<Value = Option<(f32, f32, u32)>> {
    prop_oneof![
        8 => (0.0f32..640.0, 0.0f32..480.0, 1u32..3000).prop_map(Some),
        1 => Just(None),
        1 => (net_value(), net_value(), 0u32..3).prop_map(Some),
    ]
}

fn frame_script() -> impl Strategy<Value = FrameScript> {
    (
        prop_oneof![20 => Just(1u32), 1 => Just(0u32), 1 => 2u32..5],
        prop_oneof![
            20 => Just(33_333u64),
            2 => 1u64..250_000,
            1 => Just(0u64),
            1 => 250_001u64..10_000_000,
        ],
        [marker(), marker(), marker()],
        reply(),
    )
        .prop_map(|(seq_step, dt_us, markers, reply)| FrameScript {
            seq_step,
            dt_us,
            markers,
            reply,
        })
}

/// The well-behaved world: regular frames, all markers seen, prompt OK replies.
fn regular_frames(n: usize) -> Vec<FrameScript> {
    (0..n)
        .map(|i| FrameScript {
            seq_step: 1,
            dt_us: 33_333,
            markers: [
                Some((300.0 + (i % 7) as f32, 200.0, 80)),
                Some((340.0, 180.0 - (i % 5) as f32, 500)),
                Some((100.0, 400.0, 400)),
            ],
            reply: Reply::Answer(0),
        })
        .collect()
}

struct Outcome {
    motions: u32,
    faulted: bool,
    fault: Option<FaultReason>,
}

/// Run the controller through the script, checking every released byte.
fn run(
    s: &ControlSettings,
    approach: ScriptedApproach,
    plane: ScriptedPlane,
    frames: &[FrameScript],
) -> Result<Outcome, TestCaseError> {
    let mut ctl = Controller::with_policies(s, approach, plane).expect("valid settings");
    let mut checker = InvariantChecker::new(s).expect("valid settings");
    let mut seq = 0u32;
    let mut t_us = 1_000u64;
    let mut faulted = false;
    let mut fault = None;
    for (k, fs) in frames.iter().enumerate() {
        seq = seq.wrapping_add(fs.seq_step);
        t_us = t_us.saturating_add(fs.dt_us);
        let mut markers = [None; 3];
        for (m, spec) in markers.iter_mut().zip(fs.markers.iter()) {
            *m = spec.map(|(cx, cy, area)| Blob {
                area,
                cx,
                cy,
                ..Blob::default()
            });
        }
        let features = Features {
            seq,
            t_us,
            markers,
            ..Features::default()
        };
        let er = match fs.reply {
            Reply::Wait => None,
            Reply::Answer(code) if checker.awaiting_reply() => Some(ErReply { code }),
            Reply::Answer(_) => None,
            Reply::Spurious(code) => Some(ErReply { code }),
        };
        if er.is_some() {
            checker.reply();
        }
        let out = ctl.step(&features, er);
        if let Err(v) = checker.sent(&out.batch) {
            return Err(TestCaseError::fail(format!(
                "frame {k}: {v}; batch {:?}",
                String::from_utf8_lossy(&out.batch)
            )));
        }
        let tel = out.telemetry;
        prop_assert_eq!(usize::from(tel.batch_len), out.batch.len());
        if tel.state == State::Fault {
            prop_assert!(
                out.batch.is_empty(),
                "frame {}: a faulting step released bytes",
                k
            );
            prop_assert!(tel.fault.is_some());
            checker.fault();
            faulted = true;
            fault = fault.or(tel.fault);
        }
        // At most one request outstanding, as seen by both sides.
        if !faulted {
            prop_assert_eq!(ctl.is_idle(), !checker.awaiting_reply(), "frame {}", k);
        }
        // The controller's dead reckoning is what the wire says.
        let wire = checker.theta_deg();
        for (j, (&ours, &theirs)) in tel.theta_deg.iter().zip(wire.iter()).enumerate() {
            prop_assert!(
                (f64::from(ours) - theirs).abs() < 1e-3,
                "frame {}: joint {} controller {} wire {}",
                k,
                j,
                ours,
                theirs
            );
        }
        prop_assert!(tel.theta_deg.iter().all(|v| v.is_finite()));
    }
    if let Err(v) = checker.finish() {
        return Err(TestCaseError::fail(format!("{v}")));
    }
    Ok(Outcome {
        motions: checker.motions(),
        faulted,
        fault,
    })
}

fn range() -> impl Strategy<Value = [(f32, f32); 2]> {
    prop_oneof![
        4 => Just([(-40.0f32, 40.0f32), (-30.0, 30.0)]),
        1 => [(net_value(), net_value()), (net_value(), net_value())],
    ]
}

/// `outputs` shifted by `bias` (most of the runs' moves go one way: into a limit).
fn biased(outputs: &[[f32; 3]], bias: [f32; 3]) -> Vec<[f32; 3]> {
    outputs
        .iter()
        .map(|o| [o[0] + bias[0], o[1] + bias[1], o[2] + bias[2]])
        .collect()
}

/// Never converging and never stopped by the iteration limit: long runs. The scripted world's
/// effector jitters on every frame (it never looks still): for runs that must not fault, ER
/// alone ends a move (the stop check has its own tests in control::exchange and the HIL
/// suite).
fn long(s: ControlSettings) -> ControlSettings {
    ControlSettings {
        tolerance_px: 0.01,
        max_iterations: u32::MAX,
        stop_still_frames: 0,
        ..s
    }
}

/// The long runs' inputs: settings, a bias of the nets' outputs (into a limit), the outputs
/// (mostly finite), the plane targets and the frame count.
#[allow(clippy::type_complexity)]
fn long_run_inputs(
) -> impl Strategy<Value = (ControlSettings, [f32; 3], Vec<[f32; 3]>, Vec<f32>, usize)> {
    (
        settings(),
        [-30.0f32..30.0, -30.0f32..30.0, -30.0f32..30.0],
        prop::collection::vec([mostly_finite(), mostly_finite(), mostly_finite()], 1..8),
        prop::collection::vec(-400.0f32..400.0, 1..4),
        200usize..600,
    )
}

/// A long run of `n` regular frames with the scripted nets.
fn long_run(
    s: &ControlSettings,
    outputs: &[[f32; 3]],
    targets: &[f32],
    n: usize,
) -> Result<Outcome, TestCaseError> {
    run(
        s,
        ScriptedApproach {
            outputs: outputs.to_vec(),
            range: [(-40.0, 40.0), (-30.0, 30.0)],
            i: 0,
        },
        ScriptedPlane {
            targets: targets.to_vec(),
            i: 0,
        },
        &regular_frames(n),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// Everything arbitrary: outputs, frames, replies.
    #[test]
    fn no_transcript_breaks_the_invariants(
        s in settings(),
        outputs in prop::collection::vec([net_value(), net_value(), net_value()], 1..16),
        targets in prop::collection::vec(net_value(), 1..8),
        range in range(),
        frames in prop::collection::vec(frame_script(), 1..300),
    ) {
        run(
            &s,
            ScriptedApproach { outputs, range, i: 0 },
            ScriptedPlane { targets, i: 0 },
            &frames,
        )?;
    }

    /// A well-behaved world with biased, mostly finite outputs: many moves, joints driven into
    /// their limits, so the step bound and the joint-limit clamp are exercised hard.
    #[test]
    fn long_runs_into_the_joint_limits_stay_inside(
        (s, bias, outputs, targets, n) in long_run_inputs(),
    ) {
        let outputs = biased(&outputs, bias);
        let s = ControlSettings { floor: NO_FLOOR, ..long(s) };
        let out = long_run(&s, &outputs, &targets, n)?;
        // With prompt replies and visible markers the run only stops early on a poisoned value,
        // and it moves unless every output and target asks for no motion at all (below the
        // MJ resolution and the plane tolerance).
        let poisoned = outputs.iter().flatten().any(|v| !v.is_finite());
        let half_res = s.mj_resolution_centideg() as f32 / 200.0;
        let no_motion_asked = outputs.iter().flatten().all(|v| v.abs() < half_res)
            && targets.iter().all(|t| t.abs() <= s.plane_tolerance_deg);
        prop_assert!(out.motions > 0 || out.faulted || no_motion_asked);
        if !poisoned {
            prop_assert!(!out.faulted);
        }
    }

    /// The same long runs with the rig's table as the floor (invariant 11): the checker finds
    /// no move whose end puts the gripper below it, and a run that is not poisoned ends only
    /// where the floor guard has nothing left to send (`floor_blocked`), if at all.
    #[test]
    fn long_runs_into_the_floor_stay_above(
        (s, bias, outputs, targets, n) in long_run_inputs(),
    ) {
        let outputs = biased(&outputs, bias);
        let out = long_run(&long(s), &outputs, &targets, n)?;
        let poisoned = outputs.iter().flatten().any(|v| !v.is_finite());
        if !poisoned && out.faulted {
            prop_assert_eq!(out.fault, Some(FaultReason::FloorBlocked));
        }
    }
}

/// Sanity of the harness itself: a well-behaved run really moves, reaches the joint limit and
/// the checker agrees (so the properties above are not vacuous).
#[test]
fn harness_drives_real_motion_into_a_limit() {
    let s = ControlSettings {
        tolerance_px: 0.01,
        settle_frames: 0,
        // 5° steps: the shoulder needs more than 20 moves to reach its limit.
        step_bound_deg: [5.0; 5],
        // The scripted effector jitters on every frame: ER alone ends a move (see settings()).
        stop_still_frames: 0,
        // At the limit nothing is left to send; that many such decisions in a row would end
        // the run (iteration_limit) before the 300 frames: not what this test looks at.
        max_iterations: u32::MAX,
        floor: NO_FLOOR,
        ..ControlSettings::default()
    };
    let out = run(
        &s,
        ScriptedApproach {
            outputs: vec![[50.0, 0.0, 0.0]],
            range: [(-40.0, 40.0), (-30.0, 30.0)],
            i: 0,
        },
        ScriptedPlane {
            targets: vec![12.0],
            i: 0,
        },
        &regular_frames(300),
    )
    .unwrap();
    assert!(!out.faulted);
    assert!(out.motions > 20, "{}", out.motions);
    let mut ctl = Controller::with_policies(
        &s,
        ScriptedApproach {
            outputs: vec![[50.0, 0.0, 0.0]],
            range: [(-40.0, 40.0), (-30.0, 30.0)],
            i: 0,
        },
        ScriptedPlane {
            targets: vec![12.0],
            i: 0,
        },
    )
    .unwrap();
    let mut checker = InvariantChecker::new(&s).unwrap();
    let mut seq = 0;
    for f in regular_frames(300) {
        seq += 1;
        let markers = f.markers.map(|m| {
            m.map(|(cx, cy, area)| Blob {
                area,
                cx,
                cy,
                ..Blob::default()
            })
        });
        let er = checker.awaiting_reply().then_some(ErReply { code: 0 });
        if er.is_some() {
            checker.reply();
        }
        let out = ctl.step(
            &Features {
                seq,
                t_us: u64::from(seq) * 33_333,
                markers,
                ..Features::default()
            },
            er,
        );
        checker.sent(&out.batch).unwrap();
    }
    // Shoulder driven up to 180 − 5: the limit, reached exactly and never passed.
    assert_eq!(ctl.theta_deg()[1], 175.0);
    assert_eq!(ctl.theta_deg()[0], 12.0);
    assert_eq!(checker.theta_deg()[1], 175.0);
}
