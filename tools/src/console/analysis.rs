//! One frame through the firmware's own perception, as the live view shows it.
//!
//! Owns: [`Analysis`] — per marker the class mask (every pixel's class decided by
//! `servo::perception`, chroma-edge refinement included), the chosen blob (box, centroid,
//! area), the ROI and minimum area it was chosen with, every listed blob of the marker
//! colours — and its JSON for the page, with the frame and the masks as PNG data URLs.
//! Never: decides anything perception does not (no second classifier here), or changes the
//! settings it is given.

use super::picture;
use super::source::Latest;
use crate::camera::image::{Rgb, OVERLAY};
use serde_json::{json, Value};
use servo::perception::{
    marker_name, Blob, ClassBlob, FrameError, Marker, MarkerSpec, OverflowCounts, Perception,
    YuvRange, MARKERS,
};
use servo_hal::link::{Frame, PixelFormat};

/// One marker in one frame.
#[derive(Clone, Debug)]
pub struct MarkerView {
    pub marker: Marker,
    /// Its colour class (markers with equal ranges share one).
    pub class: u8,
    pub spec: MarkerSpec,
    pub blob: Option<Blob>,
    /// Pixels of its class in the frame.
    pub mask_pixels: u32,
    /// The mask as an RGBA PNG: the marker's overlay colour where the class is, clear
    /// elsewhere.
    pub mask_png: Vec<u8>,
}

/// One frame, analysed.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The frame counter of the source (see `source::Latest::count`).
    pub frame: u64,
    pub seq: u32,
    pub t_us: u64,
    pub width: u16,
    pub height: u16,
    /// The tuning generation the masks were made with.
    pub generation: u64,
    /// A recording's frame: its position on the timeline.
    pub position: usize,
    pub markers: Vec<MarkerView>,
    pub blobs: Vec<ClassBlob>,
    pub overflow: OverflowCounts,
    pub frame_png: Vec<u8>,
}

/// Runs `perception` on `latest` and paints the masks.
pub fn analyse(
    perception: &mut Perception,
    latest: &Latest,
    range: YuvRange,
    generation: u64,
) -> Result<Analysis, FrameError> {
    let frame = Frame {
        seq: latest.seq,
        t_us: latest.t_us,
        width: latest.width,
        height: latest.height,
        format: PixelFormat::Yuyv,
        data: &latest.data,
    };
    let features = perception.process(&frame)?;
    let (w, h) = (usize::from(latest.width), usize::from(latest.height));
    let mut classes = vec![0u8; w * h];
    for (row, out) in latest
        .data
        .chunks_exact(w * 2)
        .zip(classes.chunks_exact_mut(w))
    {
        perception.classify_row(row, out);
    }
    let class_of = perception.class_of_marker();
    let markers = MARKERS
        .iter()
        .map(|&m| {
            let class = class_of[m as usize];
            let colour = OVERLAY[m as usize];
            let mut rgba = vec![0u8; w * h * 4];
            let mut n = 0u32;
            for (px, &c) in rgba.chunks_exact_mut(4).zip(&classes) {
                if c == class {
                    px.copy_from_slice(&[colour[0], colour[1], colour[2], 255]);
                    n += 1;
                }
            }
            MarkerView {
                marker: m,
                class,
                spec: *perception.settings().marker(m),
                blob: features.get(m).copied(),
                mask_pixels: n,
                mask_png: picture::png_rgba(latest.width, latest.height, &rgba),
            }
        })
        .collect();
    let rgb = Rgb::from_yuyv(latest.width, latest.height, &latest.data, range);
    Ok(Analysis {
        frame: latest.count,
        seq: latest.seq,
        t_us: latest.t_us,
        width: latest.width,
        height: latest.height,
        generation,
        position: latest.position,
        markers,
        blobs: perception.blobs().to_vec(),
        overflow: features.overflow,
        frame_png: picture::png_rgb(latest.width, latest.height, &rgb.data),
    })
}

/// A blob as the page reads it.
pub fn blob_json(b: &Blob) -> Value {
    json!({
        "area": b.area,
        "cx": b.cx,
        "cy": b.cy,
        "box": [b.x_min, b.y_min, b.x_max, b.y_max],
    })
}

/// A marker's settings with the config file's names (`hue`, `saturation`, `value`, `roi`,
/// `min_area`).
pub fn spec_json(s: &MarkerSpec) -> Value {
    json!({
        "hue": [s.hsv.h_min, s.hsv.h_max],
        "saturation": [s.hsv.s_min, s.hsv.s_max],
        "value": [s.hsv.v_min, s.hsv.v_max],
        "roi": s.roi.map(|r| [r.x0, r.y0, r.x1, r.y1]),
        "min_area": s.min_area,
    })
}

impl Analysis {
    /// The page's view of this analysis.
    pub fn to_json(&self) -> Value {
        let markers: serde_json::Map<String, Value> = self
            .markers
            .iter()
            .map(|v| {
                let c = OVERLAY[v.marker as usize];
                (
                    marker_name(v.marker).to_string(),
                    json!({
                        "class": v.class,
                        "found": v.blob.is_some(),
                        "blob": v.blob.as_ref().map(blob_json),
                        "mask_pixels": v.mask_pixels,
                        "mask": picture::data_url(&v.mask_png),
                        "colour": format!("rgb({}, {}, {})", c[0], c[1], c[2]),
                        "settings": spec_json(&v.spec),
                    }),
                )
            })
            .collect();
        json!({
            "frame": self.frame,
            "seq": self.seq,
            "t_us": self.t_us,
            "width": self.width,
            "height": self.height,
            "generation": self.generation,
            "position": self.position,
            "image": picture::data_url(&self.frame_png),
            "markers": markers,
            "blobs": self.blobs.iter().map(|cb| {
                let mut b = blob_json(&cb.blob);
                b["class"] = json!(cb.class);
                b
            }).collect::<Vec<_>>(),
            "overflow": { "runs": self.overflow.runs, "blobs": self.overflow.blobs },
        })
    }
}
