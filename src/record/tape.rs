//! The replay's seams: a recording played back as the camera, the serial link, perception
//! and the host's decisions, for the core's own `Runner`.
//!
//! Owns: [`Tape`] (the step being replayed and what of it was served), [`TapeCamera`] (the
//! recorded pulls: bad frames, the frame — its recorded pixels when there are any, else an
//! empty payload —, timeouts, errors), [`TapeLink`] (the recorded reads; every write compared
//! with the recorded one, or only kept in a what-if), [`TapePerception`] (perception on the
//! recorded pixels, or the recorded features) and [`TapeEdges`] (the recorded release
//! answers). The first thing the core does that the recording does not hold is a
//! [`Divergence`].
//! Never: invents an input: what is not recorded ends the replay with a divergence.
use std::cell::RefCell;
use std::fmt;
use std::prelude::rust_2021::*;
use std::rc::Rc;
use std::string::ToString;

use crate::control::Telemetry;
use crate::perception::{Features, FrameError, Gate, Perception};
use crate::runner::{Edges, Perceive, Release, StopReason};

use super::{
    PerceptionOutcome, Pull, ReadOutcome, Recording, ReleaseMark, StepRecord, WriteOutcome,
};
use servo_hal::link::{ByteLink, Frame, FrameSource, PixelFormat};

/// The first difference between the replay and the recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Divergence {
    pub step: u64,
    /// The frame of the step (seq, t_us), if it had one.
    pub frame: Option<(u32, u64)>,
    pub what: String,
    /// Expected (recorded) and produced bytes, for a write.
    pub bytes: Option<(Vec<u8>, Vec<u8>)>,
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "step {}", self.step)?;
        if let Some((seq, t)) = self.frame {
            write!(f, " (frame seq={seq} t_us={t})")?;
        }
        write!(f, ": {}", self.what)?;
        if let Some((want, got)) = &self.bytes {
            write!(
                f,
                "\n  expected: \"{}\"\n  produced: \"{}\"",
                want.escape_ascii(),
                got.escape_ascii()
            )?;
        }
        Ok(())
    }
}

/// The replay's position in the recording (shared by the seams, perception and edges).
pub struct Tape {
    rec: Rc<Recording>,
    /// Index into `rec.steps` of the step being replayed.
    at: usize,
    bad_served: u16,
    pull_served: bool,
    read_served: bool,
    wrote: Option<Vec<u8>>,
    /// Writes are compared (identity) or only kept (what-if).
    check: bool,
    /// Perception runs on the recorded pixels (when the step has them).
    use_frames: bool,
    pub divergence: Option<Divergence>,
    /// Frames whose perception differed from the recorded features (frames replay only).
    pub perception_differs: u64,
    /// A recorded frame that does not inflate: the recording is bad, not the replay
    /// different (the reader inflates every frame once, so this is its second line).
    pub bad_recording: Option<String>,
}

pub type SharedTape = Rc<RefCell<Tape>>;

impl Tape {
    pub fn new(rec: Rc<Recording>, check: bool, use_frames: bool) -> SharedTape {
        Rc::new(RefCell::new(Tape {
            rec,
            at: 0,
            bad_served: 0,
            pull_served: false,
            read_served: false,
            wrote: None,
            check,
            use_frames,
            divergence: None,
            perception_differs: 0,
            bad_recording: None,
        }))
    }

    fn step(&self) -> &StepRecord {
        // A recording without steps has nothing to serve: every call diverges on it.
        static NONE: StepRecord = StepRecord::new(u64::MAX);
        let last = self.rec.steps.len().saturating_sub(1);
        self.rec.steps.get(self.at.min(last)).unwrap_or(&NONE)
    }

    /// Starts step `at` (an index into the recording's steps).
    pub fn begin(&mut self, at: usize) {
        self.at = at;
        self.bad_served = 0;
        self.pull_served = false;
        self.read_served = false;
        self.wrote = None;
    }

    /// The step is over: a recorded write the replay did not make is a divergence.
    pub fn end(&mut self) {
        let s = self.step().clone();
        if self.check && s.write != WriteOutcome::None && self.wrote.is_none() {
            self.diverge(
                "the recording wrote here, the replay wrote nothing".into(),
                Some((s.tx.to_vec(), Vec::new())),
            );
        }
    }

