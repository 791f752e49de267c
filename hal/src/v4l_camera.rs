//! The real camera: a V4L2 capture device through the `v4l` crate, as a [`FrameSource`].
//!
//! Owns: opening the device, checking it can capture and stream, negotiating YUYV at the
//! requested size (and frame rate, if asked) with an error that says what the driver offered
//! instead, setting the configured controls at open (through [`crate::camera_controls`]; a
//! required one missing or refused fails the open, each outcome is kept for the caller to
//! log), memory-mapped streaming (buffers mapped once at open), turning each dequeued buffer
//! into a [`Frame`] with the driver's sequence number and timestamp, and stopping the stream
//! without a panic.
//! Never: converts or copies pixels (the frame borrows the mapped buffer until the next call),
//! allocates per frame, or hands out a buffer the driver flagged as corrupt or short (those
//! are [`V4lError::BadFrame`], which [`FrameSource::is_bad_frame`] reports as skippable).
//!
//! Timestamps: `t_us` is the driver's buffer timestamp in µs, which must come from
//! CLOCK_MONOTONIC (`V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`; any other clock is
//! [`V4lError::Clock`] on the first frame). Sequence: `Frame::seq` is the driver's buffer
//! sequence, so a frame the driver dropped shows as a gap.
//! Timeouts: the device fd is polled with the caller's timeout before a buffer is dequeued, so
//! a timeout never leaves the stream in a state the `v4l` crate would trip over (its own
//! dequeue timeout re-queues a buffer twice). A timeout before the very first frame (the
//! crate's own dequeue timeout, since a device that is not streaming cannot be polled) leaves
//! every buffer queued and none held: the stream is then turned off (`VIDIOC_STREAMOFF`
//! returns every buffer to the application) and the next call queues them all and turns it on
//! again, with the same mapped buffers. The earlier restart built a new stream
//! (`VIDIOC_REQBUFS`) while the old one was still streaming and mapped, which vb2 refuses
//! with EBUSY ("streaming active"), as do pre-vb2 drivers while buffers are mapped.
//!
//! Closing: the `v4l` crate's stream panics in its Drop when `VIDIOC_STREAMOFF` fails (any
//! errno but ENODEV), and its buffer arena when unmapping or freeing fails. Dropping a
//! [`V4lCamera`] therefore turns streaming off itself first: if that works, the crate's drop
//! repeats a STREAMOFF that cannot fail on a stopped queue and frees the buffers; if it fails,
//! the stream (mappings and its handle on the device) is deliberately leaked instead of
//! dropped — the kernel reclaims both when the process exits, which a camera failure leads
//! to anyway — so that a failing camera ends in a clean exit, never a panic (or an abort, if
//! the drop runs while unwinding). [`V4lCamera::close`] does the same and returns the error.

use crate::camera_controls::{self, ControlOutcome, ControlRequest};
use crate::link::{Frame, FrameSource, PixelFormat};
use std::format;
use std::io;
use std::mem::ManuallyDrop;
use std::os::fd::BorrowedFd;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::vec::Vec;
use v4l::buffer::{Flags, Type};
use v4l::capability::Flags as CapFlags;
use v4l::io::mmap::Stream;
use v4l::io::traits::{CaptureStream, Stream as _};
use v4l::video::capture::Parameters;
use v4l::video::Capture;
use v4l::{Device, Format, FourCC};

/// How to open the camera.
#[derive(Clone, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct V4lSettings {
    /// Device node, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// Frame width, pixels (even).
    pub width: u16,
    /// Frame height, pixels.
    pub height: u16,
    /// Memory-mapped buffers (2..=32).
    pub buffers: u32,
    /// Frames per second to ask for; `None` keeps the driver's setting.
    pub frame_rate: Option<u32>,
    /// Controls to set at open (the firmware's `[camera.controls]`).
    #[serde(skip)]
    pub controls: Vec<ControlRequest>,
}

impl Default for V4lSettings {
    fn default() -> Self {
        V4lSettings {
            device: PathBuf::from("/dev/video0"),
            width: 640,
            height: 480,
            buffers: 4,
            frame_rate: None,
            controls: Vec::new(),
        }
    }
}

