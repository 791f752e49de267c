//! The firmware's host around the core's runner: the edges of the per-frame loop.
//!
//! Owns: what only the Linux program adds to `servo::runner` — pacing the built-in rig's
//! frames to their timestamps, the capture-to-write latency clock ([`super::latency`]), one
//! telemetry record per frame pushed to the logger's wait-free queue, the systemd watchdog
//! ping, the stop request (SIGINT/SIGTERM, or an output the logger cannot write: the
//! transcript is the run's evidence, so a run that cannot keep it stops moving), the
//! allocation counter around the loop, the camera clock check's forgiveness of an operator's
//! pause ([`super::camera_clock`]), and the
//! hand-over of frames to the recorder and to the console publisher after the step's write.
//! Never: allocates on the per-frame path (measured by the counting allocator: see
//! `alloc_count`), sends anything itself (the runner writes what the controller released), or
//! formats the failure text before the loop has ended.
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use heapless::spsc::Producer;
use servo::control::Telemetry;
use servo::runner::{CameraCounts, Edges, Release, RunResult, Runner, Step, StopReason};
use servo_hal::link::{ByteLink, Frame, FrameSource};

use super::alloc_count;
use super::camera_clock::ClockedCamera;
use super::console_feed;
use super::latency::{Latency, LatencySummary};
use super::logger::{Record, QUEUE_LEN};
use super::notify::SystemdNotifier;
use super::recorder::{LoopSide, RetainsFrame, TapCamera, TapLink};
use super::signals;
use super::workbench::Gate;

/// What the loop reports when it ends.
#[derive(Clone, Debug)]
pub struct Summary {
    /// The run's result (its `Display` is the result line).
    pub result: RunResult,
    /// Heap allocations counted on the loop thread during the loop.
    pub loop_allocations: u64,
    /// Records the logger could not take (its queue was full): never silently lost.
    pub dropped_records: u64,
    /// Capture-to-write latency of the frames that wrote a batch.
    pub latency: LatencySummary,
    /// The camera, frame, link or reply failure that ended the loop, for the operator.
    pub failure: Option<String>,
    /// Bad frames skipped, sequence gaps and frames dropped in them (the `loop:` line).
    pub camera: CameraCounts,
    /// The loop asked the run to stop because the logger could not write an output.
    pub stopped_for_output: bool,
}

pub struct LoopOptions {
    /// Sleep so that frames are shown at their timestamps' pace (built-in rig, realtime).
    pub pace_to_frame_time: bool,
    /// `--dry-run` / `--step`: which batches are written.
    pub gate: Gate,
}

/// Where the loop's records and liveness go: the logger's queue (and how to wake it) and
/// systemd's watchdog.
pub struct Outlets<'a, 'q, 'c> {
    pub records: &'a mut Producer<'q, Record, QUEUE_LEN>,
    pub wake_logger: &'a dyn Fn(),
    pub notifier: &'a mut SystemdNotifier,
    /// `--record`: the recorder's loop side and how to wake its writer.
    pub recorder: Option<(&'a mut LoopSide<'q>, &'a dyn Fn())>,
    /// `[console]`: the publisher's frame hand-over (the publisher is on the logger thread).
    pub console: Option<&'a mut console_feed::LoopSide<'c>>,
    /// Set by the logger when an output (transcript, telemetry, stdout) cannot be written.
    pub output_failed: &'a AtomicBool,
}

/// The firmware's edges inside the runner's frame sequence.
struct FirmwareEdges {
    pace_to_frame_time: bool,
    pace_origin: Option<(Instant, u64)>,
    latency: Latency,
    gate: Gate,
    /// What `release` answered on this step (for the recorder).
    last_release: Option<Release>,
}

