//! `replay --model FILE`: a model as `servo-tools train` writes it (`default_model.rs`).
//!
//! Owns: reading that generated source back into a `ServoModel`: each `const NAME: … =
//! MlpWeights { … };` block's numbers in field order, and `DEFAULT`'s names for the plane,
//! image-plane and approach nets; the `GoalFit` block (`goal: Some(NAME)`) or `goal: None`. The hidden sizes must be the compiled-in ones (the core's
//! nets are sized at compile time); the error says so.
//! Never: evaluates Rust: anything but that shape is refused with the line that broke it; reads
//! a path that is not a regular file, or more than 16 MiB.
use std::collections::HashMap;
use std::path::Path;

use servo_models::{GoalFit, MlpWeights, ServoModel, APPROACH_HIDDEN, GOAL_TERMS, PLANE_HIDDEN};

/// Most bytes of a model file: the compiled-in model's source is ~10 kB (its nets' sizes are
/// fixed at compile time), so anything near this is not one.
const MAX_MODEL_BYTES: u64 = 16 << 20;

pub fn load(path: &Path) -> Result<ServoModel, String> {
    // A regular file only, size-capped: `--model /dev/zero` or a FIFO is refused at once.
    let bytes = servo::record::read_regular(path, MAX_MODEL_BYTES)
        .map_err(|e| format!("--model {}: {e}", path.display()))?;
    let text = String::from_utf8(bytes)
        .map_err(|e| format!("--model {}: not UTF-8 text: {e}", path.display()))?;
    parse(&text).map_err(|e| format!("--model {}: {e}", path.display()))
}

/// The numbers of each `const NAME` block, by name.
fn blocks(text: &str) -> Result<HashMap<String, Vec<f32>>, String> {
    let mut out = HashMap::new();
    let mut current: Option<(String, Vec<f32>)> = None;
    for (no, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with("//") {
            continue;
        }
        if let Some(rest) = l
            .strip_prefix("const ")
            .or_else(|| l.strip_prefix("pub const "))
        {
            if rest.contains("MlpWeights {") || rest.contains("GoalFit {") {
                let name = rest.split(':').next().unwrap_or("").trim().to_string();
                current = Some((name, Vec::new()));
                continue;
            }
        }
        if let Some((name, nums)) = current.as_mut() {
            if l == "};" {
                out.insert(std::mem::take(name), std::mem::take(nums));
                current = None;
                continue;
            }
            let values = l.split_once(':').map_or(l, |(_, v)| v);
            for tok in values.split(|c: char| "[](), ".contains(c)) {
                if tok.is_empty() {
                    continue;
                }
                let v: f32 = tok
                    .parse()
                    .map_err(|_| format!("line {}: `{tok}` is not a number", no + 1))?;
                if !v.is_finite() {
                    return Err(format!("line {}: {tok} is not finite", no + 1));
                }
                nums.push(v);
            }
        }
    }
    Ok(out)
}

fn net<const I: usize, const H: usize, const O: usize>(
    name: &str,
    nums: Option<&Vec<f32>>,
) -> Result<MlpWeights<I, H, O>, String> {
    let nums = nums.ok_or_else(|| format!("no `const {name}` net in the file"))?;
    let want = H * I + H + O * H + O + 2 * I + 2 * O;
    if nums.len() != want {
        return Err(format!(
            "net {name}: {} numbers, a {I}-{H}-{O} net has {want} (this build's nets have \
             {PLANE_HIDDEN} plane and {APPROACH_HIDDEN} approach hidden units)",
            nums.len()
        ));
    }
    let mut it = nums.iter().copied();
    let mut next = || it.next().unwrap_or(0.0);
    let mut w = MlpWeights {
        w_hidden: [[0.0; I]; H],
        b_hidden: [0.0; H],
        w_out: [[0.0; H]; O],
        b_out: [0.0; O],
        input_range: [(0.0, 0.0); I],
        output_range: [(0.0, 0.0); O],
    };
    w.w_hidden.iter_mut().flatten().for_each(|v| *v = next());
    w.b_hidden.iter_mut().for_each(|v| *v = next());
    w.w_out.iter_mut().flatten().for_each(|v| *v = next());
    w.b_out.iter_mut().for_each(|v| *v = next());
    for r in w.input_range.iter_mut().chain(w.output_range.iter_mut()) {
        *r = (next(), next());
    }
    Ok(w)
}

