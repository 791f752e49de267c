//! One loop step as recorded: every input the core took in it, and the bytes it wrote.
//!
//! Owns: [`StepRecord`] (a fixed-size value the loop fills and hands to the writer through a
//! wait-free queue: no allocation) and its binary layout in a `STEP` chunk, all integers
//! little-endian, in this order:
//! ```text
//! index u64 · flags u8 (bit 0: the host asked to stop before the step) · bad_pulls u16
//! pull u8: 0 none | 1 frame (seq u32, t_us u64, width u16, height u16) | 2 timeout | 3 error
//! perception u8: 0 not run | 1 features (seq u32, t_us u64, 3 × marker, runs u32, blobs u32,
//!                  then, from version 2: effector candidates seen u8, refused u8)
//!                | 2 refused (kind u8: 0 format 1 width 2 height 3 length, a u32, b u32)
//!     marker = present u8, then if 1: area u32, cx f32, cy f32, x_min y_min x_max y_max u16
//! read u8: 0 none | 1 bytes (len u16 ≤ 256, bytes) | 2 error
//! release u8: 0 not asked | 1 send | 2 send after a pause | 3 stop
//! write u8: 0 none | 1 ok | 2 error; if not 0: len u16 ≤ 128, bytes
//! frame u8: 0 not recorded | 1 in a FRAM chunk | 2 missed (no free buffer)
//! ```
//! A version-1 record has no effector candidates (the firmware had no gate then): they are
//! read as one seen where the effector was chosen, none refused — what a clean run's
//! perception gives.
//! Never: decodes a length beyond its bound, or accepts trailing bytes or a field the writer
//! would have written otherwise (what decodes encodes to the same bytes, in version 2).

use std::format;
use std::prelude::rust_2021::*;

use heapless::Vec as FixedVec;
use servo_hal::link::PixelFormat;

use crate::control::{Batch, BATCH_CAPACITY};
use crate::perception::{Blob, EffectorCandidates, Features, FrameError, OverflowCounts};
use crate::runner::seams::RX_CHUNK;

/// The camera pull that ended the step's frame search (after `bad_pulls` bad frames).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pull {
    /// No pull ended it (the run ended before, or the bad frames faulted it).
    None,
    Frame {
        seq: u32,
        t_us: u64,
        width: u16,
        height: u16,
    },
    Timeout,
    Error,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PerceptionOutcome {
    NotRun,
    Features(Features),
    Refused(FrameError),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReadOutcome {
    None,
    Bytes,
    Error,
}

/// What the host's release edge answered for the step's batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReleaseMark {
    NotAsked,
    Send,
    SendAfterPause,
    Stop,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriteOutcome {
    None,
    Ok,
    Error,
}

/// Whether the step's frame is in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameMark {
    NotRecorded,
    Recorded,
    Missed,
}

/// One loop step (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    pub index: u64,
    pub stop_requested: bool,
    pub bad_pulls: u16,
    pub pull: Pull,
    pub perception: PerceptionOutcome,
    pub read: ReadOutcome,
    /// The bytes the read returned.
    pub rx: FixedVec<u8, RX_CHUNK>,
    pub release: ReleaseMark,
    pub write: WriteOutcome,
    /// The bytes given to the write (written, or failed).
    pub tx: Batch,
    pub frame: FrameMark,
}

impl StepRecord {
    pub const fn new(index: u64) -> StepRecord {
        StepRecord {
            index,
            stop_requested: false,
            bad_pulls: 0,
            pull: Pull::None,
            perception: PerceptionOutcome::NotRun,
            read: ReadOutcome::None,
            rx: FixedVec::new(),
            release: ReleaseMark::NotAsked,
            write: WriteOutcome::None,
            tx: FixedVec::new(),
            frame: FrameMark::NotRecorded,
        }
    }

