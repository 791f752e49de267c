//! The depth stage (issue 14 item 2): the image puts the effector on the object's camera
//! ray; its apparent area says where along the ray it is.
//!
//! Owns: the depth error `d = ln(A_g) − a(u_obj, v_obj)`, where `a` is the model's learned
//! ln(effector area) with the tool point at the centre of an object seen at (u_obj, v_obj)
//! on the table ([`servo_models::GoalFit`], from the joint-1 sweep's effector pass), and the image
//! goal (the object's centroid plus the learned offset of the effector there);
//! ℓ = ln(area) as the local Jacobian measures it ([`ell`]). The response of `d` to the moves
//! is the local Jacobian's depth row (`control::finish`).
//! Never: uses kinematics or the camera model, or trusts an area clipped by the image border.
//!
//! Why ln: the disc faces the camera, so its area is ∝ 1/Z²: `d ≈ 2·ΔZ/Z` whatever the
//! distance. Why not the object's area: its faces' share of the silhouette changes with the
//! view, so it scatters 2 % about any smooth fit (1 % depth), the disc's 1 %.

use servo_models::GoalFit;

use crate::perception::Blob;

/// A blob touching the image border (within this, px) is clipped: its area is not its size.
const BORDER_PX: u16 = 1;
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

/// ℓ = ln(area) of a blob clear of the border (`None` when clipped or not finite).
pub fn ell(b: &Blob, size: [u32; 2]) -> Option<f32> {
    let l = ln_area(b);
    (inside(b, size) && l.is_finite()).then_some(l)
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
        // Clipped by the border: no error, and no ℓ.
        assert_eq!(depth_error(&f, &disc(5.0, 200.0, 200), &cube, SIZE), None);
        assert_eq!(ell(&disc(5.0, 200.0, 200), SIZE), None);
        assert_eq!(ell(&disc(300.0, 200.0, 200), SIZE), Some(libm::logf(200.0)));
    }
}
