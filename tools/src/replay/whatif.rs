//! `replay --model FILE` / `--controller NAME`: the recorded inputs through another model or
//! controller, beside what the recorded run decided; and the trajectory PNG of a replay.
//!
//! Owns: the side-by-side table (per step where either run decided: state, zone, the
//! wanted image displacement, the policy's requested and the released increments) and the
//! `--png` drawing through `trajectory_plot` (as `servo-tools sim`).
//! Never: claims the what-if's arm would have gone there: the frames are the recorded ones,
//! so after the first move that differs, the what-if is shown images of where the recorded
//! arm went, not of where it would have gone (printed with every what-if).
use std::path::Path;
use std::process::ExitCode;
use std::rc::Rc;

use servo::config::{CameraBackend, Config};
use servo::control::{Controller, LearnedPlane, Telemetry};
use servo::record::Recording;
use servo::runner::RunResult;
use servo_hal::sim::camera::Camera;
use servo_models::ServoModel;

use super::Args;
use crate::controllers;
use crate::episode::{EpisodeResult, IterationRecord};
use servo::record::replay::{build_controller, replay, Replayed};

pub fn run(rec: &Rc<Recording>, cfg: &Config, model: &ServoModel, args: &Args) -> ExitCode {
    match what_if(rec, cfg, model, args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("servo-tools replay: {e}");
            ExitCode::from(2)
        }
    }
}

fn what_if(
    rec: &Rc<Recording>,
    cfg: &Config,
    model: &ServoModel,
    args: &Args,
) -> Result<(), String> {
    let use_frames = rec.header.frames && !args.features;
    // What the recorded run decided: its own model, when this build has it.
    let compiled = servo::record::model_sha256(&servo_models::DEFAULT);
    let recorded = if compiled == rec.header.model_sha256 {
        Some(replay(
            rec,
            cfg,
            build_controller(cfg, rec, &servo_models::DEFAULT)?,
            false,
            use_frames,
        )?)
    } else {
        None
    };
    let mut settings = cfg.control_settings();
    if rec.header.dry_run {
        settings.speed = None;
    }
    let plane = LearnedPlane::new(model, settings.plane_net).map_err(|e| format!("model: {e}"))?;
    let mut calibration = None;
    let (label, other) = match args.controller {
        Some(name) => {
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            let (camera, said) = camera_of(cfg, name);
            calibration = said;
            let res = crate::eval::resources_for(
                &[name],
                &args.learned,
                camera,
                servo_models::DEFAULT,
                threads,
            )?;
            let approach = controllers::build(name, &res, &settings)?;
            let c = Controller::with_policies(&settings, approach, plane)
                .map_err(|e| format!("control.{e}"))?
                .with_goal(model.goal);
            (
                name.as_str().to_string(),
                replay(rec, cfg, c, false, use_frames)?,
            )
        }
        None => {
            let c = Controller::new(&settings, model).map_err(|e| format!("control.{e}"))?;
            let h = servo::record::model_sha256(model);
            (
                format!("model {}", &h[..16]),
                replay(rec, cfg, c, false, use_frames)?,
            )
        }
    };
    println!(
        "what-if: {label} on the inputs of {} ({} steps, from {})",
        rec.file.display(),
        rec.steps.len(),
        if use_frames { "frames" } else { "features" }
    );
    println!(
        "what-if: the frames are the recorded ones: the arm moved as the recorded run asked, \
         not as this one would have; after the first move that differs, these decisions are \
         on images of where the recorded arm went. No identity check."
    );
    println!("what-if: {TELLS}");
    if let Some(c) = &calibration {
        println!("what-if: {c}");
    }
    println!("step  seq     | recorded: state zone du,dv -> requested / sent | {label}: the same");
    let find = |r: &Replayed, step: u64| {
        r.telemetry
            .iter()
            .find(|(s, _)| *s == step)
            .map(|(_, t)| *t)
    };
    for (step, t) in &other.telemetry {
        let mine = recorded.as_ref().and_then(|r| find(r, *step));
        let decided = |t: &Telemetry| t.requested_deg.is_some() || t.sent_deg.is_some();
        if !decided(t) && !mine.as_ref().is_some_and(decided) {
            continue;
        }
        let theirs = mine.map_or("(recorded model not in this build)".to_string(), |m| {
            cell(&m)
        });
        println!("{step:<5} {:<7} | {theirs} | {}", t.seq, cell(t));
    }
    if let Some(r) = &recorded {
        println!("recorded: {}", r.result);
        println!("what-if: {}", agreement(r, &other));
    }
    println!(
        "what-if: on the recorded frames its run ended: {} (not a prediction of its result: \
         see above)",
        other.result.to_string().trim_start_matches("result: ")
    );
    if let Some(png) = &args.png {
        draw(png, rec, cfg, &other, &format!("what-if {label}"))?;
    }
    Ok(())
}

/// What a what-if can and cannot tell (printed with every one).
pub const TELLS: &str = "it tells what this controller decides on each recorded frame and \
    where its first move differs from the recorded run's; it cannot tell where the arm would \
    have gone after that move, or whether this controller would have converged";

/// The camera `name`'s resources are made with, and what that means for this recording:
/// the built-in rig's own camera (`sim.rig.camera`), else the simulator's thesis camera,
/// which for a V4L2 camera or a standalone rig is not the recording's.
fn camera_of(cfg: &Config, name: controllers::ControllerName) -> (Camera, Option<String>) {
    use controllers::ControllerName as N;
    let what = match name {
        N::Ibvs => "ibvs's Jacobian is the true one",
        N::Learned | N::Hybrid => "the `learned` nets are babbled",
        N::LearnedThesis | N::Broyden => return (Camera::thesis(), None),
    };
    match cfg.camera.backend {
        CameraBackend::Builtin => (
            cfg.sim.rig.camera,
            Some(format!(
                "{what} through the built-in rig's camera of the recording (sim.rig.camera)"
            )),
        ),
        b => (
            Camera::thesis(),
            Some(format!(
                "{what} through the SIMULATOR's thesis camera and nominal kinematics, not \
                 through this recording's camera (camera.backend = {}): its moves are those of \
                 a controller calibrated for another camera",
                match b {
                    CameraBackend::V4l => format!("v4l, {}", cfg.camera.device),
                    _ => "sim, a standalone rig's camera the recording does not describe".into(),
                }
            )),
        ),
    }
}

