//! Export of trained networks: the generated Rust source of `servo-models` and its JSON
//! provenance.
//!
//! Owns: the text of `models/src/default_model.rs` (header naming the command, the consts
//! `PLANE_HIDDEN`, `APPROACH_HIDDEN`, one `MlpWeights` const per net, `DEFAULT`) and of
//! `models/default_model.json` (data file hash, seed, settings, sizes, normalisation ranges,
//! metrics).
//! Never: trains, touches files, or writes anything that varies between runs with the same
//! input (no time stamps, no absolute paths), so regenerated sources are byte-identical.
//! Refuses non-finite numbers: they have no Rust literal.

use crate::lm::{Net, Range, StopReason, TrainSettings};
use serde::Serialize;
use std::fmt::Write as _;

/// One trained net, as exported (weights already rounded to f32).
#[derive(Clone, Debug, PartialEq)]
pub struct ExportedNet {
    /// Field path in `ServoModel` it fills, e.g. `plane` or `approach[0][1]`.
    pub slot: String,
    /// Const name in the generated source, e.g. `ZONE1_JOINT3`.
    pub const_name: String,
    /// `MlpWeights` alias of the models crate: `PlaneNet`, `PlaneImageNet`, `ApproachNet`.
    pub type_name: &'static str,
    pub description: String,
    pub input_names: Vec<&'static str>,
    pub output_name: &'static str,
    pub net: Net,
    pub input_ranges: Vec<Range>,
    pub output_range: Range,
    pub metrics: NetMetrics,
}

/// Metrics of one net (MSE on normalised outputs; errors in the output's unit).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NetMetrics {
    pub samples_train: usize,
    pub samples_validation: usize,
    pub samples_test: usize,
    pub epochs: usize,
    pub best_epoch: usize,
    pub stop: StopReason,
    pub restart: usize,
    pub mse_train: f64,
    pub mse_validation: f64,
    pub mse_test: f64,
    /// Mean absolute error on the test set, output unit (degrees).
    pub test_mean_abs_error: f64,
    /// Sample variance of the (signed) test error, output unit squared.
    pub test_error_variance: f64,
}

/// Everything the provenance file records besides the nets.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Provenance {
    pub generated_by: String,
    pub data_file: String,
    pub data_sha256: String,
    pub approach_rows: usize,
    pub plane_rows: usize,
    pub seed: u64,
    pub plane_hidden: usize,
    pub approach_hidden: usize,
    pub training: TrainSettings,
    pub test_set: crate::dataset::TestSet,
    pub normalisation: &'static str,
    pub split: &'static str,
    pub optimiser: &'static str,
    pub table1: Vec<Table1Row>,
    /// Image-space error of the predicted moves in the simulation camera, if computed.
    pub image_error_px: Option<ImageError>,
    /// The depth goal's fit (`GOAL` in the source), if the data had the effector pass.
    pub depth_goal: Option<GoalMetrics>,
}

/// How the depth goal's fit holds on its rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GoalMetrics {
    pub rows: usize,
    pub terms: &'static str,
    pub input_range: [(f32, f32); 2],
    pub rms_ln_effector_area: f64,
    pub rms_offset_px: [f64; 2],
    pub ln_effector_area_range: (f64, f64),
}

/// One row of the thesis's Table 1 comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Table1Row {
    pub joint: u8,
    /// `all` or the zone number.
    pub zone: String,
    pub mean_abs_error_deg: f64,
    pub variance: f64,
    pub thesis_mean_abs_error_deg: Option<f64>,
    pub thesis_variance: Option<f64>,
}

/// Image-space error of predicted moves (pixels).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImageError {
    pub camera: String,
    pub samples: usize,
    pub mean_px: f64,
    pub median_px: f64,
    pub p90_px: f64,
    /// Mean length of the wanted displacement, for scale.
    pub mean_wanted_px: f64,
}

/// Why the export was refused.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportError(pub String);

impl std::fmt::Display for ExportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn lit(v: f64, what: &str) -> Result<String, ExportError> {
    let x = v as f32;
    if !x.is_finite() {
        return Err(ExportError(format!(
            "{what} is not finite in f32 ({v}): refused"
        )));
    }
    // Debug of f32 is the shortest text that parses back to the same f32.
    Ok(format!("{x:?}"))
}

fn list(items: &[String]) -> String {
    format!("[{}]", items.join(", "))
}