    /// The bytes of a `STEP` chunk.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&self.index.to_le_bytes());
        out.push(u8::from(self.stop_requested));
        out.extend_from_slice(&self.bad_pulls.to_le_bytes());
        match self.pull {
            Pull::None => out.push(0),
            Pull::Frame {
                seq,
                t_us,
                width,
                height,
            } => {
                out.push(1);
                out.extend_from_slice(&seq.to_le_bytes());
                out.extend_from_slice(&t_us.to_le_bytes());
                out.extend_from_slice(&width.to_le_bytes());
                out.extend_from_slice(&height.to_le_bytes());
            }
            Pull::Timeout => out.push(2),
            Pull::Error => out.push(3),
        }
        match &self.perception {
            PerceptionOutcome::NotRun => out.push(0),
            PerceptionOutcome::Features(f) => {
                out.push(1);
                out.extend_from_slice(&f.seq.to_le_bytes());
                out.extend_from_slice(&f.t_us.to_le_bytes());
                for m in &f.markers {
                    match m {
                        None => out.push(0),
                        Some(b) => {
                            out.push(1);
                            out.extend_from_slice(&b.area.to_le_bytes());
                            out.extend_from_slice(&b.cx.to_le_bytes());
                            out.extend_from_slice(&b.cy.to_le_bytes());
                            for v in [b.x_min, b.y_min, b.x_max, b.y_max] {
                                out.extend_from_slice(&v.to_le_bytes());
                            }
                        }
                    }
                }
                out.extend_from_slice(&f.overflow.runs.to_le_bytes());
                out.extend_from_slice(&f.overflow.blobs.to_le_bytes());
                out.push(f.effector.seen);
                out.push(f.effector.refused);
            }
            PerceptionOutcome::Refused(e) => {
                out.push(2);
                let (kind, a, b) = match *e {
                    FrameError::Format { .. } => (0u8, 0u32, 0u32),
                    FrameError::Width { expected, got } => (1, u32::from(expected), u32::from(got)),
                    FrameError::Height { expected, got } => {
                        (2, u32::from(expected), u32::from(got))
                    }
                    FrameError::Length { expected, got } => (3, sat(expected), sat(got)),
                };
                out.push(kind);
                out.extend_from_slice(&a.to_le_bytes());
                out.extend_from_slice(&b.to_le_bytes());
            }
        }
        out.push(match self.read {
            ReadOutcome::None => 0,
            ReadOutcome::Bytes => 1,
            ReadOutcome::Error => 2,
        });
        if self.read == ReadOutcome::Bytes {
            out.extend_from_slice(&(self.rx.len() as u16).to_le_bytes());
            out.extend_from_slice(&self.rx);
        }
        out.push(match self.release {
            ReleaseMark::NotAsked => 0,
            ReleaseMark::Send => 1,
            ReleaseMark::SendAfterPause => 2,
            ReleaseMark::Stop => 3,
        });
        out.push(match self.write {
            WriteOutcome::None => 0,
            WriteOutcome::Ok => 1,
            WriteOutcome::Error => 2,
        });
        if self.write != WriteOutcome::None {
            out.extend_from_slice(&(self.tx.len() as u16).to_le_bytes());
            out.extend_from_slice(&self.tx);
        }
        out.push(match self.frame {
            FrameMark::NotRecorded => 0,
            FrameMark::Recorded => 1,
            FrameMark::Missed => 2,
        });
    }

    /// Reads a `STEP` payload of this build's format version; the error says which field is
    /// wrong.
    pub fn decode(payload: &[u8]) -> Result<StepRecord, String> {
        StepRecord::decode_version(payload, super::VERSION)
    }

    /// Reads a `STEP` payload of a file of format `version` (1 or 2).
    pub fn decode_version(payload: &[u8], version: u16) -> Result<StepRecord, String> {
        let mut r = Bytes { b: payload, at: 0 };
        let mut s = StepRecord::new(r.u64("index")?);
        s.stop_requested = match r.u8("flags")? {
            0 => false,
            1 => true,
            v => return Err(format!("flags {v:#x}: only bit 0 is defined")),
        };
        s.bad_pulls = r.u16("bad_pulls")?;
        s.pull = match r.u8("pull")? {
            0 => Pull::None,
            1 => Pull::Frame {
                seq: r.u32("pull.seq")?,
                t_us: r.u64("pull.t_us")?,
                width: r.u16("pull.width")?,
                height: r.u16("pull.height")?,
            },
            2 => Pull::Timeout,
            3 => Pull::Error,
            v => return Err(format!("pull kind {v} (expected 0..=3)")),
        };
        s.perception = match r.u8("perception")? {
            0 => PerceptionOutcome::NotRun,
            1 => {
                let mut f = Features {
                    seq: r.u32("features.seq")?,
                    t_us: r.u64("features.t_us")?,
                    ..Features::default()
                };
                for m in f.markers.iter_mut() {
                    *m = match r.u8("marker present")? {
                        0 => None,
                        1 => Some(Blob {
                            area: r.u32("blob.area")?,
                            cx: r.f32("blob.cx")?,
                            cy: r.f32("blob.cy")?,
                            x_min: r.u16("blob.x_min")?,
                            y_min: r.u16("blob.y_min")?,
                            x_max: r.u16("blob.x_max")?,
                            y_max: r.u16("blob.y_max")?,
                        }),
                        v => return Err(format!("marker present {v} (expected 0 or 1)")),
                    };
                }
                f.overflow = OverflowCounts {
                    runs: r.u32("overflow.runs")?,
                    blobs: r.u32("overflow.blobs")?,
                };
                f.effector = if version >= 2 {
                    EffectorCandidates {
                        seen: r.u8("effector.seen")?,
                        refused: r.u8("effector.refused")?,
                    }
                } else {
                    EffectorCandidates {
                        seen: u8::from(f.markers[0].is_some()),
                        refused: 0,
                    }
                };
                PerceptionOutcome::Features(f)
            }
            2 => {
                let kind = r.u8("refusal kind")?;
                let (a, b) = (r.u32("refusal.a")?, r.u32("refusal.b")?);
                let small =
                    |v: u32| u16::try_from(v).map_err(|_| format!("refusal value {v} > 65535"));
                PerceptionOutcome::Refused(match kind {
                    // The writer puts 0, 0 there: anything else is not a record it wrote.
                    0 if (a, b) != (0, 0) => {
                        return Err(format!(
                            "format refusal with values {a}, {b} (expected 0, 0)"
                        ))
                    }
                    0 => FrameError::Format {
                        got: PixelFormat::Yuyv,
                    },
                    1 => FrameError::Width {
                        expected: small(a)?,
                        got: small(b)?,
                    },
                    2 => FrameError::Height {
                        expected: small(a)?,
                        got: small(b)?,
                    },
                    3 => FrameError::Length {
                        expected: a as usize,
                        got: b as usize,
                    },
                    v => return Err(format!("refusal kind {v} (expected 0..=3)")),
                })
            }
            v => return Err(format!("perception kind {v} (expected 0..=2)")),
        };
        s.read = match r.u8("read")? {
            0 => ReadOutcome::None,
            1 => ReadOutcome::Bytes,
            2 => ReadOutcome::Error,
            v => return Err(format!("read kind {v} (expected 0..=2)")),
        };
        if s.read == ReadOutcome::Bytes {
            let n = usize::from(r.u16("read length")?);
            if n > RX_CHUNK {
                return Err(format!("read length {n} > {RX_CHUNK}"));
            }
            s.rx = FixedVec::from_slice(r.take(n, "read bytes")?)
                .map_err(|_| "read bytes".to_string())?;
        }
        s.release = match r.u8("release")? {
            0 => ReleaseMark::NotAsked,
            1 => ReleaseMark::Send,
            2 => ReleaseMark::SendAfterPause,
            3 => ReleaseMark::Stop,
            v => return Err(format!("release {v} (expected 0..=3)")),
        };
        s.write = match r.u8("write")? {
            0 => WriteOutcome::None,
            1 => WriteOutcome::Ok,
            2 => WriteOutcome::Error,
            v => return Err(format!("write kind {v} (expected 0..=2)")),
        };
        if s.write != WriteOutcome::None {
            let n = usize::from(r.u16("write length")?);
            if n > BATCH_CAPACITY {
                return Err(format!("write length {n} > {BATCH_CAPACITY}"));
            }
            s.tx = FixedVec::from_slice(r.take(n, "write bytes")?)
                .map_err(|_| "write bytes".to_string())?;
        }
        s.frame = match r.u8("frame")? {
            0 => FrameMark::NotRecorded,
            1 => FrameMark::Recorded,
            2 => FrameMark::Missed,
            v => return Err(format!("frame mark {v} (expected 0..=2)")),
        };
        if r.at != payload.len() {
            return Err(format!("{} byte(s) after the record", payload.len() - r.at));
        }
        Ok(s)
    }
}

fn sat(v: usize) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

/// A bounded little-endian reader over a payload.
pub(crate) struct Bytes<'a> {
    pub b: &'a [u8],
    pub at: usize,
}

impl<'a> Bytes<'a> {
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if self.b.len() - self.at < n {
            return Err(format!(
                "cut short in {what} (byte {} of the payload)",
                self.at
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }
    pub fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.arr::<1>(what)?[0])
    }
    pub fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.arr(what)?))
    }
    pub fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.arr(what)?))
    }
    pub fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.arr(what)?))
    }
    pub fn f32(&mut self, what: &str) -> Result<f32, String> {
        Ok(f32::from_le_bytes(self.arr(what)?))
    }
}
