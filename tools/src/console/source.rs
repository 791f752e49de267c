//! Where the live view's frames come from, grabbed on a thread of their own into one shared
//! slot that always holds the newest frame.
//!
//! Owns: choosing the source (the `--frame` file, the `--recording` directory, or the
//! config's camera: the built-in rig, a standalone rig's sim camera socket, a V4L2 camera),
//! opening it (each failure one line naming the flag, key or file), the grabbing thread and
//! its pace (a recording's frames in the order its [`Playback`] asks), and [`FrameSlot`],
//! the newest frame with a counter that grows with every frame.
//! Never: opens the serial port or anything that can reach the arm. Of the built-in rig only
//! its camera end is kept: the in-process lockstep rig renders the scene as `servo`'s
//! built-in rig does, and its serial end is dropped unused the moment the rig is made (no
//! PTY exists: nothing can write to the simulated arm either).

use super::playback::Playback;
use servo::config::{CameraBackend, Config};
use servo::record::Recording;
use servo_hal::camera_link::{CameraLinkClient, ClientOptions};
use servo_hal::link::{Frame, FrameSource, PixelFormat};
use servo_hal::sim::lockstep::{LockstepCamera, LockstepRig};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Pace of the sources that would serve frames as fast as they are asked (the built-in rig,
/// a saved frame, a recording): 10 frames a second is plenty to tune by.
pub const FREE_RUNNING_HZ: u32 = 10;
/// Bad frames in a row (flagged V4L2 buffers) skipped before the source is called failed.
const MAX_BAD_FRAMES: u32 = 30;

/// What the console was asked to show.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SourceChoice {
    /// The config's camera (`camera.backend`).
    Camera,
    /// One raw YUYV frame (`servo-tools camera grab --raw`).
    FrameFile(PathBuf),
    /// The frames of a recording (`servo --record DIR`).
    Recording(PathBuf),
}

/// The newest frame.
#[derive(Clone, Debug, Default)]
pub struct Latest {
    /// 1 for the first frame grabbed, one more per frame.
    pub count: u64,
    pub seq: u32,
    pub t_us: u64,
    pub width: u16,
    pub height: u16,
    /// YUYV bytes.
    pub data: Vec<u8>,
    /// A recording's frame: its position on the timeline (0 for any other source).
    pub position: usize,
}

#[derive(Default)]
struct SlotState {
    frame: Option<Latest>,
    /// Why the source stopped (it serves no more frames).
    stopped: Option<String>,
}

/// The newest frame of the source, shared by the grabbing thread and the HTTP workers.
#[derive(Default)]
pub struct FrameSlot {
    state: Mutex<SlotState>,
    changed: Condvar,
}

