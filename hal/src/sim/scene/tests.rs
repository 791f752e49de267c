//! The scene's tests: projections, painter's order, expected blobs, validation (thesis
//! mounting), and the gripper mounting's disc, occlusion and border clipping.
use super::*;
use crate::sim::kinematics::{tool_point, START_POSE};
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
