//! The rig in-process, in lockstep: the firmware's two seams ([`ByteLink`], [`FrameSource`])
//! over the simulated [`World`], without a PTY, a socket or a thread.
//!
//! Owns: [`LockstepRig`], built from a [`RigConfig`] — the world (fake controller and clock,
//! its replies delivered to an in-memory queue), the renderer and one frame buffer — and its
//! two ends for one thread: [`LockstepLink`] (bytes go into [`World::receive`] at the current
//! simulated time; replies are read from the world's queue) and [`LockstepCamera`] (each frame
//! is [`World::advance_frame`], then the scene rendered at the arm's joints with the rig's
//! camera faults, exactly as the camera server renders it: [`render_frame`]).
//! The timing rules are the world's, the same as the PTY rig's in lockstep: bytes written
//! after frame k are received at frame k's simulated time; replies that become ready as time
//! advances are readable before frame k+1 is returned; replies that need no motion are
//! readable at once.
//! Faults: the camera's (stall, truncated frame, occlusion and lighting schedules, the
//! webcam's dropped frames, flagged buffers and half frame rate) and the
//! serial `unplug_at_command` (the link fails from the receipt of that command on); the
//! controller's own faults live in the fake controller.
//! Never: reads the wall clock (same config → same bytes), allocates per frame, or lets
//! anything reach the fake controller but the bytes written to the link.

use crate::link::{ByteLink, Frame, FrameSource, PixelFormat};
use crate::sim::config::{CameraFaults, ConfigError, RigConfig};
use crate::sim::contact::{ContactModel, ContactRecord};
use crate::sim::controller::TranscriptEntry;
use crate::sim::kinematics::{tool_pose, Joints, ToolPose};
use crate::sim::render::{RenderError, RenderSettings, Renderer};
use crate::sim::scene::Scene;
use crate::sim::webcam::{FrameFate, BLUR_SAMPLES};
use crate::sim::world::World;
use heapless::Vec as FixedVec;
use std::cell::RefCell;
use std::fmt;
use std::format;
use std::rc::Rc;
use std::string::{String, ToString};
use std::vec::Vec;

/// Why the in-process rig could not serve.
#[derive(Clone, Debug, PartialEq)]
pub enum LockstepError {
    /// The configuration is not usable (names the key).
    Config(String),
    /// The camera stalls from this frame on (fault `stall_at_frame`): no frame is served.
    Stalled {
        frame: u32,
    },
    /// The serial cable was pulled (fault `unplug_at_command`).
    Unplugged,
    /// Frame `frame`'s buffer came flagged bad (faults `flag_probability`, `flagged`): a bad
    /// frame, the next call serves the next one.
    Flagged {
        frame: u32,
    },
    Render(RenderError),
}

impl fmt::Display for LockstepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LockstepError::Config(m) => write!(f, "rig config: {m}"),
            LockstepError::Stalled { frame } => {
                write!(f, "the camera stalls at frame {frame}: no frame")
            }
            LockstepError::Unplugged => f.write_str("the serial cable was pulled"),
            LockstepError::Flagged { frame } => {
                write!(f, "frame {frame} came flagged as a bad buffer")
            }
            LockstepError::Render(e) => write!(f, "render: {e}"),
        }
    }
}

impl std::error::Error for LockstepError {}

impl From<ConfigError> for LockstepError {
    fn from(e: ConfigError) -> Self {
        LockstepError::Config(e.to_string())
    }
}

/// The state both ends share.
struct Shared {
    world: World,
    unplug_at_command: Option<u32>,
    unplugged: bool,
}

/// The serial end of a [`LockstepRig`].
pub struct LockstepLink {
    shared: Rc<RefCell<Shared>>,
}

/// The camera end of a [`LockstepRig`].
pub struct LockstepCamera {
    shared: Rc<RefCell<Shared>>,
    renderer: Renderer,
    faults: CameraFaults,
    seed: u64,
    period_us: u64,
    buffer: Vec<u8>,
}

/// The in-process rig: its serial end and its camera end (use both from one thread).
pub struct LockstepRig {
    pub link: LockstepLink,
    pub camera: LockstepCamera,
}

