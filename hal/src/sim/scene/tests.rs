//! The scene's tests: projections, painter's order, expected blobs, validation (thesis
//! mounting), and the gripper mounting's disc, occlusion and border clipping.
use super::*;
use crate::sim::kinematics::{tool_point, tool_pose, START_POSE};
use std::string::ToString;
use std::{vec, vec::Vec};

fn thesis() -> Scene {
    Scene::new(Camera::thesis(), SceneConfig::default()).unwrap()
}

#[test]
fn square_area_and_centroid() {
    let sq = [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]];
    assert_eq!(area_centroid(&sq), Some((8.0, 2.0, 1.0)));
    let rev: Vec<_> = sq.iter().rev().copied().collect();
    assert_eq!(area_centroid(&rev), Some((8.0, 2.0, 1.0)));
    assert_eq!(area_centroid(&sq[..2]), None);
}

#[test]
fn clipping_keeps_the_inside_part() {
    let sq = [[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]];
    let c = clip_to_rect(&sq, [0.0, 0.0], [10.0, 10.0]);
    assert_eq!(area_centroid(&c), Some((4.0, 1.0, 1.0)));
    assert!(clip_to_rect(&sq, [5.0, 5.0], [10.0, 10.0]).is_empty());
}

#[test]
fn effector_disc_is_a_circle_of_radius_f_r_over_z() {
    let s = thesis();
    let tp = tool_point(&START_POSE);
    let b = s.expected_blob(SceneMarker::Effector, tp).unwrap();
    let q = s.camera.project(tp).unwrap();
    let r = 400.0 * 15.0 / q[2];
    let polygon_area =
        0.5 * DISC_VERTICES as f64 * r * r * (core::f64::consts::TAU / DISC_VERTICES as f64).sin();
    assert!(
        (b.area - polygon_area).abs() < 1e-6,
        "{b:?} vs {polygon_area}"
    );
    assert!((b.u - q[0]).abs() < 1e-9 && (b.v - q[1]).abs() < 1e-9);
}

#[test]
fn nearer_objects_look_bigger() {
    let s = thesis();
    let far = s
        .expected_blob(SceneMarker::Effector, [400.0, -100.0, 0.0])
        .unwrap();
    let near = s
        .expected_blob(SceneMarker::Effector, [400.0, 100.0, 0.0])
        .unwrap();
    let ratio = near.area / far.area;
    // Area goes as 1/Z²: Z = 600 vs 800.
    assert!((ratio - (800.0f64 / 600.0).powi(2)).abs() < 1e-9, "{ratio}");
}

#[test]
fn fixed_mark_lying_on_the_table_is_a_flat_ellipse() {
    let s = thesis();
    let o = s.outline(SceneMarker::Fixed, [0.0; 3]).unwrap();
    let (umin, umax) = o
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (vmin, vmax) = o
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    let (w, h) = (umax - umin, vmax - vmin);
    assert!(w > 40.0 && w < 48.0, "width {w}");
    assert!(h > 8.0 && h < 16.0, "height {h}");
}

#[test]
fn cube_shows_three_faces_in_the_thesis_view_and_its_silhouette_is_their_union() {
    let s = thesis();
    let faces = s.box_faces(&s.cube());
    let axes: Vec<usize> = faces.iter().map(|f| f.0).collect();
    assert_eq!(axes, vec![0, 1, 2]);
    let union: f64 = faces.iter().map(|f| area_centroid(&f.3).unwrap().0).sum();
    let hull = s.expected_blob(SceneMarker::Object, [0.0; 3]).unwrap();
    assert!((union - hull.area).abs() < 1e-6, "{union} vs {hull:?}");
    let c = s.camera.project([390.0, 0.0, -126.0]).unwrap();
    assert!((hull.u - c[0]).abs() < 3.0 && (hull.v - c[1]).abs() < 3.0);
}

#[test]
fn effector_inside_the_cube_is_drawn_last_unless_depth_order_is_asked_for() {
    let mut s = thesis();
    let mut out = FixedVec::new();
    // Tool point at the cube centre: behind the cube's front face in depth.
    s.shapes([390.0, 0.0, -126.0], [false; 3], &mut out);
    assert_eq!(out[out.len() - 1].marker, Some(SceneMarker::Effector));
    s.config.effector.on_top = false;
    s.shapes([390.0, 0.0, -126.0], [false; 3], &mut out);
    assert_ne!(out[out.len() - 1].marker, Some(SceneMarker::Effector));
}

