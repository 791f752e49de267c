//! The per-frame loop: camera → perception → replies → controller → serial → telemetry.
//!
//! Owns: pacing by the camera (the loop blocks only on the next frame, whose timeout is the
//! camera watchdog), the non-blocking read of serial replies at each frame, writing the
//! controller's guarded batch, pushing one telemetry record per frame to the logger's
//! wait-free queue, the systemd watchdog ping, the stop request (SIGINT/SIGTERM) and
//! `--max-frames`.
//! Never: allocates on the per-frame path (measured by the counting allocator: see
//! `alloc_count`), sends anything the controller did not release, or keeps going after a
//! link or camera failure (the controller is put in Fault and nothing is sent again).
use std::time::{Duration, Instant};

use heapless::spsc::Producer;
use servo::control::{Controller, FaultReason, State, Telemetry};
use servo::perception::Perception;
use servo_hal::link::{ByteLink, FrameSource};
use servo_hal::reply::{parse_er, ErReply, LineAssembler};

use super::alloc_count;
use super::camera::CameraTimeout;
use super::logger::{Record, QUEUE_LEN};
use super::notify::SystemdNotifier;
use super::signals;

/// How the loop ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ending {
    Converged,
    Fault(FaultReason),
    /// SIGINT/SIGTERM: no new motion, the outstanding ER (if any) has been answered.
    Stopped,
    /// `--max-frames` reached.
    MaxFrames,
}

impl Ending {
    pub fn word(&self) -> &'static str {
        match self {
            Ending::Converged => "converged",
            Ending::Fault(r) => r.as_str(),
            Ending::Stopped => "stopped",
            Ending::MaxFrames => "max_frames",
        }
    }
}

/// What the loop reports when it ends.
#[derive(Clone, Debug)]
pub struct Summary {
    pub ending: Ending,
    pub frames: u64,
    pub iterations: u32,
    /// The last image error seen, (e_u, e_v) in pixels.
    pub last_error_px: Option<[f32; 2]>,
    /// Heap allocations counted on the loop thread during the loop.
    pub loop_allocations: u64,
    /// Records the logger could not take (its queue was full): never silently lost.
    pub dropped_records: u64,
    /// The camera or link error that ended the loop, for the operator.
    pub failure: Option<FailureText>,
}

/// A short, fixed-capacity description of the failure (formatted after the loop has left
/// the per-frame path).
pub type FailureText = heapless::String<200>;

pub struct LoopOptions {
    pub camera_timeout_us: u32,
    pub max_frames: Option<u64>,
    /// Sleep so that frames are shown at their timestamps' pace (built-in rig, realtime).
    pub pace_to_frame_time: bool,
}

/// Bytes of serial input read per frame at most (replies are a few bytes).
const RX_CHUNK: usize = 256;

/// Where the loop's records and liveness go: the logger's queue (and how to wake it) and
/// systemd's watchdog.
pub struct Outlets<'a, 'q> {
    pub records: &'a mut Producer<'q, Record, QUEUE_LEN>,
    pub wake_logger: &'a dyn Fn(),
    pub notifier: &'a mut SystemdNotifier,
}

