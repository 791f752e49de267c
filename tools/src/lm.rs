//! Training one tansig-hidden, linear-output perceptron with Levenberg–Marquardt.
//!
//! Owns: the premnmx normalisation ([`Range`]), the network in f64 while it trains
//! ([`Net`]), its residuals and analytic Jacobian as a `levenberg-marquardt` least-squares
//! problem, the epoch bookkeeping of MATLAB's `trainlm` (max epochs, error goal, early stop
//! on validation error keeping the best-validation weights), seeded initialisation and
//! restarts.
//! Never: reads files, prints, uses threads or the wall clock. Same data and seed give
//! bit-identical weights: one thread, fixed evaluation order, `libm` for `tanh` (the same
//! bits on every platform).
//!
//! Epochs with the crate: `LevenbergMarquardt::minimize` runs to its own termination, so the
//! epoch loop lives in the problem: the solver asks for the Jacobian once per accepted step
//! (MINPACK's outer iteration, which is what `trainlm` calls an epoch) at exactly the
//! accepted parameters. There the monitor records training and validation error, keeps the
//! best-validation weights, and ends the run (by answering `None`) at the epoch limit, the
//! goal, or after `max_fail` epochs of rising validation error. The solver's trust region
//! (MATLAB's μ) lives on across epochs, as in `trainlm`.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;

/// premnmx: maps `[min, max]` to `[−1, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl Range {
    /// The range of `values`; `None` when empty, non-finite or constant (premnmx would
    /// divide by zero).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Range> {
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        for v in values {
            if !v.is_finite() {
                return None;
            }
            min = min.min(v);
            max = max.max(v);
        }
        (min < max).then_some(Range { min, max })
    }

    pub fn normalise(&self, x: f64) -> f64 {
        2.0 * (x - self.min) / (self.max - self.min) - 1.0
    }

    pub fn denormalise(&self, y: f64) -> f64 {
        (y + 1.0) * (self.max - self.min) / 2.0 + self.min
    }

    /// The range as the exported f32 pair.
    pub fn to_f32(self) -> Range {
        Range {
            min: self.min as f32 as f64,
            max: self.max as f32 as f64,
        }
    }
}

/// A one-output two-layer perceptron on normalised data.
///
/// Parameter layout (the LM vector): for each hidden unit h, its `inputs` weights then its
/// bias; then the `hidden` output weights, then the output bias.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    pub inputs: usize,
    pub hidden: usize,
    pub params: Vec<f64>,
}

impl Net {
    pub fn param_count(inputs: usize, hidden: usize) -> usize {
        hidden * (inputs + 1) + hidden + 1
    }

    pub fn w_hidden(&self, h: usize, i: usize) -> f64 {
        self.params[h * (self.inputs + 1) + i]
    }
    pub fn b_hidden(&self, h: usize) -> f64 {
        self.params[h * (self.inputs + 1) + self.inputs]
    }
    pub fn w_out(&self, h: usize) -> f64 {
        self.params[self.hidden * (self.inputs + 1) + h]
    }
    pub fn b_out(&self) -> f64 {
        self.params[self.hidden * (self.inputs + 2)]
    }

    /// Output for one normalised input row.
    pub fn eval(&self, x: &[f64]) -> f64 {
        let mut y = self.b_out();
        for h in 0..self.hidden {
            let mut a = self.b_hidden(h);
            for (i, xi) in x.iter().enumerate() {
                a += self.w_hidden(h, i) * xi;
            }
            y += self.w_out(h) * libm::tanh(a);
        }
        y
    }

    /// The same net with every weight rounded to f32 (what the firmware runs).
    pub fn rounded_to_f32(&self) -> Net {
        Net {
            params: self.params.iter().map(|&p| p as f32 as f64).collect(),
            ..self.clone()
        }
    }

    pub fn all_finite(&self) -> bool {
        self.params.iter().all(|p| p.is_finite())
    }

    /// Mean squared error over normalised rows (`x` row-major, `inputs` per row).
    pub fn mse(&self, x: &[f64], t: &[f64]) -> f64 {
        if t.is_empty() {
            return 0.0;
        }
        let mut sum = 0.0;
        for (row, target) in x.chunks_exact(self.inputs).zip(t) {
            let e = self.eval(row) - target;
            sum += e * e;
        }
        sum / t.len() as f64
    }