impl LockstepRig {
    /// Validates `config` and builds the world and the renderer. The config's clock and
    /// socket directory are not used (this rig is always lockstep and has no sockets).
    pub fn new(config: &RigConfig) -> Result<LockstepRig, LockstepError> {
        config.validate()?;
        let scene = Scene::new(config.camera, config.scene)
            .map_err(|e| LockstepError::Config(format!("scene.{}: {}", e.field, e.problem)))?;
        let renderer = Renderer::new(scene, config.render, config.seed)
            .map_err(|e| LockstepError::Config(format!("render.{}: {}", e.field, e.problem)))?
            .with_scene_events(&config.scene_events);
        let mut world = World::new(config.controller)
            .map_err(|e| LockstepError::Config(format!("{}: {}", e.key, e.reason)))?;
        world.attach_memory();
        world.set_contacts(ContactModel::from_scene(&config.scene));
        let shared = Rc::new(RefCell::new(Shared {
            world,
            unplug_at_command: config.faults.serial.unplug_at_command,
            unplugged: false,
        }));
        let buffer = std::vec![0u8; renderer.frame_len()];
        Ok(LockstepRig {
            link: LockstepLink {
                shared: shared.clone(),
            },
            camera: LockstepCamera {
                shared,
                renderer,
                faults: config.faults.camera.clone(),
                seed: config.seed,
                period_us: config.frame_period_us(),
                buffer,
            },
        })
    }
}

impl LockstepCamera {
    /// Reads the world (joints, time, transcript, gripper) without serving a frame.
    pub fn world<R>(&self, f: impl FnOnce(&World) -> R) -> R {
        f(&self.shared.borrow().world)
    }

    /// The arm's joints at the current simulated time.
    pub fn joints(&self) -> Joints {
        self.world(World::joints)
    }

    /// Simulated time, µs.
    pub fn t_us(&self) -> u64 {
        self.world(World::t_us)
    }

    /// Every command the controller received, in order.
    pub fn transcript(&self) -> Vec<TranscriptEntry> {
        self.world(|w| w.transcript().to_vec())
    }

    /// The contacts so far (`scene.contacts`), in order.
    pub fn contacts(&self) -> Vec<ContactRecord> {
        self.world(|w| w.contacts().to_vec())
    }

    /// The renderer (its scene and settings).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }
}

impl ByteLink for LockstepLink {
    type Error = LockstepError;

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), LockstepError> {
        let mut s = self.shared.borrow_mut();
        if s.unplugged {
            return Err(LockstepError::Unplugged);
        }
        // Replies go to the in-memory queue: `receive` cannot fail there.
        let _ = s.world.receive(bytes);
        if let Some(k) = s.unplug_at_command {
            if s.world.transcript().len() > k as usize {
                s.unplugged = true;
            }
        }
        Ok(())
    }

    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, LockstepError> {
        let mut s = self.shared.borrow_mut();
        if s.unplugged {
            return Err(LockstepError::Unplugged);
        }
        Ok(s.world.take_replies(buf))
    }

    /// No time passes without frames in lockstep: this is `read_available`.
    fn read_timeout(&mut self, buf: &mut [u8], _timeout_us: u32) -> Result<usize, LockstepError> {
        self.read_available(buf)
    }
}

impl FrameSource for LockstepCamera {
    type Error = LockstepError;

    fn next_frame(&mut self, _timeout_us: u32) -> Result<Frame<'_>, LockstepError> {
        let (seq, t_us, exposure, gripper_closed, fate) = {
            let mut s = self.shared.borrow_mut();
            let habits = self.faults.habits(self.seed);
            loop {
                let next = s.world.frame().saturating_add(1);
                if self.faults.stall_at_frame.is_some_and(|f| next >= f) {
                    return Err(LockstepError::Stalled { frame: next });
                }
                // In-memory replies: advancing cannot fail and has always landed.
                let _ = s.world.advance_frame(self.period_us * habits.periods(next));
                // A dropped frame passes time and is never served.
                if habits.fate(next) != FrameFate::Drop {
                    break;
                }
            }
            let w = &s.world;
            let t = w.t_us();
            let exposure =
                exposure_joints(self.renderer.settings(), t, |t| w.controller().joints_at(t));
            (
                w.frame(),
                t,
                exposure,
                w.gripper_closed(),
                habits.fate(w.frame()),
            )
        };
        render_frame(
            &mut self.renderer,
            &self.faults,
            seq,
            t_us,
            &exposure,
            gripper_closed,
            &mut self.buffer,
        )
        .map_err(LockstepError::Render)?;
        if fate == FrameFate::Flag {
            return Err(LockstepError::Flagged { frame: seq });
        }
        let cam = self.renderer.scene().camera;
        let len = if self.faults.truncated_frame_at == Some(seq) {
            self.buffer.len() / 2
        } else {
            self.buffer.len()
        };
        Ok(Frame {
            seq,
            t_us: self.faults.stamp_us(seq, t_us),
            width: cam.width,
            height: cam.height,
            format: PixelFormat::Yuyv,
            data: &self.buffer[..len],
        })
    }

    fn is_timeout(error: &LockstepError) -> bool {
        matches!(error, LockstepError::Stalled { .. })
    }

    fn is_bad_frame(error: &LockstepError) -> bool {
        matches!(error, LockstepError::Flagged { .. })
    }
}

