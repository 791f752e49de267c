//! V4L2 camera controls by name: the names (and their aliases across kernel versions), the
//! kernel's control structures and the four ioctls that list, read and write them.
//!
//! Owns: turning a control name as a person writes it (`exposure_auto`,
//! `White Balance Temperature, Auto`) into the driver's control (by the driver's queried name,
//! case-insensitive, with the common aliases and the standard control id), checking a value
//! against the driver's range before anything is written, the order in which controls are
//! written (automatic modes first), and `VIDIOC_QUERYCTRL` / `VIDIOC_QUERYMENU` /
//! `VIDIOC_G_CTRL` / `VIDIOC_S_CTRL` through `nix` on a borrowed device fd.
//! Never: opens, streams or closes a device, or decides what a refused control means for a
//! run (the camera and its caller do).
//!
//! Why not `v4l::Device::set_control`: v4l 0.14.0 writes every control through
//! `VIDIOC_S_EXT_CTRLS` with `v4l2_ext_control.size = 8` for integer and boolean controls.
//! The kernel ABI says `size` is 0 for every control that is not a pointer control (a nonzero
//! size means "the payload is behind a pointer"); upstream fixed this (libv4l-rs PR #76,
//! commit b7a5001) after 0.14.0, in no released version. The kernel's control framework
//! happens to ignore `size` for integer controls, but uvcvideo has its own handler and nothing
//! promises every driver does the same. v4l 0.14.0's `query_controls` can also panic on a
//! control type it does not know (libv4l-rs issue #98). `VIDIOC_S_CTRL` with the 8-byte
//! `v4l2_control` (id, value) has no size field to get wrong, so this module uses it; the
//! layout of the structures is asserted against the kernel's in the tests below.
//!
//! Compiled with `std` (not only `v4l`): nothing here needs the `v4l` crate, so the names, the
//! value checks and the structure layouts are tested in every build.
use std::format;
use std::io;
use std::os::fd::{AsRawFd, BorrowedFd};
use std::string::{String, ToString};
use std::vec::Vec;

/// `struct v4l2_control` (videodev2.h): 8 bytes, id@0, value@4.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct V4l2Control {
    pub id: u32,
    pub value: i32,
}

/// `struct v4l2_queryctrl` (videodev2.h): 68 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct V4l2QueryCtrl {
    pub id: u32,
    pub type_: u32,
    pub name: [u8; 32],
    pub minimum: i32,
    pub maximum: i32,
    pub step: i32,
    pub default_value: i32,
    pub flags: u32,
    pub reserved: [u32; 2],
}

/// `struct v4l2_querymenu` (videodev2.h, `__attribute__((packed))`): 44 bytes; the 32-byte
/// union holds the item's name (menus) or its `__s64` value (integer menus).
#[repr(C, packed)]
#[derive(Clone, Copy)]
pub struct V4l2QueryMenu {
    pub id: u32,
    pub index: u32,
    pub name_or_value: [u8; 32],
    pub reserved: u32,
}

nix::ioctl_readwrite!(vidioc_g_ctrl, b'V', 27, V4l2Control);
nix::ioctl_readwrite!(vidioc_s_ctrl, b'V', 28, V4l2Control);
nix::ioctl_readwrite!(vidioc_queryctrl, b'V', 36, V4l2QueryCtrl);
nix::ioctl_readwrite!(vidioc_querymenu, b'V', 37, V4l2QueryMenu);

/// `V4L2_CTRL_FLAG_NEXT_CTRL`: QUERYCTRL answers the next control after `id`.
const FLAG_NEXT_CTRL: u32 = 0x8000_0000;
/// `V4L2_CTRL_FLAG_DISABLED`.
pub const FLAG_DISABLED: u32 = 0x0001;
/// `V4L2_CTRL_FLAG_READ_ONLY`.
pub const FLAG_READ_ONLY: u32 = 0x0004;
/// `V4L2_CTRL_FLAG_INACTIVE` (e.g. the exposure time while exposure is automatic).
pub const FLAG_INACTIVE: u32 = 0x0010;
/// `V4L2_CTRL_FLAG_WRITE_ONLY`.
pub const FLAG_WRITE_ONLY: u32 = 0x0040;

