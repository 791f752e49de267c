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
/// Inputs (area_ratio) → theta1_deg. MSE (normalised) train 0.00775, validation 0.01065, test 0.00937;
/// epochs 7 (best 7); test mean |error| 2.4826.
const PLANE: PlaneNet = MlpWeights {
    w_hidden: [
        [-13.879052],
        [-2.3958733],
        [-1.2036685],
    ],
    b_hidden: [1.5175083, -1.62871, 1.5697504],
    w_out: [[-0.1143479, -0.9188592, -0.34931818]],
    b_out: [0.05860555],
    input_range: [(0.839506, 3.607407)],
    output_range: [(-30.0, 30.0)],
};

/// Joint 1, image variant: object image position and area ratio → θ1.
/// Inputs (u_obj_px, v_obj_px, area_ratio) → theta1_deg. MSE (normalised) train 0.00682, validation 0.00599, test 0.00733;
/// epochs 4 (best 4); test mean |error| 2.0129.
const PLANE_IMAGE: PlaneImageNet = MlpWeights {
    w_hidden: [
        [-0.0017906012, 1.0629729, -0.48841363],
        [2.1007376, 1.0169102, 6.3132734],
        [-2.8775604, -3.0983343, 1.2573252],
    ],
    b_hidden: [-0.6749552, -6.9038644, -0.74157983],
    w_out: [[-1.004014, 0.09848963, 0.0400474]],
    b_out: [0.0040273014],
    input_range: [(270.582, 379.975), (153.886, 196.05), (0.839506, 3.607407)],
    output_range: [(-30.0, 30.0)],
};

/// Zone 1, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.00951, validation 0.01284, test 0.01616;
/// epochs 22 (best 22); test mean |error| 0.3130.
const ZONE1_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.3515049, -0.0064485003, 1.3960718, -0.1389424],
        [0.5690826, 0.0785589, 0.26244244, 0.98730105],
        [-0.4100323, -0.1722339, 1.0983471, 0.69689673],
    ],
    b_hidden: [-0.5781519, 0.053677086, -1.0433122],
    w_out: [[2.9084713, -2.0709746, -2.3182821]],
    b_out: [0.069798425],
    input_range: [(252.462, 470.812), (193.038, 357.076), (-21.032, 23.917), (-21.474, 18.924)],
    output_range: [(-2.99, 2.99)],
};

/// Zone 1, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.04719, validation 0.06704, test 0.09124;
/// epochs 23 (best 17); test mean |error| 0.7412.
const ZONE1_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [0.1506435, -0.019206313, 1.4318737, -2.7092547],
        [-0.9713659, -0.20371628, 0.8705369, 0.96494824],
        [-0.99815583, -0.2694887, -1.7842368, -0.17639685],
    ],
    b_hidden: [0.17536092, 1.1157273, 1.3273939],
    w_out: [[-1.0166727, -1.1234426, 1.3156047]],
    b_out: [-0.34868026],
    input_range: [(252.462, 470.812), (193.038, 357.076), (-21.032, 23.917), (-21.474, 18.924)],
    output_range: [(-2.95, 3.0)],
};

/// Zone 1, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.21935, validation 0.27745, test 0.33008;
/// epochs 11 (best 5); test mean |error| 1.4518.
const ZONE1_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.62108153, 0.99192524, -0.21858019, 2.7015216],
        [-1.5782344, 14.0668955, -10.945646, 3.8196025],
        [-1.7165926, 1.9057761, 5.1924458, 0.18259646],
    ],
    b_hidden: [0.7974476, -7.5484767, 1.9325591],
    w_out: [[0.31344846, 0.08173606, -0.42825353]],
    b_out: [0.06088986],
    input_range: [(252.462, 470.812), (193.038, 357.076), (-21.032, 23.917), (-21.474, 18.924)],
    output_range: [(-2.94, 2.95)],
};

/// Zone 2, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.00818, validation 0.01201, test 0.01335;
/// epochs 19 (best 19); test mean |error| 0.2687.
const ZONE2_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [0.77043855, 0.15423623, -0.42240384, -0.5558753],
        [0.24890436, -0.0043073813, -1.1310605, 0.587511],
        [-0.63161725, -0.25541982, -0.8852715, -0.4388808],
    ],
    b_hidden: [0.49502888, -0.18870468, -0.9190396],
    w_out: [[2.0569859, -2.4699814, 2.0800517]],
    b_out: [0.10021552],
    input_range: [(251.19, 523.966), (187.155, 387.763), (-24.569, 21.91), (-23.225, 22.774)],
    output_range: [(-2.97, 2.99)],
};

