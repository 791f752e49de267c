//! The depth stage (issue 14 item 2): the image puts the effector on the object's camera
//! ray; its apparent area says where along the ray it is.
//!
//! Owns: the depth error `d = ln(A_g) − a(u_obj, v_obj)`, where `a` is the model's learned
//! ln(effector area) with the tool point at the centre of an object seen at (u_obj, v_obj)
//! on the table ([`servo_models::GoalFit`], from the joint-1 sweep's effector pass), and the image
//! goal (the object's centroid plus the learned offset of the effector there);
//! [`DepthMotion`], the measured response of `d` to joint 1 (least squares over the pure
//! joint-1 moves and the depth moves, recent ones weighted more), and the joint-1 part of a
//! depth move from it.
//! Never: uses kinematics or the camera model, trusts an area clipped by the image border,
//! or guesses a response it has not measured (before a measurement: a probe of
//! `depth_probe_deg`).
//!
//! Why ln: the disc faces the camera, so its area is ∝ 1/Z²: `d ≈ 2·ΔZ/Z` whatever the
//! distance. Why not the object's area: its faces' share of the silhouette changes with the
//! view, so it scatters 2 % about any smooth fit (1 % depth), the disc's 1 %.

use servo_models::GoalFit;

use super::settings::ReachSettings;
use crate::perception::Blob;

/// A blob touching the image border (within this, px) is clipped: its area is not its size.
const BORDER_PX: u16 = 1;
/// Joint-1 moves shorter than this (degrees) are not measured (the area's pixel noise).
const MIN_MEASURED_DEG: f32 = 0.3;
/// Weight of the older measurements at each new one.
const FORGET: f32 = 0.3;
/// |∂d/∂θ1| below this (per degree) is no usable response (joint 1 barely moves the depth).
const MIN_RATE: f32 = 0.002;
/// A joint-1 part below this (degrees) is not worth a move: the depth is as good as it gets.
pub const MIN_DEPTH_STEP_DEG: f32 = 0.05;

/// The blob is clear of the image border (`size` = width, height).
pub fn inside(b: &Blob, size: [u32; 2]) -> bool {
    let w = u16::try_from(size[0]).unwrap_or(u16::MAX);
    let h = u16::try_from(size[1]).unwrap_or(u16::MAX);
    b.x_min >= BORDER_PX
        && b.y_min >= BORDER_PX
        && b.x_max.saturating_add(BORDER_PX) < w
        && b.y_max.saturating_add(BORDER_PX) < h
}

fn ln_area(b: &Blob) -> f32 {
    libm::logf(b.area as f32)
}

/// The image goal: where the effector is when the tool point is at the object's centre.
pub fn goal_px(fit: &GoalFit, object: &Blob) -> [f32; 2] {
    let [_, du, dv] = fit.eval(object.cx, object.cy);
    [object.cx + du, object.cy + dv]
}

/// The depth error (see the module doc); `None` when either blob is clipped by the border or
/// the result is not finite.
pub fn depth_error(fit: &GoalFit, effector: &Blob, object: &Blob, size: [u32; 2]) -> Option<f32> {
    if !(inside(effector, size) && inside(object, size)) {
        return None;
    }
    let [a, _, _] = fit.eval(object.cx, object.cy);
    let d = ln_area(effector) - a;
    d.is_finite().then_some(d)
}

/// The measured response of the depth error to joint 1.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DepthMotion {
    /// Σ w·Δ·d1 and Σ w·d1² over the measured moves (Δ = change of ln A_g).
    sxy: f32,
    sxx: f32,
    /// A move with a joint-1 part is out: ln A_g on its decision frame, and its d1.
    pending: Option<(f32, f32)>,
    /// Depth moves released this episode.
    pub moves: u8,
}

impl DepthMotion {
    /// A move with a joint-1 part `d1` (degrees) went out from a frame with this effector.
    pub fn sent(&mut self, effector: &Blob, d1: f32, size: [u32; 2]) {
        self.pending = (inside(effector, size) && d1.abs() >= MIN_MEASURED_DEG)
            .then(|| (ln_area(effector), d1));
    }

    pub fn forget_pending(&mut self) {
        self.pending = None;
    }

    /// A decision frame after the move: measure the change of the effector's ln area.
    pub fn observe(&mut self, effector: &Blob, size: [u32; 2]) {
        let Some((before, d1)) = self.pending.take() else {
            return;
        };
        if !inside(effector, size) {
            return;
        }
        let delta = ln_area(effector) - before;
        if delta.is_finite() {
            self.sxy = FORGET * self.sxy + delta * d1;
            self.sxx = FORGET * self.sxx + d1 * d1;
        }
    }

