//! The renderer's tests (moved out of `render.rs`, which passed 700 lines).
use super::*;
use crate::sim::camera::Camera;
use crate::sim::kinematics::{tool_point, ToolPose, START_POSE};
use crate::sim::scene::{SceneConfig, SCENE_MARKERS};
use std::vec;

fn renderer(settings: RenderSettings, scene: SceneConfig) -> Renderer {
    Renderer::new(Scene::new(Camera::thesis(), scene).unwrap(), settings, 7).unwrap()
}

/// Reference colours of the scene (every cube shade), labelled by marker (None = grey).
fn references(r: &Renderer) -> Vec<([f32; 3], Option<SceneMarker>)> {
    let c = &r.scene().config;
    let mut refs = vec![(yuv_f(c.background), None)];
    for s in c.object.face_shade {
        let col = c.object.colour.map(|x| (f64::from(x) * s).round() as u8);
        refs.push((yuv_f(col), Some(SceneMarker::Object)));
    }
    refs.push((yuv_f(c.effector.colour), Some(SceneMarker::Effector)));
    refs.push((yuv_f(c.fixed_mark.colour), Some(SceneMarker::Fixed)));
    if r.scene().gripper_drawn() {
        refs.push((yuv_f(c.gripper.colour), None));
    }
    refs
}

/// The test's own segmentation: each pixel (its Y, its pair's U and V) goes to the nearest
/// reference colour; returns (area, mean u, mean v) per marker.
fn measure(r: &Renderer, frame: &[u8]) -> [(f64, f64, f64); 3] {
    let refs = references(r);
    let w = usize::from(r.scene().camera.width);
    let mut acc = [(0.0, 0.0, 0.0); 3];
    for (j, row) in frame.chunks_exact(w * 2).enumerate() {
        for (k, quad) in row.chunks_exact(4).enumerate() {
            for (half, y) in [quad[0], quad[2]].into_iter().enumerate() {
                let p = [f32::from(y), f32::from(quad[1]), f32::from(quad[3])];
                let d = |q: &[f32; 3]| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f32>();
                let best = refs
                    .iter()
                    .min_by(|a, b| d(&a.0).total_cmp(&d(&b.0)))
                    .and_then(|x| x.1);
                if let Some(m) = best {
                    let a = &mut acc[m as usize];
                    a.0 += 1.0;
                    a.1 += (2 * k + half) as f64;
                    a.2 += j as f64;
                }
            }
        }
    }
    acc.map(|(n, su, sv)| (n, su / n, sv / n))
}

fn assert_blobs_match(r: &mut Renderer, joints: &Joints) {
    let mut frame = vec![0u8; r.frame_len()];
    r.render(joints, 3, &Conditions::default(), &mut frame)
        .unwrap();
    let got = measure(r, &frame);
    for m in SCENE_MARKERS {
        let want = r.expected_blob(m, joints).unwrap();
        let (area, u, v) = got[m as usize];
        assert!(
            (area - want.area).abs() <= 0.03 * want.area,
            "{m:?}: area {area} vs expected {}",
            want.area
        );
        assert!(
            (u - want.u).abs() <= 0.5,
            "{m:?}: u {u} vs expected {}",
            want.u
        );
        assert!(
            (v - want.v).abs() <= 0.5,
            "{m:?}: v {v} vs expected {}",
            want.v
        );
    }
}

#[test]
fn rendered_blobs_match_the_projection_at_the_start_pose() {
    let mut r = renderer(RenderSettings::default(), SceneConfig::default());
    assert_blobs_match(&mut r, &START_POSE);
}

#[test]
fn rendered_blobs_match_the_projection_elsewhere_and_with_the_far_cube() {
    let mut scene = SceneConfig::default();
    scene.object.centre = [500.0, 0.0, -126.0];
    let mut r = renderer(RenderSettings::default(), scene);
    assert_blobs_match(&mut r, &[-8.0, 45.0, 90.0, 35.0, 0.0]);
    assert_blobs_match(&mut r, &[10.0, 35.0, 95.0, 30.0, 0.0]);
}

