//! Tests of the whole perception pipeline on hand-made frames (known shapes on grey) and on
//! frames rendered by the simulated rig.

extern crate std;

use std::format;
use std::vec;
use std::vec::Vec;

use super::test_frames::{
    self, add_noise, Canvas, Truth, BLUE_PAINT, GREEN_PAINT, GREY, RED_PAINT,
};
use super::*;

const W: usize = 640;
const H: usize = 480;

fn assert_close(blob: Option<Blob>, truth: Truth, what: &str) {
    let b = blob.unwrap_or_else(|| panic!("{what}: not found"));
    let da = (f64::from(b.area) - f64::from(truth.area)).abs() / f64::from(truth.area);
    let (dx, dy) = (f64::from(b.cx) - truth.cx, f64::from(b.cy) - truth.cy);
    assert!(
        da <= 0.03 && dx.abs() <= 0.3 && dy.abs() <= 0.3,
        "{what}: got area {} at ({}, {}), truth area {} at ({:.3}, {:.3})",
        b.area,
        b.cx,
        b.cy,
        truth.area,
        truth.cx,
        truth.cy
    );
}

/// The three markers as discs and a rectangle at sub-pixel positions, with and without noise.
#[test]
fn markers_on_grey_have_true_area_and_centroid() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    for noise in [0u8, 3, 6] {
        let mut c = Canvas::new(W, H, GREY);
        let red = c.disc(200.3, 150.7, 8.6, RED_PAINT);
        let green = c.rect(331, 157, 354, 181, GREEN_PAINT);
        let blue = c.disc(450.6, 300.2, 21.0, BLUE_PAINT);
        let mut data = c.yuyv();
        add_noise(&mut data, noise, 11);
        let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
        assert_close(
            f.get(Marker::Effector).copied(),
            red,
            &format!("red, noise {noise}"),
        );
        assert_close(
            f.get(Marker::Object).copied(),
            green,
            &format!("green, noise {noise}"),
        );
        assert_close(
            f.get(Marker::Fixed).copied(),
            blue,
            &format!("blue, noise {noise}"),
        );
        assert_eq!(f.overflow, OverflowCounts::default());
        assert_eq!((f.seq, f.t_us), (7, 1234));
        if noise == 0 {
            // Hard edges on a clean frame: the pixel count is exact.
            assert_eq!(f.markers[0].map(|b| b.area), Some(red.area));
            assert_eq!(f.markers[1].map(|b| b.area), Some(green.area));
            let g = f.markers[1].unwrap();
            assert_eq!((g.x_min, g.y_min, g.x_max, g.y_max), (331, 157, 353, 180));
        }
    }
}

/// A small disc swept over sub-pixel offsets (edges fall inside and between YUYV pairs):
/// against the analytic disc, not just the painted pixels.
#[test]
fn small_disc_at_every_subpixel_offset_matches_the_analytic_disc() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    let r = 8.6;
    let mut worst = (0.0f64, 0.0f64);
    for i in 0..8u32 {
        for j in 0..4u32 {
            let (cx, cy) = (300.0 + f64::from(i) * 0.25, 200.0 + f64::from(j) * 0.33);
            let mut c = Canvas::new(W, H, GREY);
            c.disc(cx, cy, r, RED_PAINT);
            let mut data = c.yuyv();
            add_noise(&mut data, 3, u64::from(i * 4 + j));
            let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
            let b = f.markers[0].expect("disc seen");
            let analytic = core::f64::consts::PI * r * r;
            let da = (f64::from(b.area) - analytic).abs() / analytic;
            let dc = (f64::from(b.cx) - cx).hypot(f64::from(b.cy) - cy);
            worst = (worst.0.max(da), worst.1.max(dc));
        }
    }
    assert!(
        worst.0 <= 0.03 && worst.1 <= 0.3,
        "worst area error {:.4}, centroid {:.3} px",
        worst.0,
        worst.1
    );
}

