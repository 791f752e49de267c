//! The firmware's own inference (`servo::control::Mlp`) on the committed default model
//! reproduces the test-set errors the trainer recorded in `models/default_model.json`: the
//! trainer and the core agree on the weight layout, premnmx and tansig.

use servo::control::Mlp;
use servo_models::{MlpWeights, DEFAULT};
use std::path::Path;

struct Rows {
    approach: Vec<Vec<f64>>,
    plane: Vec<Vec<f64>>,
}

fn rows(root: &Path) -> Rows {
    let text = std::fs::read_to_string(root.join("models/data/thesis_sim.csv")).unwrap();
    let mut r = Rows {
        approach: vec![],
        plane: vec![],
    };
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let nums: Vec<f64> = f.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect();
        match f[0] {
            "approach" => r.approach.push(nums),
            "plane" => r.plane.push(nums),
            other => panic!("unknown kind {other}"),
        }
    }
    r
}

/// Test rows of an equal-spacing split (1-based k ≡ 2 mod 4).
fn test_rows(all: &[Vec<f64>]) -> Vec<&Vec<f64>> {
    all.iter()
        .enumerate()
        .filter(|(i, _)| i % 4 == 1)
        .map(|(_, r)| r)
        .collect()
}

fn mae<const I: usize, const H: usize>(
    w: &MlpWeights<I, H, 1>,
    rows: &[&Vec<f64>],
    inputs: [usize; I],
    output: usize,
) -> f64 {
    let net = Mlp::new(w).unwrap();
    let mut sum = 0.0;
    for r in rows {
        let x = inputs.map(|c| r[c - 1] as f32);
        let y = net.infer(&x).unwrap()[0];
        sum += (f64::from(y) - r[output - 1]).abs();
    }
    sum / rows.len() as f64
}

#[test]
fn core_inference_reproduces_the_recorded_test_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("models/default_model.json")).unwrap(),
    )
    .unwrap();
    let recorded = |name: &str| -> f64 {
        json["nets"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["name"] == name)
            .unwrap_or_else(|| panic!("net {name} not in the JSON"))["metrics"]
            ["test_mean_abs_error"]
            .as_f64()
            .unwrap()
    };
    let data = rows(root);
    // Column numbers of the data file (1-based; column 1 is `kind`).
    let (zone, theta1, u_g, v_g, du, dv, dtheta2) = (2, 3, 7, 8, 9, 10, 11);
    let (u_obj, v_obj, ratio) = (15, 16, 19);

    let plane = test_rows(&data.plane);
    let got = mae(&DEFAULT.plane, &plane, [ratio], theta1);
    assert!(
        (got - recorded("PLANE")).abs() < 1e-3,
        "plane: core {got} vs recorded"
    );
    let got = mae(&DEFAULT.plane_image, &plane, [u_obj, v_obj, ratio], theta1);
    assert!(
        (got - recorded("PLANE_IMAGE")).abs() < 1e-3,
        "plane_image: core {got}"
    );

    for z in 0..3 {
        let in_zone: Vec<Vec<f64>> = data
            .approach
            .iter()
            .filter(|r| r[zone - 1] == (z + 1) as f64)
            .cloned()
            .collect();
        let test = test_rows(&in_zone);
        assert!(
            test.len() > 50,
            "zone {} has {} test rows",
            z + 1,
            test.len()
        );
        for j in 0..3 {
            let name = format!("ZONE{}_JOINT{}", z + 1, j + 2);
            let got = mae(
                &DEFAULT.approach[z][j],
                &test,
                [u_g, v_g, du, dv],
                dtheta2 + j,
            );
            let want = recorded(&name);
            assert!(
                (got - want).abs() < 1e-3,
                "{name}: core {got} vs recorded {want}"
            );
            // And the nets learned something: joint 2's error well below the mean |dθ2| of
            // its data (what always answering 0 would score), whatever the babbling range.
            if j == 0 {
                let spread = test.iter().map(|r| r[dtheta2].abs()).sum::<f64>() / test.len() as f64;
                assert!(
                    got < 0.35 * spread,
                    "{name}: mean |error| {got}° vs mean |dθ2| {spread}°"
                );
            }
        }
    }
}
