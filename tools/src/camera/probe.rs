//! `servo-tools camera probe [--device D] [--config FILE]`: what a V4L2 camera offers, and
//! whether the firmware can use it as configured.
//!
//! Owns: listing the device's formats, frame sizes and frame intervals (as a table), its
//! controls (type, range, step, default, current value, menu items), checking the config's
//! `[camera.controls]` against them, and the verdict ([`verdict`]: is YUYV at the configured
//! size and rate possible; if not, the nearest mode the core can take).
//! Never: changes a control or the format's setting for other programs beyond what
//! `VIDIOC_ENUM_*`/`QUERYCTRL`/`G_CTRL` do (all read-only), or streams.

// Without the `v4l` feature only the tests use the mode model and the verdict.
#![cfg_attr(not(feature = "v4l"), allow(dead_code))]

use super::{load, Failure};
use std::path::PathBuf;

/// Arguments of `servo-tools camera probe`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The V4L2 device (default: the config's camera.device, else /dev/video0).
    #[arg(long, value_name = "D")]
    pub device: Option<PathBuf>,
    /// The firmware's config file: its camera size, frame rate and controls are checked.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// The frame rates a mode offers.
#[derive(Clone, Debug, PartialEq)]
pub enum Rates {
    /// Discrete rates, frames per second.
    List(Vec<f64>),
    /// Any rate between these (a stepwise or continuous interval).
    Range(f64, f64),
}

impl Rates {
    /// The offered rate closest to `fps`.
    fn closest(&self, fps: f64) -> Option<f64> {
        match self {
            Rates::List(l) => l
                .iter()
                .copied()
                .min_by(|a, b| (a - fps).abs().total_cmp(&(b - fps).abs())),
            Rates::Range(lo, hi) => Some(fps.clamp(*lo, *hi)),
        }
    }

    fn describe(&self) -> String {
        match self {
            Rates::List(l) if l.is_empty() => "(rates not listed)".into(),
            Rates::List(l) => l
                .iter()
                .map(|r| {
                    format!("{r:.4}")
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string()
                })
                .collect::<Vec<_>>()
                .join(" "),
            Rates::Range(lo, hi) => format!("{lo:.2}..{hi:.2}"),
        }
    }
}

/// One format at one size.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    pub fourcc: String,
    pub width: u32,
    pub height: u32,
    pub rates: Rates,
}

/// What was asked: the config's size and rate, and the core's compile-time maximum size.
#[derive(Clone, Copy, Debug)]
pub struct Want {
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    pub max_width: u32,
    pub max_height: u32,
}

/// A rate within 1 % of the asked one counts (the firmware's open accepts the same).
fn rate_ok(rate: f64, fps: u32) -> bool {
    (rate - f64::from(fps)).abs() <= 0.01 * f64::from(fps)
}

/// The verdict, one line: possible, or the nearest usable YUYV mode (size within the core's
/// maximum and even width; nearest size first, then nearest rate), or none at all.
pub fn verdict(modes: &[Mode], want: Want) -> String {
    let asked = format!("YUYV {}x{} at {} fps", want.width, want.height, want.fps);
    let exact = modes.iter().any(|m| {
        m.fourcc == "YUYV"
            && m.width == want.width
            && m.height == want.height
            && m.rates
                .closest(f64::from(want.fps))
                .is_some_and(|r| rate_ok(r, want.fps))
    });
    if exact {
        return format!("verdict: {asked} is possible: the configured mode works");
    }
    let usable = modes.iter().filter(|m| {
        m.fourcc == "YUYV"
            && m.width <= want.max_width
            && m.height <= want.max_height
            && m.width % 2 == 0
            && m.width > 0
            && m.height > 0
    });
    let best = usable
        .filter_map(|m| m.rates.closest(f64::from(want.fps)).map(|r| (m, r)))
        .min_by(|(a, ra), (b, rb)| {
            let size = |m: &Mode| m.width.abs_diff(want.width) + m.height.abs_diff(want.height);
            size(a).cmp(&size(b)).then(
                (ra - f64::from(want.fps))
                    .abs()
                    .total_cmp(&(rb - f64::from(want.fps)).abs()),
            )
        });
    match best {
        Some((m, r)) => format!(
            "verdict: {asked} is NOT possible; nearest usable mode: YUYV {}x{} at {} fps \
             (set camera.width = {}, camera.height = {}, camera.frame_rate = {:.0})",
            m.width,
            m.height,
            Rates::List(vec![r]).describe(),
            m.width,
            m.height,
            r.round().max(1.0)
        ),
        None => format!(
            "verdict: {asked} is NOT possible, and the camera offers no YUYV mode the core can \
             take (even width, at most {}x{}): this camera cannot be used",
            want.max_width, want.max_height
        ),
    }
}

