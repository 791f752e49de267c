//! `servo-tools camera grab|probe` as a technician runs them; no camera is attached here, so
//! grab runs on the built-in rig and probe's refusals are checked.
use std::path::Path;
use std::process::{Command, Output};

const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");

fn tools(args: &[&str]) -> Output {
    Command::new(TOOLS)
        .args(args)
        .output()
        .expect("run servo-tools")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `NAME: centroid (x, y) ... drawn rgb(r, g, b)` lines of grab's output.
fn centroids(stdout: &str) -> Vec<(String, f64, f64, [u8; 3])> {
    stdout
        .lines()
        .filter_map(|l| {
            let (name, rest) = l.split_once(": centroid (")?;
            let (xy, rest) = rest.split_once(')')?;
            let (x, y) = xy.split_once(", ")?;
            let rgb = rest.split_once("drawn rgb(")?.1.trim_end_matches(')');
            let c: Vec<u8> = rgb.split(", ").map(|v| v.parse().expect("u8")).collect();
            Some((
                name.to_string(),
                x.parse().expect("x"),
                y.parse().expect("y"),
                [c[0], c[1], c[2]],
            ))
        })
        .collect()
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("png exists"));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn grab_from_the_built_in_rig_draws_each_marker_at_its_centroid() {
    let dir = tempfile::tempdir().expect("tempdir");
    let png_path = dir.path().join("frame.png");
    let raw_path = dir.path().join("frame.yuyv");
    let out = tools(&[
        "camera",
        "grab",
        "--out",
        png_path.to_str().expect("utf-8"),
        "--raw",
        raw_path.to_str().expect("utf-8"),
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    let found = centroids(&stdout);
    let names: Vec<&str> = found.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(names, ["effector", "object", "fixed"], "{stdout}");
    // The default config's camera: 640x480; the raw file is its YUYV bytes.
    let (w, h, rgb) = read_png(&png_path);
    assert_eq!((w, h), (640, 480));
    assert_eq!(
        std::fs::metadata(&raw_path).expect("raw written").len(),
        640 * 480 * 2
    );
    let at = |x: u32, y: u32| {
        let i = (y as usize * w as usize + x as usize) * 3;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    };
    let colours: Vec<[u8; 3]> = found.iter().map(|f| f.3).collect();
    assert_eq!(colours.len(), 3);
    for (name, x, y, colour) in &found {
        let (px, py) = (x.round() as u32, y.round() as u32);
        assert_eq!(at(px, py), *colour, "{name} at ({x}, {y})");
        // The marker itself is still visible beside the cross (the overlay does not paint
        // the whole blob): a pixel diagonal to the centroid is not an overlay colour.
        assert!(
            !colours.contains(&at(px + 2, py + 2)) && !colours.contains(&at(px - 2, py - 2)),
            "{name}: the marker is hidden under the overlay"
        );
    }
    // Far from every marker the picture is the scene, not overlay.
    assert!(!colours.contains(&at(5, 5)), "{:?}", at(5, 5));
}

#[test]
fn probe_of_a_missing_device_exits_2_with_one_clear_line() {
    let out = tools(&[
        "camera",
        "probe",
        "--device",
        "/dev/nonexistent-video-device",
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("servo-tools camera probe: "), "{stderr}");
    assert!(stderr.contains("/dev/nonexistent-video-device"), "{stderr}");
    if cfg!(feature = "v4l") {
        assert!(stderr.contains("cannot open"), "{stderr}");
    } else {
        assert!(stderr.contains("without the `v4l` feature"), "{stderr}");
    }
}

#[test]
fn grab_from_a_missing_v4l2_camera_exits_2_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let lab = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/lab.toml"))
        .expect("lab.toml");
    assert!(lab.contains("device = \"/dev/video0\""));
    let cfg = dir.path().join("lab.toml");
    std::fs::write(
        &cfg,
        lab.replace(
            "device = \"/dev/video0\"",
            "device = \"/dev/nonexistent-video-device\"",
        ),
    )
    .expect("write config");
    let png_path = dir.path().join("frame.png");
    let out = tools(&[
        "camera",
        "grab",
        "--out",
        png_path.to_str().expect("utf-8"),
        "--config",
        cfg.to_str().expect("utf-8"),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.starts_with("servo-tools camera grab: "), "{stderr}");
    if cfg!(feature = "v4l") {
        assert!(stderr.contains("/dev/nonexistent-video-device"), "{stderr}");
    } else {
        assert!(stderr.contains("without the `v4l` feature"), "{stderr}");
    }
    assert!(!png_path.exists(), "no picture without a frame");
}
