//! Perception: one YUYV frame → the three markers' blob features.
//!
//! Owns: the class lookup table (built once from per-marker HSV ranges), the run-length +
//! union-find connected components of fixed capacity, and the choice of one blob per marker.
//! Never: allocates, panics on any frame content, or keeps a reference to a frame.
//!
//! One frame is one pass over its rows: each row is classified into runs of equal colour
//! class (`run_length`), the runs are linked to the previous row's runs by union-find
//! (`components`), and each component is judged as soon as it ends (`marker_choice`), so
//! nothing but two rows of runs and the open components is ever held. Capacities are fixed
//! at compile time ([`MAX_WIDTH`] × [`MAX_HEIGHT`] frames, [`MAX_RUNS_PER_ROW`] runs per
//! row, [`MAX_BLOBS`] listed blobs); anything that does not fit is counted in
//! [`OverflowCounts`].

mod class_table;
mod components;
mod features;
mod marker_choice;
mod run_length;
mod settings;

#[cfg(test)]
pub(crate) mod test_frames;
#[cfg(test)]
mod tests;

use core::fmt;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use servo_hal::link::{Frame, PixelFormat};

pub use class_table::{rgb_to_hsv, yuv_to_hsv, ClassTable, BACKGROUND, CLASS_COUNT};
pub use components::MAX_LABELS;
pub use features::{Blob, EffectorCandidates, Features, Marker, OverflowCounts, MARKERS};
pub use marker_choice::Gate;
pub use run_length::MAX_RUNS_PER_ROW;
pub use settings::{
    marker_name, Connectivity, HsvRange, MarkerSpec, PerceptionSettings, Roi, SettingsError,
    YuvRange, BLUE, DEFAULT_MIN_AREA, GREEN, MAX_HEIGHT, MAX_WIDTH, RED, THESIS_FIXED_ROI,
};

use components::Components;
use marker_choice::MarkerChoice;

/// Capacity of the per-frame list of blobs ([`Perception::blobs`]).
pub const MAX_BLOBS: usize = 64;

/// A finished component with its colour class id (see [`Perception::class_of_marker`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClassBlob {
    pub class: u8,
    pub blob: Blob,
}

/// Counters of the last processed frame (for telemetry and tuning).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Runs encoded (all classes, all rows).
    pub runs: u32,
    /// Connected components finished (any size).
    pub components: u32,
    /// Components listed in [`Perception::blobs`].
    pub listed: u32,
}

/// Why a frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Not a format perception reads.
    Format { got: PixelFormat },
    /// The frame's width differs from the configured one.
    Width { expected: u16, got: u16 },
    /// The frame's height differs from the configured one.
    Height { expected: u16, got: u16 },
    /// The payload is not `width × height × 2` bytes (truncated or oversized).
    Length { expected: usize, got: usize },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FrameError::Format { got } => write!(f, "frame format {got} is not YUYV"),
            FrameError::Width { expected, got } => {
                write!(
                    f,
                    "frame width {got} differs from the configured {expected}"
                )
            }
            FrameError::Height { expected, got } => {
                write!(
                    f,
                    "frame height {got} differs from the configured {expected}"
                )
            }
            FrameError::Length { expected, got } => write!(
                f,
                "frame payload is {got} bytes, expected {expected} (width × height × 2){}",
                if got < expected { ": truncated" } else { "" }
            ),
        }
    }
}

/// The listed blobs of one frame (zero-valid, like the other large parts).
struct BlobList {
    items: [ClassBlob; MAX_BLOBS],
    len: usize,
    /// Smallest `min_area` of each class's markers: smaller components are not listed.
    min_area: [u32; CLASS_COUNT],
}

/// The perception pipeline with its table and all scratch memory (about 300 KiB: build it in
/// place with [`Perception::init_in_place`] where the stack is small).
pub struct Perception {
    settings: PerceptionSettings,
    table: ClassTable,
    components: Components,
    choice: MarkerChoice,
    blobs: BlobList,
    stats: FrameStats,
}

impl Perception {
    /// Validates `settings` and builds the class table (a few milliseconds). Returns the
    /// pipeline by value: about 300 KiB pass through the stack.
    pub fn new(settings: &PerceptionSettings) -> Result<Perception, SettingsError> {
        let mut slot = MaybeUninit::uninit();
        Perception::init_in_place(&mut slot, settings)?;
        // SAFETY: `init_in_place` returned Ok, so it initialised every field of `slot`.
        Ok(unsafe { slot.assume_init() })
    }