/// A control's type (`enum v4l2_ctrl_type`); only the first four are set through S_CTRL.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlKind {
    Integer,
    Boolean,
    Menu,
    IntegerMenu,
    /// Button, 64-bit integer, string, bitmask, compound: listed, never set here.
    Other(u32),
}

impl ControlKind {
    fn from_raw(t: u32) -> ControlKind {
        match t {
            1 => ControlKind::Integer,
            2 => ControlKind::Boolean,
            3 => ControlKind::Menu,
            9 => ControlKind::IntegerMenu,
            other => ControlKind::Other(other),
        }
    }

    /// A short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            ControlKind::Integer => "int",
            ControlKind::Boolean => "bool",
            ControlKind::Menu => "menu",
            ControlKind::IntegerMenu => "intmenu",
            ControlKind::Other(4) => "button",
            ControlKind::Other(5) => "int64",
            ControlKind::Other(7) => "string",
            ControlKind::Other(8) => "bitmask",
            ControlKind::Other(_) => "other",
        }
    }
}

/// One control as the driver describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ControlInfo {
    pub id: u32,
    /// The driver's name, e.g. `Exposure (Absolute)`.
    pub name: String,
    pub kind: ControlKind,
    pub minimum: i32,
    pub maximum: i32,
    pub step: i32,
    pub default: i32,
    pub flags: u32,
    /// Menu items (index, label), menus only.
    pub menu: Vec<(u32, String)>,
}

impl ControlInfo {
    /// The name in the form configs use: [`normalise`] of the driver's name.
    pub fn key(&self) -> String {
        normalise(&self.name)
    }

    /// Checks `value` against the type, range, step and menu; the value as the ioctl takes it.
    pub fn check_value(&self, value: i64) -> Result<i32, String> {
        if let ControlKind::Other(_) = self.kind {
            return Err(format!(
                "is a {} control, which cannot be set by value",
                self.kind.name()
            ));
        }
        if self.flags & FLAG_READ_ONLY != 0 {
            return Err("is read-only".into());
        }
        if self.flags & FLAG_DISABLED != 0 {
            return Err("is disabled by the driver".into());
        }
        let v = i32::try_from(value)
            .map_err(|_| format!("{value} is outside the i32 range of a V4L2 control"))?;
        if v < self.minimum || v > self.maximum {
            return Err(format!(
                "{v} is outside the driver's range {}..={}",
                self.minimum, self.maximum
            ));
        }
        if matches!(self.kind, ControlKind::Integer) && self.step > 1 {
            let off = i64::from(v) - i64::from(self.minimum);
            if off % i64::from(self.step) != 0 {
                return Err(format!(
                    "{v} is not on the driver's step {} from {}",
                    self.step, self.minimum
                ));
            }
        }
        if matches!(self.kind, ControlKind::Menu | ControlKind::IntegerMenu)
            && !self.menu.is_empty()
            && !self.menu.iter().any(|(i, _)| i64::from(*i) == i64::from(v))
        {
            let items: Vec<String> = self
                .menu
                .iter()
                .map(|(i, label)| format!("{i} = {label}"))
                .collect();
            return Err(format!(
                "{v} is not an item of the menu ({})",
                items.join(", ")
            ));
        }
        Ok(v)
    }
}

/// A control name as configs write it: lowercase, every run of other characters than
/// letters and digits one `_`, none at the ends (as v4l2-ctl names them):
/// `Exposure (Absolute)` → `exposure_absolute`, `White Balance, Automatic` →
/// `white_balance_automatic`.
pub fn normalise(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut gap = false;
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            if gap && !out.is_empty() {
                out.push('_');
            }
            gap = false;
            out.push(c.to_ascii_lowercase());
        } else {
            gap = true;
        }
    }
    out
}

