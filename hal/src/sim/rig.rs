//! The simulated rig: the fake Movemaster controller on a pseudo-terminal and the camera on a
//! Unix socket, wired to one shared world, started and stopped as a unit.
//!
//! Owns: the start order (validate → world → PTY server → camera server → clock and fault
//! threads), the socket directory (a fresh one under the temp dir unless configured), the
//! realtime ticker (simulated time follows the wall clock), the serial unplug fault, and a
//! clean stop (every thread joined, the socket and a directory it created removed).
//! Never: leaves a thread or a socket behind (Drop stops everything), or panics on a
//! configuration (errors name the key or the path).

use crate::sim::camera_server::{CameraServer, CameraServerOptions, CameraStats};
use crate::sim::config::{ClockMode, ConfigError, RigConfig};
use crate::sim::contact::{ContactModel, ContactRecord};
use crate::sim::controller::TranscriptEntry;
use crate::sim::kinematics::Joints;
use crate::sim::render::Renderer;
use crate::sim::scene::Scene;
use crate::sim::serial_server::{SerialServer, SerialServerOptions};
use crate::sim::world::{lock_world, SharedWorld, SyncStats, World};
use std::format;
use std::io;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use std::vec::Vec;

/// File name of the camera socket inside the socket directory.
pub const CAMERA_SOCKET_NAME: &str = "camera.sock";
/// How often the realtime ticker moves simulated time.
pub const REALTIME_TICK: Duration = Duration::from_millis(2);

/// Why the rig could not start.
#[derive(Debug)]
pub enum RigError {
    /// The configuration is unusable.
    Config(ConfigError),
    /// An operating-system resource could not be set up.
    Io {
        /// What was being done, naming the path.
        what: String,
        /// The error.
        source: io::Error,
    },
}

impl core::fmt::Display for RigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RigError::Config(e) => write!(f, "{e}"),
            RigError::Io { what, source } => write!(f, "rig: {what}: {source}"),
        }
    }
}

impl std::error::Error for RigError {}

impl From<ConfigError> for RigError {
    fn from(e: ConfigError) -> Self {
        RigError::Config(e)
    }
}

fn io_error(what: impl Into<String>) -> impl FnOnce(io::Error) -> RigError {
    let what = what.into();
    move |source| RigError::Io { what, source }
}

/// A fresh directory under the system temp dir (made with mode 0700 semantics of
/// `create_dir`, failing if it exists).
fn fresh_dir() -> Result<PathBuf, RigError> {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let base = std::env::temp_dir();
    let mut last = None;
    for _ in 0..100 {
        let n = COUNTER.fetch_add(1, Ordering::SeqCst);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let dir = base.join(format!("servo-rig-{}-{n}-{nanos:x}", std::process::id()));
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(io_error(format!("cannot create {}", dir.display()))(e)),
        }
    }
    Err(RigError::Io {
        what: format!("no fresh directory under {}", base.display()),
        source: last.unwrap_or_else(|| io::Error::other("all names taken")),
    })
}

/// The running rig. `shutdown` (or drop) stops it.
#[derive(Debug)]
pub struct Rig {
    config: RigConfig,
    world: SharedWorld,
    serial: Arc<Mutex<Option<SerialServer>>>,
    serial_path: PathBuf,
    camera: Option<CameraServer>,
    camera_path: PathBuf,
    dir: PathBuf,
    created_dir: bool,
    ticker: Option<(mpsc::Sender<()>, JoinHandle<()>)>,
    unplug_watch: Option<(Arc<AtomicBool>, JoinHandle<()>)>,
}

