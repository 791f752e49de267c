//! Perception settings: frame size, per-marker colour range (HSV), optional region of
//! interest and minimum area, and their validation.
//!
//! Owns: [`PerceptionSettings`], [`MarkerSpec`], [`HsvRange`], [`Roi`], [`YuvRange`], the
//! defaults that match the simulated rig's colours (DESIGN.md §5), the thesis red/red preset,
//! and [`SettingsError`], which names the offending field.
//! Never: touches pixels, or accepts a setting it cannot honour (a bad value is an error, not
//! a silent clamp).

use core::fmt;

use super::features::Marker;

/// Largest frame width perception supports (pixels). Sizes the run buffers.
pub const MAX_WIDTH: u16 = 640;
/// Largest frame height perception supports (pixels).
pub const MAX_HEIGHT: u16 = 480;

/// A closed range in HSV space.
///
/// Hue in degrees `0..=360`: when `h_min <= h_max` the range is `h_min ≤ h ≤ h_max`; when
/// `h_min > h_max` it wraps through 0 (`h ≥ h_min or h ≤ h_max`), as red needs.
/// Saturation and value in `0..=1` (`s = (max − min) / max`, `v = max` of R, G, B in 0..1).
///
/// Tuning note: a YUYV pixel pair shares one chroma sample, so at a colour edge inside a pair
/// both pixels see a 50 % chroma mix, each with its own luma; next to an edge between pairs,
/// perception re-evaluates the two pixels with interpolated chroma (25 % / 75 % mixes, see
/// `run_length`). Put `s_min` below the saturation of the 50 % mix at the marker's luma and
/// above that of the 50 % mix at the background's luma: then every edge lands on the right
/// pixel and areas are unbiased. For the rig's colours on its grey (160) these are: red
/// 0.56 / 0.37, green 0.45 / 0.35 (0.29 for the darkest face), blue 0.59 / 0.36; the defaults
/// below sit between them. Saturation does not change with brightness (RGB scaling).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HsvRange {
    pub h_min: f32,
    pub h_max: f32,
    pub s_min: f32,
    pub s_max: f32,
    pub v_min: f32,
    pub v_max: f32,
}

impl HsvRange {
    /// True when (h, s, v) lies in the range (hue wraps when `h_min > h_max`).
    pub fn contains(&self, h: f32, s: f32, v: f32) -> bool {
        let hue_ok = if self.h_min <= self.h_max {
            h >= self.h_min && h <= self.h_max
        } else {
            h >= self.h_min || h <= self.h_max
        };
        hue_ok && s >= self.s_min && s <= self.s_max && v >= self.v_min && v <= self.v_max
    }
}

/// A pixel rectangle, half-open: columns `x0..x1`, rows `y0..y1`. A blob is inside when its
/// centroid `(cx, cy)` satisfies `x0 ≤ cx < x1` and `y0 ≤ cy < y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    pub x0: u16,
    pub y0: u16,
    pub x1: u16,
    pub y1: u16,
}

impl Roi {
    /// True when the point (pixel-centre coordinates) lies in the rectangle.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= f32::from(self.x0)
            && x < f32::from(self.x1)
            && y >= f32::from(self.y0)
            && y < f32::from(self.y1)
    }

    /// True when the two rectangles share at least one pixel.
    pub fn overlaps(&self, other: &Roi) -> bool {
        self.x0 < other.x1 && other.x0 < self.x1 && self.y0 < other.y1 && other.y0 < self.y1
    }
}

/// How one marker is found.
///
/// Choice rule (per frame): among the connected components of the marker's colour class with
/// `area ≥ min_area`, take the largest whose centroid is in `roi`. A marker WITHOUT a ROI
/// takes the largest component whose centroid is outside the ROIs of the other markers of its
/// colour class: that is how the thesis's red effector and red fixed mark share one class.
/// Ties keep the component finished first (top-most, then left-most end row).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerSpec {
    pub hsv: HsvRange,
    pub roi: Option<Roi>,
    pub min_area: u32,
}

/// Which YUV quantisation the camera (or renderer) uses; both are ITU-R BT.601 matrices.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum YuvRange {
    /// "Studio swing": Y in 16..=235, U and V in 16..=240 (V4L2's default for YUYV).
    #[default]
    Limited,
    /// "Full swing" (JPEG): Y, U and V in 0..=255.
    Full,
}

/// Everything perception needs to know, fixed at start-up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerceptionSettings {
    /// Frame width in pixels: even (YUYV pairs), `2..=MAX_WIDTH`.
    pub width: u16,
    /// Frame height in pixels: `1..=MAX_HEIGHT`.
    pub height: u16,
    /// Indexed by `Marker as usize` (effector, object, fixed).
    pub markers: [MarkerSpec; 3],
    /// The YUV quantisation of incoming frames (extension of the brief's settings).
    pub yuv_range: YuvRange,
    /// Component connectivity (extension of the brief's settings).
    pub connectivity: Connectivity,
}