    pub fn diverge(&mut self, what: String, bytes: Option<(Vec<u8>, Vec<u8>)>) {
        if self.divergence.is_some() || !self.check {
            return;
        }
        let s = self.step();
        let frame = match s.pull {
            Pull::Frame { seq, t_us, .. } => Some((seq, t_us)),
            _ => None,
        };
        self.divergence = Some(Divergence {
            step: s.index,
            frame,
            what,
            bytes,
        });
    }
}

/// Why the tape camera gives no frame.
#[derive(Debug)]
pub enum TapeCameraError {
    BadFrame,
    Timeout,
    /// The recorded camera failed here.
    Recorded,
    /// The core pulled more than the recording holds: a divergence.
    NotRecorded,
    /// A recorded frame could not be inflated.
    Corrupt(String),
}

impl fmt::Display for TapeCameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TapeCameraError::BadFrame => f.write_str("a bad frame (recorded)"),
            TapeCameraError::Timeout => f.write_str("no frame within the timeout (recorded)"),
            TapeCameraError::Recorded => f.write_str("the camera failed (recorded)"),
            TapeCameraError::NotRecorded => f.write_str("a frame the recording does not hold"),
            TapeCameraError::Corrupt(e) => f.write_str(e),
        }
    }
}

pub struct TapeCamera {
    tape: SharedTape,
    buf: Vec<u8>,
}

impl TapeCamera {
    pub fn new(tape: SharedTape) -> TapeCamera {
        TapeCamera {
            tape,
            buf: Vec::new(),
        }
    }
}

impl FrameSource for TapeCamera {
    type Error = TapeCameraError;
    fn next_frame(&mut self, _timeout_us: u32) -> Result<Frame<'_>, TapeCameraError> {
        let mut t = self.tape.borrow_mut();
        let s = t.step().clone();
        if t.bad_served < s.bad_pulls {
            t.bad_served += 1;
            return Err(TapeCameraError::BadFrame);
        }
        if t.pull_served {
            t.diverge("the replay pulled another frame in this step".into(), None);
            return Err(TapeCameraError::NotRecorded);
        }
        t.pull_served = true;
        match s.pull {
            Pull::Frame {
                seq,
                t_us,
                width,
                height,
            } => {
                self.buf.clear();
                if t.use_frames {
                    let rec = t.rec.clone();
                    if let Some(f) = rec.frames.get(&s.index) {
                        if let Err(e) = f.decompress_into(&rec.file, &mut self.buf) {
                            let e = e.to_string();
                            t.bad_recording.get_or_insert_with(|| e.clone());
                            return Err(TapeCameraError::Corrupt(e));
                        }
                    }
                }
                Ok(Frame {
                    seq,
                    t_us,
                    width,
                    height,
                    format: PixelFormat::Yuyv,
                    data: &self.buf,
                })
            }
            Pull::Timeout => Err(TapeCameraError::Timeout),
            Pull::Error => Err(TapeCameraError::Recorded),
            Pull::None => {
                t.diverge(
                    "the replay pulled a frame, the recording did not".into(),
                    None,
                );
                Err(TapeCameraError::NotRecorded)
            }
        }
    }
    fn is_timeout(e: &TapeCameraError) -> bool {
        matches!(e, TapeCameraError::Timeout)
    }
    fn is_bad_frame(e: &TapeCameraError) -> bool {
        matches!(e, TapeCameraError::BadFrame)
    }
}

