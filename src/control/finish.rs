//! The finish stage's image-space correction (issue 14): near the goal the policy's moves
//! are measured, and the next wanted displacement is corrected so that what the image
//! actually does is what the control law asks for.
//!
//! Owns: [`FinishModel`], an affine model of the policy's achieved image motion,
//! `Δg ≈ A·d + b` (d = the displacement asked of the policy, Δg = the effector's measured
//! motion), started at `A = I, b = 0` and refined by Broyden's rank-one update after every
//! finish-stage move, and the inverse that turns the wanted motion into the `d` to ask for.
//! This removes the constant bias of a learned policy near `d = 0` (a floor of a few px at
//! gain 0.5 with the thesis nets) and its gain error, from the image alone.
//! Never: uses kinematics or the camera model, or trusts a degenerate estimate (a near
//! singular `A` falls back to the uncorrected displacement).

/// Weight of the bias column in the update (px): the bias is learned about as fast as a
/// displacement of this size.
const BIAS_SCALE_PX: f32 = 5.0;
/// |det A| below this: the estimate is not trusted.
const MIN_DET: f32 = 0.2;
/// Bounds of the estimate: A's diagonal (the policy's gain per axis), its cross terms, and
/// the bias column (× `BIAS_SCALE_PX` = px per move).
const DIAGONAL: (f32, f32) = (0.5, 2.0);
const MAX_CROSS: f32 = 0.5;
const MAX_BIAS: f32 = 1.0;

/// `[A | b / BIAS_SCALE_PX]`, rows u, v.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FinishModel {
    m: [[f32; 3]; 2],
    /// A finish-stage move is out: the effector's position on its decision frame, and the d
    /// asked for.
    pending: Option<([f32; 2], [f32; 2])>,
}

impl Default for FinishModel {
    fn default() -> Self {
        Self {
            m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            pending: None,
        }
    }
}

impl FinishModel {
    /// A finish-stage move asked for `d` from `effector_px` went out.
    pub fn sent(&mut self, effector_px: [f32; 2], d: [f32; 2]) {
        self.pending = Some((effector_px, d));
    }

    /// Any other move went out (or none): nothing to measure.
    pub fn forget_pending(&mut self) {
        self.pending = None;
    }

    /// A decision frame after the move: Broyden's update with the measured motion.
    pub fn observe(&mut self, effector_px: [f32; 2]) {
        let Some((before, d)) = self.pending.take() else {
            return;
        };
        let x = [d[0], d[1], BIAS_SCALE_PX];
        let xx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        let got = [effector_px[0] - before[0], effector_px[1] - before[1]];
        let mut next = self.m;
        for (row, &g) in next.iter_mut().zip(got.iter()) {
            let predicted = row[0] * x[0] + row[1] * x[1] + row[2] * x[2];
            let k = (g - predicted) / xx;
            for (c, &xi) in row.iter_mut().zip(x.iter()) {
                *c += k * xi;
            }
        }
        if next.iter().flatten().all(|v| v.is_finite()) {
            // Bounded: a few noisy small moves must not make the correction explode (a weak
            // image response along the camera ray would otherwise be inverted into overshoot).
            for (r, row) in next.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    let (lo, hi) = if c == r {
                        DIAGONAL
                    } else if c == 2 {
                        (-MAX_BIAS, MAX_BIAS)
                    } else {
                        (-MAX_CROSS, MAX_CROSS)
                    };
                    *v = v.max(lo).min(hi);
                }
            }
            self.m = next;
        }
    }

    /// The displacement to ask of the policy so that the image moves by `wanted` (px).
    pub fn displacement(&self, wanted: [f32; 2]) -> [f32; 2] {
        let [[a, b, bu], [c, d, bv]] = self.m;
        let det = a * d - b * c;
        if !(det.is_finite() && det.abs() >= MIN_DET) {
            return wanted;
        }
        let r = [
            wanted[0] - bu * BIAS_SCALE_PX,
            wanted[1] - bv * BIAS_SCALE_PX,
        ];
        let out = [(d * r[0] - b * r[1]) / det, (a * r[1] - c * r[0]) / det];
        if out.iter().all(|v| v.is_finite()) {
            out
        } else {
            wanted
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A policy whose moves fall short by 20 % and drift by (1, −2) px.
    fn achieved(d: [f32; 2]) -> [f32; 2] {
        [0.8 * d[0] + 1.0, 0.8 * d[1] - 2.0]
    }

    #[test]
    fn starts_as_identity_and_learns_gain_and_bias_from_the_moves() {
        let mut f = FinishModel::default();
        assert_eq!(f.displacement([4.0, -3.0]), [4.0, -3.0]);
        let mut g = [300.0f32, 200.0];
        let goal = [310.0f32, 190.0];
        let mut last = f32::MAX;
        for _ in 0..8 {
            let e = [goal[0] - g[0], goal[1] - g[1]];
            let d = f.displacement([0.8 * e[0], 0.8 * e[1]]);
            f.sent(g, d);
            let m = achieved(d);
            g = [g[0] + m[0], g[1] + m[1]];
            f.observe(g);
            last = libm::hypotf(goal[0] - g[0], goal[1] - g[1]);
        }
        assert!(last < 0.2, "{last}");
    }

    #[test]
    fn no_pending_move_no_update_and_degenerate_estimates_are_not_used() {
        let mut f = FinishModel::default();
        f.observe([1.0, 2.0]);
        assert_eq!(f, FinishModel::default());
        // A non-finite measurement leaves the estimate alone.
        f.sent([0.0, 0.0], [5.0, 0.0]);
        f.observe([f32::NAN, 0.0]);
        assert_eq!(f, FinishModel::default());
        // A nearly singular A: the uncorrected displacement.
        f.m = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]];
        assert_eq!(f.displacement([1.0, 0.5]), [1.0, 0.5]);
    }
}