/// The standard controls a servo camera sets, with the names kernels have given them (the
/// uvcvideo names of older kernels first, then the control framework's) and their id.
const ALIASES: &[(u32, &[&str])] = &[
    (0x009a_0901, &["exposure_auto", "auto_exposure"]),
    (
        0x009a_0902,
        &["exposure_absolute", "exposure_time_absolute"],
    ),
    (
        0x009a_0903,
        &["exposure_auto_priority", "exposure_dynamic_framerate"],
    ),
    (
        0x0098_090c,
        &[
            "white_balance_temperature_auto",
            "white_balance_automatic",
            "auto_white_balance",
        ],
    ),
    (0x0098_091a, &["white_balance_temperature"]),
    (0x0098_0918, &["power_line_frequency"]),
    (0x0098_0913, &["gain"]),
    (0x0098_0900, &["brightness"]),
    (0x0098_0901, &["contrast"]),
    (0x0098_0902, &["saturation"]),
    (0x0098_0903, &["hue"]),
    (0x0098_091b, &["sharpness"]),
    (0x0098_091c, &["backlight_compensation"]),
    (0x009a_090c, &["focus_auto", "focus_automatic_continuous"]),
    (0x009a_090a, &["focus_absolute"]),
];

/// Controls that switch an automatic mode: written before the others, since a manual value
/// (exposure time, colour temperature, focus) is inactive, and may be refused, while its
/// automatic mode is on.
const MODE_IDS: [u32; 4] = [0x009a_0901, 0x009a_0903, 0x0098_090c, 0x009a_090c];

/// The alias group (standard id, names) of a normalised name.
fn group_of(key: &str) -> Option<(u32, &'static [&'static str])> {
    ALIASES
        .iter()
        .copied()
        .find(|(_, names)| names.contains(&key))
}

/// Checks a configured control name: letters, digits and `_` (any case), 1..=31 characters
/// (the kernel's names have at most 31).
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > 31 {
        return Err("a control name has 1 to 31 characters".into());
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(
            "a control name has only letters, digits and `_` (write `Exposure (Absolute)` as \
             exposure_absolute)"
                .into(),
        );
    }
    Ok(())
}

/// Two configured names that mean the same control (`exposure_auto` and `auto_exposure`).
pub fn same_control(a: &str, b: &str) -> bool {
    let (a, b) = (normalise(a), normalise(b));
    a == b || matches!((group_of(&a), group_of(&b)), (Some((x, _)), Some((y, _))) if x == y)
}

/// The driver's control for a configured name: the driver's own name (normalised) first, then
/// an alias of it, then the standard id of its alias group.
pub fn resolve<'a>(wanted: &str, controls: &'a [ControlInfo]) -> Option<&'a ControlInfo> {
    let key = normalise(wanted);
    if let Some(c) = controls.iter().find(|c| c.key() == key) {
        return Some(c);
    }
    let (id, names) = group_of(&key)?;
    controls
        .iter()
        .find(|c| names.contains(&c.key().as_str()))
        .or_else(|| controls.iter().find(|c| c.id == id))
}

/// One control the config asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ControlRequest {
    /// As configured, e.g. `exposure_absolute`.
    pub name: String,
    pub value: i64,
    /// Missing or refused is a warning, not an error.
    pub optional: bool,
}

/// What became of one request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ControlOutcome {
    /// Written; `read_back` is what G_CTRL answered afterwards.
    Set {
        name: String,
        driver_name: String,
        asked: i32,
        read_back: i32,
    },
    /// The driver has no such control.
    Missing { name: String, optional: bool },
    /// The value was checked out, the write failed, or the driver kept another value.
    Refused {
        name: String,
        optional: bool,
        reason: String,
    },
}

impl ControlOutcome {
    /// A required control that is missing or refused.
    pub fn is_failure(&self) -> bool {
        matches!(
            self,
            ControlOutcome::Missing {
                optional: false,
                ..
            } | ControlOutcome::Refused {
                optional: false,
                ..
            }
        )
    }
}

impl core::fmt::Display for ControlOutcome {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ControlOutcome::Set {
                name,
                driver_name,
                asked,
                read_back,
            } => write!(
                f,
                "camera.controls.{name} ({driver_name}) = {read_back} (asked {asked})"
            ),
            ControlOutcome::Missing { name, optional } => write!(
                f,
                "camera.controls.{name}: the camera has no such control{} (see servo-tools \
                 camera probe)",
                if *optional {
                    ", skipped (optional)"
                } else {
                    ""
                }
            ),
            ControlOutcome::Refused {
                name,
                optional,
                reason,
            } => write!(
                f,
                "camera.controls.{name}: {reason}{}",
                if *optional {
                    ", skipped (optional)"
                } else {
                    ""
                }
            ),
        }
    }
}