/// What went wrong with the camera (the device path is named).
#[derive(Debug)]
pub enum V4lError {
    /// A setting is unusable.
    Settings {
        /// The key, e.g. `camera.width`.
        key: &'static str,
        /// Why.
        problem: String,
    },
    /// The device could not be opened or queried.
    Open {
        /// Device path.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The device is not a streaming video capture device.
    NotCapture {
        /// Device path.
        path: PathBuf,
        /// Driver and card name.
        device: String,
    },
    /// The driver cannot deliver what was asked.
    Format {
        /// Device path.
        path: PathBuf,
        /// What was asked, e.g. `640x480 YUYV`.
        wanted: String,
        /// What the driver chose instead and what it offers.
        offered: String,
    },
    /// A required control is missing or was refused (every failure, one per `; `).
    Control {
        /// Device path.
        path: PathBuf,
        /// What failed, each naming `camera.controls.<name>`.
        problem: String,
    },
    /// The driver's timestamps are not from CLOCK_MONOTONIC.
    Clock {
        /// Device path.
        path: PathBuf,
        /// The buffer's timestamp flags (`flags & V4L2_BUF_FLAG_TIMESTAMP_MASK`).
        flags: u32,
    },
    /// No frame within the timeout.
    Timeout {
        /// The timeout, µs.
        timeout_us: u32,
    },
    /// The driver returned a buffer flagged as corrupt or with the wrong size.
    BadFrame {
        /// Driver sequence number.
        seq: u32,
        /// Bytes in the buffer.
        bytes: usize,
        /// Bytes a frame should have.
        expected: usize,
        /// The driver flagged it as an error.
        flagged: bool,
    },
    /// Streaming failed (device gone, I/O error).
    Stream {
        /// Device path.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
}

impl core::fmt::Display for V4lError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            V4lError::Settings { key, problem } => write!(f, "camera settings: `{key}` {problem}"),
            V4lError::Open { path, source } => {
                write!(f, "cannot open camera {}: {source}", path.display())
            }
            V4lError::NotCapture { path, device } => write!(
                f,
                "{} ({device}) is not a streaming video capture device",
                path.display()
            ),
            V4lError::Format {
                path,
                wanted,
                offered,
            } => write!(
                f,
                "camera {} cannot deliver {wanted}: {offered}",
                path.display()
            ),
            V4lError::Control { path, problem } => {
                write!(f, "camera {}: {problem}", path.display())
            }
            V4lError::Clock { path, flags } => write!(
                f,
                "camera {}: the driver's frame timestamps are not from the monotonic clock \
                 (timestamp flags {flags:#06x}, expected {TIMESTAMP_MONOTONIC:#06x}): frame \
                 times could jump with the wall clock; this driver cannot be used",
                path.display()
            ),
            V4lError::Timeout { timeout_us } => write!(f, "no camera frame within {timeout_us} µs"),
            V4lError::BadFrame {
                seq,
                bytes,
                expected,
                flagged,
            } => write!(
                f,
                "camera frame {seq} unusable: {bytes} bytes (expected {expected}){}",
                if *flagged {
                    ", flagged corrupt by the driver"
                } else {
                    ""
                }
            ),
            V4lError::Stream { path, source } => {
                write!(f, "camera {} streaming failed: {source}", path.display())
            }
        }
    }
}

impl std::error::Error for V4lError {}

/// `V4L2_BUF_FLAG_TIMESTAMP_MASK` and `V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC` (videodev2.h).
const TIMESTAMP_MASK: u32 = 0xe000;
const TIMESTAMP_MONOTONIC: u32 = 0x2000;

/// True when a buffer's flags say its timestamp is from CLOCK_MONOTONIC.
pub fn timestamp_is_monotonic(flags: u32) -> bool {
    flags & TIMESTAMP_MASK == TIMESTAMP_MONOTONIC
}

