//! The live view and the tuning: the newest frame through the settings being tuned, the
//! changes to those settings, and the proposals from clicks.
//!
//! Owns: [`Live`] — the frame slot, the [`Tuner`] behind a lock, and the last analysis kept
//! for as long as neither the frame nor the settings change (several pages, or one page
//! polling, cost one analysis per frame) — and the JSON answers of `/api/live`,
//! `/api/tuning` and `/api/propose`.
//! Never: writes a file (saving is `save`'s), or holds the tuner's lock while waiting for a
//! frame.

use super::analysis::{self, blob_json, spec_json};
use super::propose;
use super::source::FrameSlot;
use super::tuning::{self, InputError, Tuner};
use serde_json::{json, Map, Value};
use servo::perception::{marker_name, MarkerSpec, PerceptionSettings, YuvRange};
use std::sync::{Arc, Mutex, MutexGuard};

/// The live view's state, shared by the HTTP workers.
pub struct Live {
    slot: Arc<FrameSlot>,
    tuner: Mutex<Tuner>,
    /// (frame counter, tuning generation) and the analysis JSON of that pair.
    cache: Mutex<Option<(u64, u64, Arc<Value>)>>,
    range: YuvRange,
    width: u16,
    height: u16,
}

/// A failure of the live view that is not the request's fault (status 503).
#[derive(Clone, Debug)]
pub struct Unavailable(pub String);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Live {
    pub fn new(slot: Arc<FrameSlot>, settings: PerceptionSettings) -> Result<Live, InputError> {
        Ok(Live {
            slot,
            range: settings.yuv_range,
            width: settings.width,
            height: settings.height,
            tuner: Mutex::new(Tuner::new(settings)?),
            cache: Mutex::new(None),
        })
    }

    /// The settings being tuned.
    pub fn settings(&self) -> PerceptionSettings {
        *lock(&self.tuner).settings()
    }

    pub fn size(&self) -> (u16, u16) {
        (self.width, self.height)
    }

    /// The current tuning of every marker, as the page's controls read it.
    pub fn tuning_json(&self) -> Value {
        let t = lock(&self.tuner);
        let markers: Map<String, Value> = servo::perception::MARKERS
            .iter()
            .map(|&m| {
                (
                    marker_name(m).to_string(),
                    spec_json(t.settings().marker(m)),
                )
            })
            .collect();
        json!({ "generation": t.generation(), "markers": markers })
    }

    /// The newest frame analysed with the current settings.
    pub fn view(&self) -> Result<Arc<Value>, Unavailable> {
        let count = self.slot.count();
        if count == 0 {
            return Err(Unavailable(match self.slot.stopped() {
                Some(why) => format!("the frame source stopped: {why}"),
                None => "no frame yet".into(),
            }));
        }
        let mut tuner = lock(&self.tuner);
        let generation = tuner.generation();
        if let Some((c, g, v)) = lock(&self.cache).as_ref() {
            if (*c, *g) == (count, generation) {
                return Ok(v.clone());
            }
        }
        let (range, perception) = (self.range, tuner.perception());
        let analysed = self.slot.with_latest(|latest| {
            let latest = latest.ok_or_else(|| Unavailable("no frame yet".into()))?;
            analysis::analyse(perception, latest, range, generation)
                .map_err(|e| Unavailable(format!("frame {} refused: {e}", latest.count)))
        })?;
        let mut v = analysed.to_json();
        if let Some(why) = self.slot.stopped() {
            v["source_stopped"] = json!(why);
        }
        let v = Arc::new(v);
        *lock(&self.cache) = Some((analysed.frame, generation, v.clone()));
        Ok(v)
    }

    /// `/api/tuning`: one marker's settings; answers the view with them.
    pub fn tune(&self, body: &Map<String, Value>) -> Result<Arc<Value>, TuneError> {
        let (m, spec) =
            tuning::marker_spec(body, self.width, self.height).map_err(TuneError::Input)?;
        lock(&self.tuner).apply(m, spec).map_err(TuneError::Input)?;
        self.view().map_err(TuneError::Unavailable)
    }

    /// `/api/propose`: the range of the marker under a click, and what it finds when tried on
    /// the same frame (the settings being tuned are not changed).
    pub fn propose(&self, body: &Map<String, Value>) -> Result<Value, TuneError> {
        let (m, x, y) = tuning::click(body, self.width, self.height).map_err(TuneError::Input)?;
        let name = marker_name(m);
        // The settings are copied first: the tuner's lock is never taken inside the slot's.
        let base = self.settings();
        let current = *base.marker(m);
        let outcome = self.slot.with_latest(|latest| {
            let latest =
                latest.ok_or_else(|| TuneError::Unavailable(Unavailable("no frame yet".into())))?;
            let p = propose::propose(&latest.data, latest.width, latest.height, self.range, x, y)
                .map_err(|e| TuneError::Input(InputError::new("x", e)))?;
            let spec = MarkerSpec {
                hsv: p.hsv,
                ..current
            };
            let mut settings = base;
            settings.markers[m as usize] = spec;
            settings
                .validate()
                .map_err(|e| TuneError::Input(tuning::settings_error(&e)))?;
            let mut trial = tuning::build(&settings).map_err(TuneError::Input)?;
            let features = trial
                .process(&servo_hal::link::Frame {
                    seq: latest.seq,
                    t_us: latest.t_us,
                    width: latest.width,
                    height: latest.height,
                    format: servo_hal::link::PixelFormat::Yuyv,
                    data: &latest.data,
                })
                .map_err(|e| TuneError::Unavailable(Unavailable(e.to_string())))?;
            Ok::<_, TuneError>((p, spec, features.markers[m as usize]))
        })?;
        let (p, spec, blob) = outcome;
        let hits = blob
            .is_some_and(|b| (b.x_min..=b.x_max).contains(&x) && (b.y_min..=b.y_max).contains(&y));
        let message = match (&blob, hits) {
            (Some(b), true) => format!(
                "proposed for the {name} from {} pixels: it finds the {name} at ({:.1}, {:.1}), area {}",
                p.pixels, b.cx, b.cy, b.area
            ),
            (Some(b), false) => format!(
                "proposed for the {name} from {} pixels, but with it the {name} is the blob at ({:.1}, {:.1}), not the one clicked: set a ROI or a larger minimum area",
                p.pixels, b.cx, b.cy
            ),
            (None, _) => format!(
                "proposed for the {name} from {} pixels, but it finds no {name} (under the minimum area {}, or outside its ROI)",
                p.pixels, current.min_area
            ),
        };
        Ok(json!({
            "marker": name,
            "click": [x, y],
            "seed_hsv": [p.seed.0, p.seed.1, p.seed.2],
            "pixels": p.pixels,
            "proposal": spec_json(&spec),
            "finds": { "found": blob.is_some(), "at_click": hits, "blob": blob.as_ref().map(blob_json) },
            "message": message,
        }))
    }
}

/// Why `/api/tuning` or `/api/propose` failed.
#[derive(Debug)]
pub enum TuneError {
    /// The request's fault (400).
    Input(InputError),
    /// No frame to show (503).
    Unavailable(Unavailable),
}