/// The order requests are written in: automatic-mode switches first, then the config's order.
pub fn write_order(requests: &[ControlRequest]) -> Vec<&ControlRequest> {
    let is_mode = |r: &&ControlRequest| {
        group_of(&normalise(&r.name)).is_some_and(|(id, _)| MODE_IDS.contains(&id))
    };
    let mut out: Vec<&ControlRequest> = requests.iter().filter(is_mode).collect();
    out.extend(requests.iter().filter(|r| !is_mode(r)));
    out
}

/// Every control of the device (`VIDIOC_QUERYCTRL` with `NEXT_CTRL`; class headings left
/// out), with menu items.
pub fn query_all(fd: BorrowedFd<'_>) -> io::Result<Vec<ControlInfo>> {
    let mut out = Vec::new();
    let mut id = 0u32;
    // The kernel has at most a few hundred controls per device; the bound only guards against
    // a driver that answers the same id forever.
    for _ in 0..4096 {
        let mut q = V4l2QueryCtrl {
            id: id | FLAG_NEXT_CTRL,
            type_: 0,
            name: [0; 32],
            minimum: 0,
            maximum: 0,
            step: 0,
            default_value: 0,
            flags: 0,
            reserved: [0; 2],
        };
        // SAFETY: `q` is a live, writable `v4l2_queryctrl` of the kernel's layout (asserted in
        // the tests); the kernel reads and writes only its 68 bytes.
        match unsafe { vidioc_queryctrl(fd.as_raw_fd(), &mut q) } {
            Ok(_) => {}
            // EINVAL: no control after `id` (the end of the list).
            Err(nix::errno::Errno::EINVAL) => return Ok(out),
            Err(e) => return Err(io::Error::from(e)),
        }
        if id != 0 && q.id <= id {
            return Ok(out);
        }
        id = q.id;
        let kind = ControlKind::from_raw(q.type_);
        // Type 6 is a class heading ("Camera Controls"), not a control.
        if kind == ControlKind::Other(6) {
            continue;
        }
        let mut info = ControlInfo {
            id: q.id,
            name: c_name(&q.name),
            kind,
            minimum: q.minimum,
            maximum: q.maximum,
            step: q.step,
            default: q.default_value,
            flags: q.flags,
            menu: Vec::new(),
        };
        if matches!(kind, ControlKind::Menu | ControlKind::IntegerMenu) && q.minimum >= 0 {
            for index in q.minimum..=q.maximum.min(q.minimum.saturating_add(64)) {
                let index = index as u32;
                let mut m = V4l2QueryMenu {
                    id: q.id,
                    index,
                    name_or_value: [0; 32],
                    reserved: 0,
                };
                // SAFETY: as above, for the 44-byte packed `v4l2_querymenu`.
                if unsafe { vidioc_querymenu(fd.as_raw_fd(), &mut m) }.is_ok() {
                    let bytes = m.name_or_value;
                    let label = if kind == ControlKind::Menu {
                        c_name(&bytes)
                    } else {
                        let mut v = [0u8; 8];
                        v.copy_from_slice(&bytes[..8]);
                        i64::from_ne_bytes(v).to_string()
                    };
                    info.menu.push((index, label));
                }
            }
        }
        out.push(info);
    }
    Ok(out)
}

