//! The simulated camera's image: the scene rasterised into a YUYV frame.
//!
//! Owns: the rendering settings (noise amplitude, brightness factor and gradient, per-marker
//! occlusion switches, and the webcam's image habits: exposure and white-balance drift, lens
//! distortion, gain, motion blur — their models in `sim::webcam`), the sRGB → YUV conversion the rig's images use (BT.601, limited range:
//! Y 16..235, U/V 16..240 around 128, as V4L2 webcams deliver YUYV), the rasteriser (convex
//! polygon scanline fill over each shape's bounding rows), and the deterministic per-pixel,
//! per-frame noise.
//! Never: allocates per frame (the prepared background is built once, and again only when the
//! lighting changes), reads clocks, or panics on a wrong buffer (an error says what size was
//! expected).
//!
//! Choices (DESIGN.md leaves them open):
//! - Brightness: every colour is scaled in RGB by `gain(u, v) = brightness · lighting ·
//!   (1 + gradient[0]·(u − W/2)/W + gradient[1]·(v − H/2)/H)` (clamped at 0), which scales
//!   Y − 16 and the chroma offsets U − 128, V − 128 alike, so hue is kept.
//! - Chroma subsampling: a YUYV pixel pair shares U and V. Where a shape's edge splits a pair,
//!   the pair's chroma becomes the mean of the shape's and what was there before (a box
//!   filter, as a 4:2:2 camera does); each pixel keeps its own Y.
//! - Noise: uniform integer noise in −noise..=noise added to every byte (Y, U and V) after
//!   drawing, from a counter-based hash of (seed, frame, byte index): the same seed, frame and
//!   scene give the same bytes on every run and machine.
//! - Webcam habits, in this order: white balance scales each shape's (and the background's)
//!   RGB before the conversion; exposure drift multiplies the lighting; motion blur averages
//!   the frame drawn at several arm poses (bytes averaged: YUV is linear in RGB); lens
//!   distortion remaps the drawn frame (unmapped pixels show the background); noise last,
//!   `noise · gain` grey levels.
//! - Speed: the background (with its gradient) is prepared once — one row when the gradient
//!   has no vertical part, else the whole frame — and copied per frame; shapes are rasterised
//!   over their own rows only.

use std::{format, vec::Vec};

use crate::sim::invalid_field::InvalidField;
use crate::sim::kinematics::{tool_pose, Joints, ToolPose};
use crate::sim::scene::{pose_at, ExpectedBlob, Scene, SceneMarker, Shape, MAX_SHAPES};

mod conditions;
mod raster;
use crate::sim::scene_events::{self, SceneEvent};
use crate::sim::webcam;
pub use conditions::{Conditions, ImageDecoy};
use heapless::Vec as FixedVec;
use serde::{Deserialize, Serialize};

/// Largest accepted noise amplitude (grey levels).
pub const MAX_NOISE: u8 = 64;

/// Which markers are switched off (not drawn at all).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Occlusion {
    /// Hide the effector disc.
    pub effector: bool,
    /// Hide the cube.
    pub object: bool,
    /// Hide the fixed mark.
    pub fixed: bool,
}

impl Occlusion {
    /// As flags indexed by `SceneMarker as usize`.
    pub fn as_flags(&self) -> [bool; 3] {
        [self.effector, self.object, self.fixed]
    }
}

