//! `servo-tools sim`: one closed-loop episode in-process, printed iteration by iteration, with
//! an optional picture of it (the thesis's Fig. 5.10/5.11).
//!
//! Owns: the command line (cube, start pose, controller, PNG, marker offset, noise seed,
//! iteration budget, contacts, marker mounting), the iteration lines, a `contact:` line per
//! contact and the `result:` line (the wording of `servo`'s),
//! and the exit code (0 converged, 1 not converged, 2 bad usage).
//! Never: runs anything but the core's controller on the in-process rig (see `episode`).

use crate::controllers::ControllerName;
use crate::episode::{self, default_perception, EpisodeLimits, SimSetup, THESIS_CUBE_A};
use crate::eval;
use crate::learned_nets;
use crate::trajectory_plot;
use servo::control::State;
use servo_hal::link::FrameSource;
use servo_hal::sim::kinematics::START_POSE;
use std::path::PathBuf;
use std::process::ExitCode;

fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (slot, p) in out.iter_mut().zip(parts) {
        let v: f64 = p.parse().map_err(|_| format!("`{p}` is not a number"))?;
        if !v.is_finite() {
            return Err(format!("`{p}` is not finite"));
        }
        *slot = v;
    }
    Ok(out)
}

fn parse_cube(s: &str) -> Result<[f64; 3], String> {
    parse_list::<3>(s)
}

fn parse_pose(s: &str) -> Result<[f64; 5], String> {
    parse_list::<5>(s)
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Cube centre X,Y,Z (mm, arm base frame).
    #[arg(long, value_parser = parse_cube, allow_hyphen_values = true, default_value = "390,0,-126")]
    pub cube: [f64; 3],
    /// Start pose W,S,E,P,R (degrees).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true, default_value = "0,30,90,0,0")]
    pub start: [f64; 5],
    /// Approach controller.
    #[arg(long, value_enum, default_value_t = ControllerName::LearnedThesis)]
    pub controller: ControllerName,
    /// Write the picture of the episode (camera image with the effector's path, and the image
    /// error against iteration) to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Seed of the renderer's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Look-and-move iterations before the episode is stopped.
    #[arg(long, default_value_t = EpisodeLimits::default().max_iterations)]
    pub max_iterations: u32,
    /// Largest increment per joint and move, degrees (the `servo` program's default).
    #[arg(long, default_value_t = episode::PROGRAM_STEP_BOUND_DEG)]
    pub step_bound_deg: f32,
    /// The rig's solids stop the arm (`scene.contacts`); each contact is printed.
    #[arg(long)]
    pub contacts: bool,
    /// The effector marker's mounting (`scene.effector.mounting`): `thesis` or `gripper`.
    #[arg(long, value_enum, default_value_t = eval::MarkerMounting::Thesis)]
    pub mounting: eval::MarkerMounting,
    #[command(flatten)]
    pub learned: learned_nets::LearnedArgs,
}

pub fn run(args: Args) -> ExitCode {
    match simulate(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err((code, m)) => {
            eprintln!("servo-tools sim: {m}");
            ExitCode::from(code)
        }
    }
}

fn fmt_move(d: &[f32; 5]) -> String {
    let parts: Vec<String> = d.iter().map(|v| format!("{v:+.2}")).collect();
    format!("[{}]", parts.join(", "))
}

fn simulate(args: &Args) -> Result<bool, (u8, String)> {
    let usage = |m: String| (2u8, m);
    let failed = |m: String| (1u8, m);
    if !(1..=10_000).contains(&args.max_iterations) {
        return Err(usage(format!(
            "--max-iterations {}: must be 1..=10000",
            args.max_iterations
        )));
    }
    args.learned.spec().map_err(usage)?;
    let setup = SimSetup {
        cube: args.cube,
        start: args.start,
        seed: args.seed,
        contacts: args.contacts,
        mounting: args.mounting.mounting(),
        ..SimSetup::thesis(THESIS_CUBE_A)
    };
    let settings = episode::control_settings(&setup, args.step_bound_deg);
    settings
        .validate()
        .map_err(|e| usage(format!("--start / --step-bound-deg: control.{e}")))?;
    let limits = EpisodeLimits {
        max_iterations: args.max_iterations,
        ..EpisodeLimits::default()
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let res = eval::resources(&[args.controller], &args.learned, threads).map_err(failed)?;
    let mut perception = default_perception().map_err(|e| failed(e.to_string()))?;
    let r = eval::run_one(
        args.controller,
        &res,
        &setup,
        args.step_bound_deg,
        &limits,
        &mut perception,
    )
    .map_err(failed)?;
    println!(
        "controller {} cube ({}, {}, {}) start {:?}",
        args.controller.as_str(),
        setup.cube[0],
        setup.cube[1],
        setup.cube[2],
        setup.start_rounded()
    );
    for rec in &r.records {
        // As the servo binary says it: the plane step that carries the first approach move
        // is a plane move in that zone.
        let word = if rec.phase == State::Plane {
            "plane"
        } else {
            "approach"
        };
        let phase = match rec.zone {
            Some(z) => format!("{word} zone={}", z + 1),
            None => word.to_string(),
        };
        let err = match rec.error_px {
            Some(e) => format!(
                "error=({:+.1}, {:+.1}) px |e|={:.1} px",
                e[0],
                e[1],
                libm::hypotf(e[0], e[1])
            ),
            None => "error=none".to_string(),
        };
        let eff = rec.effector_px.map_or("none".to_string(), |p| {
            format!("({:.1}, {:.1})", p[0], p[1])
        });
        let depth = rec
            .depth_error
            .map_or(String::new(), |d| format!(" depth={d:+.3}"));
        let guard = if rec.guards.is_empty() {
            String::new()
        } else {
            format!(" guard={}", rec.guards)
        };
        println!(
            "iteration {}: {phase} effector={eff} {err}{depth} move={}{guard}",
            rec.iteration,
            fmt_move(&rec.sent_deg)
        );
    }
    let tp = servo_hal::sim::kinematics::tool_point(&r.final_joints);
    println!(
        "final joints {:?} tool point ({:.1}, {:.1}, {:.1}) mm",
        r.final_joints.map(|v| (v * 100.0).round() / 100.0),
        tp[0],
        tp[1],
        tp[2]
    );
    for c in &r.contacts {
        println!("contact: {c}");
    }
    println!("{}", r.result_line());
    if let Some(png) = &args.png {
        // The background: the scene as the camera sees it at the start pose.
        let mut rig = setup.rig().map_err(|e| failed(e.to_string()))?;
        let cam = setup.camera;
        let frame = rig
            .camera
            .next_frame(0)
            .map_err(|e| failed(e.to_string()))?;
        let data = frame.data.to_vec();
        let title = format!(
            "{}: cube ({}, {}, {}) mm, start {} — {}",
            args.controller.as_str(),
            setup.cube[0],
            setup.cube[1],
            setup.cube[2],
            if setup.start_rounded() == START_POSE {
                "0,30,90,0,0 (thesis)".to_string()
            } else {
                setup.start_rounded().map(|v| v.to_string()).join(",")
            },
            r.result_line().trim_start_matches("result: ")
        );
        trajectory_plot::write_png(
            png,
            &title,
            Some(&data),
            cam.width,
            cam.height,
            &r,
            Some(f64::from(settings.tolerance_px)),
        )
        .map_err(failed)?;
        println!("wrote {}", png.display());
    }
    Ok(r.converged())
}
