//! `servo-tools train` on bad input: exit code 2, a message naming the file, line and column,
//! and no model files written (not even partial or temporary ones).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const HEADER: &str = "kind,zone,theta1_deg,theta2_deg,theta3_deg,theta4_deg,u_g_px,v_g_px,du_px,\
dv_px,dtheta2_deg,dtheta3_deg,dtheta4_deg,area_g_px2,u_obj_px,v_obj_px,area_obj_px2,\
area_mark_px2,area_ratio";

fn approach_row(k: usize) -> String {
    let x = k as f64;
    format!(
        "approach,2,0.00,65.00,95.00,0.00,{:.3},{:.3},{:.3},{:.3},{:.2},{:.2},{:.2},300,,,,2800,",
        300.0 + x,
        200.0 + 0.5 * x,
        (x * 0.7).sin() * 10.0,
        (x * 1.3).cos() * 10.0,
        (x * 0.3).sin() * 3.0,
        (x * 0.5).cos() * 3.0,
        (x * 0.9).sin() * 3.0
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn train(data: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["train", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// Runs train on `text`; asserts exit code 2, that stderr contains every one of `wanted`, and
/// that the output directory stays empty.
fn refused(name: &str, text: &str, wanted: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let data = write(dir.path(), name, text);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let o = train(&data, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: stderr: {stderr}");
    for w in wanted {
        assert!(stderr.contains(w), "{name}: `{w}` not in: {stderr}");
    }
    assert!(
        stderr.contains(&data.display().to_string()),
        "{name}: no file name: {stderr}"
    );
    let left: Vec<_> = walk(&out);
    assert!(left.is_empty(), "{name}: files written: {left:?}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn file_with(rows: &[String]) -> String {
    let mut s = format!("# test data\n{HEADER}\n");
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

#[test]
fn non_number_names_line_and_column() {
    let mut rows: Vec<String> = (0..8).map(approach_row).collect();
    rows[4] = rows[4].replacen(",300,", ",lots,", 1);
    refused(
        "nan.csv",
        &file_with(&rows),
        &["line 7", "column 14 (area_g_px2)", "not a number: `lots`"],
    );
}

#[test]
fn nan_and_infinity_are_refused() {
    let mut rows: Vec<String> = (0..8).map(approach_row).collect();
    let f: Vec<&str> = rows[2].split(',').collect();
    let du = f[8].to_string();
    rows[2] = rows[2].replacen(&format!(",{du},"), ",NaN,", 1);
    refused(
        "nan.csv",
        &file_with(&rows),
        &["line 5", "column 9 (du_px)", "not a finite number"],
    );
    let mut rows: Vec<String> = (0..8).map(approach_row).collect();
    rows[0] = rows[0].replacen(",65.00,", ",inf,", 1);
    refused(
        "inf.csv",
        &file_with(&rows),
        &["line 3", "column 4 (theta2_deg)", "finite"],
    );
}

#[test]
fn wrong_column_count_is_refused() {
    let mut rows: Vec<String> = (0..8).map(approach_row).collect();
    rows[1].push_str(",7");
    refused(
        "wide.csv",
        &file_with(&rows),
        &["line 4", "20 fields, expected 19"],
    );
    let mut rows: Vec<String> = (0..8).map(approach_row).collect();
    rows[3] = rows[3].split(',').take(10).collect::<Vec<_>>().join(",");
    refused(
        "narrow.csv",
        &file_with(&rows),
        &[
            "line 6",
            "column 11 (dtheta2_deg)",
            "10 fields, expected 19",
        ],
    );
}

#[test]
fn empty_file_and_bad_header_are_refused() {
    refused("empty.csv", "", &["empty file"]);
    refused("header.csv", &format!("{HEADER}\n"), &["no data rows"]);
    let bad = HEADER.replace("dv_px", "dy_px");
    refused(
        "badheader.csv",
        &format!("{bad}\n{}\n", approach_row(0)),
        &["line 1", "column 10 (dv_px)", "header names `dy_px`"],
    );
}

fn plane_rows() -> Vec<String> {
    (0..200)
        .map(|k| {
            let w = -30.0 + 0.3 * k as f64;
            format!(
                "plane,{},{w:.2},82.00,95.50,0.00,,,,,,,,,{:.3},{:.3},{:.3},1600.000,{:.6}",
                if w < -5.0 {
                    1
                } else if w <= 5.0 {
                    2
                } else {
                    3
                },
                380.0 + w,
                150.0 + 0.1 * w,
                3000.0 + 10.0 * w,
                (3000.0 + 10.0 * w) / 1600.0
            )
        })
        .collect()
}

/// 60 approach rows in zones 1 and 3, `zone2` rows in zone 2.
fn approach_rows(zone2: usize) -> Vec<String> {
    let mut rows = Vec::new();
    for zone in ["1", "3"] {
        for k in 0..60 {
            rows.push(approach_row(k).replacen(",2,", &format!(",{zone},"), 1));
        }
    }
    rows.extend((0..zone2).map(approach_row));
    rows
}

#[test]
fn too_few_rows_for_the_split_are_refused() {
    // Zone 2 has 8 approach rows (lines 123-130): 4 for training, 19 weights of a 4-3-1 net.
    let mut rows = approach_rows(8);
    rows.extend(plane_rows());
    refused(
        "few.csv",
        &file_with(&rows),
        &[
            "8 zone-2 `approach` rows (lines 123–130) are too few for the split",
            "4 training rows for 19 weights (4-3-1)",
            "need at least 37 rows",
        ],
    );
}

#[test]
fn a_constant_input_column_is_refused() {
    let mut rows = approach_rows(60);
    rows.extend(plane_rows().iter().map(|r| {
        let mut f: Vec<String> = r.split(',').map(String::from).collect();
        f[15] = "150.000".into();
        f.join(",")
    }));
    refused(
        "constant.csv",
        &file_with(&rows),
        &["column 16 (v_obj_px) is constant over the `plane` rows"],
    );
}

#[test]
fn missing_file_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = train(&dir.path().join("absent.csv"), &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("absent.csv: cannot read"));
    assert!(!out.exists());
}

#[test]
fn bad_options_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let data = write(dir.path(), "d.csv", &file_with(&[approach_row(0)]));
    let o = Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(["train", "--hidden", "0", "--data"])
        .arg(&data)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--hidden 0"));
}