/// How the image is made (static for a run; faults vary lighting and occlusion per frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSettings {
    /// Noise amplitude in grey levels (uniform in −noise..=noise on every byte), ≤ 64.
    pub noise: u8,
    /// Overall brightness factor (1 = the colours as configured), 0..=4.
    pub brightness: f64,
    /// Relative brightness change across the image width and height, each in −2..=2
    /// (0.4 = 20 % darker at the left edge and 20 % brighter at the right).
    pub gradient: [f64; 2],
    /// Markers switched off for the whole run.
    pub occlude: Occlusion,
    /// Auto-exposure drift: brightness swings by ±this fraction (0.3 = ±30 %), 0..=0.9;
    /// 0 = off.
    pub exposure_drift: f64,
    /// Period of the exposure swing, seconds of simulated time (> 0).
    pub exposure_period_s: f64,
    /// White-balance drift: the light's colour temperature swings over this range (K, each
    /// 1500..=15000), the camera balanced for its middle; `[0, 0]` = off.
    pub white_balance_drift_k: [f64; 2],
    /// Period of the white-balance swing, seconds of simulated time (> 0).
    pub white_balance_period_s: f64,
    /// Radial lens distortion [k1, k2] about the principal point (each −1..=1); 0 = none.
    pub distortion: [f64; 2],
    /// Sensor gain: the noise amplitude is `noise · gain` (0..=16).
    pub gain: f64,
    /// Exposure time (ms, 0..=200) over which a frame taken while the arm moves is blurred;
    /// 0 = no motion blur.
    pub motion_blur_ms: f64,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            noise: 3,
            brightness: 1.0,
            gradient: [0.0, 0.0],
            occlude: Occlusion::default(),
            exposure_drift: 0.0,
            exposure_period_s: 40.0,
            white_balance_drift_k: [0.0, 0.0],
            white_balance_period_s: 60.0,
            distortion: [0.0, 0.0],
            gain: 1.0,
            motion_blur_ms: 0.0,
        }
    }
}

impl RenderSettings {
    /// Checks ranges; the field is named relative to the render section.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if self.noise > MAX_NOISE {
            return Err(InvalidField {
                field: "noise",
                problem: format!("must be ≤ {MAX_NOISE}, got {}", self.noise),
            });
        }
        if !(self.brightness.is_finite() && (0.0..=4.0).contains(&self.brightness)) {
            return Err(InvalidField {
                field: "brightness",
                problem: format!("must be in 0..=4, got {}", self.brightness),
            });
        }
        if !self
            .gradient
            .iter()
            .all(|g| g.is_finite() && (-2.0..=2.0).contains(g))
        {
            return Err(InvalidField {
                field: "gradient",
                problem: format!("each must be in -2..=2, got {:?}", self.gradient),
            });
        }
        let range = |field: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(InvalidField {
                    field,
                    problem: format!("must be in {lo}..={hi}, got {v}"),
                })
            }
        };
        range("exposure_drift", self.exposure_drift, 0.0, 0.9)?;
        range("gain", self.gain, 0.0, 16.0)?;
        range("motion_blur_ms", self.motion_blur_ms, 0.0, 200.0)?;
        for (field, p) in [
            ("exposure_period_s", self.exposure_period_s),
            ("white_balance_period_s", self.white_balance_period_s),
        ] {
            if !(p.is_finite() && p > 0.0) {
                return Err(InvalidField {
                    field,
                    problem: format!("must be a number of seconds > 0, got {p}"),
                });
            }
        }
        if self.white_balance_drift_k != [0.0, 0.0] {
            for t in self.white_balance_drift_k {
                range("white_balance_drift_k", t, 1500.0, 15000.0)?;
            }
        }
        for k in self.distortion {
            range("distortion", k, -1.0, 1.0)?;
        }
        Ok(())
    }
}

/// A frame could not be rendered into the given buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RenderError {
    /// The buffer is not exactly width·height·2 bytes.
    BufferSize {
        /// Bytes a YUYV frame of this camera takes.
        expected: usize,
        /// Bytes given.
        got: usize,
    },
}

impl core::fmt::Display for RenderError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RenderError::BufferSize { expected, got } => write!(
                f,
                "frame buffer is {got} bytes, a YUYV frame of this camera takes {expected}"
            ),
        }
    }
}

impl std::error::Error for RenderError {}

/// sRGB (8 bit) → Y, U, V (BT.601 limited range), unrounded.
fn yuv_f(rgb: [u8; 3]) -> [f32; 3] {
    yuv_cast(rgb, [1.0; 3])
}

/// sRGB (8 bit) with each channel scaled by `cast` (and clipped to 255) → Y, U, V unrounded.
fn yuv_cast(rgb: [u8; 3], cast: [f32; 3]) -> [f32; 3] {
    let [r, g, b] = [0, 1, 2].map(|c| (f32::from(rgb[c]) * cast[c]).clamp(0.0, 255.0));
    [
        16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0,
        128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0,
        128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0,
    ]
}