/// Which neighbours join pixels of one class into one component.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Connectivity {
    /// Left, right, up, down.
    Four,
    /// Also the diagonals (default: a marker's anti-aliased or noisy rim stays one blob).
    #[default]
    Eight,
}

/// Red effector disc (rig colour sRGB (200, 40, 40): h 0°, s 0.80): hue wraps through 0.
pub const RED: HsvRange = HsvRange {
    h_min: 330.0,
    h_max: 30.0,
    s_min: 0.46,
    s_max: 1.0,
    v_min: 0.12,
    v_max: 1.0,
};
/// Green object cube (rig colour (40, 170, 60) and darker face shades: h 129°, s 0.76).
pub const GREEN: HsvRange = HsvRange {
    h_min: 80.0,
    h_max: 160.0,
    s_min: 0.40,
    s_max: 1.0,
    v_min: 0.12,
    v_max: 1.0,
};
/// Blue fixed mark (rig colour (40, 60, 200): h 232°, s 0.80).
pub const BLUE: HsvRange = HsvRange {
    h_min: 200.0,
    h_max: 260.0,
    s_min: 0.47,
    s_max: 1.0,
    v_min: 0.12,
    v_max: 1.0,
};

/// Default minimum blob area (pixels): larger than sensor-noise specks, far smaller than any
/// marker at the working distances of the rig (effector disc ≈ 230 px at 700 mm).
pub const DEFAULT_MIN_AREA: u32 = 20;

/// Where the thesis preset looks for the red fixed mark: around its image position with the
/// thesis camera (B(150, 150, −146) → (u, v) ≈ (174.5, 133.8)), ±60 px by ±45 px.
pub const THESIS_FIXED_ROI: Roi = Roi {
    x0: 114,
    y0: 89,
    x1: 235,
    y1: 179,
};

impl Default for PerceptionSettings {
    /// 640×480; red effector, green object, blue fixed mark, no ROIs, limited-range BT.601,
    /// 8-connectivity.
    fn default() -> Self {
        let spec = |hsv| MarkerSpec {
            hsv,
            roi: None,
            min_area: DEFAULT_MIN_AREA,
        };
        PerceptionSettings {
            width: MAX_WIDTH,
            height: MAX_HEIGHT,
            markers: [spec(RED), spec(GREEN), spec(BLUE)],
            yuv_range: YuvRange::Limited,
            connectivity: Connectivity::Eight,
        }
    }
}

impl PerceptionSettings {
    /// The thesis variant: the fixed mark is red like the effector and is told apart by
    /// [`THESIS_FIXED_ROI`]; the effector takes the largest red blob outside it.
    pub fn thesis_red_red() -> Self {
        let mut s = PerceptionSettings::default();
        s.markers[Marker::Fixed as usize] = MarkerSpec {
            hsv: RED,
            roi: Some(THESIS_FIXED_ROI),
            min_area: DEFAULT_MIN_AREA,
        };
        s
    }

    /// The spec of one marker.
    pub fn marker(&self, m: Marker) -> &MarkerSpec {
        &self.markers[m as usize]
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.width < 2 || self.width > MAX_WIDTH || self.width % 2 != 0 {
            return Err(SettingsError::frame("width", "must be even and in 2..=640"));
        }
        if self.height == 0 || self.height > MAX_HEIGHT {
            return Err(SettingsError::frame("height", "must be in 1..=480"));
        }
        for m in super::features::MARKERS {
            self.validate_marker(m)?;
        }
        // Markers sharing a colour class must be told apart by ROIs.
        for a in super::features::MARKERS {
            for b in super::features::MARKERS {
                if (b as usize) <= (a as usize) {
                    continue;
                }
                let (sa, sb) = (self.marker(a), self.marker(b));
                if sa.hsv != sb.hsv {
                    continue;
                }
                match (sa.roi, sb.roi) {
                    (None, None) => {
                        return Err(SettingsError::marker(
                            b,
                            "roi",
                            "shares its colour range with another marker and neither has a ROI: \
                             both would pick the same blob",
                        ))
                    }
                    (Some(ra), Some(rb)) if ra.overlaps(&rb) => {
                        return Err(SettingsError::marker(
                            b,
                            "roi",
                            "overlaps the ROI of another marker with the same colour range",
                        ))
                    }
                    _ => {}
                }
            }
        }
        Ok(())
    }