fn c_name(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// `VIDIOC_G_CTRL`: the control's current value.
pub fn get(fd: BorrowedFd<'_>, id: u32) -> io::Result<i32> {
    let mut c = V4l2Control { id, value: 0 };
    // SAFETY: `c` is a live, writable `v4l2_control` of the kernel's 8-byte layout.
    unsafe { vidioc_g_ctrl(fd.as_raw_fd(), &mut c) }.map_err(io::Error::from)?;
    Ok(c.value)
}

/// `VIDIOC_S_CTRL`: writes the value (the driver may adjust it; read it back with [`get`]).
pub fn set(fd: BorrowedFd<'_>, id: u32, value: i32) -> io::Result<()> {
    let mut c = V4l2Control { id, value };
    // SAFETY: as in `get`.
    unsafe { vidioc_s_ctrl(fd.as_raw_fd(), &mut c) }.map_err(io::Error::from)?;
    Ok(())
}

/// Writes every request (in [`write_order`]), reads each back, and says what became of it.
/// Never stops early: every control is tried and reported; the caller decides.
pub fn apply(
    fd: BorrowedFd<'_>,
    controls: &[ControlInfo],
    requests: &[ControlRequest],
) -> Vec<ControlOutcome> {
    let mut out = Vec::with_capacity(requests.len());
    for r in write_order(requests) {
        let Some(info) = resolve(&r.name, controls) else {
            out.push(ControlOutcome::Missing {
                name: r.name.clone(),
                optional: r.optional,
            });
            continue;
        };
        let refused = |reason: String| ControlOutcome::Refused {
            name: r.name.clone(),
            optional: r.optional,
            reason,
        };
        let value = match info.check_value(r.value) {
            Ok(v) => v,
            Err(why) => {
                out.push(refused(format!("{} {why}", info.name)));
                continue;
            }
        };
        if let Err(e) = set(fd, info.id, value) {
            out.push(refused(format!(
                "the driver refused {} = {value}: {e}",
                info.name
            )));
            continue;
        }
        match get(fd, info.id) {
            Ok(read_back) if read_back == value => out.push(ControlOutcome::Set {
                name: r.name.clone(),
                driver_name: info.name.clone(),
                asked: value,
                read_back,
            }),
            Ok(read_back) => out.push(refused(format!(
                "{} was set to {value} but reads back {read_back}",
                info.name
            ))),
            // A write-only control cannot be read back: trust the accepted write.
            Err(_) if info.flags & FLAG_WRITE_ONLY != 0 => out.push(ControlOutcome::Set {
                name: r.name.clone(),
                driver_name: info.name.clone(),
                asked: value,
                read_back: value,
            }),
            Err(e) => out.push(refused(format!(
                "{} cannot be read back after writing {value}: {e}",
                info.name
            ))),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};
    use std::vec;

    fn info(id: u32, name: &str, kind: ControlKind, min: i32, max: i32, step: i32) -> ControlInfo {
        ControlInfo {
            id,
            name: name.into(),
            kind,
            minimum: min,
            maximum: max,
            step,
            default: min,
            flags: 0,
            menu: Vec::new(),
        }
    }

    /// The kernel's layouts (x86_64 and every LP64/ILP32 Linux ABI: only u32/i32 fields, and
    /// `v4l2_querymenu` is packed), from compiling against videodev2.h with offsetof/sizeof.
    /// With no camera attached this is what keeps the control-setting code honest: the ioctl
    /// numbers encode the structure size, and the driver reads the fields at these offsets.
    #[test]
    fn control_structures_match_the_kernel_layout() {
        assert_eq!(size_of::<V4l2Control>(), 8);
        assert_eq!(offset_of!(V4l2Control, id), 0);
        assert_eq!(offset_of!(V4l2Control, value), 4);
        assert_eq!(size_of::<V4l2QueryCtrl>(), 68);
        assert_eq!(offset_of!(V4l2QueryCtrl, type_), 4);
        assert_eq!(offset_of!(V4l2QueryCtrl, name), 8);
        assert_eq!(offset_of!(V4l2QueryCtrl, minimum), 40);
        assert_eq!(offset_of!(V4l2QueryCtrl, default_value), 52);
        assert_eq!(offset_of!(V4l2QueryCtrl, flags), 56);
        assert_eq!(size_of::<V4l2QueryMenu>(), 44);
        assert_eq!(offset_of!(V4l2QueryMenu, index), 4);
        assert_eq!(offset_of!(V4l2QueryMenu, name_or_value), 8);
        // The request codes nix computes from these sizes are videodev2.h's.
        assert_eq!(
            nix::request_code_readwrite!(b'V', 27, size_of::<V4l2Control>()) as u64,
            0xc008_561b
        );
        assert_eq!(
            nix::request_code_readwrite!(b'V', 28, size_of::<V4l2Control>()) as u64,
            0xc008_561c
        );
        assert_eq!(
            nix::request_code_readwrite!(b'V', 36, size_of::<V4l2QueryCtrl>()) as u64,
            0xc044_5624
        );
        assert_eq!(
            nix::request_code_readwrite!(b'V', 37, size_of::<V4l2QueryMenu>()) as u64,
            0xc02c_5625
        );
    }

    /// The structure the `v4l` crate 0.14 passes to VIDIOC_S_EXT_CTRLS (bindgen's, from the
    /// build machine's videodev2.h): 20 bytes, packed, `size` at 4 — the field 0.14.0 sets to
    /// 8 for integer controls where the ABI wants 0. Documents why `set` above uses S_CTRL.
    #[cfg(feature = "v4l")]
    #[test]
    fn the_v4l_crates_ext_control_is_the_kernel_layout_with_the_size_field() {
        use v4l::v4l_sys::{v4l2_control, v4l2_ext_control, v4l2_ext_controls};
        assert_eq!(size_of::<v4l2_ext_control>(), 20);
        assert_eq!(offset_of!(v4l2_ext_control, id), 0);
        assert_eq!(offset_of!(v4l2_ext_control, size), 4);
        assert_eq!(offset_of!(v4l2_ext_control, reserved2), 8);
        assert_eq!(offset_of!(v4l2_ext_control, __bindgen_anon_1), 12);
        assert_eq!(size_of::<v4l2_ext_controls>(), 32);
        assert_eq!(offset_of!(v4l2_ext_controls, controls), 24);
        // Ours and the header's agree.
        assert_eq!(size_of::<v4l2_control>(), size_of::<V4l2Control>());
        assert_eq!(
            size_of::<v4l::v4l_sys::v4l2_queryctrl>(),
            size_of::<V4l2QueryCtrl>()
        );
        assert_eq!(
            size_of::<v4l::v4l_sys::v4l2_querymenu>(),
            size_of::<V4l2QueryMenu>()
        );
        assert_eq!(
            offset_of!(v4l2_control, value),
            offset_of!(V4l2Control, value)
        );
    }

    #[test]
    fn driver_names_normalise_as_v4l2_ctl_prints_them() {
        assert_eq!(normalise("Exposure, Auto"), "exposure_auto");
        assert_eq!(normalise("Exposure (Absolute)"), "exposure_absolute");
        assert_eq!(
            normalise("White Balance Temperature, Auto"),
            "white_balance_temperature_auto"
        );
        assert_eq!(
            normalise("Exposure Time, Absolute"),
            "exposure_time_absolute"
        );
        assert_eq!(normalise("  Gain "), "gain");
        assert_eq!(normalise("EXPOSURE_AUTO"), "exposure_auto");
    }

    fn old_uvc() -> Vec<ControlInfo> {
        vec![
            info(0x009a_0901, "Exposure, Auto", ControlKind::Menu, 0, 3, 1),
            info(
                0x009a_0902,
                "Exposure (Absolute)",
                ControlKind::Integer,
                3,
                2047,
                1,
            ),
            info(
                0x0098_090c,
                "White Balance Temperature, Auto",
                ControlKind::Boolean,
                0,
                1,
                1,
            ),
            info(0x0098_0913, "Gain", ControlKind::Integer, 0, 255, 1),
        ]
    }

    fn new_kernel() -> Vec<ControlInfo> {
        vec![
            info(0x009a_0901, "Auto Exposure", ControlKind::Menu, 0, 3, 1),
            info(
                0x009a_0902,
                "Exposure Time, Absolute",
                ControlKind::Integer,
                3,
                2047,
                1,
            ),
            info(
                0x0098_090c,
                "White Balance, Automatic",
                ControlKind::Boolean,
                0,
                1,
                1,
            ),
            // A driver-specific name for a standard id.
            info(0x0098_091a, "WB Temp", ControlKind::Integer, 2800, 6500, 10),
        ]
    }

    #[test]
    fn names_resolve_across_kernel_generations_case_insensitively() {
        for controls in [old_uvc(), new_kernel()] {
            for wanted in ["exposure_auto", "auto_exposure", "Exposure_Auto"] {
                assert_eq!(resolve(wanted, &controls).map(|c| c.id), Some(0x009a_0901));
            }
            for wanted in ["exposure_absolute", "exposure_time_absolute"] {
                assert_eq!(resolve(wanted, &controls).map(|c| c.id), Some(0x009a_0902));
            }
            assert_eq!(
                resolve("white_balance_temperature_auto", &controls).map(|c| c.id),
                Some(0x0098_090c)
            );
            assert_eq!(
                resolve("white_balance_automatic", &controls).map(|c| c.id),
                Some(0x0098_090c)
            );
            assert!(resolve("zoom_absolute", &controls).is_none());
        }
        assert_eq!(
            resolve("white_balance_temperature", &new_kernel()).map(|c| c.name.as_str()),
            Some("WB Temp"),
            "found by its standard id"
        );
        assert!(resolve("gain", &new_kernel()).is_none());
        assert!(same_control("exposure_auto", "AUTO_EXPOSURE"));
        assert!(!same_control("exposure_auto", "exposure_absolute"));
    }

    #[test]
    fn values_are_checked_against_the_drivers_range_step_and_menu() {
        let mut c = info(
            1,
            "White Balance Temperature",
            ControlKind::Integer,
            2800,
            6500,
            10,
        );
        assert_eq!(c.check_value(4000), Ok(4000));
        assert!(c.check_value(6510).unwrap_err().contains("2800..=6500"));
        assert!(c.check_value(4005).unwrap_err().contains("step 10"));
        assert!(c.check_value(1 << 40).unwrap_err().contains("i32 range"));
        c.flags = FLAG_READ_ONLY;
        assert!(c.check_value(4000).unwrap_err().contains("read-only"));
        let mut m = info(2, "Exposure, Auto", ControlKind::Menu, 0, 3, 1);
        m.menu = vec![
            (1, "Manual Mode".into()),
            (3, "Aperture Priority Mode".into()),
        ];
        assert_eq!(m.check_value(1), Ok(1));
        let e = m.check_value(2).unwrap_err();
        assert!(e.contains("1 = Manual Mode"), "{e}");
        let b = info(3, "Do White Balance", ControlKind::Other(4), 0, 0, 0);
        assert!(b.check_value(0).unwrap_err().contains("button"));
    }

    #[test]
    fn automatic_modes_are_written_first() {
        let r = |name: &str| ControlRequest {
            name: name.into(),
            value: 0,
            optional: false,
        };
        let reqs = [
            r("exposure_absolute"),
            r("gain"),
            r("white_balance_automatic"),
            r("auto_exposure"),
        ];
        let order: Vec<&str> = write_order(&reqs).iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            order,
            [
                "white_balance_automatic",
                "auto_exposure",
                "exposure_absolute",
                "gain"
            ]
        );
    }

    #[test]
    fn configured_names_are_checked() {
        assert!(check_name("exposure_absolute").is_ok());
        assert!(check_name("").is_err());
        assert!(check_name("Exposure (Absolute)")
            .unwrap_err()
            .contains("exposure_absolute"));
        assert!(check_name(&"x".repeat(32)).is_err());
    }

    /// The ioctls on a file that is not a V4L2 device fail with the kernel's error (ENOTTY),
    /// and `apply` reports every request as refused, required or not, without stopping.
    #[test]
    fn ioctls_on_a_non_v4l2_file_are_refused_not_fatal() {
        let f = std::fs::File::open("/dev/null").expect("/dev/null");
        use std::os::fd::AsFd;
        let fd = f.as_fd();
        let e = query_all(fd).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(nix::libc::ENOTTY), "{e}");
        assert!(get(fd, 0x0098_0913).is_err());
        assert!(set(fd, 0x0098_0913, 1).is_err());
        let reqs = [
            ControlRequest {
                name: "gain".into(),
                value: 10,
                optional: true,
            },
            ControlRequest {
                name: "exposure_auto".into(),
                value: 1,
                optional: false,
            },
            ControlRequest {
                name: "focus_absolute".into(),
                value: 1,
                optional: false,
            },
        ];
        let out = apply(fd, &old_uvc(), &reqs);
        assert_eq!(out.len(), 3);
        assert!(
            matches!(&out[0], ControlOutcome::Refused { name, optional: false, .. } if name == "exposure_auto")
        );
        assert!(out[0].is_failure());
        assert!(
            matches!(&out[1], ControlOutcome::Refused { name, optional: true, .. } if name == "gain")
        );
        assert!(!out[1].is_failure());
        assert!(
            out[1].to_string().contains("skipped (optional)"),
            "{}",
            out[1]
        );
        assert!(matches!(
            &out[2],
            ControlOutcome::Missing {
                optional: false,
                ..
            }
        ));
        assert!(out[2]
            .to_string()
            .contains("camera.controls.focus_absolute"));
    }
}