/// sRGB (8 bit) → Y, U, V bytes as the renderer writes them (BT.601, limited range).
pub fn rgb_to_yuv(rgb: [u8; 3]) -> [u8; 3] {
    scaled_yuv(yuv_f(rgb), 1.0)
}

#[inline]
fn to_byte(x: f32) -> u8 {
    // Float → int casts saturate (and map NaN to 0).
    (x + 0.5) as u8
}

/// The colour `yuv` with its RGB scaled by `gain`.
#[inline]
fn scaled_yuv(yuv: [f32; 3], gain: f32) -> [u8; 3] {
    [
        to_byte(16.0 + gain * (yuv[0] - 16.0)),
        to_byte(128.0 + gain * (yuv[1] - 128.0)),
        to_byte(128.0 + gain * (yuv[2] - 128.0)),
    ]
}

// The frame noise key uses the same deterministic mix as the webcam habits.
use crate::sim::webcam::{mix64, GOLDEN};

/// Renders the scene into YUYV frames.
#[derive(Clone, Debug)]
pub struct Renderer {
    scene: Scene,
    settings: RenderSettings,
    seed: u64,
    /// The prepared background: one row, or `height` rows when the gradient is vertical.
    background: Vec<u8>,
    /// The lighting factor `background` was prepared for.
    background_lighting: f64,
    /// The white balance `background` was prepared for.
    background_wb: [f32; 3],
    /// The white balance of the frame being drawn.
    wb: [f32; 3],
    /// Scratch list of shapes, reused every frame.
    shapes: FixedVec<Shape, MAX_SHAPES>,
    /// Lens distortion: the source pixel of each output pixel (empty without distortion).
    distortion_map: Vec<u32>,
    /// The undistorted frame (distortion only).
    undistorted: Vec<u8>,
    /// One pose's frame and the sums of a motion-blurred frame (motion blur only).
    blur_frame: Vec<u8>,
    blur_sum: Vec<u16>,
    /// Where the cube goes while the rig runs (`[[scene_events]]`; none by default).
    scene_events: Vec<SceneEvent>,
    /// The depth test (gripper mounting only): inverse depth of what was drawn per pixel
    /// (0 = nothing, infinitely far), and one row's pixels a shape covers.
    inv_depth: Vec<f32>,
    row_cover: Vec<bool>,
}

impl Renderer {
    /// A renderer for `scene` (validated) with `settings`; `seed` drives the noise.
    pub fn new(
        scene: Scene,
        settings: RenderSettings,
        seed: u64,
    ) -> Result<Renderer, InvalidField> {
        scene.camera.validate()?;
        scene.config.validate()?;
        settings.validate()?;
        let rows = if settings.gradient[1] == 0.0 {
            1
        } else {
            usize::from(scene.camera.height)
        };
        let len = usize::from(scene.camera.width) * usize::from(scene.camera.height) * 2;
        let distorted = settings.distortion != [0.0, 0.0];
        let blurred = settings.motion_blur_ms > 0.0;
        let mut r = Renderer {
            scene,
            settings,
            seed,
            background: std::vec![0; rows * usize::from(scene.camera.width) * 2],
            background_lighting: f64::NAN,
            background_wb: [1.0; 3],
            wb: [1.0; 3],
            shapes: FixedVec::new(),
            distortion_map: if distorted {
                webcam::distortion_map(&scene.camera, settings.distortion)
            } else {
                Vec::new()
            },
            undistorted: if distorted {
                std::vec![0; len]
            } else {
                Vec::new()
            },
            blur_frame: if blurred {
                std::vec![0; len]
            } else {
                Vec::new()
            },
            blur_sum: if blurred {
                std::vec![0; len]
            } else {
                Vec::new()
            },
            scene_events: Vec::new(),
            inv_depth: if scene.depth_tested() {
                std::vec![0.0; len / 2]
            } else {
                Vec::new()
            },
            row_cover: if scene.depth_tested() {
                std::vec![false; usize::from(scene.camera.width)]
            } else {
                Vec::new()
            },
        };
        r.prepare_background(1.0);
        Ok(r)
    }