/// Zone 2, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.07540, validation 0.06359, test 0.09442;
/// epochs 9 (best 3); test mean |error| 0.7752.
const ZONE2_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [1.5101136, 0.43195352, 2.9054444, 0.92483],
        [0.20355435, -0.61519223, 0.5139514, -5.106382],
        [-0.24523208, -0.2734445, 2.573931, -0.95037985],
    ],
    b_hidden: [-1.775362, -0.38687375, 0.26981854],
    w_out: [[-0.3812129, -0.3630353, -0.8129837]],
    b_out: [-0.022195049],
    input_range: [(251.19, 523.966), (187.155, 387.763), (-24.569, 21.91), (-23.225, 22.774)],
    output_range: [(-2.96, 2.98)],
};

/// Zone 2, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.26061, validation 0.23164, test 0.37718;
/// epochs 8 (best 2); test mean |error| 1.5842.
const ZONE2_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [0.66296184, -0.2256159, -0.87163496, 0.10133943],
        [-0.9556924, 0.29720482, -0.78223306, -0.7053877],
        [0.38505772, -0.8127262, -1.821688, 1.3502196],
    ],
    b_hidden: [0.0367158, 0.043237958, -0.5941718],
    w_out: [[0.20594114, 0.2410282, 0.14170027]],
    b_out: [0.061721083],
    input_range: [(251.19, 523.966), (187.155, 387.763), (-24.569, 21.91), (-23.225, 22.774)],
    output_range: [(-2.98, 3.0)],
};

/// Zone 3, joint 2: effector image position and wanted displacement → dθ2.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta2_deg. MSE (normalised) train 0.00954, validation 0.01302, test 0.01616;
/// epochs 23 (best 23); test mean |error| 0.2908.
const ZONE3_JOINT2: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.54719424, -0.24191178, -0.32652006, -0.60409987],
        [0.5940146, 0.47925553, -0.6558848, -0.3713491],
        [0.26834396, 0.0075532733, 1.0518218, -0.57513154],
    ],
    b_hidden: [-0.76041186, 1.4233049, -0.40487432],
    w_out: [[3.2349272, 2.8334854, 2.5312634]],
    b_out: [0.07910858],
    input_range: [(239.925, 577.34), (179.31, 440.05), (-34.149, 28.095), (-29.825, 35.258)],
    output_range: [(-2.98, 3.0)],
};

/// Zone 3, joint 3: effector image position and wanted displacement → dθ3.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta3_deg. MSE (normalised) train 0.04902, validation 0.06818, test 0.09280;
/// epochs 13 (best 7); test mean |error| 0.7060.
const ZONE3_JOINT3: ApproachNet = MlpWeights {
    w_hidden: [
        [0.32281095, 0.44046685, -1.0220994, -1.648409],
        [-0.19012824, 0.12550749, -0.24667405, 2.28044],
        [-0.12785496, -0.5088028, -1.6285732, -0.23187138],
    ],
    b_hidden: [-0.77520466, 0.52789134, 0.7528392],
    w_out: [[1.2122387, 1.4516413, 1.2042494]],
    b_out: [-0.29035154],
    input_range: [(239.925, 577.34), (179.31, 440.05), (-34.149, 28.095), (-29.825, 35.258)],
    output_range: [(-2.95, 3.0)],
};

/// Zone 3, joint 4: effector image position and wanted displacement → dθ4.
/// Inputs (u_g_px, v_g_px, du_px, dv_px) → dtheta4_deg. MSE (normalised) train 0.26938, validation 0.25779, test 0.33521;
/// epochs 12 (best 6); test mean |error| 1.4430.
const ZONE3_JOINT4: ApproachNet = MlpWeights {
    w_hidden: [
        [-0.9867193, -0.17666493, -0.47726962, -1.4655828],
        [0.7970564, 0.5989153, -1.8588792, -0.56599844],
        [0.69076127, 0.13313814, 1.1923552, -1.3315566],
    ],
    b_hidden: [-1.3888419, -0.63743234, -0.15458927],
    w_out: [[-0.73190194, 0.5235606, -0.7872292]],
    b_out: [-0.27587312],
    input_range: [(239.925, 577.34), (179.31, 440.05), (-34.149, 28.095), (-29.825, 35.258)],
    output_range: [(-2.97, 3.0)],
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
