//! `servo-tools rig [--config FILE]`: the simulated rig, standalone.
//!
//! Owns: loading the rig's TOML configuration (with `clock = "realtime"` unless the file says
//! otherwise, so a person at a serial terminal sees moves finish), starting the rig, writing
//! a ready `servo` config for this start's paths (`--write-config FILE`, [`servo_config`]),
//! printing `serial: PATH` and `camera: PATH` as the first two lines of standard output (then
//! `config: FILE`), a `contact: …` line for each contact with the rig's solids
//! (`scene.contacts`) as it happens (seen within [`CONTACT_POLL`]), and serving until SIGINT
//! or SIGTERM; on the way out a `contacts: N (table n, cube n)` line on standard error when
//! contacts are on.
//! Never: busy-waits (the main thread sleeps in `poll` on a signalfd of the two signals,
//! blocked before any thread starts so that only it receives them, waking every
//! [`CONTACT_POLL`] to print new contacts), or exits without stopping the rig and removing
//! its socket.
//!
//! Exit codes: 0 after a clean stop on a signal; 1 when the rig cannot start (PTY, socket);
//! 2 for a bad command line or configuration (the message names the file and key).

use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::{SfdFlags, SignalFd};
use servo_hal::sim::config::{ClockMode, RigConfig};
use servo_hal::sim::contact::{ContactRecord, CONTACT_KINDS};
use servo_hal::sim::rig::{Rig, RigError};
use std::io::Write;
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// How often the serving thread looks for new contacts between signals.
pub const CONTACT_POLL: Duration = Duration::from_millis(100);

/// Waits up to `timeout` for one of the signals `fd` takes (blocked in this thread);
/// `Ok(None)` on timeout.
fn wait_signal(fd: &SignalFd, timeout: Duration) -> nix::Result<Option<Signal>> {
    let ms = u16::try_from(timeout.as_millis()).unwrap_or(u16::MAX);
    let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
    match nix::poll::poll(&mut fds, PollTimeout::from(ms)) {
        Ok(0) | Err(nix::errno::Errno::EINTR) => return Ok(None),
        Ok(_) => {}
        Err(e) => return Err(e),
    }
    match fd.read_signal()? {
        Some(info) => Signal::try_from(info.ssi_signo as i32).map(Some),
        None => Ok(None),
    }
}

/// `contacts: N (table n, cube n)`.
pub fn contact_summary(contacts: &[ContactRecord]) -> String {
    let by_kind: Vec<String> = CONTACT_KINDS
        .iter()
        .map(|k| {
            let n = contacts.iter().filter(|c| c.kind == *k).count();
            format!("{} {n}", k.name())
        })
        .collect();
    format!("contacts: {} ({})", contacts.len(), by_kind.join(", "))
}

/// Arguments of `servo-tools rig`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Rig configuration (TOML: the keys of `servo --print-config`'s [sim.rig]). Without it:
    /// the thesis scenario. `clock` defaults to "realtime" here.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Write a ready `servo` config for this start (camera.backend = "sim", its socket, its
    /// serial port, and the rig arm's start pose, joint ranges and WH there) to FILE before
    /// the two path lines are printed: `servo --config FILE` then runs against this rig.
    #[arg(long, value_name = "FILE")]
    pub write_config: Option<PathBuf>,
}

