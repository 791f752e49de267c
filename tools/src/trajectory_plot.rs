//! The picture of one episode, like the thesis's Fig. 5.10/5.11: the camera image with the
//! cube, the fixed mark and the effector's path drawn iteration by iteration, beside the
//! image error against iteration.
//!
//! Owns: the YUYV → RGB conversion of a rendered frame (BT.601 limited range, the rig's
//! encoding), the two-panel layout — the image panel in image coordinates as the camera
//! delivers the frame and as `camera grab` and the console show it (row 0 at the top, v
//! growing downwards; with the thesis camera, whose y axis is the base's +Z, the arm then
//! stands on its head, as it does in the console), or, for a recording without frames, the
//! frame's outline only; the error panel with |e|, |e_u| and |e_v| on a log axis, so that a
//! 1 px tolerance line stays visible under a start error of hundreds of pixels — and the
//! embedded font (DejaVu Sans, registered with plotters once).
//! Never: runs or changes an episode; it draws what it is given.

use crate::episode::EpisodeResult;
use plotters::element::BitMapElement;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

const FONT: &str = "sans-serif";

/// The tolerance line's colour (apart from the mesh's greys and the three curves).
const TOLERANCE: RGBColor = RGBColor(0, 150, 60);

/// Errors below this are drawn at it (px): a log axis has no 0.
pub const ERROR_FLOOR_PX: f64 = 0.01;

fn register_font() -> Result<(), String> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu font was refused".to_string());
    });
    result
}