/// A V4L2 camera delivering YUYV frames.
pub struct V4lCamera {
    path: PathBuf,
    /// Dropped by hand (see the module doc, "Closing"): never by the `v4l` crate alone.
    stream: ManuallyDrop<Stream<'static>>,
    /// Declared after `stream`: the device outlives it.
    device: Device,
    /// True once a frame has been dequeued (the stream is running and consistent).
    streaming: bool,
    /// The first dequeue timed out inside the stream: turn streaming off before the next try.
    restart: bool,
    /// The stream was already stopped (and dropped or leaked) by `close`.
    closed: bool,
    width: u16,
    height: u16,
    controls: Vec<ControlOutcome>,
    /// The last good frame, lent again by [`V4lCamera::last_frame`] (the recorder's copy after
    /// the serial write); `None` from the start of every `next_frame` until it succeeds.
    last: Option<HeldFrame>,
}

/// Where the last good frame lies: inside the buffer the stream holds dequeued.
#[derive(Clone, Copy, Debug)]
struct HeldFrame {
    seq: u32,
    t_us: u64,
    data: *const u8,
    len: usize,
}

impl core::fmt::Debug for V4lCamera {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("V4lCamera")
            .field("path", &self.path)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("streaming", &self.streaming)
            .finish()
    }
}

fn describe_offers(device: &Device) -> String {
    let Ok(formats) = device.enum_formats() else {
        return "the driver does not list its formats".to_string();
    };
    let list: Vec<String> = formats
        .iter()
        .map(|d| {
            let sizes = device
                .enum_framesizes(d.fourcc)
                .map(|s| {
                    s.into_iter()
                        .flat_map(|fs| fs.size.to_discrete())
                        .map(|d| format!("{}x{}", d.width, d.height))
                        .collect::<Vec<_>>()
                        .join(" ")
                })
                .unwrap_or_default();
            format!("{} [{}]", d.fourcc, sizes)
        })
        .collect();
    format!("it offers {}", list.join(", "))
}

impl V4lCamera {
    /// Opens the device and negotiates the format; buffers are mapped here, streaming starts
    /// with the first `next_frame`.
    pub fn open(settings: &V4lSettings) -> Result<V4lCamera, V4lError> {
        if settings.width == 0 || settings.width % 2 != 0 {
            return Err(V4lError::Settings {
                key: "camera.width",
                problem: format!("must be even and > 0, got {}", settings.width),
            });
        }
        if settings.height == 0 {
            return Err(V4lError::Settings {
                key: "camera.height",
                problem: "must be > 0".to_string(),
            });
        }
        if !(2..=32).contains(&settings.buffers) {
            return Err(V4lError::Settings {
                key: "camera.buffers",
                problem: format!("must be 2..=32, got {}", settings.buffers),
            });
        }
        if settings.frame_rate == Some(0) {
            return Err(V4lError::Settings {
                key: "camera.frame_rate",
                problem: "must be > 0".to_string(),
            });
        }
        let path = settings.device.clone();
        let open_err = |source| V4lError::Open {
            path: path.clone(),
            source,
        };
        let device = Device::with_path(&path).map_err(open_err)?;
        let caps = device.query_caps().map_err(open_err)?;
        if !caps.capabilities.contains(CapFlags::VIDEO_CAPTURE)
            || !caps.capabilities.contains(CapFlags::STREAMING)
        {
            return Err(V4lError::NotCapture {
                path,
                device: format!("{} / {}", caps.driver, caps.card),
            });
        }
        let wanted = Format::new(
            u32::from(settings.width),
            u32::from(settings.height),
            FourCC::new(b"YUYV"),
        );
        let wanted_text = format!("{}x{} YUYV", settings.width, settings.height);
        let got = device.set_format(&wanted).map_err(|e| V4lError::Format {
            path: path.clone(),
            wanted: wanted_text.clone(),
            offered: format!(
                "the driver refused the format ({e}); {}",
                describe_offers(&device)
            ),
        })?;
        if got.width != wanted.width || got.height != wanted.height || got.fourcc != wanted.fourcc {
            return Err(V4lError::Format {
                path,
                offered: format!(
                    "the driver chose {}x{} {}; {}",
                    got.width,
                    got.height,
                    got.fourcc,
                    describe_offers(&device)
                ),
                wanted: wanted_text,
            });
        }
        if got.stride != 0 && got.stride != wanted.width * 2 {
            return Err(V4lError::Format {
                path,
                wanted: wanted_text,
                offered: format!(
                    "rows are padded to {} bytes (frames must be packed, {} bytes per row)",
                    got.stride,
                    wanted.width * 2
                ),
            });
        }
        if let Some(fps) = settings.frame_rate {
            let params =
                device
                    .set_params(&Parameters::with_fps(fps))
                    .map_err(|e| V4lError::Format {
                        path: path.clone(),
                        wanted: format!("{wanted_text} at {fps} fps"),
                        offered: format!("setting the frame rate failed: {e}"),
                    })?;
            let i = params.interval;
            // The driver rounds to an interval it supports; accept within 1 %.
            let actual = f64::from(i.denominator) / f64::from(i.numerator.max(1));
            if (actual - f64::from(fps)).abs() > 0.01 * f64::from(fps) {
                return Err(V4lError::Format {
                    path,
                    wanted: format!("{wanted_text} at {fps} fps"),
                    offered: format!("the driver chose {actual:.2} fps"),
                });
            }
        }
        let controls = set_controls(&device, &path, &settings.controls)?;
        let stream = Stream::with_buffers(&device, Type::VideoCapture, settings.buffers).map_err(
            |source| V4lError::Stream {
                path: path.clone(),
                source,
            },
        )?;
        Ok(V4lCamera {
            path,
            stream: ManuallyDrop::new(stream),
            device,
            streaming: false,
            restart: false,
            closed: false,
            width: settings.width,
            height: settings.height,
            controls,
            last: None,
        })
    }

