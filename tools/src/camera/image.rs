//! A grabbed frame as a picture: YUYV to RGB, the detected blobs drawn over it, PNG out.
//!
//! Owns: the colour conversion (BT.601, limited or full range as the config says), the
//! overlay (each class blob's box in white; each chosen marker's box and a centroid cross in
//! its overlay colour, [`OVERLAY`]), and writing the PNG.
//! Never: decides what a marker is (that is `servo::perception`'s), or touches a device.

use servo::perception::{Blob, YuvRange};
use std::io::BufWriter;
use std::path::Path;

/// Overlay colour per marker (effector, object, fixed): cyan, magenta, yellow, chosen to be
/// far from the markers' own red, green and blue.
pub const OVERLAY: [[u8; 3]; 3] = [[0, 255, 255], [255, 0, 255], [255, 255, 0]];
/// Boxes of class blobs that were not chosen as a marker.
pub const CANDIDATE: [u8; 3] = [255, 255, 255];
/// Half the length of a centroid cross's arms, pixels.
const CROSS: i32 = 6;

/// An RGB picture, row-major, 3 bytes per pixel.
pub struct Rgb {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

fn clamp(v: f32) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

impl Rgb {
    /// Converts packed YUYV (Y0 U Y1 V per two pixels).
    pub fn from_yuyv(width: u16, height: u16, yuyv: &[u8], range: YuvRange) -> Rgb {
        let (w, h) = (u32::from(width), u32::from(height));
        let mut data = Vec::with_capacity(w as usize * h as usize * 3);
        for quad in yuyv.chunks_exact(4) {
            let (u, v) = (f32::from(quad[1]) - 128.0, f32::from(quad[3]) - 128.0);
            for y in [quad[0], quad[2]] {
                let (y, cu, cv) = match range {
                    YuvRange::Limited => (
                        (f32::from(y) - 16.0) * 255.0 / 219.0,
                        u * 255.0 / 224.0,
                        v * 255.0 / 224.0,
                    ),
                    YuvRange::Full => (f32::from(y), u, v),
                };
                data.push(clamp(y + 1.402 * cv));
                data.push(clamp(y - 0.344_136 * cu - 0.714_136 * cv));
                data.push(clamp(y + 1.772 * cu));
            }
        }
        data.resize(w as usize * h as usize * 3, 0);
        Rgb {
            width: w,
            height: h,
            data,
        }
    }

    fn put(&mut self, x: i32, y: i32, c: [u8; 3]) {
        if x < 0 || y < 0 || x as u32 >= self.width || y as u32 >= self.height {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.data[i..i + 3].copy_from_slice(&c);
    }

    /// The colour at (x, y).
    #[cfg(test)]
    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// A blob's inclusive bounding box, one pixel wide.
    pub fn draw_box(&mut self, b: &Blob, c: [u8; 3]) {
        let (x0, y0, x1, y1) = (
            i32::from(b.x_min),
            i32::from(b.y_min),
            i32::from(b.x_max),
            i32::from(b.y_max),
        );
        for x in x0..=x1 {
            self.put(x, y0, c);
            self.put(x, y1, c);
        }
        for y in y0..=y1 {
            self.put(x0, y, c);
            self.put(x1, y, c);
        }
    }

    /// A cross centred on the blob's centroid (rounded to the nearest pixel).
    pub fn draw_cross(&mut self, b: &Blob, c: [u8; 3]) {
        let (cx, cy) = (b.cx.round() as i32, b.cy.round() as i32);
        for d in -CROSS..=CROSS {
            self.put(cx + d, cy, c);
            self.put(cx, cy + d, c);
        }
    }

    /// Writes an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), String> {
        let file = std::fs::File::create(path)
            .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        w.write_image_data(&self.data)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        w.finish()
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_and_saturated_yuyv_convert_as_bt601() {
        // Limited range: Y 16 is black, 235 white; full range: 0 and 255.
        let px = Rgb::from_yuyv(2, 1, &[16, 128, 235, 128], YuvRange::Limited);
        assert_eq!(px.get(0, 0), [0, 0, 0]);
        assert_eq!(px.get(1, 0), [255, 255, 255]);
        // Pure red in full range BT.601: Y 76, U 85, V 255.
        let red = Rgb::from_yuyv(2, 1, &[76, 85, 76, 255], YuvRange::Full);
        let [r, g, b] = red.get(0, 0);
        assert!(r > 250 && g < 5 && b < 5, "{:?}", red.get(0, 0));
    }

    #[test]
    fn the_cross_marks_the_rounded_centroid_and_clips_at_the_edges() {
        let mut img = Rgb::from_yuyv(8, 8, &[16, 128, 16, 128].repeat(32), YuvRange::Limited);
        let b = Blob {
            area: 1,
            cx: 0.6,
            cy: 6.4,
            x_min: 0,
            y_min: 5,
            x_max: 7,
            y_max: 7,
        };
        img.draw_cross(&b, OVERLAY[0]);
        assert_eq!(img.get(1, 6), OVERLAY[0]);
        assert_eq!(img.get(2, 5), [0, 0, 0]);
    }
}