fn goal_fit(name: &str, nums: Option<&Vec<f32>>) -> Result<GoalFit, String> {
    let nums = nums.ok_or_else(|| format!("no `const {name}` goal fit in the file"))?;
    let want = 4 + 3 * GOAL_TERMS;
    if nums.len() != want {
        return Err(format!(
            "goal fit {name}: {} numbers, expected {want}",
            nums.len()
        ));
    }
    let mut g = GoalFit {
        input_range: [(nums[0], nums[1]), (nums[2], nums[3])],
        coef: [[0.0; GOAL_TERMS]; 3],
    };
    for (k, v) in g.coef.iter_mut().flatten().enumerate() {
        *v = nums[4 + k];
    }
    Ok(g)
}

pub fn parse(text: &str) -> Result<ServoModel, String> {
    let b = blocks(text)?;
    let default = text
        .split_once("pub const DEFAULT: ServoModel = ServoModel {")
        .map(|(_, rest)| rest.split("};").next().unwrap_or(""))
        .ok_or("no `pub const DEFAULT: ServoModel` in the file")?;
    let field = |key: &str| -> Result<String, String> {
        default
            .lines()
            .find_map(|l| l.trim().strip_prefix(&format!("{key}:")))
            .map(|v| v.trim().trim_end_matches(',').to_string())
            .ok_or(format!("DEFAULT has no `{key}`"))
    };
    let approach_names: Vec<String> = default
        .split_once("approach:")
        .map(|(_, r)| r.split("goal:").next().unwrap_or(""))
        .unwrap_or("")
        .split(|c: char| "[], \n".contains(c))
        .filter(|t| !t.is_empty())
        .map(str::to_string)
        .collect();
    if approach_names.len() != 9 {
        return Err(format!(
            "DEFAULT.approach names {} nets, expected 3 zones × 3 joints",
            approach_names.len()
        ));
    }
    let plane = field("plane")?;
    let image = field("plane_image")?;
    // A model written before the depth goal existed has no `goal:` line: none.
    let goal = match field("goal").ok().as_deref() {
        None | Some("None") => None,
        Some(v) => match v.strip_prefix("Some(").and_then(|r| r.strip_suffix(')')) {
            Some(name) => Some(goal_fit(name, b.get(name))?),
            None => return Err(format!("DEFAULT.goal: `{v}`, expected None or Some(NAME)")),
        },
    };
    let mut model = ServoModel {
        plane: net(&plane, b.get(&plane))?,
        plane_image: net(&image, b.get(&image))?,
        approach: servo_models::DEFAULT.approach,
        goal,
    };
    for (k, name) in approach_names.iter().enumerate() {
        model.approach[k / 3][k % 3] = net(name, b.get(name))?;
    }
    Ok(model)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_compiled_in_model_reads_back_from_its_source() {
        let text = include_str!("../../../models/src/default_model.rs");
        let m = super::parse(text).unwrap();
        assert_eq!(m, servo_models::DEFAULT);
        assert!(m.goal.is_some(), "the default model has the depth goal");
        // A model written before the depth goal: none.
        let (head, _) = text.split_once("    goal: Some(GOAL),\n").unwrap();
        let older = format!("{head}}};\n");
        assert_eq!(super::parse(&older).unwrap().goal, None);
        let broken = text.replacen("b_out: [", "b_out: [x, ", 1);
        assert!(super::parse(&broken)
            .unwrap_err()
            .contains("`x` is not a number"));
    }
}