#[test]
fn the_largest_blob_above_min_area_is_chosen_among_distractors() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    let mut c = Canvas::new(W, H, GREY);
    // Red: a speck (below min area), two smaller discs, the true marker, a thin red line.
    c.rect(20, 20, 24, 24, RED_PAINT);
    c.disc(100.0, 400.0, 5.0, RED_PAINT);
    let effector = c.disc(520.2, 410.4, 9.0, RED_PAINT);
    c.disc(600.0, 40.0, 7.5, RED_PAINT);
    c.rect(10, 300, 200, 301, RED_PAINT);
    // Green: the cube and a smaller green patch; blue: mark and a blue speck.
    let object = c.rect(300, 150, 330, 178, GREEN_PAINT);
    c.rect(50, 60, 70, 75, GREEN_PAINT);
    let fixed = c.disc(174.0, 134.0, 20.0, BLUE_PAINT);
    c.rect(400, 20, 403, 23, BLUE_PAINT);
    let data = c.yuyv();
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    assert_close(f.markers[0], effector, "effector");
    assert_close(f.markers[1], object, "object");
    assert_close(f.markers[2], fixed, "fixed");
    // All candidates above min area are listed, with their class.
    let listed: Vec<(u8, u32)> = p.blobs().iter().map(|b| (b.class, b.blob.area)).collect();
    assert_eq!(listed.iter().filter(|b| b.0 == 1).count(), 4, "{listed:?}");
    assert_eq!(listed.iter().filter(|b| b.0 == 2).count(), 2);
    assert_eq!(listed.iter().filter(|b| b.0 == 3).count(), 1);
    assert!(p.stats().components >= 9);
}

#[test]
fn red_red_markers_are_told_apart_by_roi() {
    let s = PerceptionSettings::thesis_red_red();
    let mut p = test_frames::perception(&s);
    assert_eq!(p.class_of_marker(), [1, 2, 1]);
    let mut c = Canvas::new(W, H, GREY);
    // The fixed mark is the larger red blob, inside its ROI, with a smaller red blob next to it.
    let fixed = c.paint(RED_PAINT, |x, y| {
        ((x - 174.5) / 21.8).powi(2) + ((y - 133.8) / 6.0).powi(2) <= 1.0
    });
    c.disc(130.0, 165.0, 4.0, RED_PAINT);
    let effector = c.disc(495.4, 434.4, 8.6, RED_PAINT);
    c.disc(600.0, 100.0, 5.0, RED_PAINT);
    let object = c.rect(330, 157, 354, 180, GREEN_PAINT);
    let data = c.yuyv();
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    assert_close(f.markers[0], effector, "effector outside the fixed ROI");
    assert_close(f.markers[1], object, "object");
    assert_close(f.markers[2], fixed, "fixed mark in its ROI");

    // No red blob outside the ROI: the effector is lost, not confused with the fixed mark.
    let mut c = Canvas::new(W, H, GREY);
    c.paint(RED_PAINT, |x, y| {
        ((x - 174.5) / 21.8).powi(2) + ((y - 133.8) / 6.0).powi(2) <= 1.0
    });
    let data = c.yuyv();
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    assert_eq!(f.markers[0], None);
    assert!(f.markers[2].is_some());
    assert!(!f.all_seen());
}

#[test]
fn thousands_of_tiny_blobs_overflow_the_list_but_not_the_choice() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    let mut c = Canvas::new(W, H, GREY);
    // 6×6 red squares every 10 px (area 36 ≥ min area 20), and a big red disc among them.
    let mut squares = 0u32;
    for gy in 0..48 {
        for gx in 0..64 {
            let (x, y) = (gx * 10, gy * 10);
            if (250..=370).contains(&x) && (170..=290).contains(&y) {
                continue;
            }
            c.rect(x, y, x + 6, y + 6, RED_PAINT);
            squares += 1;
        }
    }
    let disc = c.disc(310.0, 230.0, 40.0, RED_PAINT);
    let data = c.yuyv();
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    assert_close(f.markers[0], disc, "big disc among tiny blobs");
    assert_eq!(f.markers[1], None);
    assert_eq!(p.blobs().len(), MAX_BLOBS);
    assert_eq!(f.overflow.blobs, squares + 1 - MAX_BLOBS as u32);
    assert_eq!(f.overflow.runs, 0);
    assert_eq!(p.stats().components, squares + 1);
}

