//! `ibvs`: classic image-based visual servoing with the TRUE image×arm Jacobian — the
//! calibrated ideal the uncalibrated controllers are measured against.
//!
//! Owns: the Jacobian of the effector marker's (the tool point's) image position w.r.t. joints 2, 3, 4 from the
//! simulator's own kinematics and camera (central differences of projection ∘ forward
//! kinematics at the dead-reckoned joints), and the control law of Corke / ViSP,
//! dθ = −λ J⁺ (s − s*) = J⁺ (λ e) with e = c_obj − c_g: the core hands over λe (its `gain`,
//! clamped to ±[`JACOBIAN_DISPLACEMENT_PX`]) as `displacement_px`; the move is scaled down
//! as a whole to the step bound (direction kept) and then passes the core's guards.
//! Never: exists on the firmware (it needs a calibrated model), or reads the simulator's
//! state: its only inputs are the controller's context and the fixed camera and kinematics.

use super::{pinv_solve, scale_to_bound, to_f32, Jacobian, JACOBIAN_DISPLACEMENT_PX};
use servo::control::{ApproachContext, ApproachPolicy};
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::{tool_point, Joints};

/// Finite-difference step of the Jacobian, degrees.
const H_DEG: f64 = 0.01;
/// Damping of the pseudo-inverse (px/deg): negligible away from singularities.
const DAMPING: f64 = 1e-3;

pub struct Ibvs {
    camera: Camera,
    bound_deg: f64,
}

impl Ibvs {
    pub fn new(camera: Camera, bound_deg: f64) -> Ibvs {
        Ibvs { camera, bound_deg }
    }

    /// The marker's image position at joints `j`.
    fn image(&self, j: &Joints) -> Option<[f64; 2]> {
        self.camera.project(tool_point(j)).map(|q| [q[0], q[1]])
    }

    /// ∂(u, v)/∂(θ2, θ3, θ4) at `j`, px per degree.
    pub fn jacobian(&self, j: &Joints) -> Option<Jacobian> {
        let mut out = [[0.0; 3]; 2];
        for k in 0..3 {
            let mut plus = *j;
            let mut minus = *j;
            plus[k + 1] += H_DEG;
            minus[k + 1] -= H_DEG;
            let (a, b) = (self.image(&plus)?, self.image(&minus)?);
            for r in 0..2 {
                out[r][k] = (a[r] - b[r]) / (2.0 * H_DEG);
            }
        }
        Some(out)
    }
}

impl ApproachPolicy for Ibvs {
    fn displacement_range(&self, _zone: usize) -> [(f32, f32); 2] {
        let c = JACOBIAN_DISPLACEMENT_PX;
        [(-c, c), (-c, c)]
    }

    fn increments(&mut self, ctx: &ApproachContext) -> [f32; 3] {
        let j: Joints = ctx.theta_deg.map(f64::from);
        let d = ctx.displacement_px.map(f64::from);
        match self
            .jacobian(&j)
            .and_then(|jac| pinv_solve(&jac, d, DAMPING))
        {
            Some(x) => to_f32(scale_to_bound(x, self.bound_deg)),
            // Behind the camera: no Jacobian; NaN makes the guards refuse (Fault).
            None => [f32::NAN; 3],
        }
    }

    /// The true Jacobian's prediction (the step is scaled to the bound, not `d`).
    fn expected_motion(&self, ctx: &ApproachContext, increments: &[f32; 3]) -> Option<[f32; 2]> {
        let jac = self.jacobian(&ctx.theta_deg.map(f64::from))?;
        Some(jac.map(|row| {
            (0..3)
                .map(|k| row[k] * f64::from(increments[k]))
                .sum::<f64>() as f32
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo_hal::sim::kinematics::START_POSE;

    #[test]
    fn the_move_produces_the_wanted_displacement_to_first_order() {
        let ibvs = Ibvs::new(Camera::thesis(), 5.0);
        let j0 = START_POSE;
        let jac = ibvs.jacobian(&j0).unwrap();
        let d = [-6.0, -8.0];
        let x = pinv_solve(&jac, d, DAMPING).unwrap();
        let mut j1 = j0;
        for k in 0..3 {
            j1[k + 1] += x[k];
        }
        let (a, b) = (ibvs.image(&j0).unwrap(), ibvs.image(&j1).unwrap());
        assert!((b[0] - a[0] - d[0]).abs() < 0.2, "{a:?} → {b:?}");
        assert!((b[1] - a[1] - d[1]).abs() < 0.2, "{a:?} → {b:?}");
    }
}
