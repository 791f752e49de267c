//! `servo --record DIR`: everything that entered the core, written to `DIR/run.srec`.
//!
//! Owns: the loop side ([`LoopSide::after_step`]: after the step's serial write, the step's
//! taps, features and host decisions become one `StepRecord`, and the frame perception ran on
//! is copied into a preallocated buffer) and the writer thread ([`drain`]: `STEP` chunks,
//! `FRAM` chunks compressed with LZ4, the size cap, then the `END ` chunk). Records and
//! frame buffers go through wait-free SPSC queues; buffers come back through a second one.
//! The format is `servo::record`'s.
//! Never: blocks or allocates on the loop (a step or frame the queues cannot take is
//! counted, and the recording says it is incomplete), or copies a frame before the step's
//! write has returned.
pub mod taps;

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use heapless::spsc::{Consumer, Producer, Queue};
use servo::record::{
    chunk::{file_header, write_chunk, ChunkKind, CHUNK_HEADER_LEN},
    End, FrameMark, Header, PerceptionOutcome, Pull, ReadOutcome, ReleaseMark, StepRecord,
    WriteOutcome, CODEC_LZ4,
};
use servo::runner::{Failure, Release, Runner};
use servo_hal::link::{ByteLink, FrameSource};

pub use taps::{RetainsFrame, TapCamera, TapLink};

/// Steps the writer may lag behind the loop (at 30 Hz: 8 s).
pub const STEP_QUEUE: usize = 256;
/// Most frame buffers (`record.frame_buffers` ≤ this); the queues hold one more slot.
pub const MAX_FRAME_BUFFERS: usize = 16;
const SLOTS: usize = MAX_FRAME_BUFFERS + 1;

/// One preallocated frame buffer with the frame it holds.
pub struct FrameSlot {
    step: u64,
    seq: u32,
    t_us: u64,
    width: u16,
    height: u16,
    len: usize,
    buf: Box<[u8]>,
}

/// The queues, made before the loop (boxed: the step queue is ~150 kB).
pub struct Queues {
    steps: Box<Queue<StepRecord, STEP_QUEUE>>,
    filled: Box<Queue<FrameSlot, SLOTS>>,
    free: Box<Queue<FrameSlot, SLOTS>>,
}

/// What the recorder is asked to do (from `[record]` and `--record`).
#[derive(Clone, Debug)]
pub struct Plan {
    pub dir: PathBuf,
    pub frames: bool,
    pub max_bytes: u64,
    /// `record.replace` (`--replace-recording`): an existing `DIR/run.srec` is overwritten;
    /// otherwise a start with one there is refused.
    pub replace: bool,
    pub frame_buffers: usize,
    /// Bytes of the largest frame (camera width × height × 2).
    pub frame_len: usize,
}

impl Queues {
    pub fn new(plan: &Plan) -> Queues {
        let mut q = Queues {
            steps: Box::default(),
            filled: Box::default(),
            free: Box::default(),
        };
        if plan.frames {
            for _ in 0..plan.frame_buffers.min(MAX_FRAME_BUFFERS) {
                let slot = FrameSlot {
                    step: 0,
                    seq: 0,
                    t_us: 0,
                    width: 0,
                    height: 0,
                    len: 0,
                    buf: vec![0u8; plan.frame_len].into_boxed_slice(),
                };
                // The queue has a slot more than the buffers.
                let _ = q.free.enqueue(slot);
            }
        }
        q
    }

    pub fn split(&mut self, frames: bool) -> (LoopSide<'_>, WriterSide<'_>) {
        let (steps_tx, steps_rx) = self.steps.split();
        let (filled_tx, filled_rx) = self.filled.split();
        let (free_tx, free_rx) = self.free.split();
        (
            LoopSide {
                steps: steps_tx,
                filled: filled_tx,
                free: free_rx,
                frames,
                index: 0,
                missed_steps: 0,
                missed_frames: 0,
            },
            WriterSide {
                steps: steps_rx,
                filled: filled_rx,
                free: free_tx,
            },
        )
    }
}

