//! The training-curve picture: training and validation error per epoch of every net, as PNG.
//!
//! Owns: the layout (one panel per net, error on a log10 axis, the kept epoch marked by a
//! grey line) and the
//! embedded font (DejaVu Sans, registered with plotters; no system fonts are needed).
//! Never: decides anything about training; it draws the curves it is given.

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One panel: a net's curves.
pub struct Curves<'a> {
    pub title: &'a str,
    pub train: &'a [f64],
    pub validation: &'a [f64],
    pub best_epoch: usize,
}

const FONT: &str = "sans-serif";

fn register_font() -> Result<(), String> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu font was refused".to_string());
    });
    result
}

/// Draws `panels` (3 per row) into a PNG at `path`.
pub fn training_curves(path: &Path, panels: &[Curves<'_>]) -> Result<(), String> {
    register_font()?;
    let cols = 3usize;
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (1050u32, 260 * rows as u32 + 40);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let e = |err: &dyn std::fmt::Display| format!("{}: {err}", path.display());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled(
            "Training (blue) and validation (red) MSE per epoch, normalised outputs",
            (FONT, 20),
        )
        .map_err(|x| e(&x))?;
    for (panel, area) in panels.iter().zip(root.split_evenly((rows, cols))) {
        let epochs = panel.train.len().max(2) - 1;
        // log10 of the error on a linear axis: labels stay readable over any span.
        let log = |v: f64| libm::log10(v.max(1e-12));
        let all = panel.train.iter().chain(panel.validation).map(|v| log(*v));
        let lo = all.clone().fold(f64::INFINITY, f64::min);
        let hi = all.fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            let pad = ((hi - lo) * 0.08).max(0.05);
            (lo - pad, hi + pad)
        } else {
            (-4.0, 0.0)
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(panel.title, (FONT, 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(64)
            .build_cartesian_2d(0usize..epochs, lo..hi)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("MSE")
            .light_line_style(TRANSPARENT)
            .label_style((FONT, 12))
            .y_label_formatter(&|v| format!("{:.1e}", libm::pow(10.0, *v)))
            .draw()
            .map_err(|x| e(&x))?;
        for (curve, colour) in [(panel.train, &BLUE), (panel.validation, &RED)] {
            chart
                .draw_series(LineSeries::new(
                    curve.iter().enumerate().map(|(i, v)| (i, log(*v))),
                    colour,
                ))
                .map_err(|x| e(&x))?;
        }
        let best = panel.best_epoch.min(epochs);
        chart
            .draw_series(LineSeries::new(
                [(best, lo), (best, hi)],
                BLACK.mix(0.4).stroke_width(1),
            ))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.png");
        let train = [1.0, 0.5, 0.2, 0.1];
        let val = [1.2, 0.6, 0.3, 0.35];
        let panels = [
            Curves {
                title: "a",
                train: &train,
                validation: &val,
                best_epoch: 2,
            },
            Curves {
                title: "b",
                train: &[0.0],
                validation: &[0.0],
                best_epoch: 0,
            },
        ];
        training_curves(&p, &panels).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }
}
