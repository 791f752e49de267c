//! The simulator's view of the RV-E3J's kinematics: the published geometry
//! (`crate::arm_geometry`, re-exported here), the thesis joint ranges and the thesis start
//! pose, and the closed form of annex C that cross-checks the matrix product.
//! Never: used by the control law (the controller must learn without kinematics; the firmware
//! takes only the floor guard's geometry from `arm_geometry`), does I/O, or panics.

pub use crate::arm_geometry::{
    tool_point, tool_pose, wrist_centre, DhLink, GripperGeometry, Joints, ToolPose, DH_TABLE,
    START_POSE,
};

/// Per-joint ranges in degrees (inclusive).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Lower bound per joint (W, S, E, P, R), degrees.
    pub min: Joints,
    /// Upper bound per joint (W, S, E, P, R), degrees.
    pub max: Joints,
}

impl JointLimits {
    /// Table 2 of the thesis: W ±160, S ±180, E 0..135, P ±120, R ±200.
    pub const THESIS: JointLimits = JointLimits {
        min: [-160.0, -180.0, 0.0, -120.0, -200.0],
        max: [160.0, 180.0, 135.0, 120.0, 200.0],
    };

    /// True when every joint is finite and inside its range.
    pub fn contains(&self, j: &Joints) -> bool {
        (0..5).all(|i| j[i].is_finite() && j[i] >= self.min[i] && j[i] <= self.max[i])
    }

    /// Index of the first joint outside its range (or non-finite), if any.
    pub fn first_violation(&self, j: &Joints) -> Option<usize> {
        (0..5).find(|&i| !(j[i].is_finite() && j[i] >= self.min[i] && j[i] <= self.max[i]))
    }
}

impl Default for JointLimits {
    fn default() -> Self {
        JointLimits::THESIS
    }
}

/// Tool point from the closed form of annex C (used to cross-check the matrix product).
pub fn tool_point_closed_form(j: &Joints) -> [f64; 3] {
    let t1 = j[0].to_radians();
    let t2 = (j[1] - 90.0).to_radians();
    let t3 = (j[2] - 4.1).to_radians();
    let t4 = (j[3] - 85.9).to_radians();
    let (a1, a2, a3, d1, d5) = (100.0, 250.0, 280.0, 350.0, 208.0);
    let bracket = a1 + a2 * libm::cos(t2) + a3 * libm::cos(t2 + t3) - d5 * libm::sin(t2 + t3 + t4);
    [
        libm::cos(t1) * bracket,
        libm::sin(t1) * bracket,
        d1 - a2 * libm::sin(t2) - a3 * libm::sin(t2 + t3) - d5 * libm::cos(t2 + t3 + t4),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(p: [f64; 3], want: [f64; 3], tol: f64) {
        for i in 0..3 {
            assert!(
                (p[i] - want[i]).abs() <= tol,
                "axis {i}: got {p:?}, want {want:?}"
            );
        }
    }

    #[test]
    fn digest_rest_pose() {
        assert_close(tool_point(&[0.0; 5]), [79.98, 0.00, 1087.28], 0.01);
    }

    #[test]
    fn digest_start_pose() {
        assert_close(tool_point(&START_POSE), [657.01, 0.00, 340.20], 0.01);
    }

    #[test]
    fn digest_third_pose() {
        assert_close(
            tool_point(&[10.0, 20.0, 60.0, -30.0, 0.0]),
            [607.04, 107.04, 786.84],
            0.01,
        );
    }

    #[test]
    fn closed_form_matches_matrix_product() {
        let poses = [
            [0.0; 5],
            START_POSE,
            [10.0, 20.0, 60.0, -30.0, 0.0],
            [-50.0, -40.0, 120.0, 100.0, 33.0],
        ];
        for j in poses {
            assert_close(tool_point(&j), tool_point_closed_form(&j), 1e-9);
        }
    }

    #[test]
    fn roll_does_not_move_the_tool_point_but_turns_the_frame() {
        let a = tool_pose(&START_POSE);
        let b = tool_pose(&[0.0, 30.0, 90.0, 0.0, 45.0]);
        assert_close(a.position, b.position, 1e-9);
        assert!(
            (a.rotation[0][0] - b.rotation[0][0]).abs() > 0.1
                || (a.rotation[1][0] - b.rotation[1][0]).abs() > 0.1
        );
    }

    #[test]
    fn rotation_is_orthonormal() {
        let r = tool_pose(&[10.0, 20.0, 60.0, -30.0, 15.0]).rotation;
        for i in 0..3 {
            for k in 0..3 {
                let dot: f64 = (0..3).map(|m| r[m][i] * r[m][k]).sum();
                let want = if i == k { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn thesis_limits() {
        let l = JointLimits::THESIS;
        assert!(l.contains(&START_POSE));
        assert_eq!(l.first_violation(&[0.0, 30.0, 136.0, 0.0, 0.0]), Some(2));
        assert_eq!(l.first_violation(&[0.0, 30.0, -0.01, 0.0, 0.0]), Some(2));
        assert_eq!(l.first_violation(&[161.0, 30.0, 90.0, 0.0, 0.0]), Some(0));
        assert_eq!(l.first_violation(&[0.0, f64::NAN, 90.0, 0.0, 0.0]), Some(1));
        assert!(l.contains(&[160.0, -180.0, 0.0, 120.0, -200.0]));
    }
}
