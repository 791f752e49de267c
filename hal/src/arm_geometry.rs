//! The arm's published geometry: forward kinematics of the Mitsubishi Movemaster RV-E3J and
//! the gripper's bounding box, in the arm base frame (mm).
//!
//! Owns: the joint vector type in the controller's convention (W, S, E, P, R in degrees), the
//! standard Denavit–Hartenberg table of the thesis (DIGEST.md, annexes B/C: the manufacturer's
//! link lengths), the tool pose, the wrist centre (the forearm's end), and the gripper as a box
//! around the tool axis ([`GripperGeometry`]) with its lowest point.
//! Never: knows anything about the camera (this is not a calibration: the control law stays
//! uncalibrated; the firmware uses this only for the floor guard, DESIGN.md §4 invariant 11),
//! allocates, does I/O, or panics (non-finite input gives non-finite output).
//!
//! DH convention: `A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`, tool = A1·A2·A3·A4·A5.
//! Controller angles map to DH angles as θ1 = W, θ2 = S − 90, θ3 = E − 4.1, θ4 = P − 85.9,
//! θ5 = R. The tool frame's z axis is the approach axis (from the wrist towards the tool
//! point); its y axis is taken as the fingers' opening direction.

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

/// The homogeneous transform base → frame `links` (1..=5) for controller joint angles `j`.
fn frame_transform(j: &Joints, links: usize) -> Mat4 {
    let mut t: Mat4 = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for (angle, link) in j.iter().zip(DH_TABLE.iter()).take(links) {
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
    let t = frame_transform(j, 5);
    ToolPose {
        position: [t[0][3], t[1][3], t[2][3]],
        rotation: [
            [t[0][0], t[0][1], t[0][2]],
            [t[1][0], t[1][1], t[1][2]],
            [t[2][0], t[2][1], t[2][2]],
        ],
    }
}

/// The wrist centre (DH frame 4's origin: where the forearm ends and the hand begins), mm,
/// base frame.
pub fn wrist_centre(j: &Joints) -> [f64; 3] {
    let t = frame_transform(j, 4);
    [t[0][3], t[1][3], t[2][3]]
}

/// The gripper (fingers and hand) as a box around the tool axis, in the tool frame: it spans
/// `x ∈ ±half_thickness_mm`, `y ∈ ±half_width_mm` (the fingers' opening direction) and
/// `z ∈ [−length_mm, tip_beyond_tool_mm]` (z is the approach axis; the tool point is z = 0).
/// A real gripper fits inside it; the lab measures its own (the defaults are a generic
/// parallel gripper of the arm's size class, not a datum of the RV-E3J).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperGeometry {
    /// How far the fingertips reach beyond the tool point along the approach axis, mm.
    pub tip_beyond_tool_mm: f64,
    /// Half the outer width across the fingers (opening direction, tool y), mm.
    pub half_width_mm: f64,
    /// Half the thickness of fingers and hand (tool x), mm.
    pub half_thickness_mm: f64,
    /// From the tool point back to the flange along the approach axis, mm.
    pub length_mm: f64,
    /// Radius of the forearm's end around the wrist centre, mm.
    pub wrist_radius_mm: f64,
}

impl GripperGeometry {
    /// The defaults: fingertips 10 mm beyond the tool point, 80 mm across, 30 mm thick,
    /// 100 mm from tool point to flange, a 40 mm wrist radius.
    pub const DEFAULT: GripperGeometry = GripperGeometry {
        tip_beyond_tool_mm: 10.0,
        half_width_mm: 40.0,
        half_thickness_mm: 15.0,
        length_mm: 100.0,
        wrist_radius_mm: 40.0,
    };