impl FrameSlot {
    fn lock(&self) -> MutexGuard<'_, SlotState> {
        // A worker that panicked while holding the lock left a whole frame or none: go on.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn put(&self, f: &Frame<'_>, position: usize) {
        let mut s = self.lock();
        let count = s.frame.as_ref().map_or(0, |l| l.count) + 1;
        let latest = s.frame.get_or_insert_with(Latest::default);
        latest.count = count;
        latest.seq = f.seq;
        latest.t_us = f.t_us;
        latest.width = f.width;
        latest.height = f.height;
        latest.position = position;
        latest.data.clear();
        latest.data.extend_from_slice(f.data);
        drop(s);
        self.changed.notify_all();
    }

    fn stop(&self, why: String) {
        self.lock().stopped = Some(why);
        self.changed.notify_all();
    }

    /// A slot with no source: it never has a frame, and says `why`.
    pub fn off(why: &str) -> Arc<FrameSlot> {
        let slot = Arc::new(FrameSlot::default());
        slot.stop(why.to_string());
        slot
    }

    /// Runs `f` on the newest frame (None before the first one).
    pub fn with_latest<R>(&self, f: impl FnOnce(Option<&Latest>) -> R) -> R {
        f(self.lock().frame.as_ref())
    }

    /// The counter of the newest frame (0 before the first one).
    pub fn count(&self) -> u64 {
        self.lock().frame.as_ref().map_or(0, |l| l.count)
    }

    /// Why the source stopped, if it did.
    pub fn stopped(&self) -> Option<String> {
        self.lock().stopped.clone()
    }

    /// Waits until the first frame is in or the source stopped (the console's start-up sync
    /// point: it prints its address only once there is something to show).
    pub fn wait_first(&self, timeout: Duration) -> Result<(), String> {
        let deadline = Instant::now() + timeout;
        let mut s = self.lock();
        loop {
            if s.frame.is_some() {
                return Ok(());
            }
            if let Some(why) = &s.stopped {
                return Err(why.clone());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(format!("no frame within {} s", timeout.as_secs()));
            }
            s = self
                .changed
                .wait_timeout(s, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

/// A source opened on the grabbing thread (some, like the lockstep rig, cannot move
/// between threads).
trait Grabber {
    /// Grabs the next frame into `slot`; Err ends the source.
    fn grab(&mut self, slot: &FrameSlot) -> Result<(), String>;
    /// The least time between two frames (None: the source paces itself).
    fn period(&self) -> Option<Duration>;
}

struct Camera<F: FrameSource> {
    camera: F,
    name: String,
    timeout_us: u32,
    period: Option<Duration>,
}

impl<F: FrameSource> Grabber for Camera<F> {
    fn grab(&mut self, slot: &FrameSlot) -> Result<(), String> {
        let mut bad = 0u32;
        loop {
            match self.camera.next_frame(self.timeout_us) {
                Ok(f) => {
                    slot.put(&f, 0);
                    return Ok(());
                }
                Err(e) if F::is_bad_frame(&e) && bad < MAX_BAD_FRAMES => bad += 1,
                Err(e) => return Err(format!("{}: {e}", self.name)),
            }
        }
    }
    fn period(&self) -> Option<Duration> {
        self.period
    }
}

struct Still {
    data: Vec<u8>,
    width: u16,
    height: u16,
    served: bool,
}

impl Grabber for Still {
    fn grab(&mut self, slot: &FrameSlot) -> Result<(), String> {
        // One frame: the counter stays at 1, so the page re-analyses only when tuned.
        if !self.served {
            slot.put(&frame(0, 0, self.width, self.height, &self.data), 0);
            self.served = true;
        }
        Ok(())
    }
    fn period(&self) -> Option<Duration> {
        Some(period_of(FREE_RUNNING_HZ))
    }
}

struct Replayed {
    recording: Recording,
    /// Step indices that have a frame, in order.
    steps: Vec<u64>,
    playback: Arc<Playback>,
    buffer: Vec<u8>,
}

impl Grabber for Replayed {
    fn grab(&mut self, slot: &FrameSlot) -> Result<(), String> {
        let Some(at) = self.playback.next() else {
            return Ok(()); // paused: the frame shown stays
        };
        let Some(f) = self
            .steps
            .get(at)
            .and_then(|step| self.recording.frames.get(step))
        else {
            return Err(format!("the recording has no frame {at}"));
        };
        f.decompress_into(&self.recording.file, &mut self.buffer)
            .map_err(|e| e.to_string())?;
        slot.put(&frame(f.seq, f.t_us, f.width, f.height, &self.buffer), at);
        Ok(())
    }
    fn period(&self) -> Option<Duration> {
        Some(period_of(FREE_RUNNING_HZ))
    }
}

fn frame(seq: u32, t_us: u64, width: u16, height: u16, data: &[u8]) -> Frame<'_> {
    Frame {
        seq,
        t_us,
        width,
        height,
        format: PixelFormat::Yuyv,
        data,
    }
}

fn period_of(hz: u32) -> Duration {
    Duration::from_micros(1_000_000 / u64::from(hz.max(1)))
}

/// What `start` opened: the slot, the source's name, and a recording's timeline.
pub struct Started {
    pub slot: Arc<FrameSlot>,
    pub name: String,
    pub playback: Option<Arc<Playback>>,
}

/// Starts the grabbing thread for `choice`; returns once the source is open (Err: one line
/// saying what could not be opened).
pub fn start(cfg: &Config, choice: &SourceChoice) -> Result<Started, String> {
    let slot = Arc::new(FrameSlot::default());
    type Opened = Result<(String, Option<Arc<Playback>>), String>;
    let (opened, told) = mpsc::channel::<Opened>();
    let (cfg, choice, thread_slot) = (cfg.clone(), choice.clone(), slot.clone());
    std::thread::Builder::new()
        .name("console-source".into())
        .spawn(move || {
            let mut grabber = match open(&cfg, &choice) {
                Ok((g, name, playback)) => {
                    let _ = opened.send(Ok((name, playback)));
                    g
                }
                Err(e) => {
                    let _ = opened.send(Err(e));
                    return;
                }
            };
            loop {
                let started = Instant::now();
                if let Err(e) = grabber.grab(&thread_slot) {
                    thread_slot.stop(e);
                    return;
                }
                if let Some(p) = grabber.period() {
                    std::thread::sleep(p.saturating_sub(started.elapsed()));
                }
            }
        })
        .map_err(|e| format!("cannot start the frame thread: {e}"))?;
    let (name, playback) = told
        .recv()
        .map_err(|_| "the frame thread ended before opening the source".to_string())??;
    Ok(Started {
        slot,
        name,
        playback,
    })
}

type Opened = (Box<dyn Grabber>, String, Option<Arc<Playback>>);

fn open(cfg: &Config, choice: &SourceChoice) -> Result<Opened, String> {
    let (w, h) = (cfg.camera.width, cfg.camera.height);
    match choice {
        SourceChoice::FrameFile(path) => {
            let data = read_frame_file(path, w, h)?;
            Ok((
                Box::new(Still {
                    data,
                    width: w,
                    height: h,
                    served: false,
                }),
                format!("frame file {}", path.display()),
                None,
            ))
        }
        SourceChoice::Recording(dir) => {
            let recording = crate::replay::read(dir).map_err(|e| e.to_string())?;
            let mut steps: Vec<u64> = recording.frames.keys().copied().collect();
            steps.sort_unstable();
            let Some(first) = steps.first().map(|s| &recording.frames[s]) else {
                return Err(format!(
                    "--recording {}: the recording has no frames (recorded with [record] frames = false?)",
                    dir.display()
                ));
            };
            if (first.width, first.height) != (w, h) {
                return Err(format!(
                    "--recording {}: its frames are {}x{}, the config's camera is {w}x{h} (camera.width, camera.height): give the config it was recorded with",
                    dir.display(),
                    first.width,
                    first.height
                ));
            }
            let n = steps.len();
            let playback = Arc::new(Playback::new(n));
            Ok((
                Box::new(Replayed {
                    recording,
                    steps,
                    playback: playback.clone(),
                    buffer: Vec::new(),
                }),
                format!("recording {} ({n} frames)", dir.display()),
                Some(playback),
            ))
        }
        SourceChoice::Camera => open_camera(cfg).map(|(g, name)| (g, name, None)),
    }
}

/// A raw YUYV frame of the config's size.
pub fn read_frame_file(path: &Path, w: u16, h: u16) -> Result<Vec<u8>, String> {
    let expected = usize::from(w) * usize::from(h) * 2;
    let wrong_size = |len: u64| {
        format!(
            "--frame {}: {len} bytes, expected {expected} (raw YUYV of the config's camera.width x camera.height = {w}x{h} x 2, as `servo-tools camera grab --raw` writes it)",
            path.display()
        )
    };
    // The frame's own size is the limit: a larger file (or /dev/zero) is refused unread.
    let limit = servo::files::Limit {
        bytes: expected as u64,
        what: "a raw frame",
    };
    let data = servo::files::read(path, limit).map_err(|e| match e {
        servo::files::ReadError::TooLarge { len, .. } => wrong_size(len),
        e => format!("--frame {}: {e}", path.display()),
    })?;
    if data.len() != expected {
        return Err(wrong_size(data.len() as u64));
    }
    Ok(data)
}

fn open_camera(cfg: &Config) -> Result<(Box<dyn Grabber>, String), String> {
    let c = &cfg.camera;
    let timeout_us = c.timeout_ms.max(5000).saturating_mul(1000);
    let options = ClientOptions {
        max_width: c.width,
        max_height: c.height,
        tx_counter: None,
    };
    match c.backend {
        CameraBackend::Builtin => {
            // Only the camera end: the rig's serial end is dropped here, unused.
            let camera: LockstepCamera = LockstepRig::new(&cfg.sim.rig)
                .map_err(|e| format!("built-in rig: sim.rig: {e}"))?
                .camera;
            Ok((
                Box::new(Camera {
                    camera,
                    name: "built-in rig".into(),
                    timeout_us,
                    period: Some(period_of(FREE_RUNNING_HZ)),
                }),
                "built-in rig (camera only)".into(),
            ))
        }
        CameraBackend::Sim => {
            let Some(socket) = c.socket.clone() else {
                return Err("camera.socket: required with camera.backend = \"sim\"".into());
            };
            let camera = CameraLinkClient::connect_with(&socket, options)
                .map_err(|e| format!("camera.socket {}: {e}", socket.display()))?;
            let name = format!("sim camera socket {}", socket.display());
            Ok((
                Box::new(Camera {
                    camera,
                    name: name.clone(),
                    timeout_us,
                    period: Some(period_of(c.frame_rate)),
                }),
                name,
            ))
        }
        CameraBackend::V4l => open_v4l(cfg, timeout_us),
    }
}

#[cfg(feature = "v4l")]
fn open_v4l(cfg: &Config, timeout_us: u32) -> Result<(Box<dyn Grabber>, String), String> {
    let c = &cfg.camera;
    let camera = c.open_v4l()?;
    let name = format!("V4L2 {}", c.device);
    // A camera paces itself; grabbing at its rate keeps the driver's queue fresh.
    Ok((
        Box::new(Camera {
            camera,
            name: name.clone(),
            timeout_us,
            period: None,
        }),
        name,
    ))
}

#[cfg(not(feature = "v4l"))]
fn open_v4l(_cfg: &Config, _timeout_us: u32) -> Result<(Box<dyn Grabber>, String), String> {
    Err(
        "camera.backend = \"v4l\": this servo-tools was built without the `v4l` feature \
         (cargo build -p servo-tools --features v4l)"
            .into(),
    )
}