#[test]
fn checkerboards_are_one_blob_with_8_connectivity_and_overflow_with_4() {
    let mut c = Canvas::new(W, H, GREY);
    c.paint(RED_PAINT, |x, y| {
        ((x as usize / 2) + (y as usize / 2)) % 2 == 0
    });
    let data = c.yuyv();

    let mut s = PerceptionSettings::default();
    s.markers[0].min_area = 1;
    let mut p = test_frames::perception(&s);
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    let b = f.markers[0].expect("one diagonal-connected blob");
    assert_eq!(b.area, (W * H / 2) as u32);
    assert_eq!(p.stats().components, 1);
    assert_eq!(f.overflow, OverflowCounts::default());

    s.connectivity = Connectivity::Four;
    let mut p = test_frames::perception(&s);
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    let cells = (W / 2 * H / 2 / 2) as u32;
    assert_eq!(p.stats().components, cells);
    assert_eq!(f.overflow.blobs, cells - MAX_BLOBS as u32);
    assert_eq!(f.markers[0].map(|b| b.area), Some(4));
}

#[test]
fn runs_that_do_not_fit_a_row_are_dropped_and_counted() {
    // Two classes of the same hue told apart by value; every pair is (bright, dark), so every
    // pixel starts a run: 640 runs per row, half of them fit.
    let mut s = PerceptionSettings::default();
    s.markers[0].hsv = HsvRange { v_min: 0.6, ..RED };
    s.markers[2].hsv = HsvRange { v_max: 0.5, ..RED };
    s.markers[2].roi = Some(Roi {
        x0: 0,
        y0: 0,
        x1: 640,
        y1: 480,
    });
    s.markers[0].roi = Some(Roi {
        x0: 0,
        y0: 0,
        x1: 1,
        y1: 1,
    });
    let mut p = test_frames::perception(&s);
    // The red of the rig with its luma raised (V 0.87) and lowered (V 0.47), same chroma.
    let [y, u, v] = test_frames::yuv(RED_PAINT).map(|c| c.round() as u8);
    let (bright, dark) = (y + 20, y - 70);
    let table = p.class_table();
    let (cb, cd) = (table.class(bright, u, v), table.class(dark, u, v));
    assert!(
        cb != cd && cb != BACKGROUND && cd != BACKGROUND,
        "{cb} {cd}"
    );
    let pair = [bright, u, dark, v];
    let data: Vec<u8> = pair.iter().copied().cycle().take(W * H * 2).collect();
    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
    assert_eq!(f.overflow.runs, ((W - MAX_RUNS_PER_ROW) * H) as u32);
    assert_eq!(p.stats().runs, (MAX_RUNS_PER_ROW * H) as u32);
}

#[test]
fn wrong_frames_are_refused_with_what_is_wrong() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    let data = vec![128u8; W * H * 2];
    let good = test_frames::frame(&data, W, H);
    assert!(p.process(&good).is_ok());

    let truncated = Frame {
        data: &data[..W * H * 2 - 1280],
        ..good
    };
    let e = p.process(&truncated).unwrap_err();
    assert_eq!(
        e,
        FrameError::Length {
            expected: W * H * 2,
            got: W * H * 2 - 1280
        }
    );
    assert!(format!("{e}").contains("truncated"), "{e}");

    let long = vec![128u8; W * H * 2 + 2];
    let e = p
        .process(&Frame {
            data: &long,
            ..good
        })
        .unwrap_err();
    assert_eq!(
        e,
        FrameError::Length {
            expected: W * H * 2,
            got: W * H * 2 + 2
        }
    );

    let e = p.process(&Frame { width: 320, ..good }).unwrap_err();
    assert_eq!(
        e,
        FrameError::Width {
            expected: 640,
            got: 320
        }
    );
    assert!(format!("{e}").contains("width 320"));
    let e = p
        .process(&Frame {
            height: 240,
            ..good
        })
        .unwrap_err();
    assert_eq!(
        e,
        FrameError::Height {
            expected: 480,
            got: 240
        }
    );
    let e = p.process(&Frame { data: &[], ..good }).unwrap_err();
    assert_eq!(
        e,
        FrameError::Length {
            expected: W * H * 2,
            got: 0
        }
    );
}