fn weights_literal(n: &ExportedNet) -> Result<String, ExportError> {
    let net = &n.net;
    let name = &n.const_name;
    let mut rows = Vec::new();
    for h in 0..net.hidden {
        let row: Result<Vec<String>, ExportError> = (0..net.inputs)
            .map(|i| lit(net.w_hidden(h, i), &format!("{name}.w_hidden[{h}][{i}]")))
            .collect();
        rows.push(list(&row?));
    }
    let b_hidden: Result<Vec<String>, ExportError> = (0..net.hidden)
        .map(|h| lit(net.b_hidden(h), &format!("{name}.b_hidden[{h}]")))
        .collect();
    let w_out: Result<Vec<String>, ExportError> = (0..net.hidden)
        .map(|h| lit(net.w_out(h), &format!("{name}.w_out[0][{h}]")))
        .collect();
    let range = |r: &Range, what: String| -> Result<String, ExportError> {
        Ok(format!("({}, {})", lit(r.min, &what)?, lit(r.max, &what)?))
    };
    let inputs: Result<Vec<String>, ExportError> = n
        .input_ranges
        .iter()
        .enumerate()
        .map(|(i, r)| range(r, format!("{name}.input_range[{i}]")))
        .collect();
    let mut s = String::new();
    let _ = writeln!(s, "    w_hidden: [");
    for r in rows {
        let _ = writeln!(s, "        {r},");
    }
    let _ = writeln!(s, "    ],");
    let _ = writeln!(s, "    b_hidden: {},", list(&b_hidden?));
    let _ = writeln!(s, "    w_out: [{}],", list(&w_out?));
    let _ = writeln!(
        s,
        "    b_out: [{}],",
        lit(net.b_out(), &format!("{name}.b_out"))?
    );
    let _ = writeln!(s, "    input_range: {},", list(&inputs?));
    let _ = writeln!(
        s,
        "    output_range: [{}],",
        range(&n.output_range, format!("{name}.output_range"))?
    );
    Ok(s)
}

/// The goal fit's const block (`const GOAL: GoalFit = GoalFit { … };`).
fn goal_literal(g: &servo_models::GoalFit, description: &str) -> Result<String, ExportError> {
    let mut s = String::new();
    let _ = writeln!(s, "/// {description}");
    let _ = writeln!(s, "const GOAL: GoalFit = GoalFit {{");
    let r: Result<Vec<String>, ExportError> = g
        .input_range
        .iter()
        .enumerate()
        .map(|(i, (lo, hi))| {
            let what = format!("GOAL.input_range[{i}]");
            Ok(format!(
                "({}, {})",
                lit(f64::from(*lo), &what)?,
                lit(f64::from(*hi), &what)?
            ))
        })
        .collect();
    let _ = writeln!(s, "    input_range: {},", list(&r?));
    let _ = writeln!(s, "    coef: [");
    for (k, row) in g.coef.iter().enumerate() {
        let c: Result<Vec<String>, ExportError> = row
            .iter()
            .enumerate()
            .map(|(i, v)| lit(f64::from(*v), &format!("GOAL.coef[{k}][{i}]")))
            .collect();
        let _ = writeln!(s, "        {},", list(&c?));
    }
    let _ = writeln!(s, "    ],");
    let _ = writeln!(s, "}};");
    Ok(s)
}

/// The goal fit as exported: the fit and the line that describes it in the source.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportedGoal {
    pub fit: servo_models::GoalFit,
    pub description: String,
}

