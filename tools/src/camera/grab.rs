//! `servo-tools camera grab --out F.png [--raw F.yuyv] [--config FILE]`: one frame from the
//! camera the config names, as the firmware would see it.
//!
//! Owns: opening the configured backend (the built-in rig in lockstep, a standalone rig's
//! socket, or V4L2 with the configured controls, each outcome printed), skipping bad frames
//! (flagged or short V4L2 buffers, at most [`MAX_BAD_FRAMES`]), running
//! `servo::perception` on the frame, printing each marker's centroid, area and box, and
//! writing the PNG (blobs drawn, see [`super::image`]) and the raw YUYV bytes.
//! Never: talks to the arm (the built-in rig's serial PTY is never opened).

use super::image::{Rgb, CANDIDATE, OVERLAY};
use super::{load, Failure};
use servo::config::{CameraBackend, Config};
use servo::perception::{marker_name, Perception, YuvRange, MARKERS};
use servo_hal::camera_link::{CameraLinkClient, ClientOptions};
use servo_hal::link::FrameSource;
use servo_hal::sim::config::ClockMode;
use servo_hal::sim::rig::Rig;
use std::path::PathBuf;

/// Bad frames skipped before the grab gives up (a webcam's first frames are often flagged).
pub const MAX_BAD_FRAMES: u32 = 10;

/// Arguments of `servo-tools camera grab`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The PNG to write (the frame with the detected blobs drawn).
    #[arg(long, value_name = "F.png")]
    pub out: PathBuf,
    /// Also write the frame's raw YUYV bytes here (width × height × 2).
    #[arg(long, value_name = "F.yuyv")]
    pub raw: Option<PathBuf>,
    /// The firmware's config file (camera backend, size, controls, markers). Without it: the
    /// firmware's defaults (the built-in rig, thesis scene).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// Runs `servo-tools camera grab`.
pub fn run(args: Args) -> Result<(), Failure> {
    let cfg = load(args.config.as_deref())?;
    let settings = cfg.perception_settings();
    let mut perception =
        servo_hal::boxed::new_in_place(|slot| Perception::init_in_place(slot, &settings))
            .map_err(|e| Failure::input(format!("markers: {e}")))?;
    let options = ClientOptions {
        max_width: cfg.camera.width,
        max_height: cfg.camera.height,
        tx_counter: None,
    };
    match cfg.camera.backend {
        CameraBackend::Builtin => {
            let mut rig_cfg = cfg.sim.rig.clone();
            rig_cfg.clock = ClockMode::Lockstep;
            let rig = Rig::start(rig_cfg)
                .map_err(|e| Failure::runtime(format!("built-in rig: cannot start: {e}")))?;
            let client = CameraLinkClient::connect_with(rig.camera_path(), options)
                .map_err(|e| Failure::runtime(format!("built-in rig camera: {e}")))?;
            let r = grab(client, "built-in rig", &cfg, &mut perception, &args);
            drop(rig);
            r
        }
        CameraBackend::Sim => {
            let Some(socket) = cfg.camera.socket.clone() else {
                return Err(Failure::input(
                    "camera.socket: required with camera.backend = \"sim\"",
                ));
            };
            let client = CameraLinkClient::connect_with(&socket, options)
                .map_err(|e| Failure::input(format!("camera.socket: {e}")))?;
            grab(
                client,
                &format!("sim socket {}", socket.display()),
                &cfg,
                &mut perception,
                &args,
            )
        }
        CameraBackend::V4l => v4l(&cfg, &mut perception, &args),
    }
}

#[cfg(feature = "v4l")]
fn v4l(cfg: &Config, perception: &mut Perception, args: &Args) -> Result<(), Failure> {
    use servo_hal::camera_controls::ControlOutcome;
    let camera = cfg.camera.open_v4l().map_err(Failure::input)?;
    for o in camera.controls() {
        match o {
            ControlOutcome::Set { .. } => println!("control: {o}"),
            _ => println!("control: warning: {o}"),
        }
    }
    grab(
        camera,
        &format!("V4L2 {}", cfg.camera.device),
        cfg,
        perception,
        args,
    )
}

#[cfg(not(feature = "v4l"))]
fn v4l(_cfg: &Config, _perception: &mut Perception, _args: &Args) -> Result<(), Failure> {
    Err(Failure::input(
        "camera.backend = \"v4l\": this servo-tools was built without the `v4l` feature \
         (cargo build -p servo-tools --features v4l)",
    ))
}

fn grab<F: FrameSource>(
    mut camera: F,
    source: &str,
    cfg: &Config,
    perception: &mut Perception,
    args: &Args,
) -> Result<(), Failure> {
    // A camera's first frame may take a while (warm-up): at least 5 s, or the watchdog's.
    let timeout_us = cfg.camera.timeout_ms.max(5000).saturating_mul(1000);
    let mut bad = 0u32;
    loop {
        let frame = match camera.next_frame(timeout_us) {
            Ok(f) => f,
            Err(e) if F::is_bad_frame(&e) && bad < MAX_BAD_FRAMES => {
                bad += 1;
                println!("skipped bad frame {bad}: {e}");
                continue;
            }
            Err(e) => return Err(Failure::runtime(format!("{source}: {e}"))),
        };
        println!(
            "frame: seq {}, {}x{} {}, t_us {}, from the {source}",
            frame.seq, frame.width, frame.height, frame.format, frame.t_us
        );
        let features = perception
            .process(&frame)
            .map_err(|e| Failure::runtime(format!("{source}: frame refused: {e}")))?;
        let range = match cfg.camera.yuv_range {
            servo::config::YuvRangeConfig::Limited => YuvRange::Limited,
            servo::config::YuvRangeConfig::Full => YuvRange::Full,
        };
        let mut img = Rgb::from_yuyv(frame.width, frame.height, frame.data, range);
        for cb in perception.blobs() {
            img.draw_box(&cb.blob, CANDIDATE);
        }
        for m in MARKERS {
            let colour = OVERLAY[m as usize];
            match features.get(m) {
                Some(b) => {
                    img.draw_box(b, colour);
                    img.draw_cross(b, colour);
                    println!(
                        "{}: centroid ({:.2}, {:.2}) area {} box ({}, {})-({}, {}) drawn rgb({}, {}, {})",
                        marker_name(m),
                        b.cx,
                        b.cy,
                        b.area,
                        b.x_min,
                        b.y_min,
                        b.x_max,
                        b.y_max,
                        colour[0],
                        colour[1],
                        colour[2]
                    );
                }
                None => println!("{}: not seen", marker_name(m)),
            }
        }
        println!(
            "blobs: {} of the marker colours (boxes in white)",
            perception.blobs().len()
        );
        if let Some(raw) = &args.raw {
            std::fs::write(raw, frame.data)
                .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", raw.display())))?;
            println!("wrote {} ({} bytes YUYV)", raw.display(), frame.data.len());
        }
        img.write_png(&args.out).map_err(Failure::runtime)?;
        println!(
            "wrote {} ({}x{} PNG)",
            args.out.display(),
            img.width,
            img.height
        );
        return Ok(());
    }
}
