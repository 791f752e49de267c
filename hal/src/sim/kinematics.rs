//! Forward kinematics of the Mitsubishi Movemaster RV-E3J, for the simulator only.
//!
//! Owns: the joint vector type in the controller's convention (W, S, E, P, R in degrees), the
//! standard Denavit–Hartenberg table of the thesis (DIGEST.md, annexes B/C), the tool point and
//! tool pose in the arm base frame (mm), the thesis joint ranges and the thesis start pose.
//! Never: used by the control core (the controller must learn without kinematics), never does
//! I/O, never panics (non-finite input gives non-finite output).
//!
//! DH convention: `A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`, tool = A1·A2·A3·A4·A5.
//! Controller angles map to DH angles as θ1 = W, θ2 = S − 90, θ3 = E − 4.1, θ4 = P − 85.9,
//! θ5 = R.

/// Joint angles W, S, E, P, R in degrees, in the controller's convention.
pub type Joints = [f64; 5];

/// The thesis start pose W,S,E,P,R = 0,30,90,0,0.
pub const START_POSE: Joints = [0.0, 30.0, 90.0, 0.0, 0.0];

/// One row of the standard DH table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhLink {
    /// Link twist α, degrees.
    pub alpha_deg: f64,
    /// Link length a, mm.
    pub a_mm: f64,
    /// Link offset d, mm.
    pub d_mm: f64,
    /// DH θ = controller angle + this offset, degrees.
    pub theta_offset_deg: f64,
}

/// The RV-E3J DH table (DIGEST.md).
pub const DH_TABLE: [DhLink; 5] = [
    DhLink {
        alpha_deg: -90.0,
        a_mm: 100.0,
        d_mm: 350.0,
        theta_offset_deg: 0.0,
    },
    DhLink {
        alpha_deg: 0.0,
        a_mm: 250.0,
        d_mm: 0.0,
        theta_offset_deg: -90.0,
    },
    DhLink {
        alpha_deg: 0.0,
        a_mm: 280.0,
        d_mm: 0.0,
        theta_offset_deg: -4.1,
    },
    DhLink {
        alpha_deg: -90.0,
        a_mm: 0.0,
        d_mm: 0.0,
        theta_offset_deg: -85.9,
    },
    DhLink {
        alpha_deg: 0.0,
        a_mm: 0.0,
        d_mm: 208.0,
        theta_offset_deg: 0.0,
    },
];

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

/// Position (mm, base frame) and orientation (rotation matrix, rows × columns; columns are the
/// tool frame's x, y, z axes expressed in the base frame) of the tool frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolPose {
    /// Tool point, mm, base frame.
    pub position: [f64; 3],
    /// Rotation of the tool frame relative to the base frame.
    pub rotation: [[f64; 3]; 3],
}

type Mat4 = [[f64; 4]; 4];

fn mat_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut c = [[0.0; 4]; 4];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// `Rz(θ)·Tz(d)·Tx(a)·Rx(α)` with angles in degrees.
fn dh_matrix(theta_deg: f64, link: &DhLink) -> Mat4 {
    let (st, ct) = libm::sincos(theta_deg.to_radians());
    let (sa, ca) = libm::sincos(link.alpha_deg.to_radians());
    [
        [ct, -st * ca, st * sa, link.a_mm * ct],
        [st, ct * ca, -ct * sa, link.a_mm * st],
        [0.0, sa, ca, link.d_mm],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// The homogeneous transform base → tool for controller joint angles `j`.
fn tool_transform(j: &Joints) -> Mat4 {
    let mut t: Mat4 = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for (angle, link) in j.iter().zip(DH_TABLE.iter()) {
        t = mat_mul(&t, &dh_matrix(angle + link.theta_offset_deg, link));
    }
    t
}

/// Tool point (mm, arm base frame) for controller joint angles `j` (degrees).
pub fn tool_point(j: &Joints) -> [f64; 3] {
    tool_pose(j).position
}

/// Full tool pose (position and rotation) for controller joint angles `j` (degrees).
pub fn tool_pose(j: &Joints) -> ToolPose {
    let t = tool_transform(j);
    ToolPose {
        position: [t[0][3], t[1][3], t[2][3]],
        rotation: [
            [t[0][0], t[0][1], t[0][2]],
            [t[1][0], t[1][1], t[1][2]],
            [t[2][0], t[2][1], t[2][2]],
        ],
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