#[test]
fn shapes_are_in_painters_order_and_hidden_markers_are_left_out() {
    let s = thesis();
    let mut out = FixedVec::new();
    s.shapes(tool_point(&START_POSE), [false; 3], &mut out);
    assert_eq!(out.len(), 5);
    assert!(out.windows(2).all(|w| w[0].depth >= w[1].depth));
    s.shapes(tool_point(&START_POSE), [false, true, false], &mut out);
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(|sh| sh.marker != Some(SceneMarker::Object)));
}

#[test]
fn markers_behind_the_camera_have_no_blob() {
    let s = thesis();
    assert_eq!(
        s.expected_blob(SceneMarker::Effector, [350.0, 900.0, 0.0]),
        None
    );
    // In front but far outside the image.
    assert_eq!(
        s.expected_blob(SceneMarker::Effector, [5000.0, 0.0, 0.0]),
        None
    );
}

#[test]
fn red_red_variant_and_validation() {
    let rr = SceneConfig::thesis_red_red();
    assert_eq!(rr.fixed_mark.colour, rr.effector.colour);
    let mut bad = SceneConfig::default();
    bad.object.size = 0.0;
    assert_eq!(bad.validate().unwrap_err().field, "object.size");
    let mut bad = SceneConfig::default();
    bad.object.face_shade[1] = 1.5;
    assert_eq!(bad.validate().unwrap_err().field, "object.face_shade");
    let mut bad = SceneConfig::default();
    bad.fixed_mark.centre[2] = f64::INFINITY;
    assert_eq!(bad.validate().unwrap_err().field, "fixed_mark.centre");
}

// ---- The gripper mounting ----

/// The gripper mounting with the given offset and normal (tool frame), gripper not drawn.
fn mounted(offset_mm: [f64; 3], normal: [f64; 3]) -> Scene {
    let mut c = SceneConfig::default();
    c.effector.mounting = Mounting::Gripper;
    c.effector.offset_mm = offset_mm;
    c.effector.normal = normal;
    c.gripper.visible = false;
    Scene::new(Camera::thesis(), c).unwrap()
}

/// The 64-gon's area for a circle of radius `r`.
fn polygon_area(r: f64) -> f64 {
    0.5 * DISC_VERTICES as f64 * r * r * (core::f64::consts::TAU / DISC_VERTICES as f64).sin()
}

/// First-order image area of a small plane patch of area `a` at base point `p` with normal
/// `n`: f²·a·|n·X|/Z³ (X the patch in camera coordinates).
fn patch_area(s: &Scene, p: [f64; 3], n: [f64; 3], a: f64) -> f64 {
    let x = s.camera.to_camera(p);
    let r = &s.camera.rotation;
    let nc = [0, 1, 2].map(|k| r[k][0] * n[0] + r[k][1] * n[1] + r[k][2] * n[2]);
    let dot = nc[0] * x[0] + nc[1] * x[1] + nc[2] * x[2];
    s.camera.fx * s.camera.fy * a * dot.abs() / x[2].powi(3)
}

#[test]
fn a_disc_on_the_gripper_foreshortens_with_the_roll_as_a_tilted_disc_should() {
    let s = mounted([0.0, -41.0, -40.0], [0.0, -1.0, 0.0]);
    let mut areas = Vec::new();
    for roll in [-60.0, -30.0, 0.0, 30.0] {
        let pose = tool_pose(&[0.0, 30.0, 90.0, 0.0, roll]);
        let d = s.effector_disc(&pose).unwrap();
        let want = patch_area(&s, d.centre, d.normal, polygon_area(15.0));
        let got = s.expected_blob_at(SceneMarker::Effector, &pose).unwrap();
        assert!(
            (got.area - want).abs() <= 0.005 * want,
            "roll {roll}: {} vs analytic {want}",
            got.area
        );
        areas.push(got.area);
    }
    // Seen obliquely from the camera, rolling one way turns the disc towards it, the other
    // way away from it.
    assert!(
        areas[1] > 1.1 * areas[2] && areas[3] < 0.9 * areas[2],
        "{areas:?}"
    );
    // The thesis mounting ignores the wrist: a circle of radius f·r/Z whatever the roll.
    let t = thesis();
    let a = t.expected_blob_at(SceneMarker::Effector, &tool_pose(&START_POSE));
    let b = t.expected_blob_at(
        SceneMarker::Effector,
        &tool_pose(&[0.0, 30.0, 90.0, 0.0, 60.0]),
    );
    assert_eq!(a, b);
}

#[test]
fn a_disc_on_the_gripper_seen_from_behind_is_invisible() {
    let s = mounted([0.0, -41.0, -40.0], [0.0, -1.0, 0.0]);
    let behind = tool_pose(&[0.0, 30.0, 90.0, 0.0, 180.0]);
    assert_eq!(s.effector_disc(&behind), None);
    assert_eq!(s.expected_blob_at(SceneMarker::Effector, &behind), None);
    let mut out = FixedVec::new();
    s.shapes_at(&behind, [false; 3], &mut out);
    assert!(out
        .iter()
        .all(|sh| sh.marker != Some(SceneMarker::Effector)));
}