/// Runs `servo-tools camera probe`.
pub fn run(args: Args) -> Result<(), Failure> {
    let cfg = load(args.config.as_deref())?;
    let device = args
        .device
        .clone()
        .unwrap_or_else(|| PathBuf::from(&cfg.camera.device));
    let want = Want {
        width: u32::from(cfg.camera.width),
        height: u32::from(cfg.camera.height),
        fps: cfg.camera.frame_rate,
        max_width: u32::from(servo::perception::MAX_WIDTH),
        max_height: u32::from(servo::perception::MAX_HEIGHT),
    };
    v4l::probe(&device, &cfg, want)
}

#[cfg(not(feature = "v4l"))]
mod v4l {
    use super::{Failure, Want};
    use servo::config::Config;
    use std::path::Path;

    pub fn probe(device: &Path, _cfg: &Config, _want: Want) -> Result<(), Failure> {
        Err(Failure::input(format!(
            "cannot probe {}: this servo-tools was built without the `v4l` feature \
             (cargo build -p servo-tools --features v4l)",
            device.display()
        )))
    }
}

#[cfg(feature = "v4l")]
mod v4l {
    use super::{verdict, Failure, Mode, Rates, Want};
    use servo::config::Config;
    use servo_hal::camera_controls::{self, ControlInfo};
    use std::path::Path;
    use v4l::frameinterval::FrameIntervalEnum;
    use v4l::framesize::FrameSizeEnum;
    use v4l::video::Capture;
    use v4l::Device;

    fn fps(f: v4l::Fraction) -> f64 {
        f64::from(f.denominator) / f64::from(f.numerator.max(1))
    }

    fn rates(dev: &Device, fourcc: v4l::FourCC, w: u32, h: u32) -> Rates {
        let Ok(list) = dev.enum_frameintervals(fourcc, w, h) else {
            return Rates::List(Vec::new());
        };
        let mut out = Vec::new();
        for i in list {
            match i.interval {
                FrameIntervalEnum::Discrete(f) => out.push(fps(f)),
                // The longest interval is the lowest rate.
                FrameIntervalEnum::Stepwise(s) => return Rates::Range(fps(s.max), fps(s.min)),
            }
        }
        Rates::List(out)
    }

    fn modes(dev: &Device, want: Want) -> Result<Vec<Mode>, std::io::Error> {
        let mut out = Vec::new();
        for f in dev.enum_formats()? {
            let fourcc = f.fourcc.str().unwrap_or("????").to_string();
            let mut sizes = Vec::new();
            for s in dev.enum_framesizes(f.fourcc).unwrap_or_default() {
                match s.size {
                    FrameSizeEnum::Discrete(d) => sizes.push((d.width, d.height)),
                    FrameSizeEnum::Stepwise(st) => {
                        // A range of sizes: its ends, and the configured size if it is in it.
                        sizes.push((st.min_width, st.min_height));
                        let sw = st.step_width.max(1);
                        let sh = st.step_height.max(1);
                        if (st.min_width..=st.max_width).contains(&want.width)
                            && (st.min_height..=st.max_height).contains(&want.height)
                            && (want.width - st.min_width) % sw == 0
                            && (want.height - st.min_height) % sh == 0
                        {
                            sizes.push((want.width, want.height));
                        }
                        sizes.push((st.max_width, st.max_height));
                    }
                }
            }
            for (w, h) in sizes {
                out.push(Mode {
                    fourcc: fourcc.clone(),
                    width: w,
                    height: h,
                    rates: rates(dev, f.fourcc, w, h),
                });
            }
        }
        Ok(out)
    }

    fn flags(c: &ControlInfo) -> String {
        let mut f = Vec::new();
        for (bit, name) in [
            (camera_controls::FLAG_DISABLED, "disabled"),
            (camera_controls::FLAG_READ_ONLY, "read-only"),
            (camera_controls::FLAG_INACTIVE, "inactive"),
            (camera_controls::FLAG_WRITE_ONLY, "write-only"),
        ] {
            if c.flags & bit != 0 {
                f.push(name);
            }
        }
        f.join(",")
    }

