//! The rig's configuration: one TOML document describing a whole simulated run.
//!
//! Owns: [`RigConfig`] and its sections (clock, camera, scene, render, controller, faults),
//! their defaults (the thesis scenario of DESIGN.md §5), TOML parsing with unknown keys
//! rejected, and validation whose errors name the key (`camera.fx`, `faults.camera.occlude[0]
//! .to_frame`, …). Also the per-frame camera conditions the fault schedule implies.
//! Never: starts anything, touches files other than the one it is asked to read, or panics on
//! a document (every problem is a [`ConfigError`]).
//!
//! Layout (every key optional; omitted keys take the defaults):
//! ```toml
//! seed = 1
//! clock = "lockstep"            # or "realtime"
//! frame_rate = 30.0             # Hz
//! socket_dir = "/tmp/my-rig"    # optional; default: a fresh directory under $TMPDIR
//! [camera]                      # sim::camera::Camera (pose + intrinsics)
//! [scene]                       # sim::scene::SceneConfig (cube, effector disc, fixed mark)
//! [render]                      # sim::render::RenderSettings (noise, brightness, gradient, occlude,
//!                               # exposure_drift, white_balance_drift_k, distortion, gain, motion_blur_ms)
//! [controller]                  # sim::controller::ControllerConfig (incl. controller.faults)
//! [faults.camera]               # stall_at_frame, truncated_frame_at, [[occlude]], [[lighting]],
//!                               # drop_probability, flag_probability, [[flagged]], [[half_rate]],
//!                               # [[slow_frames]], timestamp_us_per_frame
//! [faults.serial]               # unplug_at_command
//! [[scene_events]]              # the cube moves: frame + cube (jump), or from_frame +
//!                               # to_frame + to (slide); sim::scene_events
//! ```
//! The controller's own faults (ignored or garbled ER replies, latched error codes) live in
//! `[controller.faults]`, next to the controller they belong to.

use crate::sim::camera::Camera;
use crate::sim::controller::ControllerConfig;
/// Re-exported: the sections' validation error lives in its own leaf module.
pub use crate::sim::invalid_field::InvalidField;
use crate::sim::render::{Conditions, ImageDecoy, RenderSettings};
use crate::sim::scene::{SceneConfig, SceneMarker};
use crate::sim::scene_events::{self, SceneEvent};
use crate::sim::webcam::{validate_probability, StreamHabits};
pub use crate::sim::webcam::{FrameRange, SlowFrame};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::{
    format,
    string::{String, ToString},
    vec::Vec,
};

/// A rig configuration that cannot be used.
#[derive(Clone, Debug, PartialEq)]
pub enum ConfigError {
    /// The document is not valid TOML or does not fit the schema (unknown key, wrong type);
    /// the message carries the line and the key as the TOML parser reports them.
    Parse {
        /// The parser's message.
        message: String,
    },
    /// A value is out of range or inconsistent.
    Invalid {
        /// The full key, e.g. `camera.fx`.
        key: String,
        /// What is wrong with it.
        problem: String,
    },
}

impl ConfigError {
    fn invalid(key: impl Into<String>, problem: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            key: key.into(),
            problem: problem.into(),
        }
    }

    fn in_section(section: &str, e: InvalidField) -> ConfigError {
        ConfigError::invalid(format!("{section}.{}", e.field), e.problem)
    }
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::Parse { message } => write!(f, "rig config: {}", message.trim_end()),
            ConfigError::Invalid { key, problem } => write!(f, "rig config: `{key}` {problem}"),
        }
    }
}

impl std::error::Error for ConfigError {}

/// How simulated time advances.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// One frame period per frame served: deterministic (tests, `collect --sim`).
    Lockstep,
    /// Simulated time follows the wall clock (a person at a serial terminal).
    Realtime,
}

/// Hide one marker for a range of frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcclusionFault {
    /// The marker hidden.
    pub marker: SceneMarker,
    /// First frame (sequence number) without it.
    pub from_frame: u32,
    /// Last frame without it (inclusive); `None` = for the rest of the run.
    #[serde(default)]
    pub to_frame: Option<u32>,
}

/// Change the lighting for a range of frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingFault {
    /// Factor multiplying the brightness (0..=4).
    pub factor: f64,
    /// First frame with it.
    pub from_frame: u32,
    /// Last frame with it (inclusive); `None` = for the rest of the run.
    #[serde(default)]
    pub to_frame: Option<u32>,
}

