//! `[camera.controls]` of the servo config: the V4L2 controls by name, and their check.
//!
//! Owns: [`CameraControlsConfig`] and its conversion to the camera's control requests, every
//! name and value checked with an error naming `camera.controls.<name>`.
//! Never: touches a device (the V4L2 camera sets the controls when it opens).
use std::prelude::rust_2021::*;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use servo_hal::camera_controls::{self, ControlRequest};

/// `[camera.controls]`: V4L2 controls written when the camera is opened, read back and
/// logged, by the driver's name as `v4l2-ctl --list-ctrls` prints it (any case; the names
/// older and newer kernels give the same control are aliases: `exposure_auto` is
/// `auto_exposure`, `exposure_absolute` is `exposure_time_absolute`,
/// `white_balance_temperature_auto` is `white_balance_automatic`). Each is `name = value`
/// (required: missing or refused, servo exits 2 naming it) or
/// `name = { value = N, optional = true }` (a warning). Automatic modes are written first.
/// `servo-tools camera probe` lists a camera's controls with their ranges.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(transparent)]
pub struct CameraControlsConfig(pub BTreeMap<String, toml::Value>);

impl CameraControlsConfig {
    /// The controls as requests, each name and value checked (errors name
    /// `camera.controls.<name>`).
    pub fn requests(&self) -> Result<Vec<ControlRequest>, String> {
        let mut out: Vec<ControlRequest> = Vec::with_capacity(self.0.len());
        for (name, v) in &self.0 {
            // Escaped: a quoted TOML key may hold any character, a line break included, and
            // errors are one line.
            camera_controls::check_name(name)
                .map_err(|e| format!("camera.controls.{}: {e}", name.escape_debug()))?;
            let key = format!("camera.controls.{name}");
            let shape = |got: &toml::Value| {
                format!(
                    "{key}: expected an integer (`{name} = 1`) or \
                     `{name} = {{ value = 1, optional = true }}`, got a TOML {}",
                    got.type_str()
                )
            };
            let (value, optional) = match v {
                toml::Value::Integer(i) => (*i, false),
                toml::Value::Boolean(b) => (i64::from(*b), false),
                toml::Value::Table(t) => {
                    if let Some(extra) = t.keys().find(|k| *k != "value" && *k != "optional") {
                        return Err(format!(
                            "{key}: unknown key `{}` (known: value, optional)",
                            extra.escape_debug()
                        ));
                    }
                    let value = match t.get("value") {
                        Some(toml::Value::Integer(i)) => *i,
                        Some(toml::Value::Boolean(b)) => i64::from(*b),
                        Some(other) => return Err(shape(other)),
                        None => {
                            return Err(format!(
                            "{key}: `value` missing (`{name} = {{ value = 1, optional = true }}`)"
                        ))
                        }
                    };
                    let optional = match t.get("optional") {
                        None => false,
                        Some(toml::Value::Boolean(b)) => *b,
                        Some(_) => return Err(format!("{key}.optional: expected true or false")),
                    };
                    (value, optional)
                }
                other => return Err(shape(other)),
            };
            if i32::try_from(value).is_err() {
                return Err(format!(
                    "{key}: {value} is outside the range of a V4L2 control ({}..={})",
                    i32::MIN,
                    i32::MAX
                ));
            }
            if let Some(other) = out
                .iter()
                .find(|r| camera_controls::same_control(&r.name, name))
            {
                return Err(format!(
                    "{key}: the same control as camera.controls.{} (one name per control)",
                    other.name
                ));
            }
            out.push(ControlRequest {
                name: name.clone(),
                value,
                optional,
            });
        }
        Ok(out)
    }
}