    fn validate_marker(&self, m: Marker) -> Result<(), SettingsError> {
        let spec = self.marker(m);
        let h = &spec.hsv;
        let err = |field, problem| Err(SettingsError::marker(m, field, problem));
        let hue_ok = |x: f32| x.is_finite() && (0.0..=360.0).contains(&x);
        let unit_ok = |x: f32| x.is_finite() && (0.0..=1.0).contains(&x);
        if !hue_ok(h.h_min) {
            return err("hsv.h_min", "must be a number in 0..=360 (degrees)");
        }
        if !hue_ok(h.h_max) {
            return err("hsv.h_max", "must be a number in 0..=360 (degrees)");
        }
        for (field, value) in [
            ("hsv.s_min", h.s_min),
            ("hsv.s_max", h.s_max),
            ("hsv.v_min", h.v_min),
            ("hsv.v_max", h.v_max),
        ] {
            if !unit_ok(value) {
                return err(field, "must be a number in 0..=1");
            }
        }
        if h.s_min > h.s_max {
            return err("hsv.s_min", "must not exceed hsv.s_max");
        }
        if h.v_min > h.v_max {
            return err("hsv.v_min", "must not exceed hsv.v_max");
        }
        if spec.min_area == 0 {
            return err("min_area", "must be at least 1 pixel");
        }
        if let Some(r) = spec.roi {
            if r.x0 >= r.x1 {
                return err("roi.x0", "must be less than roi.x1");
            }
            if r.y0 >= r.y1 {
                return err("roi.y0", "must be less than roi.y1");
            }
            if r.x1 > self.width {
                return err("roi.x1", "must not exceed the frame width");
            }
            if r.y1 > self.height {
                return err("roi.y1", "must not exceed the frame height");
            }
        }
        Ok(())
    }
}

/// A setting perception cannot honour: which field, of which marker, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SettingsError {
    /// `None` for frame-wide fields (`width`, `height`).
    pub marker: Option<Marker>,
    /// The field path inside the settings (e.g. `"hsv.h_min"`, `"roi.x1"`, `"width"`).
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: &'static str,
}

impl SettingsError {
    fn frame(field: &'static str, problem: &'static str) -> Self {
        SettingsError {
            marker: None,
            field,
            problem,
        }
    }
    fn marker(m: Marker, field: &'static str, problem: &'static str) -> Self {
        SettingsError {
            marker: Some(m),
            field,
            problem,
        }
    }
}

/// The settings-file name of a marker.
pub fn marker_name(m: Marker) -> &'static str {
    match m {
        Marker::Effector => "effector",
        Marker::Object => "object",
        Marker::Fixed => "fixed",
    }
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.marker {
            Some(m) => write!(
                f,
                "perception.markers.{}.{}: {}",
                marker_name(m),
                self.field,
                self.problem
            ),
            None => write!(f, "perception.{}: {}", self.field, self.problem),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_preset_are_valid() {
        assert_eq!(PerceptionSettings::default().validate(), Ok(()));
        assert_eq!(PerceptionSettings::thesis_red_red().validate(), Ok(()));
    }

    #[test]
    fn hue_range_wraps_for_red() {
        assert!(RED.contains(350.0, 0.9, 0.8));
        assert!(RED.contains(5.0, 0.9, 0.8));
        assert!(!RED.contains(120.0, 0.9, 0.8));
        assert!(!RED.contains(5.0, 0.1, 0.8), "grey-ish red is out");
        assert!(GREEN.contains(120.0, 0.9, 0.8));
        assert!(!GREEN.contains(350.0, 0.9, 0.8));
    }

    #[test]
    fn errors_name_the_field() {
        let s = PerceptionSettings {
            width: 641,
            ..PerceptionSettings::default()
        };
        let e = s.validate().unwrap_err();
        assert_eq!((e.marker, e.field), (None, "width"));

        let mut s = PerceptionSettings::default();
        s.markers[1].hsv.h_min = f32::NAN;
        let e = s.validate().unwrap_err();
        assert_eq!((e.marker, e.field), (Some(Marker::Object), "hsv.h_min"));

        let mut s = PerceptionSettings::default();
        s.markers[2].hsv.s_min = 0.9;
        s.markers[2].hsv.s_max = 0.5;
        assert_eq!(s.validate().unwrap_err().field, "hsv.s_min");

        let mut s = PerceptionSettings::default();
        s.markers[0].roi = Some(Roi {
            x0: 10,
            y0: 10,
            x1: 700,
            y1: 20,
        });
        let e = s.validate().unwrap_err();
        assert_eq!((e.marker, e.field), (Some(Marker::Effector), "roi.x1"));
        let text = format!("{e}");
        assert!(text.contains("markers.effector.roi.x1"), "{text}");

        let mut s = PerceptionSettings::default();
        s.markers[0].min_area = 0;
        assert_eq!(s.validate().unwrap_err().field, "min_area");
    }

    #[test]
    fn shared_class_needs_rois() {
        let mut s = PerceptionSettings::thesis_red_red();
        s.markers[2].roi = None;
        let e = s.validate().unwrap_err();
        assert_eq!((e.marker, e.field), (Some(Marker::Fixed), "roi"));

        let mut s = PerceptionSettings::thesis_red_red();
        s.markers[0].roi = Some(Roi {
            x0: 200,
            y0: 100,
            x1: 300,
            y1: 200,
        });
        assert_eq!(s.validate().unwrap_err().field, "roi");
    }

    extern crate std;
    use std::format;
}