    /// The frame the last `next_frame` returned, lent again until the next `next_frame` (or
    /// `close`): the buffer stays dequeued, so the driver does not write into it. `None` before
    /// the first good frame and after a failed `next_frame`.
    pub fn last_frame(&self) -> Option<Frame<'_>> {
        let held = self.last?;
        // SAFETY: `held.data..+len` lies in the mmap arena owned by `self.stream`, in the buffer
        // the v4l crate's stream dequeued last and holds until its next `next()` (which
        // re-queues it) or until the stream is stopped; both need `&mut self` (`next_frame`,
        // `close`/drop, which clear `last` first), and the frame returned here borrows `self`,
        // so no such call can run while it lives. The arena's mapping lives as long as the
        // stream (ManuallyDrop, dropped only in `stop_and_release`).
        let data = unsafe { core::slice::from_raw_parts(held.data, held.len) };
        Some(Frame {
            seq: held.seq,
            t_us: held.t_us,
            width: self.width,
            height: self.height,
            format: PixelFormat::Yuyv,
            data,
        })
    }

    /// What became of each configured control (set and read back, or an optional one
    /// missing or refused), in the order they were written: for the caller's log.
    pub fn controls(&self) -> &[ControlOutcome] {
        &self.controls
    }

    /// The device, e.g. for listing its formats and controls.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Turns streaming off and frees the buffers; a failing STREAMOFF is returned (the
    /// buffers are then leaked to the process's exit, see the module doc), never a panic.
    pub fn close(mut self) -> Result<(), V4lError> {
        self.stop_and_release()
    }

    fn stop_and_release(&mut self) -> Result<(), V4lError> {
        self.last = None;
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        match self.stream.stop() {
            Ok(()) => {
                // SAFETY: `closed` was false, so the stream was never dropped, and it is set
                // now, so it is never touched (nor dropped) again.
                unsafe { ManuallyDrop::drop(&mut self.stream) };
                Ok(())
            }
            // ENODEV: the device is gone; the crate's drop ignores this errno itself.
            Err(e) if e.raw_os_error() == Some(nix::libc::ENODEV) => {
                // SAFETY: as above.
                unsafe { ManuallyDrop::drop(&mut self.stream) };
                Ok(())
            }
            // Leaked on purpose (ManuallyDrop is simply not dropped): see "Closing".
            Err(source) => Err(self.stream_err(source)),
        }
    }

    /// The device path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn stream_err(&self, source: io::Error) -> V4lError {
        V4lError::Stream {
            path: self.path.clone(),
            source,
        }
    }

    /// Waits up to `timeout_us` for a filled buffer on the device fd.
    fn wait_ready(&self, timeout_us: u32) -> Result<(), V4lError> {
        let ms = i32::try_from(u64::from(timeout_us).div_ceil(1000)).unwrap_or(i32::MAX);
        match self.stream.handle().poll(nix::libc::POLLIN, ms) {
            Ok(0) => Err(V4lError::Timeout { timeout_us }),
            Ok(_) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {
                Err(V4lError::Timeout { timeout_us })
            }
            Err(e) => Err(self.stream_err(e)),
        }
    }
}