/// Something of a marker's colour in view that is not the marker (issue 24): a disc drawn in
/// the image over everything (a red sleeve, a red tool, a reflection), still or moving, or
/// the whole frame flooded with the colour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoyFault {
    /// Whose colour it has.
    pub colour_of: SceneMarker,
    /// First frame (sequence number) with it.
    pub from_frame: u32,
    /// Last frame with it (inclusive); `None` = for the rest of the run.
    #[serde(default)]
    pub to_frame: Option<u32>,
    /// Its centre in the image on `from_frame`, px.
    #[serde(default)]
    pub at_px: [f64; 2],
    /// Its motion, px per frame (0 = still).
    #[serde(default)]
    pub velocity_px: [f64; 2],
    /// Its radius, px.
    #[serde(default = "DecoyFault::default_radius")]
    pub radius_px: f64,
    /// The whole frame in the colour instead of a disc.
    #[serde(default)]
    pub flood: bool,
}

impl DecoyFault {
    fn default_radius() -> f64 {
        16.0
    }
}

/// Decoys drawn on one frame at most (more are a configuration error).
pub const MAX_DECOYS: usize = 4;

fn window_contains(from: u32, to: Option<u32>, frame: u32) -> bool {
    frame >= from && to.is_none_or(|t| frame <= t)
}

/// Faults of the camera side (the stream habits' models are in `sim::webcam`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraFaults {
    /// From this frame on, requests are no longer answered (the camera hangs).
    pub stall_at_frame: Option<u32>,
    /// This frame is sent with half its payload, then the connection is closed.
    pub truncated_frame_at: Option<u32>,
    /// Markers hidden over frame ranges.
    pub occlude: Vec<OcclusionFault>,
    /// Lighting changes over frame ranges (overlapping factors multiply).
    pub lighting: Vec<LightingFault>,
    /// Probability that a frame is dropped (never delivered; the next `seq` jumps), 0..=1.
    pub drop_probability: f64,
    /// Probability that a frame's buffer comes flagged bad, 0..=1.
    pub flag_probability: f64,
    /// Frame ranges whose buffers all come flagged bad (a burst).
    pub flagged: Vec<FrameRange>,
    /// Frame ranges taken at half the frame rate (two periods per frame; lockstep only).
    pub half_rate: Vec<FrameRange>,
    /// Things of a marker's colour that are not the marker (at most [`MAX_DECOYS`]).
    pub decoy: Vec<DecoyFault>,
    /// Single frames that come late: each takes its own number of periods (lockstep only).
    pub slow_frames: Vec<SlowFrame>,
    /// The camera's own clock: a frame's timestamp is its sequence number times this (µs),
    /// whatever simulated time did (`None`: the timestamp is simulated time). 1 = a clock
    /// that crawls 1 µs per frame.
    pub timestamp_us_per_frame: Option<u64>,
}

impl CameraFaults {
    /// The stream habits (drops, flags, half rate) with the rig's `seed`.
    pub fn habits(&self, seed: u64) -> StreamHabits<'_> {
        StreamHabits {
            drop_probability: self.drop_probability,
            flag_probability: self.flag_probability,
            flagged: &self.flagged,
            half_rate: &self.half_rate,
            slow_frames: &self.slow_frames,
            seed,
        }
    }

    /// The timestamp the camera puts on frame `seq` taken at simulated time `t_us` (see
    /// `timestamp_us_per_frame`).
    pub fn stamp_us(&self, seq: u32, t_us: u64) -> u64 {
        match self.timestamp_us_per_frame {
            Some(step) => u64::from(seq).saturating_mul(step),
            None => t_us,
        }
    }

    /// The lighting and hidden markers of frame `frame`.
    pub fn conditions_at(&self, frame: u32) -> Conditions {
        let mut c = Conditions::default();
        for o in &self.occlude {
            if window_contains(o.from_frame, o.to_frame, frame) {
                c.hidden[o.marker as usize] = true;
            }
        }
        for l in &self.lighting {
            if window_contains(l.from_frame, l.to_frame, frame) {
                c.lighting *= l.factor;
            }
        }
        for (slot, d) in c.decoys.iter_mut().zip(&self.decoy) {
            if window_contains(d.from_frame, d.to_frame, frame) {
                let k = f64::from(frame - d.from_frame);
                *slot = Some(ImageDecoy {
                    colour_of: d.colour_of,
                    centre_px: [
                        d.at_px[0] + k * d.velocity_px[0],
                        d.at_px[1] + k * d.velocity_px[1],
                    ],
                    radius_px: if d.flood { f64::INFINITY } else { d.radius_px },
                });
            }
        }
        c
    }
}