impl Rig {
    /// Validates `config` and starts the PTY server, the camera server and (realtime) the
    /// clock.
    pub fn start(config: RigConfig) -> Result<Rig, RigError> {
        config.validate()?;
        // Both were validated with their keys above; these map_errs are for completeness.
        let scene = Scene::new(config.camera, config.scene).map_err(|e| ConfigError::Invalid {
            key: format!("scene.{}", e.field),
            problem: e.problem,
        })?;
        let renderer = Renderer::new(scene, config.render, config.seed)
            .map_err(|e| ConfigError::Invalid {
                key: format!("render.{}", e.field),
                problem: e.problem,
            })?
            .with_scene_events(&config.scene_events);
        let mut world = World::new(config.controller).map_err(|e| ConfigError::Invalid {
            key: e.key.to_string(),
            problem: e.reason,
        })?;
        world.set_contacts(ContactModel::from_scene(&config.scene));
        let world = world.into_shared();

        let (dir, created_dir) = match &config.socket_dir {
            None => (fresh_dir()?, true),
            Some(d) => {
                let existed = d.is_dir();
                std::fs::create_dir_all(d).map_err(io_error(format!(
                    "cannot create socket_dir {}",
                    d.display()
                )))?;
                (d.clone(), !existed)
            }
        };
        let camera_path = dir.join(CAMERA_SOCKET_NAME);
        let mut rig = Rig {
            serial_path: PathBuf::new(),
            camera_path: camera_path.clone(),
            world: world.clone(),
            serial: Arc::new(Mutex::new(None)),
            camera: None,
            dir,
            created_dir,
            ticker: None,
            unplug_watch: None,
            config,
        };
        // From here on, an error drops `rig`, which undoes what was started.
        remove_stale_socket(&camera_path)?;

        let serial_options = SerialServerOptions {
            unplug_at_command: rig.config.faults.serial.unplug_at_command,
            ..SerialServerOptions::default()
        };
        let serial = SerialServer::start(world.clone(), serial_options)
            .map_err(io_error("cannot start the PTY server"))?;
        rig.serial_path = serial.slave_path().to_path_buf();
        *lock_serial(&rig.serial) = Some(serial);

        let epoch = Instant::now();
        let period_us = rig.config.frame_period_us();
        let mut options = CameraServerOptions::new(&camera_path, rig.config.clock, period_us);
        options.epoch = epoch;
        options.faults = rig.config.faults.camera.clone();
        options.seed = rig.config.seed;
        rig.camera = Some(
            CameraServer::start(world.clone(), renderer, options).map_err(io_error(format!(
                "cannot start the camera server on {}",
                camera_path.display()
            )))?,
        );

        if rig.config.clock == ClockMode::Realtime {
            rig.ticker = Some(start_ticker(world.clone(), epoch)?);
        }
        if let Some(n) = rig.config.faults.serial.unplug_at_command {
            rig.unplug_watch = Some(start_unplug_watch(world, rig.serial.clone(), n)?);
        }
        Ok(rig)
    }

    /// The PTY slave clients open as the controller's serial port.
    pub fn serial_path(&self) -> &Path {
        &self.serial_path
    }

    /// The camera socket.
    pub fn camera_path(&self) -> &Path {
        &self.camera_path
    }

    /// The configuration the rig runs with.
    pub fn config(&self) -> &RigConfig {
        &self.config
    }

    /// The shared world (for tests and the built-in rig of the firmware).
    pub fn world(&self) -> &SharedWorld {
        &self.world
    }

    /// Every command the controller received so far.
    pub fn transcript(&self) -> Vec<TranscriptEntry> {
        lock_world(&self.world).transcript().to_vec()
    }

    /// The contacts so far (`scene.contacts`): each stopped a motion and latched `ER 1`.
    pub fn contacts(&self) -> Vec<ContactRecord> {
        lock_world(&self.world).contacts().to_vec()
    }

    /// The arm's joints at the current simulated time.
    pub fn joints(&self) -> Joints {
        lock_world(&self.world).joints()
    }

    /// Simulated time now, µs.
    pub fn t_us(&self) -> u64 {
        lock_world(&self.world).t_us()
    }

    /// The world's sync counters.
    pub fn sync_stats(&self) -> SyncStats {
        lock_world(&self.world).stats()
    }