/// The generated `default_model.rs`.
///
/// `nets` must hold, in order: `plane`, `plane_image`, then `approach[z][j]` for z in 0..3,
/// j in 0..3.
pub fn rust_source(
    command: &str,
    provenance_file: &str,
    plane_hidden: usize,
    approach_hidden: usize,
    nets: &[ExportedNet],
    goal: Option<&ExportedGoal>,
) -> Result<String, ExportError> {
    if nets.len() != 11 {
        return Err(ExportError(format!("expected 11 nets, got {}", nets.len())));
    }
    let mut s = String::new();
    let _ = writeln!(s, "//! GENERATED FILE: do not edit. Regenerate with:");
    let _ = writeln!(s, "//!");
    let _ = writeln!(s, "//! ```text");
    let _ = writeln!(s, "//! {command}");
    let _ = writeln!(s, "//! ```");
    let _ = writeln!(s, "//!");
    let _ = writeln!(
        s,
        "//! The networks the firmware uses when no other model is configured. Data file hash,"
    );
    let _ = writeln!(
        s,
        "//! seed, sizes, normalisation ranges and metrics: `{provenance_file}`."
    );
    let _ = writeln!(
        s,
        "//! Weights map premnmx-normalised inputs to the normalised output (see `MlpWeights`)."
    );
    let _ = writeln!(
        s,
        "#![allow(clippy::approx_constant, clippy::excessive_precision)]"
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "use crate::{{ApproachNet, {}MlpWeights, PlaneImageNet, PlaneNet, ServoModel}};",
        if goal.is_some() { "GoalFit, " } else { "" }
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "/// Hidden units of the joint-1 nets.");
    let _ = writeln!(s, "pub const PLANE_HIDDEN: usize = {plane_hidden};");
    let _ = writeln!(s, "/// Hidden units of the approach nets (joints 2, 3, 4).");
    let _ = writeln!(s, "pub const APPROACH_HIDDEN: usize = {approach_hidden};");
    for n in nets {
        let m = &n.metrics;
        let _ = writeln!(s);
        let _ = writeln!(s, "/// {}", n.description);
        let _ = writeln!(
            s,
            "/// Inputs ({}) → {}. MSE (normalised) train {:.5}, validation {:.5}, test {:.5};",
            n.input_names.join(", "),
            n.output_name,
            m.mse_train,
            m.mse_validation,
            m.mse_test
        );
        let _ = writeln!(
            s,
            "/// epochs {} (best {}); test mean |error| {:.4}.",
            m.epochs, m.best_epoch, m.test_mean_abs_error
        );
        let _ = writeln!(
            s,
            "const {}: {} = MlpWeights {{\n{}}};",
            n.const_name,
            n.type_name,
            weights_literal(n)?
        );
    }
    if let Some(g) = goal {
        let _ = writeln!(s);
        s.push_str(&goal_literal(&g.fit, &g.description)?);
    }
    let name = |i: usize| nets[i].const_name.as_str();
    let _ = writeln!(s);
    let _ = writeln!(s, "/// The default model.");
    let _ = writeln!(s, "pub const DEFAULT: ServoModel = ServoModel {{");
    let _ = writeln!(s, "    plane: {},", name(0));
    let _ = writeln!(s, "    plane_image: {},", name(1));
    let _ = writeln!(s, "    approach: [");
    for z in 0..3 {
        let base = 2 + 3 * z;
        let _ = writeln!(
            s,
            "        [{}, {}, {}],",
            name(base),
            name(base + 1),
            name(base + 2)
        );
    }
    let _ = writeln!(s, "    ],");
    let _ = writeln!(
        s,
        "    goal: {},",
        if goal.is_some() { "Some(GOAL)" } else { "None" }
    );
    let _ = writeln!(s, "}};");
    Ok(s)
}

#[derive(Serialize)]
struct JsonNet<'a> {
    slot: &'a str,
    name: &'a str,
    description: &'a str,
    inputs: &'a [&'static str],
    output: &'static str,
    /// inputs, hidden, outputs
    sizes: [usize; 3],
    input_range: Vec<(f32, f32)>,
    output_range: (f32, f32),
    metrics: &'a NetMetrics,
}

#[derive(Serialize)]
struct JsonFile<'a> {
    #[serde(flatten)]
    provenance: &'a Provenance,
    nets: Vec<JsonNet<'a>>,
}

/// The generated `default_model.json` (pretty-printed, newline-terminated).
pub fn provenance_json(p: &Provenance, nets: &[ExportedNet]) -> Result<String, ExportError> {
    let pair = |r: &Range| (r.min as f32, r.max as f32);
    let file = JsonFile {
        provenance: p,
        nets: nets
            .iter()
            .map(|n| JsonNet {
                slot: &n.slot,
                name: &n.const_name,
                description: &n.description,
                inputs: &n.input_names,
                output: n.output_name,
                sizes: [n.net.inputs, n.net.hidden, 1],
                input_range: n.input_ranges.iter().map(pair).collect(),
                output_range: pair(&n.output_range),
                metrics: &n.metrics,
            })
            .collect(),
    };
    let mut s = serde_json::to_string_pretty(&file)
        .map_err(|e| ExportError(format!("provenance JSON: {e}")))?;
    s.push('\n');
    Ok(s)
}