    /// The same renderer with the cube moved by `events` on the frames they name.
    pub fn with_scene_events(mut self, events: &[SceneEvent]) -> Renderer {
        self.scene_events = events.to_vec();
        self
    }

    /// The scene being rendered.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The render settings.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// Bytes of one YUYV frame (width · height · 2).
    pub fn frame_len(&self) -> usize {
        usize::from(self.scene.camera.width) * usize::from(self.scene.camera.height) * 2
    }

    /// The gain at pixel (u, v) is `row_gain(v) + slope · u`; returns (row_gain(v), slope).
    fn gain_line(&self, v: f64, lighting: f64) -> (f32, f32) {
        let w = f64::from(self.scene.camera.width);
        let h = f64::from(self.scene.camera.height);
        let base = self.settings.brightness * lighting;
        let [gx, gy] = self.settings.gradient;
        let slope = base * gx / w;
        let at_zero = base * (1.0 - gx / 2.0 + gy * (v - h / 2.0) / h);
        (at_zero as f32, slope as f32)
    }

    fn prepare_background(&mut self, lighting: f64) {
        let width = usize::from(self.scene.camera.width);
        let bg = yuv_cast(self.scene.config.background, self.wb);
        let rows = self.background.len() / (width * 2);
        for j in 0..rows {
            let (a, b) = self.gain_line(j as f64, lighting);
            let row = &mut self.background[j * width * 2..(j + 1) * width * 2];
            for (i, px) in row.chunks_exact_mut(2).enumerate() {
                let c = scaled_yuv(bg, (a + b * i as f32).max(0.0));
                px[0] = c[0];
                px[1] = if i % 2 == 0 { c[1] } else { c[2] };
            }
        }
        self.background_lighting = lighting;
        self.background_wb = self.wb;
    }

    /// The conditions of frame `seq` at simulated time `t_us`: `scheduled` (the fault
    /// schedule's) with this renderer's exposure and white-balance drift applied.
    pub fn webcam_conditions(&self, scheduled: Conditions, t_us: u64) -> Conditions {
        let s = &self.settings;
        let mut c = scheduled;
        c.lighting *=
            webcam::exposure_factor(s.exposure_drift, s.exposure_period_s, self.seed, t_us);
        if s.white_balance_drift_k != [0.0, 0.0] {
            let range = s.white_balance_drift_k;
            let k = webcam::colour_temperature(range, s.white_balance_period_s, self.seed, t_us);
            let g = webcam::white_balance_gains(k, webcam::reference_temperature(range));
            c.white_balance = [0, 1, 2].map(|i| c.white_balance[i] * g[i]);
        }
        c
    }

    /// The blob `marker` should make with the arm at `joints` (see `Scene::expected_blob_at`).
    pub fn expected_blob(&self, marker: SceneMarker, joints: &Joints) -> Option<ExpectedBlob> {
        self.scene.expected_blob_at(marker, &tool_pose(joints))
    }

    /// Renders frame number `frame` with the arm at `joints` into `out` (width·height·2 bytes).
    pub fn render(
        &mut self,
        joints: &Joints,
        frame: u32,
        conditions: &Conditions,
        out: &mut [u8],
    ) -> Result<(), RenderError> {
        self.render_exposure(&[tool_pose(joints)], false, frame, conditions, out)
    }

    /// Renders frame `frame` with the arm at `joints` holding the object: the cube centred on
    /// the tool point, the effector marker hidden behind it.
    pub fn render_holding(
        &mut self,
        joints: &Joints,
        frame: u32,
        conditions: &Conditions,
        out: &mut [u8],
    ) -> Result<(), RenderError> {
        self.render_exposure(&[tool_pose(joints)], true, frame, conditions, out)
    }