/// The loop's end of the recorder (see the module doc).
pub struct LoopSide<'q> {
    steps: Producer<'q, StepRecord, STEP_QUEUE>,
    filled: Producer<'q, FrameSlot, SLOTS>,
    free: Consumer<'q, FrameSlot, SLOTS>,
    frames: bool,
    index: u64,
    pub missed_steps: u64,
    pub missed_frames: u64,
}

impl LoopSide<'_> {
    /// The loop starts: what the taps saw during the start-up handshake is not a step.
    pub fn start<F: FrameSource, L: ByteLink>(
        &mut self,
        runner: &mut Runner<'_, TapCamera<F>, TapLink<L>>,
    ) {
        runner.seams_mut().camera_mut().take_tap();
        runner.seams_mut().link_mut().take_tap();
    }

    /// Steps run so far.
    pub fn steps(&self) -> u64 {
        self.index
    }

    /// After one `step_with`: `features` is the step's report's (none if the step ended
    /// before one), `stop_requested` whether the host asked to stop before the step, and
    /// `release` what the host's release edge answered.
    pub fn after_step<F: FrameSource + RetainsFrame, L: ByteLink>(
        &mut self,
        runner: &mut Runner<'_, TapCamera<F>, TapLink<L>>,
        features: Option<servo::perception::Features>,
        stop_requested: bool,
        release: Option<Release>,
    ) {
        let cam = runner.seams_mut().camera_mut().take_tap();
        let link = runner.seams_mut().link_mut().take_tap();
        let mut r = StepRecord::new(self.index);
        self.index += 1;
        r.stop_requested = stop_requested;
        r.bad_pulls = cam.bad_pulls;
        r.pull = cam.pull;
        r.perception = match (features, runner.failure(), cam.pull) {
            (Some(f), _, _) => PerceptionOutcome::Features(f),
            (None, Some(Failure::Frame { error, .. }), Pull::Frame { .. }) => {
                PerceptionOutcome::Refused(*error)
            }
            _ => PerceptionOutcome::NotRun,
        };
        r.read = link.read.unwrap_or(ReadOutcome::None);
        r.rx = link.rx;
        r.release = match release {
            None => ReleaseMark::NotAsked,
            Some(Release::Send) => ReleaseMark::Send,
            Some(Release::SendAfterPause) => ReleaseMark::SendAfterPause,
            Some(Release::Stop(_)) => ReleaseMark::Stop,
        };
        r.write = link.write.unwrap_or(WriteOutcome::None);
        r.tx = link.tx;
        if link.extra > 0 {
            // Not a step the replay can reproduce: leave a gap (the recording is incomplete).
            self.missed_steps += 1;
            return;
        }
        if self.frames && r.perception != PerceptionOutcome::NotRun {
            r.frame = if self.take_frame(runner.seams().camera(), r.index) {
                FrameMark::Recorded
            } else {
                self.missed_frames += 1;
                FrameMark::Missed
            };
        }
        if self.steps.enqueue(r).is_err() {
            self.missed_steps += 1;
        }
    }

    /// Copies the camera's last frame into a free buffer (after the write: see the module doc).
    fn take_frame<F: RetainsFrame>(&mut self, camera: &TapCamera<F>, step: u64) -> bool {
        let Some(frame) = camera.retained() else {
            return false;
        };
        let Some(mut slot) = self.free.dequeue() else {
            return false;
        };
        let n = frame.data.len();
        if n > slot.buf.len() {
            let _ = self.filled.enqueue(FrameSlot { len: 0, ..slot });
            return false;
        }
        slot.buf[..n].copy_from_slice(frame.data);
        slot.len = n;
        slot.step = step;
        slot.seq = frame.seq;
        slot.t_us = frame.t_us;
        slot.width = frame.width;
        slot.height = frame.height;
        // Every slot came from the free queue, so the filled one has room.
        self.filled.enqueue(slot).is_ok()
    }
}

/// The writer's end of the recorder.
pub struct WriterSide<'q> {
    steps: Consumer<'q, StepRecord, STEP_QUEUE>,
    filled: Consumer<'q, FrameSlot, SLOTS>,
    free: Producer<'q, FrameSlot, SLOTS>,
}