    pub fn probe(device: &Path, cfg: &Config, want: Want) -> Result<(), Failure> {
        let dev = Device::with_path(device)
            .map_err(|e| Failure::input(format!("cannot open {}: {e}", device.display())))?;
        let caps = dev.query_caps().map_err(|e| {
            Failure::input(format!(
                "{} is not a V4L2 device (VIDIOC_QUERYCAP: {e})",
                device.display()
            ))
        })?;
        println!(
            "device: {} driver {} card {} bus {}",
            device.display(),
            caps.driver,
            caps.card,
            caps.bus
        );
        let modes = modes(&dev, want).map_err(|e| {
            Failure::input(format!("{}: cannot list formats: {e}", device.display()))
        })?;
        println!();
        println!("{:<6} {:>11}  frame rates (fps)", "format", "size");
        for m in &modes {
            println!(
                "{:<6} {:>11}  {}",
                m.fourcc,
                format!("{}x{}", m.width, m.height),
                m.rates.describe()
            );
        }
        let listed = servo_hal::v4l_camera::list_controls(&dev).map_err(|e| {
            Failure::input(format!("{}: cannot list controls: {e}", device.display()))
        })?;
        println!();
        println!(
            "{:<34} {:<7} {:>8} {:>8} {:>5} {:>8} {:>8}  flags / menu",
            "control (config name)", "type", "min", "max", "step", "default", "current"
        );
        for (c, current) in &listed {
            let current = current.map_or_else(|| "-".to_string(), |v| v.to_string());
            let menu: Vec<String> = c.menu.iter().map(|(i, l)| format!("{i}={l}")).collect();
            println!(
                "{:<34} {:<7} {:>8} {:>8} {:>5} {:>8} {:>8}  {}{}{}",
                c.key(),
                c.kind.name(),
                c.minimum,
                c.maximum,
                c.step,
                c.default,
                current,
                flags(c),
                if menu.is_empty() || c.flags == 0 {
                    ""
                } else {
                    " "
                },
                menu.join(" ")
            );
        }
        let requests = cfg.camera.controls.requests().map_err(Failure::input)?;
        if !requests.is_empty() {
            println!();
            println!("configured controls (camera.controls):");
            for r in &requests {
                let controls: Vec<ControlInfo> = listed.iter().map(|(c, _)| c.clone()).collect();
                let what = match camera_controls::resolve(&r.name, &controls) {
                    None => "MISSING: the camera has no such control".to_string(),
                    Some(c) => match c.check_value(r.value) {
                        Ok(v) => format!("ok: {} = {v}", c.name),
                        Err(why) => format!("REFUSED: {} {why}", c.name),
                    },
                };
                println!(
                    "  {} = {}{}: {what}",
                    r.name,
                    r.value,
                    if r.optional { " (optional)" } else { "" }
                );
            }
        }
        println!();
        println!("{}", verdict(&modes, want));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mode(w: u32, h: u32, rates: Rates) -> Mode {
        Mode {
            fourcc: "YUYV".into(),
            width: w,
            height: h,
            rates,
        }
    }

    const WANT: Want = Want {
        width: 640,
        height: 480,
        fps: 30,
        max_width: 640,
        max_height: 480,
    };

    #[test]
    fn the_configured_mode_is_possible_when_listed() {
        let modes = [mode(640, 480, Rates::List(vec![30.0, 15.0]))];
        assert!(verdict(&modes, WANT).contains("is possible"));
        let modes = [mode(640, 480, Rates::Range(5.0, 30.0))];
        assert!(verdict(&modes, WANT).contains("is possible"));
    }

    #[test]
    fn otherwise_the_nearest_usable_mode_is_named() {
        // 640x480 only at 15 fps (a USB 2 camera's YUYV bandwidth), 1280x720 too big for the
        // core, MJPG not usable.
        let mut mjpg = mode(640, 480, Rates::List(vec![30.0]));
        mjpg.fourcc = "MJPG".into();
        let modes = [
            mjpg,
            mode(1280, 720, Rates::List(vec![30.0])),
            mode(640, 480, Rates::List(vec![15.0, 10.0])),
            mode(320, 240, Rates::List(vec![30.0])),
        ];
        let v = verdict(&modes, WANT);
        assert!(v.contains("NOT possible"), "{v}");
        assert!(
            v.contains("nearest usable mode: YUYV 640x480 at 15 fps"),
            "{v}"
        );
        let v = verdict(&modes[..2], WANT);
        assert!(v.contains("cannot be used"), "{v}");
    }
}
