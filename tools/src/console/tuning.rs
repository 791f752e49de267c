//! The marker settings being tuned, and every HTTP input that changes them, validated.
//!
//! Owns: [`Tuner`] (the current perception settings, the pipeline built from them, and a
//! generation number that grows with every accepted change), [`InputError`] (the field, in
//! the config file's own names, e.g. `markers.effector.hue`, and what is wrong with it), and
//! the parsing of a marker's settings and of a click from a JSON body.
//! Never: accepts a value the firmware would refuse (the whole settings pass the core's own
//! validation before they are used), or clamps a bad value into range.

use serde_json::{Map, Value};
use servo::perception::{
    marker_name, HsvRange, Marker, MarkerSpec, Perception, PerceptionSettings, Roi, SettingsError,
    MARKERS,
};
use std::fmt;

/// A bad HTTP input: which field and why (status 400).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    pub field: String,
    pub problem: String,
}

impl InputError {
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> InputError {
        InputError {
            field: field.into(),
            problem: problem.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

/// The core's settings error in the config file's names (as `servo --config` reports it).
pub fn settings_error(e: &SettingsError) -> InputError {
    let field = match e.field {
        "hsv.h_min" | "hsv.h_max" => "hue",
        "hsv.s_min" | "hsv.s_max" => "saturation",
        "hsv.v_min" | "hsv.v_max" => "value",
        f if f.starts_with("roi") => "roi",
        other => other,
    };
    match e.marker {
        Some(m) => InputError::new(format!("markers.{}.{field}", marker_name(m)), e.problem),
        None => InputError::new(format!("camera.{field}"), e.problem),
    }
}

/// The settings being tuned and the pipeline built from them.
pub struct Tuner {
    settings: PerceptionSettings,
    perception: Box<Perception>,
    generation: u64,
}

/// Builds a pipeline on the heap (it is about 300 KiB).
pub fn build(settings: &PerceptionSettings) -> Result<Box<Perception>, InputError> {
    servo_hal::boxed::new_in_place(|slot| Perception::init_in_place(slot, settings))
        .map_err(|e| settings_error(&e))
}

impl Tuner {
    pub fn new(settings: PerceptionSettings) -> Result<Tuner, InputError> {
        Ok(Tuner {
            perception: build(&settings)?,
            settings,
            generation: 1,
        })
    }

    pub fn settings(&self) -> &PerceptionSettings {
        &self.settings
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    pub fn perception(&mut self) -> &mut Perception {
        &mut self.perception
    }

    /// The settings with marker `m` replaced by `spec`, validated as a whole.
    pub fn with(&self, m: Marker, spec: MarkerSpec) -> Result<PerceptionSettings, InputError> {
        let mut s = self.settings;
        s.markers[m as usize] = spec;
        s.validate().map_err(|e| settings_error(&e))?;
        Ok(s)
    }

    /// Replaces marker `m`'s settings (rebuilding the class table: a few milliseconds).
    pub fn apply(&mut self, m: Marker, spec: MarkerSpec) -> Result<(), InputError> {
        let s = self.with(m, spec)?;
        if s != self.settings {
            self.perception = build(&s)?;
            self.settings = s;
            self.generation += 1;
        }
        Ok(())
    }
}

/// The JSON object of a request body (`{}` for an empty body is refused too).
pub fn object(body: &[u8]) -> Result<Map<String, Value>, InputError> {
    let v: Value = serde_json::from_slice(body)
        .map_err(|e| InputError::new("body", format!("not JSON: {e}")))?;
    match v {
        Value::Object(m) => Ok(m),
        _ => Err(InputError::new("body", "must be a JSON object")),
    }
}

/// Refuses any key of `obj` not in `known`.
pub fn only(obj: &Map<String, Value>, known: &[&str]) -> Result<(), InputError> {
    match obj.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(InputError::new(
            k.clone(),
            format!("unknown field (expected one of: {})", known.join(", ")),
        )),
        None => Ok(()),
    }
}

/// The `marker` field: `effector`, `object` or `fixed`.
pub fn marker(obj: &Map<String, Value>) -> Result<Marker, InputError> {
    let name = obj
        .get("marker")
        .ok_or_else(|| InputError::new("marker", "missing (effector, object or fixed)"))?;
    MARKERS
        .into_iter()
        .find(|&m| name.as_str() == Some(marker_name(m)))
        .ok_or_else(|| {
            InputError::new(
                "marker",
                format!("{name} is not a marker (effector, object or fixed)"),
            )
        })
}

fn number(v: &Value, field: &str, lo: f64, hi: f64, unit: &str) -> Result<f32, InputError> {
    match v.as_f64() {
        Some(x) if x.is_finite() && (lo..=hi).contains(&x) => Ok(x as f32),
        _ => Err(InputError::new(
            field,
            format!("{v} is not a number in {lo}..={hi}{unit}"),
        )),
    }
}

fn pair(
    obj: &Map<String, Value>,
    key: &str,
    prefix: &str,
    hi: f64,
    unit: &str,
) -> Result<[f32; 2], InputError> {
    let field = format!("{prefix}.{key}");
    let v = obj
        .get(key)
        .ok_or_else(|| InputError::new(&field, "missing: [min, max]"))?;
    match v.as_array().map(Vec::as_slice) {
        Some([a, b]) => Ok([
            number(a, &field, 0.0, hi, unit)?,
            number(b, &field, 0.0, hi, unit)?,
        ]),
        _ => Err(InputError::new(&field, format!("{v} is not [min, max]"))),
    }
}

fn integer(v: &Value, field: &str, lo: u64, hi: u64) -> Result<u64, InputError> {
    match v.as_u64() {
        Some(x) if (lo..=hi).contains(&x) => Ok(x),
        _ => Err(InputError::new(
            field,
            format!("{v} is not a whole number in {lo}..={hi}"),
        )),
    }
}

/// A marker's settings from a tuning body: `marker`, `hue` `[min, max]` (degrees 0..=360,
/// wrapping through 0 when min > max, as red needs), `saturation` and `value` `[min, max]`
/// in 0..=1, `min_area` (pixels, 1..=width·height), `roi` `[x0, y0, x1, y1]` (half-open,
/// inside the frame) or null.
pub fn marker_spec(
    obj: &Map<String, Value>,
    width: u16,
    height: u16,
) -> Result<(Marker, MarkerSpec), InputError> {
    only(
        obj,
        &["marker", "hue", "saturation", "value", "min_area", "roi"],
    )?;
    let m = marker(obj)?;
    let prefix = format!("markers.{}", marker_name(m));
    let hue = pair(obj, "hue", &prefix, 360.0, " (degrees)")?;
    let sat = pair(obj, "saturation", &prefix, 1.0, "")?;
    let val = pair(obj, "value", &prefix, 1.0, "")?;
    let area_field = format!("{prefix}.min_area");
    let min_area = integer(
        obj.get("min_area")
            .ok_or_else(|| InputError::new(&area_field, "missing (pixels)"))?,
        &area_field,
        1,
        u64::from(width) * u64::from(height),
    )? as u32;
    let roi_field = format!("{prefix}.roi");
    let roi = match obj.get("roi") {
        None | Some(Value::Null) => None,
        Some(v) => {
            let Some([x0, y0, x1, y1]) = v.as_array().map(Vec::as_slice) else {
                return Err(InputError::new(
                    &roi_field,
                    format!("{v} is not [x0, y0, x1, y1] or null"),
                ));
            };
            let (w, h) = (u64::from(width), u64::from(height));
            let r = Roi {
                x0: integer(x0, &roi_field, 0, w)? as u16,
                y0: integer(y0, &roi_field, 0, h)? as u16,
                x1: integer(x1, &roi_field, 0, w)? as u16,
                y1: integer(y1, &roi_field, 0, h)? as u16,
            };
            if r.x0 >= r.x1 || r.y0 >= r.y1 {
                return Err(InputError::new(
                    &roi_field,
                    format!("{v}: x0 must be less than x1 and y0 less than y1"),
                ));
            }
            Some(r)
        }
    };
    let spec = MarkerSpec {
        hsv: HsvRange {
            h_min: hue[0],
            h_max: hue[1],
            s_min: sat[0],
            s_max: sat[1],
            v_min: val[0],
            v_max: val[1],
        },
        roi,
        min_area,
    };
    if spec.hsv.s_min > spec.hsv.s_max {
        return Err(InputError::new(
            format!("{prefix}.saturation"),
            "min must not exceed max",
        ));
    }
    if spec.hsv.v_min > spec.hsv.v_max {
        return Err(InputError::new(
            format!("{prefix}.value"),
            "min must not exceed max",
        ));
    }
    Ok((m, spec))
}

/// A click from a propose body: `marker`, `x` and `y` (image pixels, inside the frame).
pub fn click(
    obj: &Map<String, Value>,
    width: u16,
    height: u16,
) -> Result<(Marker, u16, u16), InputError> {
    only(obj, &["marker", "x", "y"])?;
    let m = marker(obj)?;
    let coord = |key: &str, size: u16| -> Result<u16, InputError> {
        let v = obj
            .get(key)
            .ok_or_else(|| InputError::new(key, "missing (image pixels)"))?;
        match v.as_f64() {
            Some(c) if c.is_finite() && c >= 0.0 && c < f64::from(size) => Ok(c as u16),
            _ => Err(InputError::new(
                key,
                format!("{v} is not a pixel inside the {width}x{height} frame"),
            )),
        }
    };
    Ok((m, coord("x", width)?, coord("y", height)?))
}

#[cfg(test)]
mod tests;
