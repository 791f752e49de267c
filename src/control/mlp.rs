//! Inference of the two-layer perceptrons of `servo-models` (tansig hidden layer, linear
//! output), with the premnmx normalisation of the training on both sides.
//!
//! Owns: the conversion of compiled-in [`MlpWeights`] into fixed-size nalgebra matrices
//! (checked once, at construction) and the forward pass.
//! Never: allocates, panics, or returns a non-finite number: non-finite inputs and outputs are
//! errors that name the offending index.

use nalgebra::{SMatrix, SVector};
use servo_models::MlpWeights;

/// Why a network cannot be built from its weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlpBuildError {
    /// A weight or bias is NaN or infinite.
    NonFiniteWeight,
    /// `input_range[i]` is not finite or has `max <= min` (premnmx would divide by zero).
    BadInputRange(usize),
    /// `output_range[o]` is not finite or has `max < min`.
    BadOutputRange(usize),
}

impl core::fmt::Display for MlpBuildError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFiniteWeight => f.write_str("a weight or bias is not finite"),
            Self::BadInputRange(i) => write!(f, "input_range[{i}] is not finite or max <= min"),
            Self::BadOutputRange(o) => write!(f, "output_range[{o}] is not finite or max < min"),
        }
    }
}

/// Why one forward pass produced no value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MlpError {
    /// Input `i` is NaN or infinite.
    NonFiniteInput(usize),
    /// Output `o` came out NaN or infinite (overflow inside the net).
    NonFiniteOutput(usize),
}

impl core::fmt::Display for MlpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NonFiniteInput(i) => write!(f, "network input {i} is not finite"),
            Self::NonFiniteOutput(o) => write!(f, "network output {o} is not finite"),
        }
    }
}

/// A checked, ready-to-run perceptron: `I` inputs, `H` tansig hidden units, `O` linear outputs.
#[derive(Clone, Copy, Debug)]
pub struct Mlp<const I: usize, const H: usize, const O: usize> {
    w_hidden: SMatrix<f32, H, I>,
    b_hidden: SVector<f32, H>,
    w_out: SMatrix<f32, O, H>,
    b_out: SVector<f32, O>,
    input_range: [(f32, f32); I],
    output_range: [(f32, f32); O],
}