    /// The box's eight corners in the base frame, mm, for the tool pose `pose`.
    pub fn corners(&self, pose: &ToolPose) -> [[f64; 3]; 8] {
        let mut out = [[0.0; 3]; 8];
        for (k, corner) in out.iter_mut().enumerate() {
            let x = if k & 1 == 0 { -1.0 } else { 1.0 } * self.half_thickness_mm;
            let y = if k & 2 == 0 { -1.0 } else { 1.0 } * self.half_width_mm;
            let z = if k & 4 == 0 {
                -self.length_mm
            } else {
                self.tip_beyond_tool_mm
            };
            let local = [x, y, z];
            for (axis, c) in corner.iter_mut().enumerate() {
                let r = &pose.rotation[axis];
                *c = pose.position[axis] + r[0] * local[0] + r[1] * local[1] + r[2] * local[2];
            }
        }
        out
    }

    /// The lowest point (base-frame z, mm) of the gripper box and of the forearm's end for
    /// controller joint angles `j`: what must stay above the floor.
    pub fn lowest_z(&self, j: &Joints) -> f64 {
        let pose = tool_pose(j);
        let wrist = wrist_centre(j)[2] - self.wrist_radius_mm;
        self.corners(&pose)
            .iter()
            .map(|c| c[2])
            .fold(wrist, |low, z| if z < low { z } else { low })
    }
}

impl Default for GripperGeometry {
    fn default() -> Self {
        GripperGeometry::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// W,S,E,P,R with θ2+θ3+θ4 = 0: the approach axis points straight down.
    const POINTING_DOWN: Joints = [0.0, 30.0, 90.0, 60.0, 0.0];

    #[test]
    fn pointing_down_the_fingertips_are_lowest() {
        let g = GripperGeometry::DEFAULT;
        let tool = tool_point(&POINTING_DOWN);
        let low = g.lowest_z(&POINTING_DOWN);
        assert!(
            (low - (tool[2] - g.tip_beyond_tool_mm)).abs() < 1e-9,
            "{low} vs {tool:?}"
        );
        // The wrist is d5 = 208 mm straight above the tool point.
        let w = wrist_centre(&POINTING_DOWN);
        assert!((w[2] - tool[2] - 208.0).abs() < 1e-9);
        assert!((w[0] - tool[0]).abs() < 1e-9);
    }

    #[test]
    fn a_tilted_gripper_reaches_lower_than_its_tool_point_with_a_corner() {
        // The start pose: the approach axis 30° below the horizontal, so the hand's far
        // corners, not the fingertips' centre, decide the lowest point.
        let g = GripperGeometry::DEFAULT;
        let pose = tool_pose(&START_POSE);
        let low = g.lowest_z(&START_POSE);
        // The tip centre is 10·sin 30° = 5 mm below the tool point; a corner of the 30 mm
        // thick box adds 15·cos 30° ≈ 13 mm.
        let want = pose.position[2] - 10.0 * 0.5 - 15.0 * 0.75f64.sqrt();
        assert!((low - want).abs() < 1e-6, "{low} vs {want}");
    }

    #[test]
    fn corners_are_the_box_in_the_tool_frame() {
        let g = GripperGeometry {
            tip_beyond_tool_mm: 5.0,
            half_width_mm: 20.0,
            half_thickness_mm: 10.0,
            length_mm: 50.0,
            wrist_radius_mm: 0.0,
        };
        let pose = tool_pose(&[12.0, 20.0, 70.0, -10.0, 33.0]);
        for c in g.corners(&pose) {
            // Back to the tool frame: Rᵀ (c − p).
            let d = [0, 1, 2].map(|a| c[a] - pose.position[a]);
            let local = [0, 1, 2].map(|k| (0..3).map(|a| pose.rotation[a][k] * d[a]).sum::<f64>());
            assert!((local[0].abs() - 10.0).abs() < 1e-9);
            assert!((local[1].abs() - 20.0).abs() < 1e-9);
            assert!((local[2] - 5.0).abs() < 1e-9 || (local[2] + 50.0).abs() < 1e-9);
        }
    }

    #[test]
    fn non_finite_joints_give_a_non_finite_lowest_point() {
        let g = GripperGeometry::DEFAULT;
        assert!(!g.lowest_z(&[f64::NAN, 30.0, 90.0, 0.0, 0.0]).is_finite());
    }
}