    /// Renders with the tool point at `tool_point` (mm, base frame; the tool frame turned as
    /// at the start pose, [`pose_at`]).
    pub fn render_at(
        &mut self,
        tool_point: [f64; 3],
        frame: u32,
        conditions: &Conditions,
        out: &mut [u8],
    ) -> Result<(), RenderError> {
        self.render_exposure(&[pose_at(tool_point)], false, frame, conditions, out)
    }

    /// Renders frame `frame` exposed while the tool passed the poses `tool_poses` (base
    /// frame, in time order; one pose = a still arm): with motion blur on and the poses
    /// apart, the frame is the average of the scene drawn at each; else it is drawn at the
    /// last. `holding`: the cube sits on the tool point, the effector hidden behind it.
    pub fn render_exposure(
        &mut self,
        tool_poses: &[ToolPose],
        holding: bool,
        frame: u32,
        conditions: &Conditions,
        out: &mut [u8],
    ) -> Result<(), RenderError> {
        let expected = self.frame_len();
        if out.len() != expected {
            return Err(RenderError::BufferSize {
                expected,
                got: out.len(),
            });
        }
        let Some(last) = tool_poses.last() else {
            return Ok(());
        };
        let lighting = if conditions.lighting.is_finite() {
            conditions.lighting.clamp(0.0, 4.0)
        } else {
            1.0
        };
        self.wb = if conditions.white_balance.iter().all(|g| g.is_finite()) {
            conditions.white_balance.map(|g| g.clamp(0.0, 4.0))
        } else {
            [1.0; 3]
        };
        if lighting != self.background_lighting || self.wb != self.background_wb {
            self.prepare_background(lighting);
        }
        let placed = self.scene.config.object.centre;
        self.scene.config.object.centre =
            scene_events::cube_centre_at(&self.scene_events, placed, frame);
        let moving = tool_poses.iter().any(|p| p != last);
        let blur = moving && !self.blur_sum.is_empty();
        let mut undistorted = core::mem::take(&mut self.undistorted);
        {
            let target: &mut [u8] = if self.distortion_map.is_empty() {
                &mut *out
            } else {
                &mut undistorted
            };
            if blur {
                let mut one = core::mem::take(&mut self.blur_frame);
                let mut sum = core::mem::take(&mut self.blur_sum);
                sum.fill(0);
                for p in tool_poses {
                    self.draw(p, holding, lighting, conditions, &mut one);
                    for (s, &b) in sum.iter_mut().zip(one.iter()) {
                        *s += u16::from(b);
                    }
                }
                let n = tool_poses.len() as u16;
                for (t, &s) in target.iter_mut().zip(sum.iter()) {
                    *t = ((s + n / 2) / n) as u8;
                }
                self.blur_frame = one;
                self.blur_sum = sum;
            } else {
                self.draw(last, holding, lighting, conditions, target);
            }
        }
        if !self.distortion_map.is_empty() {
            self.remap(&undistorted, out);
        }
        self.undistorted = undistorted;
        self.scene.config.object.centre = placed;

        let amplitude = webcam::noise_amplitude(self.settings.noise, self.settings.gain);
        if amplitude > 0 {
            add_noise(out, amplitude, self.seed, frame);
        }
        Ok(())
    }