    /// Nguyen–Widrow initialisation (MATLAB's `initnw`) for inputs in [−1, 1]: hidden weight
    /// rows of norm 0.7·H^(1/I) in random directions, biases spread over that magnitude;
    /// output weights and bias uniform in [−0.5, 0.5].
    pub fn init(inputs: usize, hidden: usize, rng: &mut ChaCha8Rng) -> Net {
        let beta = 0.7 * libm::pow(hidden as f64, 1.0 / inputs as f64);
        let mut params = Vec::with_capacity(Net::param_count(inputs, hidden));
        for _ in 0..hidden {
            let w: Vec<f64> = (0..inputs).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let norm = libm::sqrt(w.iter().map(|v| v * v).sum::<f64>()).max(1e-12);
            params.extend(w.iter().map(|v| beta * v / norm));
            params.push(rng.gen_range(-beta..beta));
        }
        for _ in 0..=hidden {
            params.push(rng.gen_range(-0.5..0.5));
        }
        Net {
            inputs,
            hidden,
            params,
        }
    }
}

/// Stopping rules and restarts of one training (defaults: the thesis / `trainlm`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TrainSettings {
    pub max_epochs: usize,
    /// Goal on the training MSE of the normalised output.
    pub goal: f64,
    /// Stop after this many consecutive epochs whose validation error is above the best.
    pub max_fail: usize,
    /// Independent initialisations; the one with the lowest validation error is kept.
    pub restarts: usize,
}

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            max_epochs: 200,
            goal: 0.01,
            max_fail: 6,
            restarts: 3,
        }
    }
}

/// Why a training run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    MaxEpochs,
    Goal,
    ValidationStop,
    /// The solver itself converged (tolerances of `levenberg-marquardt`).
    SolverConverged,
}

/// Normalised training data of one net.
#[derive(Clone, Debug, PartialEq)]
pub struct Subsets {
    pub inputs: usize,
    pub x_train: Vec<f64>,
    pub t_train: Vec<f64>,
    pub x_val: Vec<f64>,
    pub t_val: Vec<f64>,
}

/// Result of training one net.
#[derive(Clone, Debug, PartialEq)]
pub struct Trained {
    /// Best-validation weights of the best restart.
    pub net: Net,
    /// Training and validation MSE per epoch (epoch 0 = initial weights) of that restart.
    pub train_curve: Vec<f64>,
    pub val_curve: Vec<f64>,
    /// Epoch whose weights were kept.
    pub best_epoch: usize,
    /// Epochs run.
    pub epochs: usize,
    pub stop: StopReason,
    /// Which restart (0-based) was kept.
    pub restart: usize,
}

/// Why no net could be trained.
#[derive(Clone, Debug, PartialEq)]
pub enum TrainError {
    TooFewSamples {
        train: usize,
        params: usize,
    },
    /// Every restart ended with non-finite weights or errors.
    NonFinite {
        detail: String,
    },
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::TooFewSamples { train, params } => write!(
                f,
                "{train} training samples for {params} weights (need at least as many)"
            ),
            TrainError::NonFinite { detail } => {
                write!(
                    f,
                    "training produced non-finite weights or errors ({detail}): refused"
                )
            }
        }
    }
}

/// Trains with LM from `settings.restarts` seeded initialisations drawn from `rng`.
pub fn train(
    data: &Subsets,
    hidden: usize,
    settings: &TrainSettings,
    rng: &mut ChaCha8Rng,
) -> Result<Trained, TrainError> {
    let params = Net::param_count(data.inputs, hidden);
    if data.t_train.len() < params {
        return Err(TrainError::TooFewSamples {
            train: data.t_train.len(),
            params,
        });
    }
    let mut best: Option<Trained> = None;
    let mut failures = Vec::new();
    for restart in 0..settings.restarts.max(1) {
        let init = Net::init(data.inputs, hidden, rng);
        match train_once(data, init, settings) {
            Ok(mut t) => {
                t.restart = restart;
                let better = match &best {
                    None => true,
                    Some(b) => t.val_curve[t.best_epoch] < b.val_curve[b.best_epoch],
                };
                if better {
                    best = Some(t);
                }
            }
            Err(reason) => failures.push(format!("restart {restart}: {reason}")),
        }
    }
    best.ok_or_else(|| TrainError::NonFinite {
        detail: failures.join("; "),
    })
}

struct Monitor {
    settings: TrainSettings,
    train_curve: Vec<f64>,
    val_curve: Vec<f64>,
    best_val: f64,
    best_epoch: usize,
    best_params: Vec<f64>,
    last_params: Vec<f64>,
    fails: usize,
    stop: Option<StopReason>,
    non_finite: bool,
}