    /// The camera server's counters.
    pub fn camera_stats(&self) -> CameraStats {
        self.camera.as_ref().map(|c| c.stats()).unwrap_or_default()
    }

    /// True once the serial cable has been pulled (fault `unplug_at_command`) or stopped.
    pub fn serial_unplugged(&self) -> bool {
        !lock_world(&self.world).has_pty()
    }

    /// Stops every thread, closes the PTY, removes the socket (and the directory when the rig
    /// created it). Idempotent.
    pub fn shutdown(&mut self) {
        if let Some((stop, t)) = self.unplug_watch.take() {
            {
                // Set under the world lock so the watcher cannot miss the wake-up.
                let _w = lock_world(&self.world);
                stop.store(true, Ordering::SeqCst);
                self.world.1.notify_all();
            }
            let _ = t.join();
        }
        if let Some((tx, t)) = self.ticker.take() {
            drop(tx);
            let _ = t.join();
        }
        if let Some(mut c) = self.camera.take() {
            c.shutdown();
        }
        if let Some(s) = lock_serial(&self.serial).take() {
            let _ = s.shutdown();
        }
        // The camera server removes its socket; a stale one (bind failed) is not ours.
        if self.created_dir {
            let _ = std::fs::remove_dir(&self.dir);
            self.created_dir = false;
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn lock_serial(
    s: &Arc<Mutex<Option<SerialServer>>>,
) -> std::sync::MutexGuard<'_, Option<SerialServer>> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

/// A socket file left by a rig that died: nobody accepts on it, so it is removed. A live one
/// is an error (two rigs on one path).
fn remove_stale_socket(path: &Path) -> Result<(), RigError> {
    if std::fs::symlink_metadata(path).is_err() {
        return Ok(());
    }
    match UnixStream::connect(path) {
        Ok(_) => Err(RigError::Io {
            what: format!("camera socket {} is in use by another rig", path.display()),
            source: io::Error::from(io::ErrorKind::AddrInUse),
        }),
        Err(_) => std::fs::remove_file(path).map_err(io_error(format!(
            "cannot remove stale socket {}",
            path.display()
        ))),
    }
}

/// Realtime clock: moves simulated time to the wall clock every [`REALTIME_TICK`], until the
/// sender is dropped.
fn start_ticker(
    world: SharedWorld,
    epoch: Instant,
) -> Result<(mpsc::Sender<()>, JoinHandle<()>), RigError> {
    let (tx, rx) = mpsc::channel::<()>();
    let t = std::thread::Builder::new()
        .name("sim-clock".into())
        .spawn(move || loop {
            match rx.recv_timeout(REALTIME_TICK) {
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    let now_us = u64::try_from(epoch.elapsed().as_micros()).unwrap_or(u64::MAX);
                    // A PTY write error is counted by the world; keep the clock going.
                    let _ = lock_world(&world).advance_to(now_us);
                    world.1.notify_all();
                }
                Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => return,
            }
        })
        .map_err(io_error("cannot start the realtime clock thread"))?;
    Ok((tx, t))
}

/// Fault `unplug_at_command = n`: once the command with transcript index `n` has been
/// received, pull the cable (close the PTY master).
fn start_unplug_watch(
    world: SharedWorld,
    serial: Arc<Mutex<Option<SerialServer>>>,
    n: u32,
) -> Result<(Arc<AtomicBool>, JoinHandle<()>), RigError> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let t = std::thread::Builder::new()
        .name("sim-unplug".into())
        .spawn(move || {
            let mut w = lock_world(&world);
            while !flag.load(Ordering::SeqCst) && w.transcript().len() <= n as usize {
                w = match world.1.wait(w) {
                    Ok(g) => g,
                    Err(p) => p.into_inner(),
                };
            }
            let fire = !flag.load(Ordering::SeqCst);
            drop(w);
            if fire {
                if let Some(s) = lock_serial(&serial).as_mut() {
                    let _ = s.unplug();
                }
            }
        })
        .map_err(io_error("cannot start the unplug fault thread"))?;
    Ok((stop, t))
}
