//! Where the samples come from: the plan run on a byte link and a frame source, for each
//! kind of source the configuration names.
//!
//! Owns: [`run_on_link`] (a [`LinkArm`] on the link and camera, the plan with a progress bar,
//! the travel back to the start pose), `--sim`'s in-process rig ([`sim`]: reached through its
//! PTY and camera socket) and the V4L2 camera ([`v4l`]: only with the `v4l` feature).
//! Never: makes data other than through the link and the camera (not from the simulator's
//! kinematics), or writes the data file.

use super::arm::{travel_to, LinkArm};
use super::config::{guard_settings, perception_settings, CameraConfig, CollectConfig};
use super::execution::{execute_from, Counts, Progress};
use super::CollectError;
use crate::babble::Plan;
use crate::dataset::Sample;
use crate::progress::Progress as Bar;
use servo_hal::camera_link::{CameraLinkClient, ClientOptions};
use servo_hal::link::{ByteLink, FrameSource};
use servo_hal::serial::{SerialLink, SerialSettings};

/// Saves a checkpoint: `save(source, progress, samples so far)`.
pub(super) type SaveCheckpoint<'a> =
    &'a dyn Fn(&str, &Progress, &[Sample]) -> Result<(), CollectError>;

/// Where a run starts (a fresh run, or a stopped one's checkpoint) and how it saves its
/// checkpoints.
pub(super) struct Start<'a> {
    pub progress: Progress,
    pub samples: Vec<Sample>,
    pub save: SaveCheckpoint<'a>,
}

impl Start<'_> {
    /// From the beginning, keeping nothing on the way (eval's re-collections).
    pub fn fresh() -> Start<'static> {
        Start {
            progress: Progress::default(),
            samples: Vec::new(),
            save: &|_, _, _| Ok(()),
        }
    }
}

fn counts_message(c: &Counts) -> String {
    format!(
        "{} samples, skipped: {} floor, {} unseen",
        c.approach + c.plane,
        c.skipped_floor,
        c.skipped_approach + c.skipped_plane
    )
}

/// Runs the plan on a link + camera from `start` and returns the samples (`source` names
/// them in the checkpoints).
pub(super) fn run_on_link<L: ByteLink, F: FrameSource>(
    link: L,
    frames: F,
    cfg: &CollectConfig,
    plan: &Plan,
    source: &str,
    start: Start<'_>,
) -> Result<(Vec<Sample>, Counts), CollectError> {
    let control = guard_settings(&cfg.motion)?;
    let perception = perception_settings(&cfg.perception)?;
    let mut arm = LinkArm::new(link, frames, &perception, &control, &cfg.motion)?;
    let bar = Bar::new("collect", plan.steps(), "moves");
    bar.resume_at(start.progress.steps_done);
    bar.note(counts_message(&start.progress.counts));
    let mut samples = start.samples;
    let save = start.save;
    let result = execute_from(
        &mut arm,
        plan,
        start.progress,
        &mut samples,
        |c| {
            bar.note(counts_message(c));
            bar.inc();
        },
        |p, s| save(source, p, s),
    );
    let result = result.and_then(|p| {
        if cfg.motion.return_to_start {
            let s = cfg.motion.start_pose_deg;
            if !travel_to(&mut arm, [s[0], s[1], s[2], s[3]])? {
                return Err(CollectError::run(
                    "no way back to the start pose clears the floor: jog the arm there",
                ));
            }
        }
        Ok((samples, p.counts))
    });
    bar.finish();
    result
}

pub(super) mod v4l {
    //! `[link.camera] kind = "v4l"`: a V4L2 camera (servo-tools built with `--features v4l`).
    use super::*;

    #[cfg(feature = "v4l")]
    pub fn run(
        serial: SerialLink,
        camera: &CameraConfig,
        cfg: &CollectConfig,
        plan: &Plan,
        start: Start<'_>,
    ) -> Result<(String, (Vec<Sample>, Counts)), CollectError> {
        use servo_hal::v4l_camera::{V4lCamera, V4lSettings};
        let settings: V4lSettings = camera
            .v4l
            .clone()
            .unwrap_or_default()
            .try_into()
            .map_err(|e| CollectError::Config(format!("link.camera.v4l: {e}")))?;
        let device = V4lCamera::open(&settings)
            .map_err(|e| CollectError::Config(format!("link.camera.v4l: {e}")))?;
        let source = format!(
            "serial {} + V4L2 camera {}",
            serial.path(),
            settings.device.display()
        );
        let out = run_on_link(serial, device, cfg, plan, &source, start)?;
        Ok((source, out))
    }

    #[cfg(not(feature = "v4l"))]
    pub fn run(
        _serial: SerialLink,
        _camera: &CameraConfig,
        _cfg: &CollectConfig,
        _plan: &Plan,
        _start: Start<'_>,
    ) -> Result<(String, (Vec<Sample>, Counts)), CollectError> {
        Err(CollectError::Config(
            "link.camera.kind = \"v4l\": this servo-tools was built without the `v4l` \
             feature (cargo build -p servo-tools --features v4l)"
                .into(),
        ))
    }
}

pub(super) mod sim {
    //! `--sim`: the rig started in-process, reached through its PTY and camera socket.
    use super::*;
    use servo_hal::sim::config::RigConfig;
    use servo_hal::sim::rig::Rig;

    pub fn run(
        cfg: &CollectConfig,
        plan: &Plan,
        start: Start<'_>,
    ) -> Result<(String, (Vec<Sample>, Counts)), CollectError> {
        let mut rig_cfg: RigConfig = cfg.rig.clone().unwrap_or_default();
        // The joint-1 sweep closes the gripper on the cube: the rig draws it there.
        rig_cfg.scene.object.held_when_gripper_closed = true;
        let mut rig =
            Rig::start(rig_cfg.clone()).map_err(|e| CollectError::Config(format!("rig: {e}")))?;
        let serial = SerialLink::open(&SerialSettings::with_path(
            rig.serial_path().to_string_lossy().into_owned(),
        ))
        .map_err(|e| CollectError::run(format!("rig serial: {e}")))?;
        let camera = CameraLinkClient::connect_with(
            rig.camera_path(),
            ClientOptions {
                tx_counter: Some(serial.tx_counter()),
                ..ClientOptions::default()
            },
        )
        .map_err(|e| CollectError::run(format!("rig camera: {e}")))?;
        let source = format!(
            "simulated rig in-process ({:?} clock, seed {}) through its PTY and camera \
             socket; plane rows: the rig draws the cube in the closed gripper",
            rig_cfg.clock, rig_cfg.seed
        );
        let out = run_on_link(serial, camera, cfg, plan, &source, start);
        rig.shutdown();
        Ok((source, out?))
    }
}