/// One net as the models crate's weights (`I` inputs, `H` hidden units, one output); refuses
/// another shape or a non-finite number, naming the net.
fn weights<const I: usize, const H: usize>(
    n: &ExportedNet,
) -> Result<servo_models::MlpWeights<I, H, 1>, ExportError> {
    let net = &n.net;
    if net.inputs != I || net.hidden != H || n.input_ranges.len() != I {
        return Err(ExportError(format!(
            "net {}: {}-{}-1 does not fit the compiled architecture {I}-{H}-1",
            n.const_name, net.inputs, net.hidden
        )));
    }
    let f = |v: f64, what: &str| -> Result<f32, ExportError> {
        let x = v as f32;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(ExportError(format!(
                "net {}: {what} is not finite in f32 ({v}): refused",
                n.const_name
            )))
        }
    };
    let mut w = servo_models::MlpWeights {
        w_hidden: [[0.0; I]; H],
        b_hidden: [0.0; H],
        w_out: [[0.0; H]; 1],
        b_out: [f(net.b_out(), "b_out")?],
        input_range: [(0.0, 0.0); I],
        output_range: [(
            f(n.output_range.min, "output_range")?,
            f(n.output_range.max, "output_range")?,
        )],
    };
    for h in 0..H {
        for i in 0..I {
            w.w_hidden[h][i] = f(net.w_hidden(h, i), "w_hidden")?;
        }
        w.b_hidden[h] = f(net.b_hidden(h), "b_hidden")?;
        w.w_out[0][h] = f(net.w_out(h), "w_out")?;
    }
    for (slot, r) in w.input_range.iter_mut().zip(&n.input_ranges) {
        *slot = (f(r.min, "input_range")?, f(r.max, "input_range")?);
    }
    Ok(w)
}

/// The model the generated source would compile to, in memory (same nets, same order as
/// [`rust_source`]): what `eval --camera`/`--cameras` run for a re-learned placement.
pub fn servo_model(
    nets: &[ExportedNet],
    goal: Option<&ExportedGoal>,
) -> Result<servo_models::ServoModel, ExportError> {
    use servo_models::{APPROACH_HIDDEN as AH, PLANE_HIDDEN as PH};
    if nets.len() != 11 {
        return Err(ExportError(format!("expected 11 nets, got {}", nets.len())));
    }
    let mut model = servo_models::DEFAULT;
    model.plane = weights::<1, PH>(&nets[0])?;
    model.plane_image = weights::<3, PH>(&nets[1])?;
    for z in 0..3 {
        for j in 0..3 {
            model.approach[z][j] = weights::<4, AH>(&nets[2 + 3 * z + j])?;
        }
    }
    model.goal = goal.map(|g| g.fit);
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(i: usize, v: f64) -> ExportedNet {
        let inputs = if i == 0 {
            1
        } else if i == 1 {
            3
        } else {
            4
        };
        ExportedNet {
            slot: format!("s{i}"),
            const_name: format!("N{i}"),
            type_name: "ApproachNet",
            description: "d".into(),
            input_names: vec!["x"; inputs],
            output_name: "y",
            net: Net {
                inputs,
                hidden: 2,
                params: vec![v; Net::param_count(inputs, 2)],
            },
            input_ranges: vec![
                Range {
                    min: -1.5,
                    max: 2.0
                };
                inputs
            ],
            output_range: Range {
                min: -3.0,
                max: 3.0,
            },
            metrics: NetMetrics {
                samples_train: 1,
                samples_validation: 1,
                samples_test: 1,
                epochs: 1,
                best_epoch: 1,
                stop: StopReason::Goal,
                restart: 0,
                mse_train: 0.0,
                mse_validation: 0.0,
                mse_test: 0.0,
                test_mean_abs_error: 0.0,
                test_error_variance: 0.0,
            },
        }
    }

    #[test]
    fn source_has_header_consts_and_round_trip_literals() {
        let nets: Vec<_> = (0..11).map(|i| net(i, 0.1 + i as f64)).collect();
        let s = rust_source(
            "servo-tools train --data d.csv",
            "p.json",
            2,
            2,
            &nets,
            None,
        )
        .unwrap();
        assert!(s.starts_with("//! GENERATED FILE: do not edit."));
        assert!(s.contains("//! servo-tools train --data d.csv\n"));
        assert!(s.contains("pub const PLANE_HIDDEN: usize = 2;"));
        assert!(s.contains("        [N2, N3, N4],\n"));
        assert!(s.contains("b_out: [0.1],"));
        assert!(s.contains("input_range: [(-1.5, 2.0)],"));
    }

    #[test]
    fn non_finite_weights_are_refused() {
        let mut nets: Vec<_> = (0..11).map(|i| net(i, 0.5)).collect();
        nets[4].net.params[2] = f64::NAN;
        let e = rust_source("c", "p", 2, 2, &nets, None).unwrap_err();
        assert!(e.0.contains("N4.w_hidden[0][2]"), "{e}");
        nets[4].net.params[2] = 1e300; // finite in f64, infinite in f32
        assert!(rust_source("c", "p", 2, 2, &nets, None).is_err());
    }
}
