//! GENERATED FILE: do not edit. Regenerate with:
//!
//! ```text
//! servo-tools train --data models/data/thesis_sim.csv --seed 1 --hidden 3 --plane-hidden 3 --restarts 3 --epochs 200 --goal 0.01 --max-fail 6 --test-set unseen
//! ```
//!
//! The networks the firmware uses when no other model is configured. Data file hash,
//! seed, sizes, normalisation ranges and metrics: `models/default_model.json`.
//! Weights map premnmx-normalised inputs to the normalised output (see `MlpWeights`).
#![allow(clippy::approx_constant, clippy::excessive_precision)]

use crate::{ApproachNet, MlpWeights, PlaneImageNet, PlaneNet, ServoModel};

/// Hidden units of the joint-1 nets.
pub const PLANE_HIDDEN: usize = 3;
/// Hidden units of the approach nets (joints 2, 3, 4).
pub const APPROACH_HIDDEN: usize = 3;

/// Joint 1, thesis variant: area ratio object / fixed mark → θ1.
/// Inputs (area_ratio) → theta1_deg. MSE (normalised) train 0.01568, validation 0.01492, test 0.01568;
/// epochs 42 (best 36); test mean |error| 2.8745.
const PLANE: PlaneNet = MlpWeights {
    w_hidden: [
        [-0.16262268],
        [21.554895],
        [-1.5080125],
    ],
    b_hidden: [0.6824316, 2.6585546, -1.9233532],
    w_out: [[-1.0554044, -0.057185035, -3.2284672]],
    b_out: [-1.6902252],
    input_range: [(0.795062, 6.148148)],
    output_range: [(-30.0, 30.0)],
};

/// Joint 1, image variant: object image position and area ratio → θ1.
/// Inputs (u_obj_px, v_obj_px, area_ratio) → theta1_deg. MSE (normalised) train 0.00362, validation 0.00322, test 0.00371;
/// epochs 5 (best 5); test mean |error| 1.4224.
const PLANE_IMAGE: PlaneImageNet = MlpWeights {
    w_hidden: [
        [-3.8237803, -10.621654, -2.5097892],
        [0.26399288, -1.1854769, 0.25251836],
        [1.0811151, 0.67753893, -0.5856639],
    ],
    b_hidden: [2.21444, 0.9543966, 1.0181018],
    w_out: [[0.11393111, 1.0106428, -0.55830973]],
    b_out: [0.20840205],
    input_range: [(271.082, 468.12), (116.555, 188.5), (0.795062, 6.148148)],
    output_range: [(-30.0, 30.0)],
};

/// Zone 1, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.01435, validation 0.01721, test 0.02286;
/// epochs 30 (best 24); test mean |error| 0.6863.
const ZONE1_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.2697751, 0.06910506, -1.1121874, -0.36596426],
        [0.3417441, 0.1711815, 1.0042084, 0.48580235],
        [0.03525605, 0.038337138, 1.0096203, 0.07497713],
    ],
    b_hidden: [0.71120733, 0.3031746, -0.26022142],
    w_out: [[6.4573264, -4.340572, 10.118835]],
    b_out: [0.19927943],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.34, 45.0), (-42.853, 35.241)],
    output_range: [(-5.99, 5.99)],
};

/// Zone 1, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01591, validation 0.02602, test 0.02719;
/// epochs 52 (best 46); test mean |error| 0.7902.
const ZONE1_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [0.15785395, -0.0061117876, -0.10228319, -0.63111424],
        [-0.39358455, -0.13431452, 0.1556222, 0.4092928],
        [-0.63670087, -0.29894507, -0.39762518, 0.2668692],
    ],
    b_hidden: [-0.99356174, 1.1539801, 0.70641786],
    w_out: [[-19.921114, -32.33622, 7.983114]],
    b_out: [6.236816],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.34, 45.0), (-42.853, 35.241)],
    output_range: [(-5.9, 6.0)],
};

/// Zone 1, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.26035, validation 0.33178, test 0.30757;
/// epochs 21 (best 15); test mean |error| 0.5427.
const ZONE1_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [0.2738757, -3.797446, -0.58831555, 3.9212255],
        [-0.20783101, 1.5059296, -8.337979, -2.960487],
        [-0.327956, 0.64246005, 0.4747593, -0.17936216],
    ],
    b_hidden: [0.63725406, -1.9034045, -0.011421926],
    w_out: [[0.2952539, 0.3052091, 0.4210076]],
    b_out: [0.038221862],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.34, 45.0), (-42.853, 35.241)],
    output_range: [(-1.18, 1.18)],
};