impl Monitor {
    fn new(settings: TrainSettings, init: &[f64]) -> Monitor {
        Monitor {
            settings,
            train_curve: Vec::new(),
            val_curve: Vec::new(),
            best_val: f64::INFINITY,
            best_epoch: 0,
            best_params: init.to_vec(),
            last_params: Vec::new(),
            fails: 0,
            stop: None,
            non_finite: false,
        }
    }

    /// Records one epoch at `net`'s weights; returns whether training goes on.
    fn record(&mut self, net: &Net, data: &Subsets) -> bool {
        let tr = net.mse(&data.x_train, &data.t_train);
        let va = net.mse(&data.x_val, &data.t_val);
        if !tr.is_finite() || !va.is_finite() || !net.all_finite() {
            self.non_finite = true;
            return false;
        }
        let epoch = self.train_curve.len();
        self.train_curve.push(tr);
        self.val_curve.push(va);
        self.last_params.clone_from(&net.params);
        if epoch == 0 || va < self.best_val {
            self.best_val = va;
            self.best_epoch = epoch;
            self.best_params.clone_from(&net.params);
            self.fails = 0;
        } else if va > self.best_val {
            self.fails += 1;
        }
        self.stop = if tr <= self.settings.goal {
            Some(StopReason::Goal)
        } else if self.fails >= self.settings.max_fail {
            Some(StopReason::ValidationStop)
        } else if epoch >= self.settings.max_epochs {
            Some(StopReason::MaxEpochs)
        } else {
            None
        };
        self.stop.is_none()
    }
}

struct MlpProblem<'a> {
    net: Net,
    data: &'a Subsets,
    monitor: RefCell<Monitor>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for MlpProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.net.params.clear();
        self.net.params.extend(x.iter());
    }

    fn params(&self) -> DVector<f64> {
        DVector::from_column_slice(&self.net.params)
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let n = self.data.inputs;
        let r: Vec<f64> = self
            .data
            .x_train
            .chunks_exact(n)
            .zip(&self.data.t_train)
            .map(|(x, t)| self.net.eval(x) - t)
            .collect();
        Some(DVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // One call per accepted step: the epoch boundary.
        if !self.monitor.borrow_mut().record(&self.net, self.data) {
            return None;
        }
        let net = &self.net;
        let (ni, nh) = (net.inputs, net.hidden);
        let m = self.data.t_train.len();
        let mut j = DMatrix::<f64>::zeros(m, Net::param_count(ni, nh));
        for (k, x) in self.data.x_train.chunks_exact(ni).enumerate() {
            for h in 0..nh {
                let mut a = net.b_hidden(h);
                for (i, xi) in x.iter().enumerate() {
                    a += net.w_hidden(h, i) * xi;
                }
                let z = libm::tanh(a);
                let dz = net.w_out(h) * (1.0 - z * z);
                let base = h * (ni + 1);
                for (i, xi) in x.iter().enumerate() {
                    j[(k, base + i)] = dz * xi;
                }
                j[(k, base + ni)] = dz;
                j[(k, nh * (ni + 1) + h)] = z;
            }
            j[(k, nh * (ni + 2))] = 1.0;
        }
        Some(j)
    }
}