/// The arm's joints over the exposure of a frame at `t_us`: [`BLUR_SAMPLES`] poses evenly
/// spread over [t − motion_blur_ms, t] when motion blur is on, else the one at `t_us`.
/// `joints_at` is the controller's (`FakeController::joints_at`).
pub fn exposure_joints(
    settings: &RenderSettings,
    t_us: u64,
    joints_at: impl Fn(u64) -> Joints,
) -> FixedVec<Joints, BLUR_SAMPLES> {
    let mut v = FixedVec::new();
    if settings.motion_blur_ms > 0.0 {
        let span = (settings.motion_blur_ms * 1000.0) as u64;
        for k in 0..BLUR_SAMPLES as u64 {
            let back = span * (BLUR_SAMPLES as u64 - 1 - k) / (BLUR_SAMPLES as u64 - 1);
            let _ = v.push(joints_at(t_us.saturating_sub(back)));
        }
    } else {
        let _ = v.push(joints_at(t_us));
    }
    v
}

/// Renders frame `seq` of the rig, taken at `t_us` while the arm passed `exposure` (see
/// [`exposure_joints`]; the last is the arm at `t_us`): the scene under the camera faults'
/// conditions of that frame (occlusion, lighting) and the renderer's webcam drift at that
/// time, the cube in the gripper while it is closed if the scene says so
/// (`object.held_when_gripper_closed`). Shared by the camera server and the lockstep rig.
pub fn render_frame(
    renderer: &mut Renderer,
    faults: &CameraFaults,
    seq: u32,
    t_us: u64,
    exposure: &[Joints],
    gripper_closed: bool,
    out: &mut [u8],
) -> Result<(), RenderError> {
    let conditions = renderer.webcam_conditions(faults.conditions_at(seq), t_us);
    let holding = gripper_closed && renderer.scene().config.object.held_when_gripper_closed;
    let mut points: FixedVec<ToolPose, BLUR_SAMPLES> = FixedVec::new();
    for j in exposure {
        let _ = points.push(tool_pose(j));
    }
    renderer.render_exposure(&points, holding, seq, &conditions, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn er_is_answered_after_the_motion_in_frame_time() {
        let mut rig = LockstepRig::new(&RigConfig::default()).unwrap();
        rig.camera.next_frame(0).unwrap();
        rig.link.write_all(b"SP 30\rMJ 0,3,0,0,0\rER\r").unwrap();
        let mut buf = [0u8; 16];
        // SP and the ER are not answered before the motion is done (one at a time).
        assert_eq!(rig.link.read_available(&mut buf).unwrap(), 0);
        let mut frames = 0;
        let n = loop {
            rig.camera.next_frame(0).unwrap();
            frames += 1;
            let n = rig.link.read_available(&mut buf).unwrap();
            if n > 0 {
                break n;
            }
            assert!(frames < 30, "no reply");
        };
        assert_eq!(&buf[..n], b"0\r");
        // 3° at SP 30 (180°/s) = 16.7 ms + 1 ms: answered on the next frame.
        assert_eq!(frames, 1);
        let j = rig.camera.joints();
        assert!((j[1] - 33.0).abs() < 1e-9, "{j:?}");
        assert_eq!(rig.camera.transcript().len(), 3);
    }

    #[test]
    fn a_reply_needing_no_motion_is_readable_at_once() {
        let mut rig = LockstepRig::new(&RigConfig::default()).unwrap();
        rig.link.write_all(b"ER\r").unwrap();
        let mut buf = [0u8; 4];
        assert_eq!(rig.link.read_available(&mut buf).unwrap(), 2);
    }

    #[test]
    fn a_held_cube_follows_the_tool_point_while_the_gripper_is_closed() {
        use crate::sim::kinematics::tool_point;
        use crate::sim::scene::SceneMarker;
        let frames_after_gc = |held_mode: bool| {
            let mut cfg = RigConfig::default();
            cfg.render.noise = 0;
            cfg.scene.object.held_when_gripper_closed = held_mode;
            let mut rig = LockstepRig::new(&cfg).unwrap();
            let open = rig.camera.next_frame(0).unwrap().data.to_vec();
            rig.link.write_all(b"GC\rER\r").unwrap();
            for _ in 0..12 {
                rig.camera.next_frame(0).unwrap();
            }
            assert!(rig.camera.world(World::gripper_closed));
            let closed = rig.camera.next_frame(0).unwrap().data.to_vec();
            let tool = tool_point(&rig.camera.joints());
            let at_tool = rig
                .camera
                .renderer()
                .scene()
                .expected_blob(SceneMarker::Effector, tool)
                .unwrap();
            (open, closed, at_tool)
        };
        let (open, closed, at_tool) = frames_after_gc(true);
        // The effector disc is hidden, and the cube's colour is drawn at the tool point.
        let (u, v) = (at_tool.u.round() as usize, at_tool.v.round() as usize);
        let y = |f: &[u8]| f[(v * 640 + u) * 2];
        assert_ne!(y(&open), y(&closed), "the pixel at the tool point changed");
        assert!(open != closed);
        let (open, closed, _) = frames_after_gc(false);
        assert!(
            open == closed,
            "without the mode a closed gripper draws nothing new"
        );
    }

    #[test]
    fn camera_and_serial_faults() {
        let mut cfg = RigConfig::default();
        cfg.faults.camera.stall_at_frame = Some(3);
        cfg.faults.camera.truncated_frame_at = Some(2);
        cfg.faults.serial.unplug_at_command = Some(1);
        let mut rig = LockstepRig::new(&cfg).unwrap();
        let full = rig.camera.next_frame(0).unwrap().data.len();
        assert_eq!(full, 640 * 480 * 2);
        assert_eq!(rig.camera.next_frame(0).unwrap().data.len(), full / 2);
        let e = rig.camera.next_frame(0).unwrap_err();
        assert_eq!(e, LockstepError::Stalled { frame: 3 });
        assert!(LockstepCamera::is_timeout(&e));
        rig.link.write_all(b"ER\r").unwrap();
        rig.link.write_all(b"ER\r").unwrap();
        let mut buf = [0u8; 4];
        assert_eq!(
            rig.link.read_available(&mut buf),
            Err(LockstepError::Unplugged)
        );
        assert_eq!(rig.link.write_all(b"ER\r"), Err(LockstepError::Unplugged));
    }

    #[test]
    fn dropped_frames_pass_time_unseen_and_flagged_ones_are_bad_frames() {
        let mut cfg = RigConfig::default();
        cfg.render.noise = 0;
        cfg.faults.camera.drop_probability = 0.3;
        cfg.faults
            .camera
            .flagged
            .push(crate::sim::config::FrameRange {
                from_frame: 5,
                to_frame: Some(6),
            });
        let habits = cfg.faults.camera.habits(cfg.seed);
        let schedule = habits.schedule(cfg.frame_period_us(), 40);
        let mut rig = LockstepRig::new(&cfg).unwrap();
        let mut seen = Vec::new();
        while seen.len() < 20 {
            match rig.camera.next_frame(0) {
                Ok(f) => seen.push((f.seq, f.t_us, FrameFate::Deliver)),
                Err(e) => {
                    assert!(LockstepCamera::is_bad_frame(&e), "{e}");
                    let LockstepError::Flagged { frame } = e else {
                        unreachable!()
                    };
                    seen.push((frame, rig.camera.t_us(), FrameFate::Flag));
                }
            }
        }
        // Exactly the rig's schedule, without its dropped frames.
        let served: Vec<(u32, u64, FrameFate)> = schedule
            .into_iter()
            .filter(|s| s.2 != FrameFate::Drop)
            .take(20)
            .collect();
        assert_eq!(seen, served);
        assert!(
            seen.windows(2).any(|w| w[1].0 > w[0].0 + 1),
            "some frames dropped"
        );
        assert!(
            seen.iter().any(|s| s.2 == FrameFate::Flag),
            "some buffers flagged"
        );
    }
}