impl Edges for FirmwareEdges {
    fn frame_arrived(&mut self, frame: &Frame<'_>) {
        if self.pace_to_frame_time {
            let (wall0, t0) = *self.pace_origin.get_or_insert((Instant::now(), frame.t_us));
            let due = wall0 + Duration::from_micros(frame.t_us.saturating_sub(t0));
            let now = Instant::now();
            if due > now {
                // Pacing for a person watching, not synchronisation: the rig already served
                // this frame; we only show it at its simulated time.
                std::thread::sleep(due - now);
            }
        }
        // The latency clock starts after pacing: the sleep is the host's, not the loop's.
        self.latency.arrived();
    }

    fn release(&mut self, batch: &[u8], telemetry: &Telemetry) -> Release {
        let asked = (self.gate == Gate::Step).then(Instant::now);
        let r = self.gate.release(batch, telemetry);
        if let (Release::SendAfterPause, Some(asked)) = (r, asked) {
            // The operator's pause before the write is not the loop's latency.
            self.latency.host_paused(asked);
        }
        self.last_release = Some(r);
        r
    }

    fn batch_written(&mut self) {
        self.latency.written();
    }
}

/// Runs the loop until the runner's run ends (Done, Fault, a stop request, max-frames).
pub fn run<F: FrameSource + RetainsFrame, L: ByteLink>(
    runner: &mut Runner<'_, TapCamera<ClockedCamera<F>>, TapLink<L>>,
    latency: Latency,
    outlets: Outlets<'_, '_, '_>,
    options: &LoopOptions,
) -> Summary {
    let Outlets {
        records,
        wake_logger,
        notifier,
        mut recorder,
        mut console,
        output_failed,
    } = outlets;
    let mut edges = FirmwareEdges {
        pace_to_frame_time: options.pace_to_frame_time,
        pace_origin: None,
        latency,
        gate: options.gate,
        last_release: None,
    };
    let mut dropped: u64 = 0;
    let mut stopped_for_output = false;
    let start = Instant::now();

    // The step prompt's stdin and stdout buffers exist before the count starts.
    super::workbench::prepare(options.gate);
    if let Some((rec, _)) = recorder.as_mut() {
        rec.start(runner);
    }
    alloc_count::count_this_thread(true);
    let before = alloc_count::counted();
    loop {
        // A transcript (or telemetry) that cannot be written stops the run like SIGTERM: the
        // move in flight ends (its ER is awaited), nothing new is sent.
        let output_lost = output_failed.load(Ordering::Acquire);
        let stop_asked =
            (signals::stop_requested() || output_lost) && !runner.controller().stop_requested();
        if stop_asked {
            stopped_for_output |= output_lost;
            runner.request_stop(if output_lost {
                StopReason::OutputLost
            } else {
                StopReason::Signal
            });
        }
        let (features, ended) = match runner.step_with(&mut edges) {
            Step::Frame(report) => {
                if records
                    .enqueue(Record::new(report.telemetry, &report.written))
                    .is_err()
                {
                    dropped += 1;
                }
                wake_logger();
                notifier.tick(start.elapsed().as_micros() as u64);
                (Some(report.features), report.ending.is_some())
            }
            Step::Ended(_) => (None, true),
        };
        let framed = features.is_some();
        let release = edges.last_release.take();
        if release == Some(Release::SendAfterPause) {
            // The operator's pause: frames queued meanwhile are late by the host's doing.
            runner.seams_mut().camera_mut().host_paused();
        }
        // After the step's write: the recorder's copy costs the latency clock nothing.
        if let Some((rec, wake)) = recorder.as_mut() {
            rec.after_step(runner, features, stop_asked, release);
            wake();
        }
        // The same frame for the console, also after the write; nobody connected costs one
        // atomic load.
        if let (Some(feed), true) = (console.as_mut(), framed) {
            if feed.offer(|| runner.seams().camera().retained()) {
                wake_logger();
            }
        }
        if ended {
            break;
        }
    }
    alloc_count::count_this_thread(false);
    let loop_allocations = alloc_count::counted() - before;

    Summary {
        result: runner.result(),
        loop_allocations,
        dropped_records: dropped,
        latency: edges.latency.summary(),
        failure: runner.failure().map(|f| f.to_string()),
        camera: runner.camera_counts(),
        stopped_for_output,
    }
}