#[derive(Debug)]
pub struct TapeLinkError(&'static str);

impl fmt::Display for TapeLinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

pub struct TapeLink {
    tape: SharedTape,
    /// Reply bytes pending at the loop's start, served by the first read.
    pending: Vec<u8>,
}

impl TapeLink {
    pub fn new(tape: SharedTape, pending: Vec<u8>) -> TapeLink {
        TapeLink { tape, pending }
    }
}

impl ByteLink for TapeLink {
    type Error = TapeLinkError;
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TapeLinkError> {
        let mut t = self.tape.borrow_mut();
        let s = t.step().clone();
        if t.wrote.is_some() {
            t.diverge("a second write in one step".into(), None);
            return Err(TapeLinkError("a second write"));
        }
        t.wrote = Some(bytes.to_vec());
        match s.write {
            WriteOutcome::None => {
                t.diverge(
                    "the replay wrote here, the recording wrote nothing".into(),
                    Some((Vec::new(), bytes.to_vec())),
                );
                Ok(())
            }
            _ if s.tx.as_slice() != bytes => {
                t.diverge(
                    "the bytes written differ".into(),
                    Some((s.tx.to_vec(), bytes.to_vec())),
                );
                Ok(())
            }
            WriteOutcome::Ok => Ok(()),
            WriteOutcome::Error => Err(TapeLinkError("the serial write failed (recorded)")),
        }
    }
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, TapeLinkError> {
        if !self.pending.is_empty() {
            let n = self.pending.len().min(buf.len());
            buf[..n].copy_from_slice(&self.pending[..n]);
            self.pending.drain(..n);
            return Ok(n);
        }
        let mut t = self.tape.borrow_mut();
        let s = t.step().clone();
        if t.read_served {
            t.diverge("a second read in one step".into(), None);
            return Ok(0);
        }
        t.read_served = true;
        match s.read {
            ReadOutcome::Bytes => {
                let n = s.rx.len().min(buf.len());
                buf[..n].copy_from_slice(&s.rx[..n]);
                Ok(n)
            }
            ReadOutcome::Error => Err(TapeLinkError("the serial read failed (recorded)")),
            ReadOutcome::None => {
                t.diverge(
                    "the replay read the link, the recording did not".into(),
                    None,
                );
                Ok(0)
            }
        }
    }
    fn read_timeout(&mut self, buf: &mut [u8], _timeout_us: u32) -> Result<usize, TapeLinkError> {
        self.read_available(buf)
    }
}

/// Perception on the recorded pixels, or the recorded features.
pub struct TapePerception {
    pub tape: SharedTape,
    pub perception: Option<Box<Perception>>,
}

impl Perceive for TapePerception {
    /// The controller's gate for the effector reaches the replay's perception as it reached
    /// the firmware's (recorded features were chosen under it already).
    fn set_effector_gate(&mut self, gate: Option<Gate>) {
        if let Some(p) = &mut self.perception {
            p.set_effector_gate(gate);
        }
    }
    fn perceive(&mut self, frame: &Frame<'_>) -> Result<Features, FrameError> {
        let recorded = self.tape.borrow().step().perception;
        match (&mut self.perception, frame.data.is_empty()) {
            (Some(p), false) => {
                let got = p.process(frame);
                let same = match (&got, &recorded) {
                    (Ok(f), PerceptionOutcome::Features(r)) => f == r,
                    (Err(e), PerceptionOutcome::Refused(r)) => e == r,
                    _ => false,
                };
                if !same {
                    self.tape.borrow_mut().perception_differs += 1;
                }
                got
            }
            _ => match recorded {
                PerceptionOutcome::Features(f) => Ok(f),
                PerceptionOutcome::Refused(e) => Err(e),
                // The step ended before the controller used them (a failed read).
                PerceptionOutcome::NotRun => Ok(Features {
                    seq: frame.seq,
                    t_us: frame.t_us,
                    ..Features::default()
                }),
            },
        }
    }
}

/// The recorded answers of the host's release edge.
pub struct TapeEdges {
    pub tape: SharedTape,
    /// Why a held-back batch stopped the recorded run (the recording says only that it was
    /// held back: a dry run's gate holds back with `dry_run`, `--step`'s with `operator`).
    pub held_back: StopReason,
}

impl Edges for TapeEdges {
    fn release(&mut self, _batch: &[u8], _telemetry: &Telemetry) -> Release {
        match self.tape.borrow().step().release {
            ReleaseMark::SendAfterPause => Release::SendAfterPause,
            ReleaseMark::Stop => Release::Stop(self.held_back),
            ReleaseMark::Send | ReleaseMark::NotAsked => Release::Send,
        }
    }
}
