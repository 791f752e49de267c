use super::*;
use servo::runner::{Ending, RunResult};

/// Where `e` sits on the log error axis (lo, hi) as plotters maps it: 0 at the bottom, 1 at
/// the top.
fn error_height(e: f64, (lo, hi): (f64, f64)) -> f64 {
    libm::log(e.max(ERROR_FLOOR_PX) / lo) / libm::log(hi / lo)
}

fn empty_result() -> EpisodeResult {
    EpisodeResult {
        run: RunResult {
            ending: Ending::Converged,
            iterations: 0,
            frames: 1,
            error_px: None,
            convergences: None,
        },
        records: Vec::new(),
        final_effector_px: None,
        object_px: None,
        joint_limit_clamps: 0,
        step_bound_clamps: 0,
        final_joints: [0.0; 5],
        miss_mm: f64::NAN,
        t_us: 0,
        transcript: Vec::new(),
        violation: None,
        evidence: Vec::new(),
        contacts: Vec::new(),
    }
}

/// The PNG's pixels as RGB rows.
fn decode(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// Mean row (in the PNG) of the pixels close to `rgb`.
fn mean_row(w: usize, px: &[u8], rgb: [u8; 3]) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for (i, p) in px.chunks_exact(3).enumerate() {
        if p.iter().zip(rgb).all(|(a, b)| a.abs_diff(b) <= 12) {
            sum += (i / w) as f64;
            n += 1;
        }
    }
    (n > 100).then(|| sum / n as f64)
}

#[test]
fn grey_stays_grey_and_row_0_stays_first() {
    // 2×2: top row black (Y 16), bottom row white (Y 235), no chroma.
    let f = [16, 128, 16, 128, 235, 128, 235, 128];
    let rgb = yuyv_to_rgb(&f, 2, 2).unwrap();
    assert_eq!(&rgb[..6], &[0; 6]);
    assert_eq!(&rgb[6..], &[255; 6]);
    assert!(yuyv_to_rgb(&f, 3, 2).is_none());
}

#[test]
fn the_image_panel_shows_row_0_at_the_top_as_camera_grab_does() {
    // Top half of the frame red, bottom half blue.
    let (w, h) = (64usize, 48usize);
    let (red, blue) = (
        servo_hal::sim::render::rgb_to_yuv([200, 30, 30]),
        servo_hal::sim::render::rgb_to_yuv([30, 30, 200]),
    );
    let mut frame = Vec::with_capacity(w * h * 2);
    for row in 0..h {
        let c = if row < h / 2 { red } else { blue };
        for _ in 0..w / 2 {
            frame.extend_from_slice(&[c[0], c[1], c[0], c[2]]);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.png");
    write_png(
        &p,
        "t",
        Some(&frame),
        w as u16,
        h as u16,
        &empty_result(),
        Some(1.0),
    )
    .unwrap();
    let (pw, _, px) = decode(&p);
    let rgb = yuyv_to_rgb(&frame, w, h).unwrap();
    let (top, bottom) = (
        [rgb[0], rgb[1], rgb[2]],
        [rgb[rgb.len() - 3], rgb[rgb.len() - 2], rgb[rgb.len() - 1]],
    );
    let (t, b) = (mean_row(pw, &px, top), mean_row(pw, &px, bottom));
    assert!(
        t.zip(b).is_some_and(|(t, b)| t < b),
        "row 0's colour {top:?} at mean PNG row {t:?}, the last row's {bottom:?} at {b:?}"
    );
}

#[test]
fn a_recording_without_frames_draws_no_image_box() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.png");
    write_png(&p, "t", None, 64, 48, &empty_result(), Some(1.0)).unwrap();
    let (pw, _, px) = decode(&p);
    // Nothing but white, black, the greys of text and lines: no filled box of one colour
    // other than white.
    let dark = px
        .chunks_exact(3)
        .filter(|p| p.iter().all(|&c| c < 200))
        .count();
    assert!(
        dark < px.len() / 3 / 20,
        "{dark} dark pixels of {}",
        px.len() / 3
    );
    assert!(pw > 0);
}

#[test]
fn the_error_axis_is_logarithmic_so_a_1_px_tolerance_stands_clear_of_0() {
    // Errors from 300 px down to 0.4 px, tolerance 1 px: on a linear axis from 0 the
    // tolerance line would sit 0.3 % above the bottom, under the curve's line width.
    let axis = error_axis([300.0, 40.0, 3.0, 0.4, 0.0].into_iter(), Some(1.0));
    assert!(axis.0 <= 0.4 && axis.1 >= 300.0, "{axis:?}");
    let tol = error_height(1.0, axis);
    assert!(tol > 0.15, "1 px at {tol} of the height");
    assert!(error_height(0.4, axis) < tol && tol < error_height(3.0, axis));
    assert!(error_height(0.0, axis) >= 0.0);
    // Nothing to draw: a sane axis still.
    let (lo, hi) = error_axis(std::iter::empty(), None);
    assert!(lo > 0.0 && hi > lo);
}