/// Faults of the serial side (the controller's own are in `controller.faults`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SerialFaults {
    /// The cable is pulled when the command with this transcript index (0-based) arrives:
    /// the rig closes its side of the pseudo-terminal.
    pub unplug_at_command: Option<u32>,
}

/// All injected faults (off by default).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Camera-side faults.
    pub camera: CameraFaults,
    /// Serial-side faults.
    pub serial: SerialFaults,
}

/// A whole simulated run. `Default` is the thesis scenario in lockstep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigConfig {
    /// Seed of every random choice (render noise).
    pub seed: u64,
    /// How simulated time advances.
    pub clock: ClockMode,
    /// Camera frame rate, Hz (0 < rate ≤ 1000).
    pub frame_rate: f64,
    /// Directory for the camera socket; `None` = a fresh temporary directory.
    pub socket_dir: Option<PathBuf>,
    /// The camera.
    pub camera: Camera,
    /// What the camera sees.
    pub scene: SceneConfig,
    /// How the image is made.
    pub render: RenderSettings,
    /// The fake Movemaster controller.
    pub controller: ControllerConfig,
    /// Injected faults.
    pub faults: FaultConfig,
    /// The cube moved at given frames (track mode's rehearsal; none by default).
    pub scene_events: Vec<SceneEvent>,
}

impl Default for RigConfig {
    fn default() -> Self {
        RigConfig {
            seed: 1,
            clock: ClockMode::Lockstep,
            frame_rate: 30.0,
            socket_dir: None,
            camera: Camera::thesis(),
            scene: SceneConfig::default(),
            render: RenderSettings::default(),
            controller: ControllerConfig::default(),
            faults: FaultConfig::default(),
            scene_events: Vec::new(),
        }
    }
}