#[test]
fn blobs_match_with_a_gradient_and_without_noise() {
    let settings = RenderSettings {
        noise: 0,
        brightness: 1.0,
        gradient: [0.2, 0.1],
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    assert_blobs_match(&mut r, &START_POSE);
}

#[test]
fn same_seed_and_frame_give_the_same_bytes_other_frames_differ() {
    let mut a = renderer(RenderSettings::default(), SceneConfig::default());
    let mut b = renderer(RenderSettings::default(), SceneConfig::default());
    let (mut fa, mut fb) = (vec![0u8; a.frame_len()], vec![0u8; b.frame_len()]);
    a.render(&START_POSE, 5, &Conditions::default(), &mut fa)
        .unwrap();
    b.render(&START_POSE, 5, &Conditions::default(), &mut fb)
        .unwrap();
    assert!(fa == fb);
    b.render(&START_POSE, 6, &Conditions::default(), &mut fb)
        .unwrap();
    assert!(fa != fb);
    let differing = fa.iter().zip(&fb).filter(|(x, y)| x != y).count();
    assert!(
        differing > fa.len() / 2,
        "noise changes most bytes: {differing}"
    );
}

#[test]
fn noise_stays_within_its_amplitude() {
    let settings = RenderSettings {
        noise: 5,
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    let mut frame = vec![0u8; r.frame_len()];
    let hidden = Conditions {
        lighting: 1.0,
        hidden: [true; 3],
        ..Conditions::default()
    };
    r.render(&START_POSE, 1, &hidden, &mut frame).unwrap();
    let grey = rgb_to_yuv(GREY_FOR_TEST);
    let mut seen = [false; 11];
    for px in frame.chunks_exact(2) {
        let d = i16::from(px[0]) - i16::from(grey[0]);
        assert!(d.abs() <= 5, "Y {} vs {}", px[0], grey[0]);
        seen[(d + 5) as usize] = true;
    }
    assert!(
        seen.iter().all(|&s| s),
        "every noise level occurs: {seen:?}"
    );
}

const GREY_FOR_TEST: [u8; 3] = crate::sim::scene::GREY;

#[test]
fn brightness_gradient_and_lighting_change_luma() {
    let settings = RenderSettings {
        noise: 0,
        gradient: [0.5, 0.0],
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    let mut frame = vec![0u8; r.frame_len()];
    r.render(&START_POSE, 0, &Conditions::default(), &mut frame)
        .unwrap();
    let (left, right) = (frame[0], frame[2 * 639]);
    assert!(right > left + 40, "gradient: {left} → {right}");
    let dark = Conditions {
        lighting: 0.5,
        hidden: [false; 3],
        ..Conditions::default()
    };
    let before = frame[2 * 320];
    r.render(&START_POSE, 0, &dark, &mut frame).unwrap();
    let after = frame[2 * 320];
    assert!(
        f32::from(after) < 16.0 + 0.55 * (f32::from(before) - 16.0),
        "{before} → {after}"
    );
}

#[test]
fn occluded_markers_are_not_drawn() {
    let mut settings = RenderSettings {
        noise: 0,
        ..RenderSettings::default()
    };
    settings.occlude.object = true;
    let mut r = renderer(settings, SceneConfig::default());
    let mut frame = vec![0u8; r.frame_len()];
    let cond = Conditions {
        lighting: 1.0,
        hidden: [false, false, true],
        ..Conditions::default()
    };
    r.render(&START_POSE, 0, &cond, &mut frame).unwrap();
    let got = measure(&r, &frame);
    assert_eq!(got[SceneMarker::Object as usize].0, 0.0);
    assert_eq!(got[SceneMarker::Fixed as usize].0, 0.0);
    assert!(got[SceneMarker::Effector as usize].0 > 100.0);
}

#[test]
fn nearer_marker_is_painted_over_the_farther_one() {
    let settings = RenderSettings {
        noise: 0,
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    let mut frame = vec![0u8; r.frame_len()];
    // Effector disc just in front of the cube's front face, on the line of sight.
    r.render_at([390.0, 40.0, -126.0], 0, &Conditions::default(), &mut frame)
        .unwrap();
    let q = r.scene().camera.project([390.0, 40.0, -126.0]).unwrap();
    let (i, j) = (q[0].round() as usize, q[1].round() as usize);
    let row = &frame[j * 1280..(j + 1) * 1280];
    let red = rgb_to_yuv(crate::sim::scene::RED);
    assert!((i16::from(row[2 * i]) - i16::from(red[0])).abs() <= 1);
}

#[test]
fn wrong_buffer_size_is_an_error() {
    let mut r = renderer(RenderSettings::default(), SceneConfig::default());
    let mut small = vec![0u8; 100];
    assert_eq!(
        r.render(&START_POSE, 0, &Conditions::default(), &mut small),
        Err(RenderError::BufferSize {
            expected: 640 * 480 * 2,
            got: 100
        })
    );
}

#[test]
fn settings_validation_names_the_field() {
    let s = RenderSettings {
        noise: 200,
        ..RenderSettings::default()
    };
    assert_eq!(s.validate().unwrap_err().field, "noise");
    let s = RenderSettings {
        brightness: f64::NAN,
        ..RenderSettings::default()
    };
    assert_eq!(s.validate().unwrap_err().field, "brightness");
    let s = RenderSettings {
        gradient: [0.0, 3.0],
        ..RenderSettings::default()
    };
    assert_eq!(s.validate().unwrap_err().field, "gradient");
}

#[test]
fn exposure_drift_scales_luma_and_white_balance_casts_the_grey() {
    let settings = RenderSettings {
        noise: 0,
        exposure_drift: 0.3,
        exposure_period_s: 20.0,
        white_balance_drift_k: [3000.0, 6500.0],
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    let mut frame = vec![0u8; r.frame_len()];
    let grey = rgb_to_yuv(GREY_FOR_TEST);
    let mut seen_y = Vec::new();
    for t_s in [0u64, 5, 10, 15] {
        let t_us = t_s * 1_000_000;
        let c = r.webcam_conditions(Conditions::default(), t_us);
        let want = webcam::exposure_factor(0.3, 20.0, 7, t_us);
        assert!((c.lighting - want).abs() < 1e-12);
        r.render(&START_POSE, 0, &c, &mut frame).unwrap();
        // Background luma scales with the factor (the cast keeps luma).
        let y = f64::from(frame[0]) - 16.0;
        let expected = want * (f64::from(grey[0]) - 16.0);
        assert!(
            (y - expected).abs() <= 1.5,
            "t = {t_s} s: Y − 16 = {y}, want {expected}"
        );
        seen_y.push(frame[0]);
        // The cast moves the grey's chroma off neutral (U, V ≠ 128) unless at 4105 K.
        let k = webcam::colour_temperature([3000.0, 6500.0], 60.0, 7, t_us);
        if (k - 4105.0).abs() > 300.0 {
            assert!(
                frame[1] != grey[1] || frame[3] != grey[2],
                "t = {t_s} s, {k} K"
            );
        }
    }
    seen_y.dedup();
    assert!(seen_y.len() > 2, "the exposure drifts: {seen_y:?}");
}

#[test]
fn motion_blur_smears_a_moving_effector_and_leaves_a_still_one_sharp() {
    let settings = RenderSettings {
        noise: 0,
        motion_blur_ms: 30.0,
        ..RenderSettings::default()
    };
    let mut r = renderer(settings, SceneConfig::default());
    let still = tool_point(&START_POSE);
    let mut sharp = vec![0u8; r.frame_len()];
    r.render_exposure(
        &[pose_at(still); 5],
        false,
        0,
        &Conditions::default(),
        &mut sharp,
    )
    .unwrap();
    let mut plain = vec![0u8; r.frame_len()];
    let mut p0 = renderer(
        RenderSettings {
            noise: 0,
            ..RenderSettings::default()
        },
        SceneConfig::default(),
    );
    p0.render_at(still, 0, &Conditions::default(), &mut plain)
        .unwrap();
    assert!(sharp == plain, "a still arm is not blurred");
    // The tool point moving 20 mm along X_B during the exposure.
    let path: Vec<[f64; 3]> = (0..5)
        .map(|k| [still[0] + 5.0 * k as f64, still[1], still[2]])
        .collect();
    let mut blurred = vec![0u8; r.frame_len()];
    let poses: Vec<_> = path.iter().map(|p| pose_at(*p)).collect();
    r.render_exposure(&poses, false, 0, &Conditions::default(), &mut blurred)
        .unwrap();
    let mut at_end = vec![0u8; r.frame_len()];
    p0.render_at(path[4], 0, &Conditions::default(), &mut at_end)
        .unwrap();
    let differing = blurred.iter().zip(&at_end).filter(|(a, b)| a != b).count();
    assert!(
        differing > 200,
        "the blurred frame is not the last pose's: {differing}"
    );
    // Intermediate luma values appear: neither grey nor red.
    let (g, red) = (
        rgb_to_yuv(GREY_FOR_TEST)[0],
        rgb_to_yuv(crate::sim::scene::RED)[0],
    );
    let (lo, hi) = (g.min(red) + 5, g.max(red) - 5);
    assert!(blurred.chunks_exact(2).any(|p| p[0] > lo && p[0] < hi));
}

#[test]
fn barrel_distortion_pulls_the_markers_towards_the_principal_point() {
    let plain = renderer(
        RenderSettings {
            noise: 0,
            ..RenderSettings::default()
        },
        SceneConfig::default(),
    );
    let mut bent = renderer(
        RenderSettings {
            noise: 0,
            distortion: [-0.25, 0.0],
            ..RenderSettings::default()
        },
        SceneConfig::default(),
    );
    let mut frame = vec![0u8; bent.frame_len()];
    bent.render(&START_POSE, 0, &Conditions::default(), &mut frame)
        .unwrap();
    let got = measure(&plain, &frame);
    let (cx, cy) = (320.0, 240.0);
    for m in SCENE_MARKERS {
        let want = plain.expected_blob(m, &START_POSE).unwrap();
        let (area, u, v) = got[m as usize];
        assert!(area > 0.5 * want.area, "{m:?} still visible: {area}");
        let (r_ideal, r_bent) = ((want.u - cx).hypot(want.v - cy), (u - cx).hypot(v - cy));
        // r_d = r_u (1 − 0.25 r_u²) in normalised units (f = 400 px).
        let x = r_ideal / 400.0;
        let expected = 400.0 * x * (1.0 - 0.25 * x * x);
        assert!(
            (r_bent - expected).abs() < 2.0,
            "{m:?}: radius {r_bent:.1} px, model {expected:.1} px (ideal {r_ideal:.1})"
        );
    }
}

#[test]
fn gain_scales_the_noise_and_the_webcam_settings_are_validated() {
    assert_eq!(webcam::noise_amplitude(3, 1.0), 3);
    assert_eq!(webcam::noise_amplitude(3, 4.0), 12);
    assert_eq!(webcam::noise_amplitude(30, 16.0), 64);
    let bad = |s: RenderSettings| s.validate().unwrap_err().field;
    let d = RenderSettings::default();
    assert_eq!(bad(RenderSettings { gain: -1.0, ..d }), "gain");
    assert_eq!(
        bad(RenderSettings {
            exposure_drift: 0.95,
            ..d
        }),
        "exposure_drift"
    );
    assert_eq!(
        bad(RenderSettings {
            distortion: [0.0, 1.5],
            ..d
        }),
        "distortion"
    );
    assert_eq!(
        bad(RenderSettings {
            motion_blur_ms: f64::NAN,
            ..d
        }),
        "motion_blur_ms"
    );
    assert_eq!(
        bad(RenderSettings {
            white_balance_drift_k: [3000.0, 0.0],
            ..d
        }),
        "white_balance_drift_k"
    );
    assert_eq!(
        bad(RenderSettings {
            white_balance_period_s: 0.0,
            ..d
        }),
        "white_balance_period_s"
    );
}

/// The gripper mounting (the gripper drawn), noise off, the cube at `cube`.
fn on_the_gripper(cube: [f64; 3]) -> Renderer {
    let mut scene = SceneConfig::default();
    scene.effector.mounting = crate::sim::scene::Mounting::Gripper;
    scene.object.centre = cube;
    renderer(
        RenderSettings {
            noise: 0,
            ..RenderSettings::default()
        },
        scene,
    )
}

/// (area, mean u, mean v) of the pixels whose luma is exactly `colour`'s (noise off, no
/// gradient: a shape's pixels all have its luma; the chroma of a pixel pair an edge splits is
/// mixed, so the luma alone tells the shapes apart pixel by pixel).
fn luma_blob(r: &Renderer, frame: &[u8], colour: [u8; 3]) -> (f64, f64, f64) {
    let y = rgb_to_yuv(colour)[0];
    let w = usize::from(r.scene().camera.width);
    let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (p, px) in frame.chunks_exact(2).enumerate() {
        if px[0] == y {
            n += 1.0;
            su += (p % w) as f64;
            sv += (p / w) as f64;
        }
    }
    (n, su / n, sv / n)
}

/// The effector's rendered pixels against its expected blob (occlusion and border counted).
fn assert_effector_matches(r: &mut Renderer, pose: &ToolPose, what: &str) -> f64 {
    let mut frame = vec![0u8; r.frame_len()];
    r.render_exposure(&[*pose], false, 0, &Conditions::default(), &mut frame)
        .unwrap();
    let (area, u, v) = luma_blob(r, &frame, r.scene().config.effector.colour);
    match r.scene().expected_blob_at(SceneMarker::Effector, pose) {
        None => assert_eq!(area, 0.0, "{what}: drawn but expected hidden"),
        Some(want) => {
            assert!(
                (area - want.area).abs() <= 0.05 * want.area + 6.0,
                "{what}: area {area} vs expected {}",
                want.area
            );
            assert!(
                (u - want.u).hypot(v - want.v) <= 0.75,
                "{what}: ({u}, {v}) vs expected ({}, {})",
                want.u,
                want.v
            );
        }
    }
    area
}

#[test]
fn the_disc_on_the_gripper_is_drawn_as_its_expected_blob_says() {
    use crate::sim::kinematics::tool_pose;
    let mut r = on_the_gripper([390.0, 0.0, -126.0]);
    let start = tool_pose(&START_POSE);
    let whole = assert_effector_matches(&mut r, &start, "start pose");
    assert!(whole > 150.0, "{whole}");
    // Tilted by the roll: an ellipse.
    let rolled = tool_pose(&[0.0, 30.0, 90.0, 0.0, 30.0]);
    let thin = assert_effector_matches(&mut r, &rolled, "roll 30°");
    assert!(thin < 0.7 * whole, "{thin} vs {whole}");
    // Seen from behind: nothing red.
    let behind = tool_pose(&[0.0, 30.0, 90.0, 0.0, 180.0]);
    assert_eq!(assert_effector_matches(&mut r, &behind, "from behind"), 0.0);
    // Cut by the left border.
    let mut left = start;
    let c = r.scene().effector_disc(&start).unwrap().centre;
    let q = r.scene().camera.project(c).unwrap();
    left.position[0] -= (q[0] + 0.5) * q[2] / 400.0;
    let cut = assert_effector_matches(&mut r, &left, "left border");
    assert!((cut - whole / 2.0).abs() < 0.1 * whole, "{cut} vs {whole}");
}

#[test]
fn the_cube_in_front_hides_part_or_all_of_the_disc_on_the_gripper() {
    use crate::sim::kinematics::tool_pose;
    let start = tool_pose(&START_POSE);
    let probe = on_the_gripper([390.0, 0.0, -126.0]);
    let c = probe.scene().effector_disc(&start).unwrap().centre;
    let eye = probe.scene().camera.position;
    let on_ray = |t: f64| [0, 1, 2].map(|k| eye[k] + t * (c[k] - eye[k]));
    let mut all = on_the_gripper(on_ray(0.75));
    assert_eq!(
        assert_effector_matches(&mut all, &start, "cube in front"),
        0.0
    );
    let mut right = on_ray(0.75);
    right[0] += 30.0;
    let mut part = on_the_gripper(right);
    let seen = assert_effector_matches(&mut part, &start, "cube half in front");
    let whole = assert_effector_matches(&mut on_the_gripper(on_ray(1.3)), &start, "cube behind");
    assert!(seen > 0.0 && seen < 0.9 * whole, "{seen} of {whole}");
}

#[test]
fn the_gripper_hides_the_cube_it_is_in_front_of() {
    use crate::sim::kinematics::tool_pose;
    // The cube just beyond the fingertips on the camera's line through the tool point, the
    // gripper between: the depth test draws the gripper over it.
    let start = tool_pose(&START_POSE);
    let probe = on_the_gripper([390.0, 0.0, -126.0]);
    let eye = probe.scene().camera.position;
    let p = start.position;
    let cube = [0, 1, 2].map(|k| eye[k] + 1.15 * (p[k] - eye[k]));
    let mut r = on_the_gripper(cube);
    let mut frame = vec![0u8; r.frame_len()];
    r.render_exposure(&[start], false, 0, &Conditions::default(), &mut frame)
        .unwrap();
    let (area, _, _) = measure(&r, &frame)[SceneMarker::Object as usize];
    let want = r.scene().expected_blob_at(SceneMarker::Object, &start);
    let open = r
        .scene()
        .expected_blob(SceneMarker::Object, [0.0, 0.0, -1000.0]);
    let (Some(want), Some(open)) = (want, open) else {
        panic!("{want:?} {open:?}")
    };
    assert!(want.area < 0.8 * open.area, "{want:?} vs unhidden {open:?}");
    assert!(
        (area - want.area).abs() <= 0.05 * want.area + 10.0,
        "{area} vs {want:?}"
    );
}