#[test]
fn garbage_frames_never_panic_and_leave_no_state_behind() {
    let mut p = test_frames::perception(&PerceptionSettings::default());
    let mut c = Canvas::new(W, H, GREY);
    let red = c.disc(100.5, 100.5, 10.0, RED_PAINT);
    let clean = c.yuyv();
    let first = p.process(&test_frames::frame(&clean, W, H)).unwrap();
    for seed in 0..4u64 {
        let mut junk = vec![0u8; W * H * 2];
        let mut state = seed.wrapping_add(0x1234_5678_9ABC_DEF1);
        for b in junk.iter_mut() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            *b = state as u8;
        }
        let f = p.process(&test_frames::frame(&junk, W, H)).unwrap();
        assert!(f
            .markers
            .iter()
            .flatten()
            .all(|b| b.area >= DEFAULT_MIN_AREA));
    }
    for fill in [0u8, 255] {
        let flat = vec![fill; W * H * 2];
        assert!(p.process(&test_frames::frame(&flat, W, H)).is_ok());
    }
    let again = p.process(&test_frames::frame(&clean, W, H)).unwrap();
    assert_eq!(first, again);
    assert_close(again.markers[0], red, "after junk");
}

#[test]
fn smaller_frames_and_blobs_touching_the_borders() {
    let s = PerceptionSettings {
        width: 64,
        height: 2,
        ..PerceptionSettings::default()
    };
    let mut p = test_frames::perception(&s);
    let mut c = Canvas::new(64, 2, GREY);
    let red = c.rect(0, 0, 30, 2, RED_PAINT);
    let blue = c.rect(40, 0, 64, 2, BLUE_PAINT);
    let data = c.yuyv();
    let f = p.process(&test_frames::frame(&data, 64, 2)).unwrap();
    assert_close(f.markers[0], red, "red at the left edge");
    assert_close(f.markers[2], blue, "blue at the right edge");
    let b = f.markers[2].unwrap();
    assert_eq!((b.x_min, b.x_max, b.y_min, b.y_max), (40, 63, 0, 1));
}

#[test]
fn the_pipeline_is_about_300_kib_and_the_table_most_of_it() {
    let size = core::mem::size_of::<Perception>();
    std::println!("size_of::<Perception>() = {size} bytes");
    assert!(size < 320 * 1024 && size > 256 * 1024, "{size}");
}

#[test]
fn settings_errors_come_out_of_new() {
    let s = PerceptionSettings {
        height: 0,
        ..PerceptionSettings::default()
    };
    let e = Perception::new(&s).err().expect("refused");
    assert_eq!(e.field, "height");
    let mut slot = std::boxed::Box::new(core::mem::MaybeUninit::uninit());
    assert!(Perception::init_in_place(&mut slot, &s).is_err());
}

