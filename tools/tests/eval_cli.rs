//! `servo-tools eval` and `servo-tools sim` end to end: the real binary, its files.
//!
//! The `learned` nets are trained by every eval run; the tests ask for a small babbling set
//! (`--learned-poses`) so that the suite stays quick — the code path is the same.

use std::path::Path;
use std::process::{Command, Output};

const CONTROLLERS: [&str; 5] = ["learned-thesis", "learned", "ibvs", "broyden", "hybrid"];
/// `--thesis-seeds` of the eval runs (small: the suite stays quick).
const SEEDS: usize = 2;

fn tools(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servo-tools"))
        .args(args)
        .output()
        .expect("servo-tools runs")
}

fn eval_markdown(dir: &Path, name: &str, threads: &str) -> String {
    let md = dir.join(name);
    let csv = dir.join(format!("{name}.csv"));
    let seeds = SEEDS.to_string();
    let out = tools(&[
        "eval",
        "--episodes",
        "6",
        "--seed",
        "1",
        "--learned-poses",
        "20",
        "--thesis-seeds",
        &seeds,
        "--threads",
        threads,
        "--markdown",
        md.to_str().expect("utf-8 path"),
        "--csv",
        csv.to_str().expect("utf-8 path"),
    ]);
    assert!(
        out.status.success(),
        "eval failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(&csv).expect("csv written");
    // Header + 6 episodes × 5 controllers + 2 experiments × SEEDS seeds × 5 controllers.
    assert_eq!(
        csv.lines().count(),
        1 + 6 * CONTROLLERS.len() + 2 * SEEDS * CONTROLLERS.len(),
        "{csv}"
    );
    let mut lines = csv.lines();
    assert!(
        lines
            .next()
            .is_some_and(|h| h.ends_with(",step_bound_clamps,thesis_experiment,thesis_seed")),
        "{csv}"
    );
    // One kind of value per column: the random episodes have an integer index and no
    // thesis columns, the thesis rows no index.
    for l in lines {
        let episode = l.split(',').next().unwrap_or("");
        assert!(
            (episode.parse::<usize>().is_ok() && l.ends_with(",,"))
                || (episode.is_empty() && !l.ends_with(",,")),
            "{l}"
        );
    }
    for exp in ['a', 'b'] {
        for seed in 1..=SEEDS {
            for c in CONTROLLERS {
                // `episode` empty, zone 2, …, the experiment and the seed last.
                let end = format!(",{exp},{seed}");
                assert!(
                    csv.lines().any(|l| l.starts_with(",2,")
                        && l.ends_with(&end)
                        && l.contains(&format!(",{c},"))),
                    "no CSV row ,2,…{end} for {c}"
                );
            }
        }
    }
    std::fs::read_to_string(&md).expect("markdown written")
}

#[test]
fn eval_table_has_every_controller_and_is_reproducible() {
    let dir = tempfile::tempdir().expect("temp dir");
    let first = eval_markdown(dir.path(), "a.md", "2");
    for c in CONTROLLERS {
        let row = format!("| {c} | ");
        let line = first
            .lines()
            .find(|l| l.starts_with(&row))
            .unwrap_or_else(|| panic!("no row for {c} in\n{first}"));
        // success cell "k/6 (...)"
        assert!(line.contains("/6 ("), "{line}");
        // Both thesis experiments, for every controller.
        for exp in ["(a) cube (390, 0, -126)", "(b) cube (500, 0, -126)"] {
            assert!(
                first
                    .lines()
                    .any(|l| l.starts_with(&format!("| {exp} | {c} | "))),
                "no thesis row {exp} for {c}"
            );
        }
    }
    // The thesis experiments over the noise seeds: one row per experiment and controller,
    // each of SEEDS runs.
    let seeds_table = first
        .find("#### The thesis experiments over the renderer's noise: seeds 1..=2")
        .unwrap_or_else(|| panic!("no thesis-seeds table in\n{first}"));
    for exp in ["(a) cube (390, 0, -126)", "(b) cube (500, 0, -126)"] {
        for c in CONTROLLERS {
            let row = format!("| {exp} | {c} | ");
            let line = first[seeds_table..]
                .lines()
                .find(|l| l.starts_with(&row))
                .unwrap_or_else(|| panic!("no thesis-seeds row {exp} for {c}"));
            // converged k/2 … meet the target k/2
            assert!(line.contains(&format!("/{SEEDS} | ")), "{line}");
            assert!(line.ends_with(&format!("/{SEEDS} |")), "{line}");
        }
    }
    assert!(first.contains("#### The `learned` nets"), "{first}");
    // Another thread count: the same bytes.
    let second = eval_markdown(dir.path(), "b.md", "1");
    assert_eq!(first, second, "same seed, different table");
}

#[test]
fn sim_writes_a_png_and_prints_each_iteration() {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("a.png");
    let out = tools(&[
        "sim",
        "--controller",
        "ibvs",
        "--png",
        png.to_str().expect("utf-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The first move steps joint 1 towards the plane: alone ("plane"), or riding on the first
    // approach move (issue 14, commit 073f228: "plane zone=N", as the servo binary says it).
    let first = stdout
        .lines()
        .find(|l| l.starts_with("iteration 1: "))
        .unwrap_or_else(|| panic!("no iteration 1 in\n{stdout}"));
    let joint1 = first
        .split_once("move=[")
        .and_then(|(_, m)| m.split(',').next())
        .and_then(|v| v.trim().parse::<f64>().ok());
    assert!(
        joint1.is_some_and(|d| d != 0.0) && first.starts_with("iteration 1: plane"),
        "{stdout}"
    );
    let result = stdout
        .lines()
        .find(|l| l.starts_with("result: "))
        .expect("result line");
    assert!(
        result.starts_with("result: converged iterations="),
        "{result}"
    );
    let bytes = std::fs::read(&png).expect("png written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height (big endian) of the two-panel picture.
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    assert_eq!((w, h), (1400, 620));
    assert!(
        bytes.len() > 50_000,
        "an image with content, {} bytes",
        bytes.len()
    );
}

#[test]
fn bad_usage_is_exit_code_2_naming_the_option() {
    let out = tools(&["sim", "--cube", "1,2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--cube"));
    let out = tools(&["eval", "--episodes", "1", "--learned-hidden", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--learned-hidden"));
    for bad in ["1001", "-1", "many"] {
        let out = tools(&["eval", "--episodes", "1", "--thesis-seeds", bad]);
        assert_eq!(out.status.code(), Some(2), "--thesis-seeds {bad}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--thesis-seeds"),
            "--thesis-seeds {bad}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// Lines of `text` that are markdown table rows.
fn table_rows(text: &str) -> usize {
    text.lines().filter(|l| l.starts_with('|')).count()
}

#[test]
fn eval_without_a_terminal_says_its_plan_and_progress_and_keeps_the_tables_off_stdout() {
    let dir = tempfile::tempdir().expect("temp dir");
    let md = dir.path().join("eval.md");
    let quick = [
        "eval",
        "--episodes",
        "1",
        "--thesis-seeds",
        "0",
        "--controllers",
        "ibvs",
        "--threads",
        "1",
    ];
    let with = |extra: &[&str]| {
        let out = tools(&[&quick[..], extra].concat());
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        );
        assert!(out.status.success(), "{stdout}\n{stderr}");
        (stdout, stderr)
    };
    // The output is piped here: no terminal, so plain progress lines on stderr.
    let (stdout, stderr) = with(&["--markdown", md.to_str().expect("utf-8 path")]);
    assert!(
        stderr.contains(
            "eval: 1 random episodes x 1 controllers = 1 runs, + 2 thesis runs, + 0 thesis \
             seed runs (--thesis-seeds 0) = 3 episode runs"
        ),
        "{stderr}"
    );
    assert!(stderr.contains("eval: 0/3 episode runs (0 %)"), "{stderr}");
    assert!(
        stderr.contains("eval: 3/3 episode runs, ended after "),
        "{stderr}"
    );
    // stdout: the summary and where the report went, not the tables.
    assert_eq!(table_rows(&stdout), 0, "{stdout}");
    assert!(stdout.contains("summary: ibvs 1/1 (100.0 %)"), "{stdout}");
    assert!(
        stdout.contains(&format!("report: {} (", md.display())),
        "{stdout}"
    );
    let report = std::fs::read_to_string(&md).expect("markdown written");
    assert!(table_rows(&report) > 5, "{report}");
    // No file: said so; `-`: the tables on stdout, as before.
    let (stdout, _) = with(&[]);
    assert!(
        stdout.contains("report: not written") && table_rows(&stdout) == 0,
        "{stdout}"
    );
    let (stdout, _) = with(&["--markdown", "-"]);
    assert!(stdout.contains(&report), "{stdout}");
}

#[test]
fn eval_help_says_what_a_run_includes_and_how_long_it_takes() {
    let out = tools(&["eval", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{help}");
    for needle in [
        "thesis seed runs",
        "first the `learned` nets are trained",
        "--markdown -",
        "Release build",
        "minutes",
    ] {
        assert!(help.contains(needle), "no {needle:?} in\n{help}");
    }
}