/// Every control of `device` with its current value (`None`: it cannot be read, e.g.
/// write-only), for `servo-tools camera probe`.
pub fn list_controls(
    device: &Device,
) -> io::Result<Vec<(camera_controls::ControlInfo, Option<i32>)>> {
    let handle = device.handle();
    // SAFETY: the fd belongs to `handle` (an Arc held for this whole function) and stays open
    // for the borrow's lifetime, which ends with this function.
    let fd = unsafe { BorrowedFd::borrow_raw(handle.fd()) };
    let listed = camera_controls::query_all(fd)?;
    Ok(listed
        .into_iter()
        .map(|c| {
            let current = camera_controls::get(fd, c.id).ok();
            (c, current)
        })
        .collect())
}

/// Lists the device's controls and writes the requested ones; every required control that is
/// missing or refused is named in the error.
fn set_controls(
    device: &Device,
    path: &Path,
    requests: &[ControlRequest],
) -> Result<Vec<ControlOutcome>, V4lError> {
    if requests.is_empty() {
        return Ok(Vec::new());
    }
    let handle = device.handle();
    // SAFETY: the fd belongs to `handle` (an Arc held for this whole function) and stays open
    // for the borrow's lifetime, which ends with this function.
    let fd = unsafe { BorrowedFd::borrow_raw(handle.fd()) };
    let listed = camera_controls::query_all(fd).map_err(|e| V4lError::Control {
        path: path.to_path_buf(),
        problem: format!("cannot list the camera's controls (VIDIOC_QUERYCTRL): {e}"),
    })?;
    let outcomes = camera_controls::apply(fd, &listed, requests);
    let failures: Vec<String> = outcomes
        .iter()
        .filter(|o| o.is_failure())
        .map(ToString::to_string)
        .collect();
    if failures.is_empty() {
        Ok(outcomes)
    } else {
        Err(V4lError::Control {
            path: path.to_path_buf(),
            problem: failures.join("; "),
        })
    }
}

impl Drop for V4lCamera {
    fn drop(&mut self) {
        // The error cannot be returned from here; `close` returns it.
        let _ = self.stop_and_release();
    }
}

impl FrameSource for V4lCamera {
    type Error = V4lError;

    fn is_timeout(error: &V4lError) -> bool {
        matches!(error, V4lError::Timeout { .. })
    }

    /// A buffer the driver flagged (`V4L2_BUF_FLAG_ERROR`) or whose size is wrong: the next
    /// buffer may be fine.
    fn is_bad_frame(error: &V4lError) -> bool {
        matches!(error, V4lError::BadFrame { .. })
    }

