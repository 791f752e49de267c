// PLACEHOLDER: replaced by `servo-tools train` output (issue: trainer). All-zero weights.
pub const PLANE_HIDDEN: usize = 3;
pub const APPROACH_HIDDEN: usize = 3;
const Z1: crate::MlpWeights<1, PLANE_HIDDEN, 1> = crate::MlpWeights { w_hidden: [[0.0; 1]; 3], b_hidden: [0.0; 3], w_out: [[0.0; 3]; 1], b_out: [0.0; 1], input_range: [(0.0, 1.0); 1], output_range: [(-1.0, 1.0); 1] };
const Z3: crate::MlpWeights<3, PLANE_HIDDEN, 1> = crate::MlpWeights { w_hidden: [[0.0; 3]; 3], b_hidden: [0.0; 3], w_out: [[0.0; 3]; 1], b_out: [0.0; 1], input_range: [(0.0, 1.0); 3], output_range: [(-1.0, 1.0); 1] };
const Z4: crate::MlpWeights<4, APPROACH_HIDDEN, 1> = crate::MlpWeights { w_hidden: [[0.0; 4]; 3], b_hidden: [0.0; 3], w_out: [[0.0; 3]; 1], b_out: [0.0; 1], input_range: [(0.0, 1.0); 4], output_range: [(-1.0, 1.0); 1] };
pub const DEFAULT: crate::ServoModel = crate::ServoModel { plane: Z1, plane_image: Z3, approach: [[Z4; 3]; 3] };