    /// ∂d/∂θ1 (per degree), once measured and usable.
    pub fn rate(&self) -> Option<f32> {
        if self.sxx < MIN_MEASURED_DEG * MIN_MEASURED_DEG {
            return None;
        }
        let r = self.sxy / self.sxx;
        (r.is_finite() && r.abs() >= MIN_RATE).then_some(r)
    }

    /// The joint-1 part (degrees) that cancels the depth error `d`: `−d / rate`, at most
    /// `depth_step_bound_deg`; before a measurement, `depth_probe_deg` against the error's
    /// sign (the response's sign is measured on it).
    pub fn step(&self, d: f32, reach: &ReachSettings) -> f32 {
        let b = reach.depth_step_bound_deg;
        let raw = match self.rate() {
            Some(r) => -d / r,
            None => -libm::copysignf(reach.depth_probe_deg, d),
        };
        if raw > b {
            b
        } else if raw < -b {
            -b
        } else if raw.is_finite() {
            raw
        } else {
            0.0
        }
    }

    /// A new episode (start or replan): the response stays measured, the moves count anew.
    pub fn new_episode(&mut self) {
        self.moves = 0;
        self.pending = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZE: [u32; 2] = [640, 480];

    fn disc(cx: f32, cy: f32, area: u32) -> Blob {
        let r = libm::sqrtf(area as f32 / core::f32::consts::PI) as u16 + 1;
        Blob {
            area,
            cx,
            cy,
            x_min: (cx as u16).saturating_sub(r),
            y_min: (cy as u16).saturating_sub(r),
            x_max: cx as u16 + r,
            y_max: cy as u16 + r,
        }
    }

    fn fit(ln_area: f32, du: f32) -> GoalFit {
        let mut coef = [[0.0; servo_models::GOAL_TERMS]; 3];
        coef[0][0] = ln_area;
        coef[1][0] = du;
        GoalFit {
            input_range: [(0.0, 640.0), (0.0, 480.0)],
            coef,
        }
    }

    #[test]
    fn the_error_is_the_log_area_against_the_learned_one_and_needs_whole_blobs() {
        let f = fit(libm::logf(200.0), 1.5);
        let cube = disc(300.0, 200.0, 400);
        // Exactly the learned area: at the object's depth.
        let d = depth_error(&f, &disc(300.0, 200.0, 200), &cube, SIZE).unwrap();
        assert!(d.abs() < 1e-5, "{d}");
        // 4 % larger: nearer the camera (ΔZ/Z ≈ −2 %).
        let d = depth_error(&f, &disc(300.0, 200.0, 208), &cube, SIZE).unwrap();
        assert!((d - libm::logf(1.04)).abs() < 1e-5, "{d}");
        assert_eq!(goal_px(&f, &cube), [301.5, 200.0]);
        // Clipped by the border: no error.
        assert_eq!(depth_error(&f, &disc(5.0, 200.0, 200), &cube, SIZE), None);
    }

    #[test]
    fn the_response_is_measured_then_used_and_probed_before() {
        let r = ReachSettings::PROGRAM;
        let mut m = DepthMotion::default();
        // Nothing measured: a probe against the error's sign.
        assert_eq!(m.step(0.05, &r), -r.depth_probe_deg);
        assert_eq!(m.step(-0.05, &r), r.depth_probe_deg);
        // 2° of joint 1 grew the area by 4 %: 0.0196 per degree.
        m.sent(&disc(300.0, 200.0, 200), 2.0, SIZE);
        m.observe(&disc(310.0, 200.0, 208), SIZE);
        let rate = m.rate().unwrap();
        assert!((rate - libm::logf(1.04) / 2.0).abs() < 1e-5, "{rate}");
        let s = m.step(0.0196, &r);
        assert!((s + 1.0).abs() < 0.01, "{s}");
        // Bounded.
        assert_eq!(m.step(1.0, &r), -r.depth_step_bound_deg);
        // Too short a move, or a clipped blob, measures nothing.
        let before = m;
        m.sent(&disc(300.0, 200.0, 200), 0.1, SIZE);
        m.observe(&disc(300.0, 200.0, 300), SIZE);
        m.sent(&disc(300.0, 200.0, 200), 1.0, SIZE);
        m.observe(&disc(2.0, 200.0, 300), SIZE);
        assert_eq!(m, before);
    }
}