/// The `servo` config for a started rig: its paths, its camera's size and rate, and the
/// values a lab measures at its arm, here known exactly (the rig's start pose and joint
/// ranges, and what its `WH` answers at that pose). The markers are servo's defaults, which
/// are the default scene's colours.
pub fn servo_config(rig: &Rig) -> Result<String, String> {
    use toml::Value;
    let cfg = rig.config();
    let c = &cfg.controller;
    let start = c.start_pose;
    let wh = servo_hal::sim::kinematics::tool_point(&start).map(|v| (v * 100.0).round() / 100.0);
    let floats = |v: &[f64]| Value::Array(v.iter().map(|&x| Value::Float(x)).collect());
    let table = |pairs: Vec<(&str, Value)>| {
        Value::Table(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
    };
    let path = |p: &Path| Value::String(p.to_string_lossy().into_owned());
    let doc = table(vec![
        (
            "camera",
            table(vec![
                ("backend", Value::String("sim".into())),
                ("socket", path(rig.camera_path())),
                ("width", Value::Integer(cfg.camera.width.into())),
                ("height", Value::Integer(cfg.camera.height.into())),
                ("frame_rate", Value::Integer(cfg.frame_rate.round() as i64)),
            ]),
        ),
        (
            "serial",
            table(vec![
                ("path", path(rig.serial_path())),
                ("expected_wh", floats(&wh)),
            ]),
        ),
        (
            "control",
            table(vec![
                ("start_pose_deg", floats(&start)),
                (
                    "joint_limits_deg",
                    Value::Array(
                        (0..5)
                            .map(|i| floats(&[c.joint_limits.min[i], c.joint_limits.max[i]]))
                            .collect(),
                    ),
                ),
            ]),
        ),
    ]);
    let body = toml::to_string(&doc).map_err(|e| format!("cannot format the config: {e}"))?;
    Ok(format!(
        "# servo config for `servo-tools rig` (pid {}): its paths change at every start.\n\
         # Written by `servo-tools rig --write-config`; run `servo --config THIS_FILE`.\n{body}",
        std::process::id(),
    ))
}

/// The configuration: the file's, or the thesis defaults, with a realtime clock unless the
/// file sets `clock`.
pub fn load_config(path: Option<&Path>) -> Result<RigConfig, String> {
    let Some(path) = path else {
        return Ok(RigConfig {
            clock: ClockMode::Realtime,
            ..RigConfig::default()
        });
    };
    let text = servo::files::read_text(path, servo::files::CONFIG)
        .map_err(|e| format!("config file {}: {e}", path.display()))?;
    let mut cfg =
        RigConfig::from_toml_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    // Parsed once more as a plain table only to see whether `clock` was given (it parsed
    // above, so this cannot fail differently).
    let sets_clock = text
        .parse::<toml::Table>()
        .map(|t| t.contains_key("clock"))
        .unwrap_or(false);
    if !sets_clock {
        cfg.clock = ClockMode::Realtime;
    }
    Ok(cfg)
}

/// Runs `servo-tools rig`.
pub fn run(args: Args) -> ExitCode {
    let cfg = match load_config(args.config.as_deref()) {
        Ok(c) => c,
        Err(msg) => {
            eprintln!("servo-tools rig: {msg}");
            return ExitCode::from(2);
        }
    };
    // Block the stop signals before the rig's threads exist: they inherit the mask, so the
    // signals stay pending until this thread takes them with sigwait.
    let mut signals = SigSet::empty();
    signals.add(Signal::SIGINT);
    signals.add(Signal::SIGTERM);
    if let Err(e) = signals.thread_block() {
        eprintln!("servo-tools rig: cannot block SIGINT/SIGTERM: {e}");
        return ExitCode::from(1);
    }
    let mut rig = match Rig::start(cfg) {
        Ok(r) => r,
        Err(e @ RigError::Config(_)) => {
            eprintln!("servo-tools rig: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("servo-tools rig: {e}");
            return ExitCode::from(1);
        }
    };
    // The config is on disk before the path lines: a reader of the lines may use it at once.
    if let Some(file) = &args.write_config {
        let written = servo_config(&rig)
            .and_then(|text| std::fs::write(file, text).map_err(|e| format!("cannot write: {e}")));
        if let Err(e) = written {
            eprintln!("servo-tools rig: --write-config {}: {e}", file.display());
            rig.shutdown();
            return ExitCode::from(2);
        }
    }
    {
        let mut out = std::io::stdout().lock();
        // Nobody may be reading stdout (e.g. started in the background): serve anyway.
        let _ = writeln!(out, "serial: {}", rig.serial_path().display());
        let _ = writeln!(out, "camera: {}", rig.camera_path().display());
        if let Some(file) = &args.write_config {
            let _ = writeln!(out, "config: {} (servo --config {0})", file.display());
        }
        let _ = out.flush();
    }
    let fd = match SignalFd::with_flags(&signals, SfdFlags::SFD_NONBLOCK) {
        Ok(fd) => fd,
        Err(e) => {
            eprintln!("servo-tools rig: cannot open a signalfd for SIGINT/SIGTERM: {e}");
            return ExitCode::from(1);
        }
    };
    let mut printed = 0;
    let mut print_new = |rig: &Rig| {
        let contacts = rig.contacts();
        if contacts.len() > printed {
            let mut out = std::io::stdout().lock();
            for c in &contacts[printed..] {
                let _ = writeln!(out, "contact: {c}");
            }
            let _ = out.flush();
            printed = contacts.len();
        }
    };
    let code = loop {
        print_new(&rig);
        match wait_signal(&fd, CONTACT_POLL) {
            Ok(None) => {}
            Ok(Some(sig)) => {
                eprintln!("servo-tools rig: {sig} received, stopping");
                break ExitCode::SUCCESS;
            }
            Err(e) => {
                eprintln!("servo-tools rig: waiting for a signal failed: {e}");
                break ExitCode::from(1);
            }
        }
    };
    print_new(&rig);
    if rig.config().scene.contacts {
        eprintln!("servo-tools rig: {}", contact_summary(&rig.contacts()));
    }
    rig.shutdown();
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("servo-tools-rig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn no_file_is_the_thesis_scenario_in_realtime() {
        let cfg = load_config(None).unwrap();
        assert_eq!(cfg.clock, ClockMode::Realtime);
        assert_eq!(cfg.scene, RigConfig::default().scene);
    }

    #[test]
    fn a_file_without_clock_runs_realtime_and_one_with_it_keeps_it() {
        let p = write("noclock.toml", "seed = 3\n");
        let cfg = load_config(Some(&p)).unwrap();
        assert_eq!((cfg.clock, cfg.seed), (ClockMode::Realtime, 3));
        let p = write("lockstep.toml", "clock = \"lockstep\"\n");
        assert_eq!(load_config(Some(&p)).unwrap().clock, ClockMode::Lockstep);
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let p = write("bad.toml", "[camera]\nfx = -3.0\n");
        let e = load_config(Some(&p)).unwrap_err();
        assert!(e.contains("bad.toml") && e.contains("camera.fx"), "{e}");
        let e = load_config(Some(Path::new("/nonexistent/rig.toml"))).unwrap_err();
        assert!(e.contains("/nonexistent/rig.toml"), "{e}");
    }
}