    fn next_frame(&mut self, timeout_us: u32) -> Result<Frame<'_>, V4lError> {
        // The held buffer is re-queued by the stream's `next` below.
        self.last = None;
        if self.closed {
            return Err(self.stream_err(io::Error::new(
                io::ErrorKind::NotConnected,
                "the stream was closed",
            )));
        }
        if self.restart {
            // Every buffer is queued and none is held: STREAMOFF hands them all back, so that
            // the crate's start path below can queue them again and turn streaming on.
            self.stream.stop().map_err(|e| self.stream_err(e))?;
            self.restart = false;
        }
        if self.streaming {
            // Buffers are queued and streaming: wait here, so that `next` (which first
            // re-queues the buffer we held) finds a filled buffer at once.
            self.wait_ready(timeout_us)?;
            self.stream.clear_timeout();
        } else {
            // First frame: `next` queues every buffer and starts streaming; its own dequeue
            // waits with our timeout.
            let ms = u64::from(timeout_us).div_ceil(1000).max(1);
            self.stream
                .set_timeout(std::time::Duration::from_millis(ms.min(i32::MAX as u64)));
        }
        let first = !self.streaming;
        let expected = usize::from(self.width) * usize::from(self.height) * 2;
        let path = self.path.clone();
        let (width, height) = (self.width, self.height);
        let (bytes, meta) = match self.stream.next() {
            Ok(x) => x,
            Err(e) if e.kind() == io::ErrorKind::TimedOut => {
                if first {
                    self.restart = true;
                }
                return Err(V4lError::Timeout { timeout_us });
            }
            Err(source) => return Err(V4lError::Stream { path, source }),
        };
        self.streaming = true;
        let flags = meta.flags.bits();
        if !timestamp_is_monotonic(flags) {
            return Err(V4lError::Clock {
                path,
                flags: flags & TIMESTAMP_MASK,
            });
        }
        let used = (meta.bytesused as usize).min(bytes.len());
        let flagged = meta.flags.contains(Flags::ERROR);
        if flagged || used != expected {
            return Err(V4lError::BadFrame {
                seq: meta.sequence,
                bytes: used,
                expected,
                flagged,
            });
        }
        let ts = meta.timestamp;
        let t_us = u64::try_from(ts.sec)
            .unwrap_or(0)
            .saturating_mul(1_000_000)
            .saturating_add(u64::try_from(ts.usec).unwrap_or(0));
        let data = &bytes[..used];
        self.last = Some(HeldFrame {
            seq: meta.sequence,
            t_us,
            data: data.as_ptr(),
            len: data.len(),
        });
        Ok(Frame {
            seq: meta.sequence,
            t_us,
            width,
            height,
            format: PixelFormat::Yuyv,
            data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_checked_before_the_device_is_touched() {
        let bad = V4lSettings {
            width: 641,
            ..V4lSettings::default()
        };
        let e = V4lCamera::open(&bad).unwrap_err();
        assert!(e.to_string().contains("camera.width"), "{e}");
        let bad = V4lSettings {
            buffers: 1,
            ..V4lSettings::default()
        };
        assert!(V4lCamera::open(&bad)
            .unwrap_err()
            .to_string()
            .contains("camera.buffers"));
    }

    #[test]
    fn only_monotonic_timestamps_are_accepted() {
        // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, with other flags (DONE, ERROR, SOE source).
        assert!(timestamp_is_monotonic(0x2000));
        assert!(timestamp_is_monotonic(0x2000 | 0x40 | 0x4 | 0x1_0000));
        // Unknown (0) and COPY (0x4000) are not.
        assert!(!timestamp_is_monotonic(0x0004));
        assert!(!timestamp_is_monotonic(0x4000));
        assert!(!timestamp_is_monotonic(0x6000));
        let e = V4lError::Clock {
            path: PathBuf::from("/dev/video9"),
            flags: 0x4000,
        };
        assert!(e.to_string().contains("monotonic"), "{e}");
        assert!(!V4lCamera::is_bad_frame(&e), "a wrong clock is fatal");
    }

    #[test]
    fn flagged_and_short_buffers_are_bad_frames_and_nothing_else_is() {
        let flagged = V4lError::BadFrame {
            seq: 7,
            bytes: 614_400,
            expected: 614_400,
            flagged: true,
        };
        let short = V4lError::BadFrame {
            seq: 8,
            bytes: 1000,
            expected: 614_400,
            flagged: false,
        };
        assert!(V4lCamera::is_bad_frame(&flagged));
        assert!(V4lCamera::is_bad_frame(&short));
        assert!(flagged.to_string().contains("flagged corrupt"), "{flagged}");
        let timeout = V4lError::Timeout { timeout_us: 1 };
        assert!(!V4lCamera::is_bad_frame(&timeout));
        assert!(V4lCamera::is_timeout(&timeout));
        let gone = V4lError::Stream {
            path: PathBuf::from("/dev/video0"),
            source: io::Error::from_raw_os_error(nix::libc::ENODEV),
        };
        assert!(!V4lCamera::is_bad_frame(&gone));
    }

    #[test]
    fn a_missing_device_names_its_path() {
        let s = V4lSettings {
            device: PathBuf::from("/dev/nonexistent-video-device"),
            ..V4lSettings::default()
        };
        let e = V4lCamera::open(&s).unwrap_err();
        assert!(matches!(e, V4lError::Open { .. }));
        assert!(
            e.to_string().contains("/dev/nonexistent-video-device"),
            "{e}"
        );
    }
}
