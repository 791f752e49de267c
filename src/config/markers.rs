//! `[markers]` of the servo config: each marker's colour range, ROI and minimum area, and the
//! blob connectivity.
//!
//! Owns: [`MarkersConfig`] (defaults from the core's perception settings) and the conversion
//! of a [`MarkerConfig`] to and from the core's `MarkerSpec`.
//! Never: validates a range itself (the core's perception settings do, naming the field).
use serde::{Deserialize, Serialize};

use crate::perception::{HsvRange, MarkerSpec, PerceptionSettings, Roi};

/// One marker: HSV ranges (hue in degrees, wrapping when min > max; saturation and value in
/// 0..1), an optional ROI `[x0, y0, x1, y1]` (half-open) and a minimum area in pixels.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerConfig {
    #[serde(serialize_with = "super::as_written")]
    pub hue: [f32; 2],
    #[serde(serialize_with = "super::as_written")]
    pub saturation: [f32; 2],
    #[serde(serialize_with = "super::as_written")]
    pub value: [f32; 2],
    #[serde(default)]
    pub roi: Option<[u16; 4]>,
    pub min_area: u32,
}

impl MarkerConfig {
    pub(super) fn from_spec(s: &MarkerSpec) -> Self {
        MarkerConfig {
            hue: [s.hsv.h_min, s.hsv.h_max],
            saturation: [s.hsv.s_min, s.hsv.s_max],
            value: [s.hsv.v_min, s.hsv.v_max],
            roi: s.roi.map(|r| [r.x0, r.y0, r.x1, r.y1]),
            min_area: s.min_area,
        }
    }
    pub(super) fn to_spec(&self) -> MarkerSpec {
        MarkerSpec {
            hsv: HsvRange {
                h_min: self.hue[0],
                h_max: self.hue[1],
                s_min: self.saturation[0],
                s_max: self.saturation[1],
                v_min: self.value[0],
                v_max: self.value[1],
            },
            roi: self.roi.map(|[x0, y0, x1, y1]| Roi { x0, y0, x1, y1 }),
            min_area: self.min_area,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ConnectivityConfig {
    Four,
    #[default]
    Eight,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MarkersConfig {
    pub effector: MarkerConfig,
    pub object: MarkerConfig,
    pub fixed: MarkerConfig,
    pub connectivity: ConnectivityConfig,
}

impl Default for MarkersConfig {
    fn default() -> Self {
        let d = PerceptionSettings::default();
        MarkersConfig {
            effector: MarkerConfig::from_spec(&d.markers[0]),
            object: MarkerConfig::from_spec(&d.markers[1]),
            fixed: MarkerConfig::from_spec(&d.markers[2]),
            connectivity: ConnectivityConfig::Eight,
        }
    }
}