impl<const I: usize, const H: usize, const O: usize> Mlp<I, H, O> {
    /// Checks the weights (all finite, usable ranges) and lays them out as matrices.
    pub fn new(w: &MlpWeights<I, H, O>) -> Result<Self, MlpBuildError> {
        let weights_finite = w.w_hidden.iter().flatten().all(|x| x.is_finite())
            && w.b_hidden.iter().all(|x| x.is_finite())
            && w.w_out.iter().flatten().all(|x| x.is_finite())
            && w.b_out.iter().all(|x| x.is_finite());
        if !weights_finite {
            return Err(MlpBuildError::NonFiniteWeight);
        }
        for (i, &(lo, hi)) in w.input_range.iter().enumerate() {
            // `hi - lo` must also be finite and non-zero for the normalisation.
            if !(lo.is_finite() && hi.is_finite() && hi > lo && (hi - lo).is_finite()) {
                return Err(MlpBuildError::BadInputRange(i));
            }
        }
        for (o, &(lo, hi)) in w.output_range.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && hi >= lo && (hi - lo).is_finite()) {
                return Err(MlpBuildError::BadOutputRange(o));
            }
        }
        Ok(Self {
            w_hidden: SMatrix::from_fn(|r, c| w.w_hidden[r][c]),
            b_hidden: SVector::from_fn(|r, _| w.b_hidden[r]),
            w_out: SMatrix::from_fn(|r, c| w.w_out[r][c]),
            b_out: SVector::from_fn(|r, _| w.b_out[r]),
            input_range: w.input_range,
            output_range: w.output_range,
        })
    }

    /// (min, max) of each input over the training data.
    pub fn input_range(&self) -> &[(f32, f32); I] {
        &self.input_range
    }

    /// (min, max) of each output over the training data.
    pub fn output_range(&self) -> &[(f32, f32); O] {
        &self.output_range
    }

    /// One forward pass in physical units: `x` is normalised with `input_range`, the net runs,
    /// and its output is mapped back with `output_range`. Inputs outside the training range
    /// are not clamped here (callers decide); the tanh layer keeps the output bounded.
    pub fn infer(&self, x: &[f32; I]) -> Result<[f32; O], MlpError> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(MlpError::NonFiniteInput(i));
        }
        let x_n = SVector::<f32, I>::from_fn(|r, _| {
            let (lo, hi) = self.input_range[r];
            2.0 * (x[r] - lo) / (hi - lo) - 1.0
        });
        let hidden = (self.w_hidden * x_n + self.b_hidden).map(libm::tanhf);
        let y_n = self.w_out * hidden + self.b_out;
        let mut y = [0.0f32; O];
        for (o, out) in y.iter_mut().enumerate() {
            let (lo, hi) = self.output_range[o];
            let v = (y_n[o] + 1.0) * (hi - lo) / 2.0 + lo;
            if !v.is_finite() {
                return Err(MlpError::NonFiniteOutput(o));
            }
            *out = v;
        }
        Ok(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2 inputs, 2 hidden, 1 output, with asymmetric ranges so that every normalisation step
    /// shows in the result.
    fn net() -> MlpWeights<2, 2, 1> {
        MlpWeights {
            w_hidden: [[0.5, -1.0], [2.0, 0.25]],
            b_hidden: [0.1, -0.2],
            w_out: [[1.5, -0.5]],
            b_out: [0.05],
            input_range: [(0.0, 640.0), (-10.0, 30.0)],
            output_range: [(-4.0, 6.0)],
        }
    }

    #[test]
    fn forward_pass_matches_hand_computation() {
        let mlp = Mlp::new(&net()).unwrap();
        // x = (480, 0): x_n = (2*480/640 - 1, 2*10/40 - 1) = (0.5, -0.5)
        // h_pre = (0.5*0.5 + 0.5 + 0.1, 2*0.5 - 0.125 - 0.2) = (0.85, 0.675)
        let h0 = libm::tanh(0.85);
        let h1 = libm::tanh(0.675);
        let y_n = 1.5 * h0 - 0.5 * h1 + 0.05;
        let expect = (y_n + 1.0) * 10.0 / 2.0 - 4.0;
        let y = mlp.infer(&[480.0, 0.0]).unwrap();
        assert!((y[0] as f64 - expect).abs() < 1e-5, "{} vs {expect}", y[0]);
        // And the number itself, so a wrong libm binding would show: ≈ 4.96237.
        assert!((y[0] - 4.962_37).abs() < 1e-4, "{}", y[0]);
    }

    #[test]
    fn zero_weights_give_middle_of_output_range() {
        let w = MlpWeights::<1, 3, 1> {
            w_hidden: [[0.0]; 3],
            b_hidden: [0.0; 3],
            w_out: [[0.0; 3]],
            b_out: [0.0],
            input_range: [(0.0, 1.0)],
            output_range: [(10.0, 20.0)],
        };
        let y = Mlp::new(&w).unwrap().infer(&[123.0]).unwrap();
        assert_eq!(y, [15.0]);
    }

    #[test]
    fn identity_like_linear_net_round_trips_ranges() {
        // With a tiny hidden weight tanh is ~linear: y_n ≈ x_n, so y ≈ x mapped across ranges.
        let w = MlpWeights::<1, 1, 1> {
            w_hidden: [[0.001]],
            b_hidden: [0.0],
            w_out: [[1000.0]],
            b_out: [0.0],
            input_range: [(0.0, 2.0)],
            output_range: [(-30.0, 30.0)],
        };
        let mlp = Mlp::new(&w).unwrap();
        let y = mlp.infer(&[1.5]).unwrap()[0]; // x_n = 0.5 → y ≈ 15
        assert!((y - 15.0).abs() < 1e-2, "{y}");
    }

    #[test]
    fn non_finite_inputs_are_errors_naming_the_index() {
        let mlp = Mlp::new(&net()).unwrap();
        assert_eq!(
            mlp.infer(&[1.0, f32::NAN]),
            Err(MlpError::NonFiniteInput(1))
        );
        assert_eq!(
            mlp.infer(&[f32::INFINITY, 0.0]),
            Err(MlpError::NonFiniteInput(0))
        );
    }

    #[test]
    fn overflowing_output_is_an_error_not_infinity() {
        let mut w = net();
        w.b_out = [3.0e38];
        w.output_range = [(-1.0e38, 1.0e38)];
        let mlp = Mlp::new(&w).unwrap();
        assert_eq!(mlp.infer(&[0.0, 0.0]), Err(MlpError::NonFiniteOutput(0)));
    }

    #[test]
    fn huge_inputs_stay_bounded_through_tanh() {
        let mlp = Mlp::new(&net()).unwrap();
        let y = mlp.infer(&[1.0e30, -1.0e30]).unwrap()[0];
        // |y_n| ≤ 1.5 + 0.5 + 0.05 → y ∈ [-9.25, 11.25].
        assert!(y.is_finite() && (-9.25..=11.25).contains(&y), "{y}");
    }

    #[test]
    fn bad_weights_and_ranges_are_refused() {
        let mut w = net();
        w.w_out[0][1] = f32::NAN;
        assert_eq!(Mlp::new(&w).err(), Some(MlpBuildError::NonFiniteWeight));
        let mut w = net();
        w.input_range[1] = (5.0, 5.0);
        assert_eq!(Mlp::new(&w).err(), Some(MlpBuildError::BadInputRange(1)));
        let mut w = net();
        w.input_range[0] = (-3.0e38, 3.0e38); // span overflows
        assert_eq!(Mlp::new(&w).err(), Some(MlpBuildError::BadInputRange(0)));
        let mut w = net();
        w.output_range[0] = (1.0, f32::INFINITY);
        assert_eq!(Mlp::new(&w).err(), Some(MlpBuildError::BadOutputRange(0)));
    }
}