/// Frames from the rig's renderer, against the renderer's analytic blobs (area and centroid
/// of the projected outline) and against the same outline sampled at pixel centres, which is
/// what the renderer fills (a pixel is drawn when its centre is inside).
///
/// The hard-edged rasterisation itself moves a blob's centroid away from the analytic one:
/// a straight edge at v = 154.1 is drawn from row 155, so a 27-row cube's centroid can sit
/// 0.3 px off the analytic value with perfect perception. So the 0.3 px / 3 % criterion is
/// asserted against the sampled outline, and the analytic blob is held to 3 % in area and
/// 0.5 px in centroid (the worst seen is printed).
mod rendered {
    use super::*;
    use servo_hal::sim::camera::Camera;
    use servo_hal::sim::kinematics::{tool_point, Joints, START_POSE};
    use servo_hal::sim::render::{Conditions, RenderSettings, Renderer};
    use servo_hal::sim::scene::{Scene, SceneConfig, SceneMarker, SCENE_MARKERS};

    /// Pixel-centre sampling of a convex outline (either orientation).
    fn sampled(outline: &[[f64; 2]]) -> Truth {
        let n = outline.len();
        let (mut area, mut sx, mut sy) = (0u32, 0.0, 0.0);
        for y in 0..H {
            for x in 0..W {
                let (px, py) = (x as f64, y as f64);
                let (mut pos, mut neg) = (false, false);
                for k in 0..n {
                    let [x0, y0] = outline[k];
                    let [x1, y1] = outline[(k + 1) % n];
                    let cross = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0);
                    pos |= cross > 0.0;
                    neg |= cross < 0.0;
                }
                if !(pos && neg) {
                    area += 1;
                    sx += px;
                    sy += py;
                }
            }
        }
        Truth {
            area,
            cx: sx / f64::from(area.max(1)),
            cy: sy / f64::from(area.max(1)),
        }
    }

    fn marker_of(m: SceneMarker) -> Marker {
        match m {
            SceneMarker::Effector => Marker::Effector,
            SceneMarker::Object => Marker::Object,
            SceneMarker::Fixed => Marker::Fixed,
        }
    }

    /// Worst (area error, centroid error) per marker against the analytic blob, for reporting.
    fn check(
        scene: SceneConfig,
        render: RenderSettings,
        settings: &PerceptionSettings,
        poses: &[Joints],
    ) -> [(f64, f64); 3] {
        check_in(scene, render, settings, poses, &Conditions::default())
    }

    /// [`check`] under `conditions` (lighting, white balance).
    fn check_in(
        scene: SceneConfig,
        render: RenderSettings,
        settings: &PerceptionSettings,
        poses: &[Joints],
        conditions: &Conditions,
    ) -> [(f64, f64); 3] {
        let scene = Scene::new(Camera::thesis(), scene).unwrap();
        let mut r = Renderer::new(scene, render, 42).unwrap();
        let mut p = test_frames::perception(settings);
        let mut data = vec![0u8; r.frame_len()];
        let mut worst = [(0.0f64, 0.0f64); 3];
        for (k, joints) in poses.iter().enumerate() {
            r.render(joints, k as u32, conditions, &mut data).unwrap();
            let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
            assert_eq!(f.overflow, OverflowCounts::default());
            for m in SCENE_MARKERS {
                let what = format!("{m:?} at {joints:?} ({render:?}, {conditions:?})");
                let b = f.get(marker_of(m)).copied();
                let outline = scene
                    .outline(m, tool_point(joints))
                    .expect("in front of the camera");
                assert_close(b, sampled(&outline), &what);
                let b = b.unwrap_or_default();
                let e = r.expected_blob(m, joints).expect("marker in view");
                let da = (f64::from(b.area) - e.area).abs() / e.area;
                let dc = (f64::from(b.cx) - e.u).hypot(f64::from(b.cy) - e.v);
                assert!(
                    da <= 0.03 && dc <= 0.5,
                    "{what}: got area {} at ({}, {}), analytic {:.1} at ({:.3}, {:.3})",
                    b.area,
                    b.cx,
                    b.cy,
                    e.area,
                    e.u,
                    e.v
                );
                let w = &mut worst[m as usize];
                *w = (w.0.max(da), w.1.max(dc));
            }
        }
        worst
    }

    /// Poses around the start pose whose markers are wholly in view and apart (occlusion is
    /// another test's business), at least `n` of them.
    fn poses(n: usize) -> Vec<Joints> {
        let scene = Scene::new(Camera::thesis(), SceneConfig::default()).unwrap();
        let bbox = |m: SceneMarker, j: &Joints| {
            let o = scene.outline(m, tool_point(j))?;
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in o.iter() {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            Some((lo, hi))
        };
        let mut out = vec![START_POSE];
        for (w, s, e, p) in [
            (0.0, 20.0, 80.0, 10.0),
            (8.0, 35.0, 95.0, -10.0),
            (-8.0, 25.0, 70.0, 20.0),
            (0.0, 40.0, 100.0, 0.0),
            (5.0, 30.0, 110.0, -20.0),
            (-5.0, 15.0, 100.0, 30.0),
            (0.0, 35.0, 60.0, 40.0),
            (3.0, 45.0, 85.0, 5.0),
        ] {
            let j = [w, s, e, p, 0.0];
            let Some(eff) = bbox(SceneMarker::Effector, &j) else {
                continue;
            };
            let inside = eff.0[0] > 1.0 && eff.0[1] > 1.0 && eff.1[0] < 638.0 && eff.1[1] < 478.0;
            let apart = [SceneMarker::Object, SceneMarker::Fixed].iter().all(|&m| {
                bbox(m, &j).is_some_and(|o| {
                    eff.1[0] + 3.0 < o.0[0]
                        || o.1[0] + 3.0 < eff.0[0]
                        || eff.1[1] + 3.0 < o.0[1]
                        || o.1[1] + 3.0 < eff.0[1]
                })
            });
            if inside && apart {
                out.push(j);
            }
        }
        assert!(out.len() >= n, "only {} usable poses", out.len());
        out
    }

    #[test]
    fn default_scene_markers_match_the_renderer() {
        let poses = poses(5);
        let worst = check(
            SceneConfig::default(),
            RenderSettings::default(),
            &PerceptionSettings::default(),
            &poses,
        );
        for m in SCENE_MARKERS {
            let (da, dc) = worst[m as usize];
            std::println!("{m:?} over {} poses, worst against the analytic blob: area {:.2} %, centroid {:.3} px", poses.len(), da * 100.0, dc);
        }
    }

    #[test]
    fn dim_bright_and_graded_lighting() {
        for (brightness, gradient) in [(0.6, [0.0, 0.0]), (1.3, [0.0, 0.0]), (1.0, [0.4, -0.3])] {
            let render = RenderSettings {
                brightness,
                gradient,
                ..RenderSettings::default()
            };
            check(
                SceneConfig::default(),
                render,
                &PerceptionSettings::default(),
                &poses(2)[..2],
            );
        }
    }

    #[test]
    fn thesis_red_red_scene() {
        check(
            SceneConfig::thesis_red_red(),
            RenderSettings::default(),
            &PerceptionSettings::thesis_red_red(),
            &poses(5),
        );
    }

    /// The webcam's drift (`sim::webcam`): auto exposure ±30 % and the light's colour
    /// temperature over 3000–6500 K (the camera balanced for the middle, 4105 K), at the
    /// extremes and their corners, over 3 poses. Measured (worst over the 9 conditions):
    /// see the numbers asserted below.
    #[test]
    fn exposure_and_white_balance_drift_keep_the_default_ranges_working() {
        use servo_hal::sim::webcam::{reference_temperature, white_balance_gains};
        let range = [3000.0, 6500.0];
        let reference = reference_temperature(range);
        let poses = poses(3);
        let scene = Scene::new(Camera::thesis(), SceneConfig::default()).unwrap();
        let mut r = Renderer::new(scene, RenderSettings::default(), 42).unwrap();
        let mut p = test_frames::perception(&PerceptionSettings::default());
        let mut data = vec![0u8; r.frame_len()];
        // Worst (area error, centroid error) per marker, and where the area was worst.
        let mut worst = [(0.0f64, 0.0f64); 3];
        let mut worst_at = [(0.0f64, 0.0f64); 3];
        for lighting in [0.7, 1.0, 1.3] {
            for kelvin in [3000.0, reference, 6500.0] {
                let conditions = Conditions {
                    lighting,
                    white_balance: white_balance_gains(kelvin, reference),
                    ..Conditions::default()
                };
                for (k, joints) in poses.iter().enumerate() {
                    r.render(joints, k as u32, &conditions, &mut data).unwrap();
                    let f = p.process(&test_frames::frame(&data, W, H)).unwrap();
                    for m in SCENE_MARKERS {
                        let what = format!("{m:?} at {joints:?}, {lighting} × light, {kelvin} K");
                        let b = f
                            .get(marker_of(m))
                            .copied()
                            .unwrap_or_else(|| panic!("{what}: not found"));
                        let t = sampled(&scene.outline(m, tool_point(joints)).unwrap());
                        let da = (f64::from(b.area) - f64::from(t.area)).abs() / f64::from(t.area);
                        let dc = (f64::from(b.cx) - t.cx).hypot(f64::from(b.cy) - t.cy);
                        let w = &mut worst[m as usize];
                        if da > w.0 {
                            worst_at[m as usize] = (lighting, kelvin);
                        }
                        *w = (w.0.max(da), w.1.max(dc));
                    }
                }
            }
        }
        for m in SCENE_MARKERS {
            let (da, dc) = worst[m as usize];
            std::println!(
                "{m:?} under drift, worst: area {:.2} % (at {:?}), centroid {:.3} px",
                da * 100.0,
                worst_at[m as usize],
                dc
            );
            assert!(dc <= 0.3, "{m:?}: centroid off by {dc} px under drift");
        }
        // The areas a decision uses (the plane's object/fixed ratio) stay as exact as under
        // the ideal camera; the effector's grows at the warm end (the red-cast grey of its
        // edge pixels reaches red's saturation), and no decision uses it.
        assert!(worst[SceneMarker::Object as usize].0 <= 0.03);
        assert!(worst[SceneMarker::Fixed as usize].0 <= 0.03);
        assert!(worst[SceneMarker::Effector as usize].0 <= 0.16);
    }
}