impl RigConfig {
    /// Parses a TOML document (unknown keys are errors) and validates it.
    pub fn from_toml_str(text: &str) -> Result<RigConfig, ConfigError> {
        let cfg: RigConfig =
            crate::strict_toml::from_str(text).map_err(|e| ConfigError::Parse {
                message: e.to_string().replace(
                    e.message().trim_end(),
                    &crate::strict_toml::suggest(
                        e.message().trim_end(),
                        "`servo --print-config`, under [sim.rig],",
                    ),
                ),
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The TOML text of this configuration (every key written out).
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Parse {
            message: format!("cannot write the configuration as TOML: {e}"),
        })
    }

    /// The frame period in µs of simulated time (10⁶ / frame_rate, rounded; frame n is at
    /// n · period).
    pub fn frame_period_us(&self) -> u64 {
        let p = (1e6 / self.frame_rate).round();
        if p.is_finite() && p >= 1.0 {
            p as u64
        } else {
            1
        }
    }

    /// Checks every value; the error names the full key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.frame_rate.is_finite() && self.frame_rate > 0.0 && self.frame_rate <= 1000.0) {
            return Err(ConfigError::invalid(
                "frame_rate",
                format!("must be in (0, 1000] Hz, got {}", self.frame_rate),
            ));
        }
        if let Some(dir) = &self.socket_dir {
            if dir.as_os_str().is_empty() {
                return Err(ConfigError::invalid("socket_dir", "must not be empty"));
            }
            // sun_path holds 108 bytes including the NUL; the socket is `camera.sock` inside.
            if dir.as_os_str().len() + "/camera.sock".len() >= 108 {
                return Err(ConfigError::invalid(
                    "socket_dir",
                    format!(
                        "is too long for a Unix socket path ({} bytes, at most 95): {}",
                        dir.as_os_str().len(),
                        dir.display()
                    ),
                ));
            }
        }
        self.camera
            .validate()
            .map_err(|e| ConfigError::in_section("camera", e))?;
        self.scene
            .validate()
            .map_err(|e| ConfigError::in_section("scene", e))?;
        self.render
            .validate()
            .map_err(|e| ConfigError::in_section("render", e))?;
        // ControllerConfig's keys already carry the `controller.` prefix.
        self.controller
            .validate()
            .map_err(|e| ConfigError::invalid(e.key, e.reason))?;
        scene_events::validate(&self.scene_events)
            .map_err(|e| ConfigError::invalid(e.key, e.problem))?;
        for (k, o) in self.faults.camera.occlude.iter().enumerate() {
            if o.to_frame.is_some_and(|t| t < o.from_frame) {
                return Err(ConfigError::invalid(
                    format!("faults.camera.occlude[{k}].to_frame"),
                    format!("must be ≥ from_frame ({})", o.from_frame),
                ));
            }
        }
        let cf = &self.faults.camera;
        if cf.decoy.len() > MAX_DECOYS {
            return Err(ConfigError::invalid(
                "faults.camera.decoy",
                format!("at most {MAX_DECOYS} decoys, got {}", cf.decoy.len()),
            ));
        }
        for (k, d) in cf.decoy.iter().enumerate() {
            let key = |f: &str| format!("faults.camera.decoy[{k}].{f}");
            if d.to_frame.is_some_and(|t| t < d.from_frame) {
                return Err(ConfigError::invalid(
                    key("to_frame"),
                    format!("must be ≥ from_frame ({})", d.from_frame),
                ));
            }
            if !(d.radius_px.is_finite() && d.radius_px > 0.0 && d.radius_px <= 10_000.0) {
                return Err(ConfigError::invalid(
                    key("radius_px"),
                    format!("must be in (0, 10000] px, got {}", d.radius_px),
                ));
            }
            for (f, v) in [("at_px", d.at_px), ("velocity_px", d.velocity_px)] {
                if !v.iter().all(|x| x.is_finite() && x.abs() <= 100_000.0) {
                    return Err(ConfigError::invalid(
                        key(f),
                        format!("must be finite and within ±100000 px, got {v:?}"),
                    ));
                }
            }
        }
        for (field, p) in [
            ("drop_probability", cf.drop_probability),
            ("flag_probability", cf.flag_probability),
        ] {
            validate_probability(field, p)
                .map_err(|e| ConfigError::in_section("faults.camera", e))?;
        }
        if cf.drop_probability >= 1.0 {
            return Err(ConfigError::invalid(
                "faults.camera.drop_probability",
                "must be less than 1 (a camera that drops every frame serves none)",
            ));
        }
        for (name, ranges) in [("flagged", &cf.flagged), ("half_rate", &cf.half_rate)] {
            for (k, r) in ranges.iter().enumerate() {
                if r.to_frame.is_some_and(|t| t < r.from_frame) {
                    return Err(ConfigError::invalid(
                        format!("faults.camera.{name}[{k}].to_frame"),
                        format!("must be ≥ from_frame ({})", r.from_frame),
                    ));
                }
            }
        }
        for (k, f) in cf.slow_frames.iter().enumerate() {
            if f.periods == 0 || f.periods > 10_000 {
                return Err(ConfigError::invalid(
                    format!("faults.camera.slow_frames[{k}].periods"),
                    format!("must be 1..=10000 frame periods, got {}", f.periods),
                ));
            }
        }
        if cf.timestamp_us_per_frame == Some(0) {
            return Err(ConfigError::invalid(
                "faults.camera.timestamp_us_per_frame",
                "must be at least 1 µs (timestamps must increase)",
            ));
        }
        for (k, l) in self.faults.camera.lighting.iter().enumerate() {
            if !(l.factor.is_finite() && (0.0..=4.0).contains(&l.factor)) {
                return Err(ConfigError::invalid(
                    format!("faults.camera.lighting[{k}].factor"),
                    format!("must be in 0..=4, got {}", l.factor),
                ));
            }
            if l.to_frame.is_some_and(|t| t < l.from_frame) {
                return Err(ConfigError::invalid(
                    format!("faults.camera.lighting[{k}].to_frame"),
                    format!("must be ≥ from_frame ({})", l.from_frame),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn invalid_key(text: &str) -> String {
        match RigConfig::from_toml_str(text) {
            Err(ConfigError::Invalid { key, .. }) => key,
            other => panic!("expected an invalid key, got {other:?}"),
        }
    }

    #[test]
    fn empty_document_is_the_thesis_scenario() {
        let cfg = RigConfig::from_toml_str("").unwrap();
        assert_eq!(cfg, RigConfig::default());
        assert_eq!(cfg.clock, ClockMode::Lockstep);
        assert_eq!(cfg.camera, Camera::thesis());
        assert_eq!(cfg.scene.object.centre, [390.0, 0.0, -126.0]);
        assert_eq!(cfg.frame_rate, 30.0);
        assert_eq!(cfg.frame_period_us(), 33_333);
    }

    #[test]
    fn a_full_document_parses() {
        let cfg = RigConfig::from_toml_str(
            r#"
            seed = 42
            clock = "realtime"
            frame_rate = 25.0
            [camera]
            fx = 500.0
            [scene.object]
            centre = [500.0, 0.0, -126.0]
            [scene.fixed_mark]
            colour = [200, 40, 40]
            [render]
            noise = 0
            gradient = [0.1, 0.0]
            occlude = { fixed = true }
            [controller]
            mj_fields = 6
            [faults.camera]
            stall_at_frame = 100
            truncated_frame_at = 50
            [[faults.camera.occlude]]
            marker = "effector"
            from_frame = 10
            to_frame = 12
            [[faults.camera.lighting]]
            factor = 0.5
            from_frame = 20
            [faults.serial]
            unplug_at_command = 7
            "#,
        )
        .unwrap();
        assert_eq!(cfg.seed, 42);
        assert_eq!(cfg.clock, ClockMode::Realtime);
        assert_eq!(cfg.camera.fx, 500.0);
        assert_eq!(
            cfg.camera.fy, 400.0,
            "the rest of [camera] keeps its defaults"
        );
        assert_eq!(cfg.scene.object.size, 40.0);
        assert!(cfg.render.occlude.fixed);
        assert_eq!(cfg.controller.mj_fields, 6);
        assert_eq!(cfg.faults.serial.unplug_at_command, Some(7));
        let f = &cfg.faults.camera;
        assert_eq!(f.conditions_at(9), Conditions::default());
        assert_eq!(f.conditions_at(11).hidden, [true, false, false]);
        assert_eq!(f.conditions_at(13).hidden, [false; 3]);
        assert_eq!(f.conditions_at(19).lighting, 1.0);
        assert_eq!(f.conditions_at(1000).lighting, 0.5);
    }

    #[test]
    fn the_webcam_habits_parse_and_are_off_by_default() {
        let d = RigConfig::default();
        assert_eq!(
            d.faults.camera.habits(1).fate(7),
            crate::sim::webcam::FrameFate::Deliver
        );
        assert_eq!(d.render.exposure_drift, 0.0);
        assert_eq!(d.render.distortion, [0.0, 0.0]);
        let cfg = RigConfig::from_toml_str(
            r#"
            [render]
            exposure_drift = 0.3
            white_balance_drift_k = [3000.0, 6500.0]
            distortion = [-0.25, 0.0]
            gain = 2.0
            motion_blur_ms = 20.0
            [faults.camera]
            drop_probability = 0.05
            flag_probability = 0.01
            [[faults.camera.flagged]]
            from_frame = 40
            to_frame = 45
            [[faults.camera.half_rate]]
            from_frame = 100
            to_frame = 200
            "#,
        )
        .unwrap();
        let h = cfg.faults.camera.habits(cfg.seed);
        assert_eq!(h.fate(42), crate::sim::webcam::FrameFate::Flag);
        assert_eq!(h.periods(150), 2);
        assert_eq!(h.periods(201), 1);
        let text = cfg.to_toml_string().unwrap();
        assert_eq!(RigConfig::from_toml_str(&text).unwrap(), cfg, "{text}");
    }

    #[test]
    fn written_toml_reads_back_the_same() {
        let mut cfg = RigConfig::default();
        cfg.faults.camera.occlude.push(OcclusionFault {
            marker: SceneMarker::Fixed,
            from_frame: 3,
            to_frame: None,
        });
        cfg.faults.serial.unplug_at_command = Some(2);
        cfg.scene = SceneConfig::thesis_red_red();
        cfg.scene_events.push(SceneEvent {
            frame: Some(40),
            cube: Some([330.0, -120.0, -126.0]),
            ..SceneEvent::default()
        });
        cfg.scene_events.push(SceneEvent {
            from_frame: Some(50),
            to_frame: Some(60),
            to: Some([400.0, 0.0, -126.0]),
            ..SceneEvent::default()
        });
        let text = cfg.to_toml_string().unwrap();
        assert_eq!(RigConfig::from_toml_str(&text).unwrap(), cfg, "{text}");
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_parse_errors_naming_the_key() {
        for (doc, needle) in [
            ("sede = 1", "sede"),
            ("[camera]\nfocal = 1.0", "focal"),
            ("[faults.camera]\nstall = 3", "stall"),
            ("clock = \"fast\"", "fast"),
            ("frame_rate = \"thirty\"", "frame_rate"),
        ] {
            match RigConfig::from_toml_str(doc) {
                Err(e @ ConfigError::Parse { .. }) => {
                    assert!(e.to_string().contains(needle), "{doc:?}: {e}")
                }
                other => panic!("{doc:?}: expected a parse error, got {other:?}"),
            }
        }
    }

    #[test]
    fn out_of_range_values_name_the_full_key() {
        assert_eq!(invalid_key("frame_rate = 0.0"), "frame_rate");
        assert_eq!(invalid_key("[camera]\nfx = -1.0"), "camera.fx");
        assert_eq!(invalid_key("[camera]\nwidth = 641"), "camera.width");
        assert_eq!(
            invalid_key("[scene.object]\nsize = 0.0"),
            "scene.object.size"
        );
        assert_eq!(invalid_key("[render]\nnoise = 100"), "render.noise");
        assert_eq!(
            invalid_key("[controller]\nmj_fields = 4"),
            "controller.mj_fields"
        );
        assert_eq!(
            invalid_key(
                "[[faults.camera.occlude]]\nmarker = \"object\"\nfrom_frame = 5\nto_frame = 4"
            ),
            "faults.camera.occlude[0].to_frame"
        );
        assert_eq!(
            invalid_key("[[faults.camera.lighting]]\nfactor = -1.0\nfrom_frame = 0"),
            "faults.camera.lighting[0].factor"
        );
        assert_eq!(
            invalid_key("[faults.camera]\ndrop_probability = 1.0"),
            "faults.camera.drop_probability"
        );
        assert_eq!(
            invalid_key("[faults.camera]\nflag_probability = -0.1"),
            "faults.camera.flag_probability"
        );
        assert_eq!(
            invalid_key("[[faults.camera.half_rate]]\nfrom_frame = 5\nto_frame = 4"),
            "faults.camera.half_rate[0].to_frame"
        );
        assert_eq!(
            invalid_key("[[faults.camera.flagged]]\nfrom_frame = 5\nto_frame = 1"),
            "faults.camera.flagged[0].to_frame"
        );
        assert_eq!(
            invalid_key("[[faults.camera.slow_frames]]\nframe = 2\nperiods = 0"),
            "faults.camera.slow_frames[0].periods"
        );
        assert_eq!(
            invalid_key("[faults.camera]\ntimestamp_us_per_frame = 0"),
            "faults.camera.timestamp_us_per_frame"
        );
        assert_eq!(
            invalid_key("[controller]\nmotion_start_delay_us = 20000000"),
            "controller.motion_start_delay_us"
        );
        let slow = RigConfig::from_toml_str(
            "[[faults.camera.slow_frames]]\nframe = 2\nperiods = 11\n[faults.camera]\n\
             timestamp_us_per_frame = 1\n",
        )
        .unwrap();
        assert_eq!(slow.faults.camera.habits(0).periods(2), 11);
        assert_eq!(slow.faults.camera.stamp_us(7, 233_331), 7);
        assert_eq!(
            RigConfig::default().faults.camera.stamp_us(7, 233_331),
            233_331
        );
        assert_eq!(
            invalid_key("[render]\nexposure_drift = 1.5"),
            "render.exposure_drift"
        );
        assert_eq!(
            invalid_key("[render]\nwhite_balance_drift_k = [1000.0, 6500.0]"),
            "render.white_balance_drift_k"
        );
        assert_eq!(
            invalid_key("[render]\ndistortion = [-2.0, 0.0]"),
            "render.distortion"
        );
        assert_eq!(invalid_key("[render]\ngain = 20.0"), "render.gain");
        assert_eq!(
            invalid_key("[render]\nmotion_blur_ms = 500.0"),
            "render.motion_blur_ms"
        );
        assert_eq!(
            invalid_key("[render]\nexposure_period_s = 0.0"),
            "render.exposure_period_s"
        );
        assert_eq!(
            invalid_key("[[scene_events]]\nframe = 3\nto = [0.0, 0.0, 0.0]"),
            "scene_events[0]"
        );
        assert_eq!(
            invalid_key("[[scene_events]]\nfrom_frame = 3\nto_frame = 2\nto = [0.0, 0.0, 0.0]"),
            "scene_events[0].to_frame"
        );
        let long = format!("socket_dir = \"/{}\"", "x".repeat(120));
        assert_eq!(invalid_key(&long), "socket_dir");
        let e = RigConfig::from_toml_str("[camera]\nfx = -1.0").unwrap_err();
        assert!(e.to_string().contains("`camera.fx`"), "{e}");
    }
}