    /// Like [`Perception::new`], but builds into `slot` (e.g. a `Box<MaybeUninit<_>>`)
    /// without any large stack temporary. On error, `slot` is left uninitialised.
    pub fn init_in_place<'s>(
        slot: &'s mut MaybeUninit<Perception>,
        settings: &PerceptionSettings,
    ) -> Result<&'s mut Perception, SettingsError> {
        settings.validate()?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` points to writable, properly aligned memory for a `Perception`. Each field
        // is written exactly once through a raw pointer (no reference to uninitialised memory
        // is made): `table`, `components` and `blobs` with all-zero bytes, which their type
        // docs guarantee to be valid values (integers, floats, bools and arrays of those);
        // `settings`, `choice` and `stats` with whole values. After that every field is
        // initialised, so `assume_init_mut` is sound.
        let this = unsafe {
            addr_of_mut!((*p).table).write_bytes(0, 1);
            addr_of_mut!((*p).components).write_bytes(0, 1);
            addr_of_mut!((*p).blobs).write_bytes(0, 1);
            addr_of_mut!((*p).settings).write(*settings);
            addr_of_mut!((*p).choice).write(MarkerChoice::new(settings, [BACKGROUND; 3]));
            addr_of_mut!((*p).stats).write(FrameStats::default());
            slot.assume_init_mut()
        };
        this.table.build(settings);
        let classes = this.table.class_of_marker();
        this.choice = MarkerChoice::new(settings, classes);
        for class in 0..CLASS_COUNT {
            this.blobs.min_area[class] = this.choice.min_area_of_class(class as u8);
        }
        Ok(this)
    }

    /// The settings this pipeline was built for.
    pub fn settings(&self) -> &PerceptionSettings {
        &self.settings
    }

    /// The colour class id of each marker (indexed by `Marker as usize`); markers with equal
    /// HSV ranges share one.
    pub fn class_of_marker(&self) -> [u8; 3] {
        self.table.class_of_marker()
    }

    /// The class lookup table (e.g. for a tool that paints the class of every pixel).
    pub fn class_table(&self) -> &ClassTable {
        &self.table
    }

    /// The components of the last frame with at least the smallest `min_area` of their
    /// class, in the order they finished, at most [`MAX_BLOBS`] (the rest is counted in
    /// `Features::overflow.blobs`; the marker choice saw them all regardless).
    pub fn blobs(&self) -> &[ClassBlob] {
        &self.blobs.items[..self.blobs.len.min(MAX_BLOBS)]
    }

    /// Holds the effector's candidates to `gate` from the next frame on (`None`: the largest
    /// candidate anywhere, as without a controller's word on where it can be).
    pub fn set_effector_gate(&mut self, gate: Option<Gate>) {
        self.choice.set_effector_gate(gate);
    }

    /// Counters of the last frame.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// The colour class of every pixel of one YUYV row, decided exactly as [`process`] decides
    /// it (table lookup and the chroma-edge refinement of `run_length`): `classes[x]` for
    /// `x < row.len() / 2` (at most [`MAX_WIDTH`]), [`BACKGROUND`] elsewhere. For tools that
    /// show the class mask the firmware sees. Returns the runs that did not fit the row's
    /// buffer (their pixels are left background, as `process` drops them).
    ///
    /// [`process`]: Perception::process
    pub fn classify_row(&self, row: &[u8], classes: &mut [u8]) -> u32 {
        let mut runs = run_length::RunRow {
            runs: [run_length::Run::default(); MAX_RUNS_PER_ROW],
            len: 0,
        };
        let dropped = run_length::encode_row(&self.table, row, &mut runs);
        classes.fill(BACKGROUND);
        for run in runs.as_slice() {
            let end = (usize::from(run.x1) + 1).min(classes.len());
            if let Some(span) = classes.get_mut(usize::from(run.x0)..end) {
                span.fill(run.class);
            }
        }
        dropped
    }

    /// Checks that `frame` is what the settings describe.
    pub fn check_frame(&self, frame: &Frame) -> Result<(), FrameError> {
        if frame.format != PixelFormat::Yuyv {
            return Err(FrameError::Format { got: frame.format });
        }
        let (w, h) = (self.settings.width, self.settings.height);
        if frame.width != w {
            return Err(FrameError::Width {
                expected: w,
                got: frame.width,
            });
        }
        if frame.height != h {
            return Err(FrameError::Height {
                expected: h,
                got: frame.height,
            });
        }
        let expected = usize::from(w) * usize::from(h) * 2;
        if frame.data.len() != expected {
            return Err(FrameError::Length {
                expected,
                got: frame.data.len(),
            });
        }
        Ok(())
    }

    /// One frame → the chosen blob per marker. A refused frame leaves no trace.
    pub fn process(&mut self, frame: &Frame) -> Result<Features, FrameError> {
        self.check_frame(frame)?;
        let row_bytes = usize::from(self.settings.width) * 2;
        let Perception {
            settings,
            table,
            components,
            choice,
            blobs,
            stats,
        } = self;
        components.start_frame(settings.connectivity);
        choice.start_frame();
        blobs.len = 0;
        let (mut finished, mut listed_overflow) = (0u32, 0u32);
        let (mut runs_total, mut runs_dropped) = (0u32, 0u32);
        let mut sink = |class: u8, blob: Blob| {
            finished += 1;
            choice.consider(class, &blob);
            let min_area = blobs
                .min_area
                .get(usize::from(class))
                .copied()
                .unwrap_or(u32::MAX);
            if blob.area >= min_area {
                match blobs.items.get_mut(blobs.len) {
                    Some(slot) => {
                        *slot = ClassBlob { class, blob };
                        blobs.len += 1;
                    }
                    None => listed_overflow += 1,
                }
            }
        };
        for (y, row) in frame.data.chunks_exact(row_bytes).enumerate() {
            let runs = components.current_row_mut();
            runs_dropped += run_length::encode_row(table, row, runs);
            runs_total += runs.len as u32;
            components.link_row(y as u16, &mut sink);
        }
        components.finish_frame(&mut sink);
        let overflow = OverflowCounts {
            runs: runs_dropped,
            blobs: listed_overflow + components.dropped_runs,
        };
        *stats = FrameStats {
            runs: runs_total,
            components: finished,
            listed: blobs.len as u32,
        };
        Ok(Features {
            seq: frame.seq,
            t_us: frame.t_us,
            markers: choice.chosen(),
            overflow,
            effector: choice.effector_candidates(),
        })
    }
}