/// The open file with its `HEAD` chunk written.
pub struct Sink {
    out: BufWriter<File>,
    path: PathBuf,
    bytes: u64,
    max_bytes: u64,
    steps_written: u64,
    frames_written: u64,
    truncated: bool,
    /// The next chunk's sequence number (the `HEAD` is 0).
    seq: u32,
}

/// Room kept for the `END ` chunk under the size cap.
const END_RESERVE: u64 = 64 * 1024;

impl Sink {
    /// Creates `DIR` (if needed) and `DIR/run.srec` (before anything is sent to the arm:
    /// a directory that cannot be written is a config-class error). An earlier recording
    /// there is refused, untouched, unless the plan says to replace it.
    pub fn create(plan: &Plan) -> Result<Sink, String> {
        let path = plan.dir.join(servo::record::FILE_NAME);
        std::fs::create_dir_all(&plan.dir)
            .map_err(|e| format!("record.dir: cannot create {}: {e}", plan.dir.display()))?;
        let mut open = std::fs::OpenOptions::new();
        if plan.replace {
            open.write(true).create(true).truncate(true);
        } else {
            // Atomic: a recording made meanwhile by another run is refused too.
            open.write(true).create_new(true);
        }
        let file = open.open(&path).map_err(|e| match e.kind() {
            io::ErrorKind::AlreadyExists => format!(
                "record.dir: {} holds an earlier recording (left as it is); record into another                  directory, move it away, or pass --replace-recording (record.replace = true)                  to overwrite it",
                path.display()
            ),
            _ => format!("record.dir: cannot create {}: {e}", path.display()),
        })?;
        Ok(Sink {
            out: BufWriter::with_capacity(1 << 20, file),
            path,
            bytes: 0,
            max_bytes: plan.max_bytes,
            steps_written: 0,
            frames_written: 0,
            truncated: false,
            seq: 0,
        })
    }