    /// The scene with the tool at `tool` into `out` (background, shapes; no noise).
    fn draw(
        &mut self,
        tool: &ToolPose,
        holding: bool,
        lighting: f64,
        conditions: &Conditions,
        out: &mut [u8],
    ) {
        let row_bytes = usize::from(self.scene.camera.width) * 2;
        if self.background.len() == row_bytes {
            for row in out.chunks_exact_mut(row_bytes) {
                row.copy_from_slice(&self.background);
            }
        } else {
            out.copy_from_slice(&self.background);
        }
        let placed = self.scene.config.object.centre;
        let mut hidden_now = conditions.hidden;
        if holding {
            self.scene.config.object.centre = tool.position;
            hidden_now[SceneMarker::Effector as usize] = true;
        }
        let occluded = self.settings.occlude.as_flags();
        let hidden = core::array::from_fn(|k| occluded[k] || hidden_now[k]);
        let mut shapes = core::mem::take(&mut self.shapes);
        self.scene.shapes_at(tool, hidden, &mut shapes);
        let mut depth = core::mem::take(&mut self.inv_depth);
        let mut cover = core::mem::take(&mut self.row_cover);
        depth.fill(0.0);
        for shape in shapes.iter() {
            let test = match shape.inv_depth {
                Some(plane) if !depth.is_empty() => Some(raster::DepthTest {
                    plane,
                    depth: &mut depth,
                    cover: &mut cover,
                }),
                _ => None,
            };
            self.fill_tested(shape, lighting, test, out);
        }
        self.inv_depth = depth;
        self.row_cover = cover;
        for d in conditions.decoys.iter().flatten() {
            if let Some(shape) = conditions::decoy_shape(&self.scene, d) {
                self.fill(&shape, lighting, out);
            }
        }
        self.shapes = shapes;
        self.scene.config.object.centre = placed;
    }

    /// Lens distortion: each output pixel from its source pixel (the map), the background
    /// where the map has none.
    fn remap(&self, src: &[u8], out: &mut [u8]) {
        let map = &self.distortion_map;
        let row_pixels = usize::from(self.scene.camera.width);
        let one_row = self.background.len() == row_pixels * 2;
        for (p, &m) in map.iter().enumerate() {
            let o = 2 * p;
            if m == u32::MAX {
                let b = if one_row { 2 * (p % row_pixels) } else { o };
                out[o] = self.background[b];
                out[o + 1] = self.background[b + 1];
                continue;
            }
            out[o] = src[2 * m as usize];
            // The pair's chroma from the source pair of its first pixel (one sample per pair,
            // as YUYV has).
            let first = match map[p & !1] {
                u32::MAX => m,
                f => f,
            } as usize
                & !1;
            out[o + 1] = src[2 * first + 1 + 2 * (p % 2)];
        }
    }
}

/// Bytes of noise made per block (16 hashes of 32 bits).
const NOISE_BLOCK: usize = 64;

/// A 32-bit integer hash (murmur3's finaliser) of `x`: cheap and vectorisable.
#[inline(always)]
fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x85EB_CA6B);
    x ^= x >> 13;
    x = x.wrapping_mul(0xC2B2_AE35);
    x ^ (x >> 16)
}

/// Adds uniform noise in −amplitude..=amplitude to every byte. Byte `i` of frame `frame`
/// takes byte `i % 4` of `hash32(key ^ (i / 4))` with `key` derived from (seed, frame): the
/// same bytes on every run.
fn add_noise(out: &mut [u8], amplitude: u8, seed: u64, frame: u32) {
    let key = mix64(seed ^ mix64(u64::from(frame).wrapping_add(1).wrapping_mul(GOLDEN))) as u32;
    let span = u16::from(amplitude) * 2 + 1;
    let amp = i16::from(amplitude);
    let apply = |bytes: &mut [u8], random: &[u8]| {
        for (b, &r) in bytes.iter_mut().zip(random) {
            let n = ((u16::from(r) * span) >> 8) as i16 - amp;
            *b = (i16::from(*b) + n).clamp(0, 255) as u8;
        }
    };
    let mut word: u32 = 0;
    let mut blocks = out.chunks_exact_mut(NOISE_BLOCK);
    for block in &mut blocks {
        let mut random = [0u8; NOISE_BLOCK];
        for (k, r) in random.chunks_exact_mut(4).enumerate() {
            r.copy_from_slice(&hash32(key ^ word.wrapping_add(k as u32)).to_le_bytes());
        }
        word = word.wrapping_add((NOISE_BLOCK / 4) as u32);
        apply(block, &random);
    }
    let rest = blocks.into_remainder();
    let mut random = [0u8; NOISE_BLOCK];
    for (k, r) in random.chunks_exact_mut(4).enumerate() {
        r.copy_from_slice(&hash32(key ^ word.wrapping_add(k as u32)).to_le_bytes());
    }
    apply(rest, &random);
}

#[cfg(test)]
mod tests;
