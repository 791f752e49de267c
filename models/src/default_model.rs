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

use crate::{ApproachNet, GoalFit, MlpWeights, PlaneImageNet, PlaneNet, ServoModel};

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
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.01482, validation 0.01713, test 0.02299;
/// epochs 31 (best 25); test mean |error| 0.6849.
const ZONE1_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.27244446, 0.07566577, -1.142018, -0.36276415],
        [0.3556469, 0.17573026, 1.051839, 0.5000848],
        [0.032471262, 0.03391615, 1.0535799, 0.062201414],
    ],
    b_hidden: [0.6980427, 0.33248398, -0.2443296],
    w_out: [[6.0771375, -3.9304676, 9.245808]],
    b_out: [0.10868933],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.196, 45.474), (-42.898, 34.94)],
    output_range: [(-6.0, 6.0)],
};

/// Zone 1, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01587, validation 0.02621, test 0.02724;
/// epochs 54 (best 48); test mean |error| 0.7951.
const ZONE1_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [0.15572214, -0.008080195, -0.100237906, -0.63233405],
        [-0.3966773, -0.13600403, 0.16054666, 0.40768474],
        [-0.64339525, -0.30432448, -0.40850726, 0.26441497],
    ],
    b_hidden: [-0.99617803, 1.16175, 0.7011881],
    w_out: [[-19.490091, -31.468956, 7.6951056]],
    b_out: [6.08036],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.196, 45.474), (-42.898, 34.94)],
    output_range: [(-5.9, 6.0)],
};

/// Zone 1, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.28609, validation 0.33013, test 0.30166;
/// epochs 9 (best 3); test mean |error| 0.5479.
const ZONE1_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.24399994, -0.13142344, 1.9073948, -0.15753098],
        [0.8119781, 0.11247563, -0.16469081, -0.19381928],
        [0.34986025, 0.85308605, -0.5310121, 0.61062235],
    ],
    b_hidden: [0.6885607, 0.8763004, -0.026560323],
    w_out: [[-0.3220064, -0.08333078, 0.054457795]],
    b_out: [0.20031345],
    input_range: [(176.842, 492.857), (171.0, 410.774), (-40.196, 45.474), (-42.898, 34.94)],
    output_range: [(-1.2, 1.2)],
};

/// Zone 2, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.00973, validation 0.00934, test 0.00889;
/// epochs 30 (best 30); test mean |error| 0.4457.
const ZONE2_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.42890653, 0.16627537, 0.29490888, -0.4665727],
        [0.51042557, 0.17334786, -0.88264275, -0.36561283],
        [-0.33544278, -0.17535143, -0.794, -0.4945104],
    ],
    b_hidden: [-0.1879898, -0.9887475, -0.8536013],
    w_out: [[5.0207744, -4.1446385, 4.744531]],
    b_out: [0.9609599],
    input_range: [(173.749, 556.431), (161.578, 453.126), (-46.487, 47.346), (-45.566, 47.966)],
    output_range: [(-5.9, 6.0)],
};

/// Zone 2, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01166, validation 0.01745, test 0.01641;
/// epochs 200 (best 198); test mean |error| 0.6189.
const ZONE2_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.26447123, -0.1765838, 0.13309652, -0.2833452],
        [-0.016992526, 0.05573681, -0.49508348, -0.3699508],
        [0.06649612, -0.017988224, 0.47218043, 0.35691938],
    ],
    b_hidden: [-0.003577468, 0.61357415, -0.61680436],
    w_out: [[-11.142937, -74.03431, -81.35266]],
    b_out: [-4.2143846],
    input_range: [(173.749, 556.431), (161.578, 453.126), (-46.487, 47.346), (-45.566, 47.966)],
    output_range: [(-5.9, 6.0)],
};

/// Zone 2, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.30877, validation 0.26527, test 0.35171;
/// epochs 8 (best 2); test mean |error| 0.6206.
const ZONE2_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [0.4506756, -0.10611037, -0.41447267, 0.5686501],
        [-0.9113641, -0.14538823, -0.3354924, -0.34183806],
        [0.6403608, -0.38584343, -0.044703312, -1.3882484],
    ],
    b_hidden: [-0.15325584, -0.039633952, -0.2647573],
    w_out: [[-0.07443669, 0.080819696, 0.17644937]],
    b_out: [0.0537561],
    input_range: [(173.749, 556.431), (161.578, 453.126), (-46.487, 47.346), (-45.566, 47.966)],
    output_range: [(-1.2, 1.2)],
};

/// Zone 3, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.01726, validation 0.03358, test 0.02480;
/// epochs 65 (best 59); test mean |error| 0.7370.
const ZONE3_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.89898616, -0.34015617, 0.109875895, -0.79891],
        [1.0168365, 0.44914377, -0.4414231, 0.52109456],
        [0.9585994, 0.11805524, 2.8877094, -3.5173202],
    ],
    b_hidden: [-1.3209046, 1.6127245, -0.010026187],
    w_out: [[10.49018, 9.982289, 0.72224647]],
    b_out: [0.17341615],
    input_range: [(166.53, 628.573), (149.176, 470.898), (-56.797, 51.94), (-71.756, 56.67)],
    output_range: [(-6.0, 6.0)],
};

/// Zone 3, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.01375, validation 0.01844, test 0.01194;
/// epochs 200 (best 200); test mean |error| 0.5014.
const ZONE3_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.077864595, -0.09300449, -0.5373882, -0.19797412],
        [0.14851598, 0.15301438, 0.5195088, 0.14117569],
        [-0.19302568, -0.18809353, -0.50271535, -0.064420424],
    ],
    b_hidden: [-0.55563164, 0.51317036, -0.45524102],
    w_out: [[86.5213, 185.95735, 104.20734]],
    b_out: [0.087376356],
    input_range: [(166.53, 628.573), (149.176, 470.898), (-56.797, 51.94), (-71.756, 56.67)],
    output_range: [(-5.9, 6.0)],
};

/// Zone 3, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.26607, validation 0.38174, test 0.43166;
/// epochs 33 (best 27); test mean |error| 0.7028.
const ZONE3_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [1.1357397, 0.8669985, -0.0001955518, 0.82615113],
        [4.094464, 8.332741, -13.320358, 11.517594],
        [2.6166735, 3.8754249, 8.010409, -20.09936],
    ],
    b_hidden: [-2.602245, -4.8557253, -0.45413134],
    w_out: [[-1.5569791, 0.4966329, -0.20458356]],
    b_out: [-1.3141599],
    input_range: [(166.53, 628.573), (149.176, 470.898), (-56.797, 51.94), (-71.756, 56.67)],
    output_range: [(-1.2, 1.2)],
};

/// Depth goal and image offset at the object: cubic fits in the object's image position over 305 joint-1 rows with the effector pass; RMS residual ln(effector area) 0.0096, offset u 0.208 px, v 0.182 px.
const GOAL: GoalFit = GoalFit {
    input_range: [(271.082, 468.12), (116.555, 188.5)],
    coef: [
        [5.817798, -0.000675512, -0.81027704, 0.0036869769, -0.0044862563, -0.18137231, -0.010213609, 0.0033867767, -0.018660424, -0.06613746],
        [-0.49946636, -0.5191855, 0.3434548, 0.6630031, 0.23781869, -0.3569725, -0.2915758, 0.003048339, 0.4098214, 0.2617694],
        [0.6376976, -0.19360358, -0.569707, -0.010198647, 0.16374786, 0.2408072, 0.14420807, -0.05613047, -0.005119835, -0.13416657],
    ],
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
    goal: Some(GOAL),
};