/// Runs the loop until Done, Fault, a stop request or max-frames.
pub fn run<F: FrameSource<Error: CameraTimeout>, L: ByteLink>(
    camera: &mut F,
    link: &mut L,
    perception: &mut Perception,
    controller: &mut Controller,
    outlets: Outlets<'_, '_>,
    options: &LoopOptions,
) -> Summary {
    let Outlets {
        records,
        wake_logger,
        notifier,
    } = outlets;
    let mut assembler: LineAssembler<64> = LineAssembler::default();
    let mut rx = [0u8; RX_CHUNK];
    let mut frames: u64 = 0;
    let mut dropped: u64 = 0;
    let mut last_error_px = None;
    let mut failure: Option<FailureText> = None;
    let start = Instant::now();
    let mut pace_origin: Option<(Instant, u64)> = None;

    alloc_count::count_this_thread(true);
    let before = alloc_count::counted();
    let ending = loop {
        if signals::stop_requested() && !controller.stop_requested() {
            controller.request_stop();
        }
        if controller.stop_requested() && controller.is_idle() && controller.state() != State::Fault
        {
            break Ending::Stopped;
        }
        if let Some(max) = options.max_frames {
            if frames >= max {
                break Ending::MaxFrames;
            }
        }

        // 1. The next frame: the only place the loop blocks.
        let frame = match camera.next_frame(options.camera_timeout_us) {
            Ok(f) => f,
            Err(e) => {
                alloc_count::count_this_thread(false);
                failure = Some(text(format_args!("camera: {e}")));
                // The camera watchdog is a frame timeout; anything else is a camera failure.
                let reason = if e.is_timeout() {
                    FaultReason::FrameTimeout
                } else {
                    FaultReason::Camera
                };
                controller.fault(reason);
                break Ending::Fault(reason);
            }
        };
        frames += 1;
        if options.pace_to_frame_time {
            let (wall0, t0) = *pace_origin.get_or_insert((Instant::now(), frame.t_us));
            let due = wall0 + Duration::from_micros(frame.t_us.saturating_sub(t0));
            let now = Instant::now();
            if due > now {
                // Pacing for a person watching, not synchronisation: the rig already served
                // this frame; we only show it at its simulated time.
                std::thread::sleep(due - now);
            }
        }
        let features = match perception.process(&frame) {
            Ok(f) => f,
            Err(e) => {
                alloc_count::count_this_thread(false);
                failure = Some(text(format_args!("frame {}: {e}", frame.seq)));
                controller.fault(FaultReason::Camera);
                break Ending::Fault(FaultReason::Camera);
            }
        };

        // 2. Replies that arrived since the last frame (never blocks).
        let mut reply: Option<ErReply> = None;
        let mut garbage = false;
        match link.read_available(&mut rx) {
            Ok(n) => assembler.feed(&rx[..n], |line| match line.map(parse_er) {
                Ok(Ok(r)) if reply.is_none() => reply = Some(r),
                // A second reply in one frame, an unparsable or an over-long line: the link
                // is out of step with the controller.
                _ => garbage = true,
            }),
            Err(e) => {
                alloc_count::count_this_thread(false);
                failure = Some(text(format_args!("serial: {e}")));
                controller.fault(FaultReason::Link);
                break Ending::Fault(FaultReason::Link);
            }
        }
        if garbage {
            alloc_count::count_this_thread(false);
            failure = Some(text(format_args!(
                "serial: reply not understood (expected one ER code per motion)"
            )));
            controller.fault(FaultReason::Link);
            break Ending::Fault(FaultReason::Link);
        }

        // 3. The core decides; 4. its guarded bytes go to the wire.
        let out = controller.step(&features, reply);
        if !out.batch.is_empty() {
            if let Err(e) = link.write_all(&out.batch) {
                alloc_count::count_this_thread(false);
                failure = Some(text(format_args!("serial: {e}")));
                controller.fault(FaultReason::Link);
                push(records, &mut dropped, out.telemetry, &[], wake_logger);
                break Ending::Fault(FaultReason::Link);
            }
        }
        if out.telemetry.error_px.is_some() {
            last_error_px = out.telemetry.error_px;
        }
        push(
            records,
            &mut dropped,
            out.telemetry,
            &out.batch,
            wake_logger,
        );
        notifier.tick(start.elapsed().as_micros() as u64);

        match controller.state() {
            State::Done => break Ending::Converged,
            State::Fault => {
                break Ending::Fault(controller.fault_reason().unwrap_or(FaultReason::Guard))
            }
            _ => {}
        }
    };
    alloc_count::count_this_thread(false);
    let loop_allocations = alloc_count::counted() - before;

    Summary {
        ending,
        frames,
        iterations: controller.iteration(),
        last_error_px,
        loop_allocations,
        dropped_records: dropped,
        failure,
    }
}

fn push(
    records: &mut Producer<'_, Record, QUEUE_LEN>,
    dropped: &mut u64,
    telemetry: Telemetry,
    batch: &[u8],
    wake_logger: &dyn Fn(),
) {
    let record = Record::new(telemetry, batch);
    if records.enqueue(record).is_err() {
        *dropped += 1;
    }
    wake_logger();
}

fn text(args: std::fmt::Arguments<'_>) -> FailureText {
    use std::fmt::Write;
    let mut s = FailureText::new();
    // Truncation of an over-long message is acceptable: the first 200 bytes name the thing.
    let _ = s.write_fmt(args);
    s
}