fn train_once(data: &Subsets, init: Net, settings: &TrainSettings) -> Result<Trained, String> {
    let monitor = Monitor::new(*settings, &init.params);
    let problem = MlpProblem {
        net: init,
        data,
        monitor: RefCell::new(monitor),
    };
    // The evaluation budget is not the limit (epochs are): allow plenty of inner steps.
    let solver = LevenbergMarquardt::new().with_patience(1000);
    let (problem, report) = solver.minimize(problem);
    let MlpProblem { net, monitor, .. } = problem;
    let mut monitor = monitor.into_inner();
    if monitor.non_finite {
        return Err("non-finite weights or errors".into());
    }
    match report.termination {
        TerminationReason::User(_) => {}
        TerminationReason::Numerical(what) => return Err(format!("numerical failure in {what}")),
        _ => {
            // The solver stopped on its own after an accepted step the monitor has not
            // seen yet: record it as the last epoch.
            if net.params != monitor.last_params && monitor.record(&net, data) {
                monitor.stop = Some(StopReason::SolverConverged);
            }
            if monitor.non_finite {
                return Err("non-finite weights or errors".into());
            }
            monitor.stop.get_or_insert(StopReason::SolverConverged);
        }
    }
    if monitor.train_curve.is_empty() {
        return Err("no epoch completed".into());
    }
    let best = Net {
        params: monitor.best_params,
        ..net
    };
    if !best.all_finite() {
        return Err("non-finite weights".into());
    }
    Ok(Trained {
        net: best,
        epochs: monitor.train_curve.len() - 1,
        train_curve: monitor.train_curve,
        val_curve: monitor.val_curve,
        best_epoch: monitor.best_epoch,
        stop: monitor.stop.unwrap_or(StopReason::SolverConverged),
        restart: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn subsets(f: impl Fn(f64, f64) -> f64, n: usize) -> Subsets {
        let mut s = Subsets {
            inputs: 2,
            x_train: vec![],
            t_train: vec![],
            x_val: vec![],
            t_val: vec![],
        };
        for k in 0..n {
            let a = -1.0 + 2.0 * ((k * 37) % n) as f64 / n as f64;
            let b = -1.0 + 2.0 * ((k * 11) % n) as f64 / n as f64;
            let (x, t) = if k % 4 == 3 {
                (&mut s.x_val, &mut s.t_val)
            } else {
                (&mut s.x_train, &mut s.t_train)
            };
            x.extend([a, b]);
            t.push(f(a, b));
        }
        s
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let data = subsets(|a, b| 0.5 * a - b * b, 40);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Net::init(2, 3, &mut rng);
        let problem = |net: Net| MlpProblem {
            monitor: RefCell::new(Monitor::new(TrainSettings::default(), &net.params)),
            net,
            data: &data,
        };
        let p = problem(net.clone());
        let j = p.jacobian().unwrap();
        let r0 = p.residuals().unwrap();
        for c in 0..net.params.len() {
            let mut q = problem(net.clone());
            q.net.params[c] += 1e-7;
            let r1 = q.residuals().unwrap();
            for k in 0..r0.len() {
                let fd = (r1[k] - r0[k]) / 1e-7;
                assert!(
                    (fd - j[(k, c)]).abs() < 1e-5,
                    "param {c} row {k}: {fd} vs {}",
                    j[(k, c)]
                );
            }
        }
    }

    #[test]
    fn fits_a_smooth_function_below_goal() {
        let data = subsets(|a, b| 0.8 * libm::tanh(a + 0.5 * b) - 0.2 * a, 200);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let settings = TrainSettings {
            goal: 1e-6,
            ..TrainSettings::default()
        };
        let t = train(&data, 3, &settings, &mut rng).unwrap();
        assert!(t.val_curve[t.best_epoch] < 1e-3, "{:?}", t.val_curve);
        assert!(t.train_curve[t.best_epoch] < t.train_curve[0]);
        assert_eq!(t.train_curve.len(), t.epochs + 1);
        assert!(t.epochs <= 200);
    }

    #[test]
    fn goal_stops_training() {
        let data = subsets(|a, _| 0.5 * a, 100);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t = train(&data, 3, &TrainSettings::default(), &mut rng).unwrap();
        assert_eq!(t.stop, StopReason::Goal);
        assert!(t.train_curve[t.epochs] <= 0.01);
    }

    #[test]
    fn max_epochs_limits_the_run() {
        let data = subsets(|a, b| libm::sin(3.0 * a) * libm::cos(4.0 * b), 200);
        let settings = TrainSettings {
            max_epochs: 3,
            goal: 0.0,
            max_fail: 100,
            restarts: 1,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let t = train(&data, 3, &settings, &mut rng).unwrap();
        assert_eq!(t.epochs, 3);
        assert_eq!(t.stop, StopReason::MaxEpochs);
    }

    #[test]
    fn same_seed_same_bits() {
        let data = subsets(|a, b| libm::sin(2.0 * a) + b, 120);
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            train(&data, 3, &TrainSettings::default(), &mut rng).unwrap()
        };
        let (a, b, c) = (run(9), run(9), run(10));
        assert_eq!(a, b);
        assert_ne!(a.net.params, c.net.params);
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let data = subsets(|a, _| a, 12);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let e = train(&data, 3, &TrainSettings::default(), &mut rng).unwrap_err();
        assert_eq!(
            e,
            TrainError::TooFewSamples {
                train: 9,
                params: 13
            }
        );
    }

    #[test]
    fn premnmx_maps_the_range_to_unit_interval() {
        let r = Range::of([2.0, 4.0, 3.0]).unwrap();
        assert_eq!(r.normalise(2.0), -1.0);
        assert_eq!(r.normalise(4.0), 1.0);
        assert_eq!(r.denormalise(r.normalise(3.3)), 3.3);
        assert_eq!(Range::of([1.0, 1.0]), None);
        assert_eq!(Range::of([1.0, f64::NAN]), None);
    }
}