/// `classify_row` paints the pixels `process` counts: on a clean frame each class's pixel
/// count is its marker's area exactly, and with noise never less than it.
#[test]
fn classify_row_is_the_mask_process_counts() {
    let p = test_frames::perception(&PerceptionSettings::default());
    let mut p2 = test_frames::perception(&PerceptionSettings::default());
    for noise in [0u8, 6] {
        let mut c = Canvas::new(W, H, GREY);
        c.disc(200.3, 150.7, 8.6, RED_PAINT);
        c.rect(331, 157, 354, 181, GREEN_PAINT);
        c.disc(450.6, 300.2, 21.0, BLUE_PAINT);
        let mut data = c.yuyv();
        add_noise(&mut data, noise, 11);
        let f = p2.process(&test_frames::frame(&data, W, H)).unwrap();
        let mut counts = [0u32; CLASS_COUNT];
        let mut classes = vec![0u8; W];
        for row in data.chunks_exact(W * 2) {
            assert_eq!(p.classify_row(row, &mut classes), 0);
            for &c in &classes {
                counts[usize::from(c)] += 1;
            }
        }
        for m in MARKERS {
            let class = usize::from(p.class_of_marker()[m as usize]);
            let area = f.get(m).map(|b| b.area).unwrap_or(0);
            if noise == 0 {
                assert_eq!(counts[class], area, "{m:?}");
            } else {
                assert!(counts[class] >= area, "{m:?}: {} < {area}", counts[class]);
            }
        }
    }
    // A short row and a short output: nothing written past either.
    let mut few = [9u8; 3];
    p.classify_row(&[16, 128, 16, 128, 16], &mut few);
    assert_eq!(few, [BACKGROUND; 3]);
}
