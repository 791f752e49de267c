//! The start-up banner: what this run is, on stderr, before any device is opened.
//!
//! Owns: the `start:` lines — the version and the mode (built-in rig, sim camera socket or
//! V4L2) and the kind of run, the config file, the serial port and its settings, the camera
//! and its mode, the compiled-in model's hash, the controller's mode, the fault latch — so a
//! journal or a terminal shows what a run ran with before its first line of output.
//! Never: opens, reads or checks anything (the config was checked; the devices are opened
//! by `startup`), or prints after the loop has started.
use std::path::Path;

use servo::config::{CameraBackend, Config, FlowControlConfig, Pace, ParityConfig, RunModeConfig};

use super::workbench::Gate;

/// The banner's lines, each starting `start: `, in the order they print.
pub fn lines(config_file: Option<&Path>, cfg: &Config, gate: Gate) -> Vec<String> {
    let run = match gate {
        Gate::Run => "a run",
        Gate::DryRun => "a dry run (--dry-run: no motion is sent)",
        Gate::Step => "step by step (--step: each motion waits for Enter)",
    };
    let mode = match cfg.camera.backend {
        CameraBackend::Builtin => format!(
            "the built-in simulated rig ({})",
            match cfg.sim.pace {
                Pace::Realtime => "paced at its frame rate",
                Pace::Fast => "unpaced: --fast",
            }
        ),
        CameraBackend::Sim => "a simulated rig's camera socket (camera.backend = \"sim\")".into(),
        CameraBackend::V4l => "a V4L2 camera and the arm (camera.backend = \"v4l\")".into(),
    };
    let config = match config_file {
        Some(p) => p.display().to_string(),
        None => "none (the built-in defaults; see servo --print-config)".into(),
    };
    let s = &cfg.serial;
    let port = match (cfg.camera.backend, &s.path) {
        (CameraBackend::Builtin, _) => "the built-in rig's PTY".to_string(),
        (_, Some(p)) => p.clone(),
        (_, None) => "none (serial.path is not set)".to_string(),
    };
    let parity = match s.parity {
        ParityConfig::None => "no parity",
        ParityConfig::Even => "even parity",
        ParityConfig::Odd => "odd parity",
    };
    let flow = match s.flow_control {
        FlowControlConfig::None => "no flow control",
        FlowControlConfig::Software => "software flow control (XON/XOFF)",
        FlowControlConfig::Hardware => "hardware flow control (RTS/CTS)",
    };
    let c = &cfg.camera;
    let camera = match c.backend {
        CameraBackend::Builtin => "the built-in rig's camera".to_string(),
        CameraBackend::Sim => match &c.socket {
            Some(p) => format!("sim socket {}", p.display()),
            None => "sim socket (camera.socket is not set)".into(),
        },
        CameraBackend::V4l => format!("V4L2 {}", c.device),
    };
    let k = &cfg.control;
    let control_mode = match k.mode {
        RunModeConfig::Once => "once (stop at the first convergence)",
        RunModeConfig::Track => "track (keep servoing until stopped)",
    };
    let latch = match &cfg.safety.fault_latch {
        Some(p) => p.display().to_string(),
        None => {
            "none (safety.fault_latch is not set: a fault does not block the next start)".into()
        }
    };
    vec![
        format!(
            "start: servo {} on {mode}, {run}",
            env!("CARGO_PKG_VERSION")
        ),
        format!("start: config: {config}"),
        format!(
            "start: serial: {port}, {} baud, {} data bits, {parity}, {} stop bit{}, {flow}",
            s.baud,
            s.data_bits,
            s.stop_bits,
            if s.stop_bits == 1 { "" } else { "s" }
        ),
        format!(
            "start: camera: {camera}, {}x{} {} at {} fps",
            c.width, c.height, c.pixel_format, c.frame_rate
        ),
        format!(
            "start: model: sha256 {} (compiled in; provenance: models/default_model.json)",
            servo::record::model_sha256(&servo_models::DEFAULT)
        ),
        format!(
            "start: control: mode {control_mode}, tolerance {} px, speed {}",
            k.tolerance_px,
            match k.speed {
                Some(v) => v.to_string(),
                None => "none".into(),
            }
        ),
        format!("start: fault latch: {latch}"),
    ]
}

/// Prints [`lines`] on stderr.
pub fn print(config_file: Option<&Path>, cfg: &Config, gate: Gate) {
    for line in lines(config_file, cfg, gate) {
        eprintln!("{line}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_v4l_run_names_its_device_port_settings_and_latch() {
        let mut cfg = Config::default();
        cfg.camera.backend = CameraBackend::V4l;
        cfg.camera.device = "/dev/video2".into();
        cfg.serial.path = Some("/dev/serial/by-id/usb-FTDI-if00-port0".into());
        cfg.serial.parity = ParityConfig::Even;
        cfg.serial.stop_bits = 2;
        cfg.serial.flow_control = FlowControlConfig::Hardware;
        cfg.control.mode = RunModeConfig::Track;
        cfg.safety.fault_latch = Some("/var/lib/servo/fault".into());
        let l = lines(Some(Path::new("/etc/servo/lab.toml")), &cfg, Gate::Step);
        assert_eq!(l.len(), 7, "{l:#?}");
        assert!(l[0].starts_with("start: servo "), "{}", l[0]);
        assert!(
            l[0].contains("on a V4L2 camera and the arm")
                && l[0].ends_with("step by step (--step: each motion waits for Enter)"),
            "{}",
            l[0]
        );
        assert_eq!(l[1], "start: config: /etc/servo/lab.toml");
        assert_eq!(
            l[2],
            format!(
                "start: serial: /dev/serial/by-id/usb-FTDI-if00-port0, {} baud, {} data bits, even parity, 2 stop bits, hardware flow control (RTS/CTS)",
                cfg.serial.baud, cfg.serial.data_bits
            )
        );
        assert!(
            l[3].starts_with("start: camera: V4L2 /dev/video2, "),
            "{}",
            l[3]
        );
        let hash = servo::record::model_sha256(&servo_models::DEFAULT);
        assert_eq!(hash.len(), 64);
        assert!(l[4].contains(&hash), "{}", l[4]);
        assert!(l[5].starts_with("start: control: mode track "), "{}", l[5]);
        assert_eq!(l[6], "start: fault latch: /var/lib/servo/fault");
    }

    #[test]
    fn a_sim_socket_run_names_its_socket() {
        let mut cfg = Config::default();
        cfg.camera.backend = CameraBackend::Sim;
        cfg.camera.socket = Some("/tmp/rig/camera.sock".into());
        cfg.serial.path = Some("/dev/pts/7".into());
        let l = lines(None, &cfg, Gate::DryRun);
        assert!(
            l[0].contains("camera socket") && l[0].contains("a dry run"),
            "{}",
            l[0]
        );
        assert!(l[1].starts_with("start: config: none"), "{}", l[1]);
        assert!(l[2].starts_with("start: serial: /dev/pts/7, "), "{}", l[2]);
        assert!(
            l[3].starts_with("start: camera: sim socket /tmp/rig/camera.sock, "),
            "{}",
            l[3]
        );
    }
}