/// YUYV (BT.601 limited range) → RGB, row 0 first (as the camera delivers it).
pub fn yuyv_to_rgb(yuyv: &[u8], width: usize, height: usize) -> Option<Vec<u8>> {
    if width % 2 != 0 || yuyv.len() != width * height * 2 {
        return None;
    }
    let mut rgb = vec![0u8; width * height * 3];
    for (at, px) in yuyv.chunks_exact(4).enumerate() {
        let (u, v) = (f32::from(px[1]) - 128.0, f32::from(px[3]) - 128.0);
        for (k, y) in [px[0], px[2]].into_iter().enumerate() {
            let c = 1.164 * (f32::from(y) - 16.0);
            let r = c + 1.596 * v;
            let g = c - 0.392 * u - 0.813 * v;
            let b = c + 2.017 * u;
            let at = (at * 2 + k) * 3;
            rgb[at] = (r + 0.5).clamp(0.0, 255.0) as u8;
            rgb[at + 1] = (g + 0.5).clamp(0.0, 255.0) as u8;
            rgb[at + 2] = (b + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
    Some(rgb)
}

/// The error axis (px, log): from below the smallest error and the tolerance to above the
/// largest error.
pub fn error_axis(errors: impl Iterator<Item = f64>, tolerance_px: Option<f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 1.0f64);
    for e in errors.chain(tolerance_px) {
        if e.is_finite() {
            let e = e.max(ERROR_FLOOR_PX);
            lo = lo.min(e);
            hi = hi.max(e);
        }
    }
    let lo = if lo.is_finite() { lo.min(1.0) } else { 1.0 };
    ((lo / 2.0).max(ERROR_FLOOR_PX), hi * 1.5)
}

/// A tick label of the log error axis: as many decimals as the value needs.
fn px_label(v: f64) -> String {
    if v >= 10.0 {
        format!("{v:.0}")
    } else if v >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Nearest-neighbour resize of an RGB image.
fn resize(rgb: &[u8], w: usize, h: usize, nw: usize, nh: usize) -> Vec<u8> {
    let mut out = vec![0u8; nw * nh * 3];
    for y in 0..nh {
        let sy = (y * h / nh.max(1)).min(h.saturating_sub(1));
        for x in 0..nw {
            let sx = (x * w / nw.max(1)).min(w.saturating_sub(1));
            let s = (sy * w + sx) * 3;
            let d = (y * nw + x) * 3;
            out[d..d + 3].copy_from_slice(&rgb[s..s + 3]);
        }
    }
    out
}

/// Writes the two-panel PNG. `frame` is a YUYV frame of `width`×`height` (the scene at the
/// start pose), None for a recording without frames (the image panel then shows the frame's
/// outline only); `tolerance_px` is drawn as a line on the error panel.
pub fn write_png(
    path: &Path,
    title: &str,
    frame: Option<&[u8]>,
    width: u16,
    height: u16,
    result: &EpisodeResult,
    tolerance_px: Option<f64>,
) -> Result<(), String> {
    register_font()?;
    let (w, h) = (usize::from(width), usize::from(height));
    let rgb = match frame {
        Some(f) => {
            Some(yuyv_to_rgb(f, w, h).ok_or_else(|| format!("frame is not a {w}x{h} YUYV image"))?)
        }
        None => None,
    };
    let e = |err: &dyn std::fmt::Display| format!("{}: {err}", path.display());
    let root = BitMapBackend::new(path, (1400, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, (FONT, 20)).map_err(|x| e(&x))?;
    let (left, right) = root.split_horizontally(760);

    // Panel 1: the camera image and the effector's path. Plotted at y = −v, so that v grows
    // downwards as in the frame; the labels say v.
    let (uw, vh) = (f64::from(width), f64::from(height));
    let caption = if rgb.is_some() {
        "camera image (start pose, row 0 at the top), effector path, cube centroid"
    } else {
        "effector path, cube centroid (no frames recorded: the frame's outline only)"
    };
    let mut chart = ChartBuilder::on(&left)
        .caption(caption, (FONT, 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(44)
        .build_cartesian_2d(-0.5..uw - 0.5, -(vh - 0.5)..0.5)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("u (px)")
        .y_desc("v (px, down)")
        .label_style((FONT, 12))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{:.0}", -v + 0.0))
        .draw()
        .map_err(|x| e(&x))?;
    let at = |u: f64, v: f64| (u, -v);
    if let Some(rgb) = &rgb {
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let scaled = resize(rgb, w, h, pw as usize, ph as usize);
        let image = BitMapElement::with_owned_buffer(at(-0.5, -0.5), (pw, ph), scaled)
            .ok_or_else(|| "image buffer too small".to_string())?;
        chart
            .draw_series(std::iter::once(image))
            .map_err(|x| e(&x))?;
    }
    // On the image: white and yellow; on the blank outline: black and orange.
    let (ink, path_colour) = if rgb.is_some() {
        (WHITE, RGBColor(255, 210, 0))
    } else {
        (BLACK, RGBColor(230, 120, 0))
    };

    let mut path_px: Vec<(f64, f64)> = result
        .records
        .iter()
        .filter_map(|r| r.effector_px)
        .map(|p| at(f64::from(p[0]), f64::from(p[1])))
        .collect();
    if let Some(p) = result.final_effector_px {
        path_px.push(at(f64::from(p[0]), f64::from(p[1])));
    }
    chart
        .draw_series(LineSeries::new(
            path_px.iter().copied(),
            path_colour.stroke_width(2),
        ))
        .map_err(|x| e(&x))?;
    chart
        .draw_series(
            path_px
                .iter()
                .map(|&p| Circle::new(p, 3, ShapeStyle::from(&BLACK).filled())),
        )
        .map_err(|x| e(&x))?;
    // Iteration numbers (every one while few, then every fifth), below right of the point.
    let every = if path_px.len() > 25 { 5 } else { 1 };
    chart
        .draw_series(
            path_px
                .iter()
                .enumerate()
                .filter(|(i, _)| i % every == 0)
                .map(|(i, &(u, y))| {
                    Text::new(
                        format!("{i}"),
                        (u + 5.0, y - 5.0),
                        (FONT, 12).into_font().color(&ink),
                    )
                }),
        )
        .map_err(|x| e(&x))?;
    if let Some(o) = result.object_px {
        let c = at(f64::from(o[0]), f64::from(o[1]));
        chart
            .draw_series([
                PathElement::new(
                    vec![(c.0 - 10.0, c.1), (c.0 + 10.0, c.1)],
                    ink.stroke_width(2),
                ),
                PathElement::new(
                    vec![(c.0, c.1 - 10.0), (c.0, c.1 + 10.0)],
                    ink.stroke_width(2),
                ),
            ])
            .map_err(|x| e(&x))?;
    }

    // Panel 2: image error against iteration, log axis.
    let mut points: Vec<(f64, [f64; 2])> = result
        .records
        .iter()
        .filter_map(|r| {
            r.error_px
                .map(|e| (f64::from(r.iteration - 1), e.map(f64::from)))
        })
        .collect();
    if let Some(fe) = result.final_error_px() {
        points.push((f64::from(result.iterations()), fe.map(f64::from)));
    }
    let (lo, hi) = error_axis(
        points
            .iter()
            .flat_map(|(_, p)| [libm::hypot(p[0], p[1]), p[0].abs(), p[1].abs()]),
        tolerance_px,
    );
    let last = points.last().map_or(1.0, |p| p.0.max(1.0));
    let mut chart = ChartBuilder::on(&right)
        .caption("image error against iteration (log axis)", (FONT, 15))
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..last, (lo..hi).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("iteration (moves made)")
        .y_desc("error (px)")
        .light_line_style(TRANSPARENT)
        .label_style((FONT, 12))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| px_label(*v))
        .draw()
        .map_err(|x| e(&x))?;
    type Component = fn(&[f64; 2]) -> f64;
    let series: [(&str, RGBColor, Component); 3] = [
        ("|e|", BLACK, |p| libm::hypot(p[0], p[1])),
        ("|e_u|", BLUE, |p| p[0].abs()),
        ("|e_v|", RED, |p| p[1].abs()),
    ];
    for (name, colour, f) in series {
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|(x, p)| (*x, f(p).max(ERROR_FLOOR_PX))),
                colour.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour));
    }
    if let Some(tol) = tolerance_px {
        chart
            .draw_series(LineSeries::new(
                [(0.0, tol), (last, tol)],
                TOLERANCE.stroke_width(2),
            ))
            .map_err(|x| e(&x))?
            .label(format!("tolerance {tol} px"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], TOLERANCE));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 13))
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests;