#[test]
fn the_cube_in_front_of_the_disc_hides_it_and_behind_it_does_not() {
    let pose = tool_pose(&START_POSE);
    let mut s = mounted([0.0, -41.0, -40.0], [0.0, -1.0, 0.0]);
    let full = s.expected_blob_at(SceneMarker::Effector, &pose).unwrap();
    let c = s.effector_disc(&pose).unwrap().centre;
    let eye = s.camera.position;
    let on_ray = |t: f64| [0, 1, 2].map(|k| eye[k] + t * (c[k] - eye[k]));
    // On the line of sight, 3/4 of the way to the disc: the whole disc hidden.
    s.config.object.centre = on_ray(0.75);
    assert_eq!(s.expected_blob_at(SceneMarker::Effector, &pose), None);
    // Moved 30 mm to the right (+X_B): its left side crosses the disc's image.
    let mut right = on_ray(0.75);
    right[0] += 30.0;
    s.config.object.centre = right;
    let part = s.expected_blob_at(SceneMarker::Effector, &pose).unwrap();
    assert!(
        part.area > 0.1 * full.area && part.area < 0.9 * full.area,
        "{part:?} of {full:?}"
    );
    assert!(part.u < full.u, "the visible part is on the left: {part:?}");
    // Behind the disc on the same line: nothing hidden.
    s.config.object.centre = on_ray(1.3);
    assert_eq!(s.expected_blob_at(SceneMarker::Effector, &pose), Some(full));
}

#[test]
fn the_image_border_cuts_the_disc_on_the_gripper() {
    let s = mounted([0.0, -41.0, -40.0], [0.0, -1.0, 0.0]);
    let pose = tool_pose(&START_POSE);
    let d = s.effector_disc(&pose).unwrap();
    let q = s.camera.project(d.centre).unwrap();
    // Shift the whole tool so that the disc's centre lands on the left border's line.
    let dx = (-0.5 - q[0]) * q[2] / s.camera.fx;
    let mut moved = pose;
    moved.position[0] += dx;
    let whole = s.expected_blob_at(SceneMarker::Effector, &pose).unwrap();
    let cut = s.expected_blob_at(SceneMarker::Effector, &moved).unwrap();
    assert!(
        (cut.area - whole.area / 2.0).abs() < 0.01 * whole.area,
        "{cut:?} vs {whole:?}"
    );
    assert!(cut.u > -0.5 && cut.u < 10.0, "{cut:?}");
}

#[test]
fn the_gripper_mounting_validates_its_keys() {
    let key = |doc: &str| match crate::sim::config::RigConfig::from_toml_str(doc) {
        Err(crate::sim::config::ConfigError::Invalid { key, .. }) => key,
        other => panic!("{doc:?}: expected an invalid key, got {other:?}"),
    };
    assert_eq!(
        key("[scene.effector]\nnormal = [0.0, 0.0, 0.0]"),
        "scene.effector.normal"
    );
    assert_eq!(
        key("[scene.effector]\noffset_mm = [0.0, 2000.0, 0.0]"),
        "scene.effector.offset_mm"
    );
    assert_eq!(
        key("[scene.gripper]\nfinger_thickness_mm = 50.0"),
        "scene.gripper.finger_thickness_mm"
    );
    assert_eq!(
        key("[scene.gripper]\nfinger_length_mm = 110.0"),
        "scene.gripper.finger_length_mm"
    );
    assert_eq!(
        key("[scene.gripper]\nhalf_width_mm = -1.0"),
        "scene.gripper.half_width_mm"
    );
    assert_eq!(key("[scene]\ntable_z_mm = 1e9"), "scene.table_z_mm");
    match crate::sim::config::RigConfig::from_toml_str("[scene.effector]\nmounting = \"tape\"") {
        Err(e @ crate::sim::config::ConfigError::Parse { .. }) => {
            assert!(e.to_string().contains("mounting"), "{e}")
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let cfg = crate::sim::config::RigConfig::from_toml_str(
        "[scene]\ncontacts = true\ntable_z_mm = -100.0\n[scene.effector]\nmounting = \"gripper\"\n",
    )
    .unwrap();
    assert!(cfg.scene.contacts);
    assert_eq!(cfg.scene.effector.mounting, Mounting::Gripper);
    let text = cfg.to_toml_string().unwrap();
    assert_eq!(
        crate::sim::config::RigConfig::from_toml_str(&text).unwrap(),
        cfg
    );
}