/// Zone 2, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.00959, validation 0.00935, test 0.00877;
/// epochs 35 (best 35); test mean |error| 0.4461.
const ZONE2_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.43749574, 0.17303512, 0.3078351, -0.45689762],
        [0.4975673, 0.16668366, -0.8409889, -0.3801375],
        [-0.29741317, -0.16500321, -0.739216, -0.46694592],
    ],
    b_hidden: [-0.19978978, -0.9645253, -0.8302059],
    w_out: [[5.1445527, -4.3413844, 5.251261]],
    b_out: [1.2311263],
    input_range: [(173.749, 556.431), (161.594, 453.126), (-46.154, 47.213), (-45.543, 47.931)],
    output_range: [(-5.9, 5.98)],
};

/// Zone 2, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01242, validation 0.01864, test 0.01210;
/// epochs 40 (best 34); test mean |error| 0.5621.
const ZONE2_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.21428765, -0.117202945, 0.57644606, 0.38543513],
        [-0.20628408, -0.20137542, -0.6058051, -0.5595138],
        [0.32418635, 0.223897, 0.43540987, -0.22233276],
    ],
    b_hidden: [0.93678755, -0.7900171, 0.01717275],
    w_out: [[-8.988233, -6.98417, -6.108553]],
    b_out: [2.1448348],
    input_range: [(173.749, 556.431), (161.594, 453.126), (-46.154, 47.213), (-45.543, 47.931)],
    output_range: [(-5.91, 5.95)],
};

/// Zone 2, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.30680, validation 0.25808, test 0.35280;
/// epochs 9 (best 3); test mean |error| 0.6192.
const ZONE2_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [0.5314732, 0.0516628, -0.5353755, 0.9398052],
        [-1.750664, -0.14792421, -0.64672834, 1.5818886],
        [1.0219555, -0.595401, -0.5158231, -1.7577488],
    ],
    b_hidden: [-0.17275353, -0.3342549, -0.5378344],
    w_out: [[-0.119457744, 0.047324486, 0.14208467]],
    b_out: [0.053766184],
    input_range: [(173.749, 556.431), (161.594, 453.126), (-46.154, 47.213), (-45.543, 47.931)],
    output_range: [(-1.19, 1.2)],
};

/// Zone 3, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.01732, validation 0.03362, test 0.02495;
/// epochs 65 (best 59); test mean |error| 0.7375.
const ZONE3_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.90251297, -0.34078178, 0.10842723, -0.8004804],
        [1.0208373, 0.4508118, -0.44199532, 0.52005845],
        [0.95787835, 0.117466, 2.8757234, -3.5168102],
    ],
    b_hidden: [-1.3171467, 1.6145228, -0.008676387],
    w_out: [[10.370244, 9.890756, 0.72602296]],
    b_out: [0.14148962],
    input_range: [(166.53, 628.573), (149.157, 470.898), (-56.669, 51.537), (-71.702, 56.394)],
    output_range: [(-5.95, 5.99)],
};

/// Zone 3, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01371, validation 0.01848, test 0.01178;
/// epochs 200 (best 200); test mean |error| 0.4999.
const ZONE3_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.07649095, -0.091961205, -0.5364614, -0.19646534],
        [0.14915355, 0.1538483, 0.51844406, 0.1392243],
        [-0.19458885, -0.18971172, -0.50109935, -0.060460262],
    ],
    b_hidden: [-0.5570818, 0.5140846, -0.45468017],
    w_out: [[82.674706, 177.1563, 99.32713]],
    b_out: [0.14382634],
    input_range: [(166.53, 628.573), (149.157, 470.898), (-56.669, 51.537), (-71.702, 56.394)],
    output_range: [(-5.9, 5.99)],
};

/// Zone 3, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.35214, validation 0.38550, test 0.39881;
/// epochs 7 (best 1); test mean |error| 0.6743.
const ZONE3_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.046901003, 0.6693391, 1.0951868, 1.6006911],
        [-0.16752084, 0.19691427, -0.2606802, 0.6729628],
        [-1.7816746, 1.3918188, -6.9133387, 2.3274636],
    ],
    b_hidden: [-0.8102608, 0.3392747, 0.30529162],
    w_out: [[0.04890908, -0.12580591, 0.033248127]],
    b_out: [0.18830928],
    input_range: [(166.53, 628.573), (149.157, 470.898), (-56.669, 51.537), (-71.702, 56.394)],
    output_range: [(-1.19, 1.2)],
};

/// The default model.
pub const DEFAULT: ServoModel = ServoModel {
    plane: PLANE,
    plane_image: PLANE_IMAGE,
    approach: [
        [ZONE1_JOINT2, ZONE1_JOINT3, ZONE1_JOINT4],
        [ZONE2_JOINT2, ZONE2_JOINT3, ZONE2_JOINT4],
        [ZONE3_JOINT2, ZONE3_JOINT3, ZONE3_JOINT4],
    ],
};