/// Where the two runs' moves first differ.
fn agreement(recorded: &Replayed, other: &Replayed) -> String {
    let sent = |r: &Replayed, step: u64| {
        r.telemetry
            .iter()
            .find(|(s, _)| *s == step)
            .and_then(|(_, t)| t.sent_deg)
    };
    let mut steps: Vec<u64> = recorded
        .telemetry
        .iter()
        .chain(&other.telemetry)
        .filter(|(_, t)| t.sent_deg.is_some())
        .map(|(s, _)| *s)
        .collect();
    steps.sort_unstable();
    steps.dedup();
    match steps.iter().find(|&&s| sent(recorded, s) != sent(other, s)) {
        Some(s) => format!(
            "the first move that differs from the recorded run's is at step {s}: the \
             decisions before it are exact, those after it are on frames of the recorded arm"
        ),
        None => "every move is the recorded run's: the what-if would have driven the arm the \
                 same way"
            .into(),
    }
}

fn cell(t: &Telemetry) -> String {
    let mv = |d: Option<[f32; 5]>| {
        d.map_or("-".to_string(), |d| {
            let p: Vec<String> = d.iter().map(|v| format!("{v:+.2}")).collect();
            format!("[{}]", p.join(","))
        })
    };
    format!(
        "{} {} {} -> {} / {}",
        t.state.as_str(),
        t.zone.map_or("-".into(), |z| (z + 1).to_string()),
        t.displacement_px
            .map_or("-".into(), |d| format!("{:+.1},{:+.1}", d[0], d[1])),
        mv(t.requested_deg),
        mv(t.sent_deg)
    )
}

/// The replay's trajectory as `servo-tools sim --png` draws an episode; the background is the
/// first recorded frame, or none for a features-only recording (the frame's outline only).
pub fn draw(
    path: &Path,
    rec: &Recording,
    cfg: &Config,
    r: &Replayed,
    title: &str,
) -> Result<(), String> {
    let (w, h) = (cfg.camera.width, cfg.camera.height);
    let mut frame = Vec::new();
    let background = match rec.steps.iter().find_map(|s| rec.frames.get(&s.index)) {
        Some(f) if f.width == w && f.height == h => {
            f.decompress_into(&rec.file, &mut frame)
                .map_err(|e| e.to_string())?;
            Some(frame.as_slice())
        }
        _ => None,
    };
    let mut records = Vec::new();
    let mut last: Option<&Telemetry> = None;
    for (_, t) in &r.telemetry {
        if let Some(sent) = t.sent_deg {
            records.push(IterationRecord {
                iteration: t.iteration,
                phase: t.state,
                frame: t.seq,
                effector_px: t.markers[0].map(|b| [b.cx, b.cy]),
                object_px: t.markers[1].map(|b| [b.cx, b.cy]),
                error_px: t.error_px,
                zone: t.zone,
                depth_error: t.depth_error,
                requested_deg: t.requested_deg.unwrap_or(sent),
                sent_deg: sent,
                guards: t.guards,
            });
        }
        if t.error_px.is_some() {
            last = Some(t);
        }
    }
    let result = EpisodeResult {
        run: RunResult { ..r.result },
        records,
        final_effector_px: last.and_then(|t| t.markers[0].map(|b| [b.cx, b.cy])),
        object_px: last.and_then(|t| t.markers[1].map(|b| [b.cx, b.cy])),
        joint_limit_clamps: 0,
        step_bound_clamps: 0,
        final_joints: [0.0; 5],
        miss_mm: f64::NAN,
        t_us: 0,
        transcript: Vec::new(),
        violation: None,
        evidence: Vec::new(),
        contacts: Vec::new(),
    };
    crate::trajectory_plot::write_png(
        path,
        &format!("{title}: {}", rec.file.display()),
        background,
        w,
        h,
        &result,
        Some(f64::from(cfg.control.tolerance_px)),
    )?;
    println!("png: {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::ControllerName as N;

    #[test]
    fn a_lab_recording_s_what_if_says_ibvs_uses_the_simulator_s_jacobian() {
        let mut cfg = Config::default();
        cfg.camera.backend = CameraBackend::V4l;
        cfg.camera.device = "/dev/video0".into();
        let (camera, said) = camera_of(&cfg, N::Ibvs);
        assert_eq!(camera, Camera::thesis());
        let said = said.unwrap();
        assert!(
            said.starts_with(
                "ibvs's Jacobian is the true one through the SIMULATOR's thesis camera"
            ) && said.contains("camera.backend = v4l, /dev/video0")
                && said.contains("calibrated for another camera"),
            "{said}"
        );
        assert!(camera_of(&cfg, N::Hybrid)
            .1
            .unwrap()
            .contains("SIMULATOR's"));
        assert_eq!(camera_of(&cfg, N::Broyden).1, None);
        // The built-in rig: its own camera.
        let mut cfg = Config::default();
        cfg.sim.rig.camera.fx = 350.0;
        let (camera, said) = camera_of(&cfg, N::Ibvs);
        assert_eq!(camera.fx, 350.0);
        assert!(said.unwrap().contains("built-in rig's camera"));
    }
}