    /// The file header and the `HEAD` chunk (after the start-up handshake: it records the
    /// state the loop starts from).
    pub fn head(&mut self, header: &Header) -> Result<(), String> {
        let named = |e: io::Error| format!("record: {}: {e}", self.path.display());
        let head = serde_json::to_vec(header).map_err(|e| format!("record: header: {e}"))?;
        self.out.write_all(&file_header()).map_err(named)?;
        self.bytes = 12 + write_chunk(&mut self.out, ChunkKind::Head, 0, &head).map_err(named)?;
        self.seq = 1;
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn chunk(&mut self, kind: ChunkKind, payload: &[u8]) -> io::Result<bool> {
        if self.truncated {
            return Ok(false);
        }
        let len = (CHUNK_HEADER_LEN + payload.len()) as u64;
        // The last sequence number is the END's: running out of numbers is the cap too.
        if self.bytes + len + END_RESERVE > self.max_bytes || self.seq == u32::MAX {
            self.truncated = true;
            return Ok(false);
        }
        self.bytes += write_chunk(&mut self.out, kind, self.seq, payload)?;
        self.seq += 1;
        Ok(true)
    }

    /// The `END ` chunk, then the file flushed and synced; returns the bytes written.
    pub fn finish(mut self, end: &End) -> Result<u64, String> {
        let named = |e: io::Error| format!("record: {}: {e}", self.path.display());
        let payload = serde_json::to_vec(end).map_err(|e| format!("record: end: {e}"))?;
        self.bytes +=
            write_chunk(&mut self.out, ChunkKind::End, self.seq, &payload).map_err(named)?;
        self.out.flush().map_err(named)?;
        self.out.get_ref().sync_all().map_err(named)?;
        Ok(self.bytes)
    }

    pub fn steps_written(&self) -> u64 {
        self.steps_written
    }
    pub fn frames_written(&self) -> u64 {
        self.frames_written
    }
    pub fn truncated(&self) -> bool {
        self.truncated
    }
}

/// The writer thread: drains both queues until `done` and both are empty (woken by unpark,
/// or every 50 ms). Returns the sink for its `END ` chunk.
pub fn drain(mut w: WriterSide<'_>, mut sink: Sink, done: &AtomicBool) -> io::Result<Sink> {
    let mut step_bytes = Vec::with_capacity(1024);
    let mut packed = Vec::new();
    loop {
        let finished = done.load(Ordering::Acquire);
        let mut idle = true;
        while let Some(s) = w.steps.dequeue() {
            idle = false;
            s.encode(&mut step_bytes);
            if sink.chunk(ChunkKind::Step, &step_bytes)? {
                sink.steps_written += 1;
            }
        }
        while let Some(mut slot) = w.filled.dequeue() {
            idle = false;
            if slot.len > 0 {
                let raw = &slot.buf[..slot.len];
                packed.clear();
                packed.extend_from_slice(&slot.step.to_le_bytes());
                packed.extend_from_slice(&slot.seq.to_le_bytes());
                packed.extend_from_slice(&slot.t_us.to_le_bytes());
                packed.extend_from_slice(&slot.width.to_le_bytes());
                packed.extend_from_slice(&slot.height.to_le_bytes());
                packed.push(CODEC_LZ4);
                packed.extend_from_slice(&(raw.len() as u32).to_le_bytes());
                let at = packed.len();
                packed.resize(at + lz4_flex::block::get_maximum_output_size(raw.len()), 0);
                let n = lz4_flex::block::compress_into(raw, &mut packed[at..])
                    .map_err(|e| io::Error::other(format!("lz4: {e}")))?;
                packed.truncate(at + n);
                if sink.chunk(ChunkKind::Frame, &packed)? {
                    sink.frames_written += 1;
                }
            }
            slot.len = 0;
            // Back to the loop: the free queue has room for every buffer.
            let _ = w.free.enqueue(slot);
        }
        if finished && idle {
            return Ok(sink);
        }
        if idle {
            std::thread::park_timeout(Duration::from_millis(50));
        }
    }
}

impl Plan {
    /// The plan of a checked config (`record.dir` set by the file or `--record`).
    pub fn from_config(cfg: &servo::config::Config) -> Option<Plan> {
        let r = &cfg.record;
        Some(Plan {
            dir: r.dir.clone()?,
            frames: r.frames,
            max_bytes: r.max_mb.saturating_mul(1_000_000),
            replace: r.replace,
            frame_buffers: usize::from(r.frame_buffers),
            frame_len: usize::from(cfg.camera.width) * usize::from(cfg.camera.height) * 2,
        })
    }
}

/// The `HEAD` record of this run: the loop starts on `seams` as they are now.
pub fn header<F: FrameSource, L: ByteLink>(
    cfg: &servo::config::Config,
    plan: &Plan,
    dry_run: bool,
    max_frames: Option<u64>,
    seams: &servo::runner::Seams<F, L>,
) -> Result<Header, String> {
    Ok(Header {
        firmware: env!("CARGO_PKG_VERSION").to_string(),
        model_sha256: servo::record::model_sha256(&servo_models::DEFAULT),
        config_toml: cfg.to_toml().map_err(|e| format!("record: {e}"))?,
        frames: plan.frames,
        dry_run,
        max_frames,
        frames_before: seams.frames(),
        pending_reply: seams.pending_reply().to_vec(),
    })
}

/// Writes the `END ` chunk; returns the `record:` line for stderr (an incomplete recording
/// says so there as in the file).
pub fn finish(
    sink: Sink,
    steps: u64,
    missed: (u64, u64),
    result: &servo::runner::RunResult,
) -> Result<String, String> {
    let end = End {
        steps,
        steps_written: sink.steps_written(),
        steps_missed: missed.0,
        frames_written: sink.frames_written(),
        frames_missed: missed.1,
        truncated: sink.truncated(),
        ending: result.ending.word().to_string(),
        result: result.to_string(),
    };
    let path = sink.path().to_path_buf();
    let bytes = sink.finish(&end)?;
    Ok(format!(
        "record: {} steps={} frames={} missed_steps={} missed_frames={} truncated={} bytes={} complete={}",
        path.display(),
        end.steps_written,
        end.frames_written,
        end.steps_missed,
        end.frames_missed,
        end.truncated,
        bytes,
        if end.complete() && end.frames_missed == 0 { "yes" } else { "no" }
    ))
}
