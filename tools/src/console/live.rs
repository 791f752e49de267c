//! The live view and the tuning: the newest frame through the settings being tuned, the
//! changes to those settings, and the proposals from clicks.
//!
//! Owns: [`Live`] — the frame slot, the [`Tuner`] behind a lock, and the last analysis kept
//! for as long as neither the frame nor the settings change (several pages, or one page
//! polling, cost one analysis per frame) — and the JSON answers of `/api/live`,
//! `/api/tuning`, `/api/propose` and `/api/pixel`, and what a save is checked against.
//! Never: writes a file (saving is `save`'s), or holds the tuner's lock while waiting for a
//! frame.

use super::analysis::{self, blob_json, spec_json};
use super::checks;
use super::propose;
use super::source::FrameSlot;
use super::tuning::{self, InputError, Tuner};
use serde_json::{json, Map, Value};
use servo::perception::{
    marker_name, Blob, Marker, MarkerSpec, PerceptionSettings, YuvRange, MARKERS,
};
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
        let overlaps = checks::overlaps(tuner.settings());
        let (range, perception) = (self.range, tuner.perception());
        let analysed = self.slot.with_latest(|latest| {
            let latest = latest.ok_or_else(|| Unavailable("no frame yet".into()))?;
            analysis::analyse(perception, latest, range, generation)
                .map_err(|e| Unavailable(format!("frame {} refused: {e}", latest.count)))
        })?;
        let mut v = analysed.to_json();
        v["overlaps"] = json!(overlaps);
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
    /// the same frame (the settings being tuned are not changed). `apply` is true only when
    /// the proposal finds the clicked blob, the click is on no other marker's blob, and the
    /// range shares no colour with another marker's.
    pub fn propose(&self, body: &Map<String, Value>) -> Result<Value, TuneError> {
        let (m, x, y) = tuning::click(body, self.width, self.height).map_err(TuneError::Input)?;
        let name = marker_name(m);
        let base = self.settings();
        let current = *base.marker(m);
        // A copy of the frame: no lock is held while the pipelines are built and run.
        let latest = self
            .slot
            .with_latest(|l| l.cloned())
            .ok_or_else(|| TuneError::Unavailable(Unavailable("no frame yet".into())))?;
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
        let features = |s: &PerceptionSettings| {
            let mut pipeline = tuning::build(s).map_err(TuneError::Input)?;
            pipeline
                .process(&servo_hal::link::Frame {
                    seq: latest.seq,
                    t_us: latest.t_us,
                    width: latest.width,
                    height: latest.height,
                    format: servo_hal::link::PixelFormat::Yuyv,
                    data: &latest.data,
                })
                .map(|f| f.markers)
                .map_err(|e| TuneError::Unavailable(Unavailable(e.to_string())))
        };
        let inside =
            |b: &Blob| (b.x_min..=b.x_max).contains(&x) && (b.y_min..=b.y_max).contains(&y);
        // Whose blob the click is on with the markers as tuned now.
        let now = features(&base)?;
        let taken = MARKERS
            .into_iter()
            .filter(|&o| o != m)
            .find_map(|o| now[o as usize].filter(inside).map(|b| (o, b)));
        let blob = features(&settings)?[m as usize];
        let hits = blob.as_ref().is_some_and(inside);
        let overlaps: Vec<String> = checks::overlaps(&settings)
            .into_iter()
            .filter(|o| o.contains(&format!("markers.{name} ")))
            .collect();
        let message = match (&taken, &blob, hits) {
            (Some((o, b)), _, _) => format!(
                "not applied: the pixel at ({x}, {y}) is on the {} (its blob at ({:.1}, {:.1}), area {}): select \"{}\" to tune it, or click on the {name}",
                marker_name(*o), b.cx, b.cy, b.area, marker_name(*o)
            ),
            (None, _, _) if !overlaps.is_empty() => format!(
                "not applied: the range proposed for the {name} from {} pixels would share colours with another marker: {}",
                p.pixels,
                overlaps.join("; ")
            ),
            (None, Some(b), true) => format!(
                "proposed for the {name} from {} pixels: it finds the {name} at ({:.1}, {:.1}), area {}",
                p.pixels, b.cx, b.cy, b.area
            ),
            (None, Some(b), false) => format!(
                "not applied: proposed for the {name} from {} pixels, but with it the {name} is the blob at ({:.1}, {:.1}), not the one clicked: set a ROI or a larger minimum area",
                p.pixels, b.cx, b.cy
            ),
            (None, None, _) => format!(
                "not applied: proposed for the {name} from {} pixels, but it finds no {name} (under the minimum area {}, or outside its ROI)",
                p.pixels, current.min_area
            ),
        };
        let apply = taken.is_none() && overlaps.is_empty() && hits;
        Ok(json!({
            "marker": name,
            "click": [x, y],
            "seed_hsv": [p.seed.0, p.seed.1, p.seed.2],
            "pixels": p.pixels,
            "proposal": spec_json(&spec),
            "finds": { "found": blob.is_some(), "at_click": hits, "blob": blob.as_ref().map(blob_json) },
            "taken_by": taken.map(|(o, _)| marker_name(o)),
            "overlaps": overlaps,
            "apply": apply,
            "message": message,
        }))
    }

    /// `/api/pixel?x=X&y=Y`: pixel (x, y) of the newest frame as perception sees it: its
    /// YUV and HSV, its colour class with the settings being tuned (chroma-edge refinement
    /// included), the markers of that class and the markers whose range holds its HSV.
    pub fn pixel(&self, x: u16, y: u16) -> Result<Value, TuneError> {
        if x >= self.width || y >= self.height {
            return Err(TuneError::Input(InputError::new(
                if x >= self.width { "x" } else { "y" },
                format!(
                    "({x}, {y}) is not inside the {}x{} frame",
                    self.width, self.height
                ),
            )));
        }
        let mut tuner = lock(&self.tuner);
        let settings = *tuner.settings();
        let (range, perception) = (self.range, tuner.perception());
        let classes = perception.class_of_marker();
        self.slot.with_latest(|latest| {
            let l =
                latest.ok_or_else(|| TuneError::Unavailable(Unavailable("no frame yet".into())))?;
            let (w, xi, yi) = (usize::from(l.width), usize::from(x), usize::from(y));
            let row = &l.data[yi * w * 2..(yi + 1) * w * 2];
            let mut out = vec![0u8; w];
            perception.classify_row(row, &mut out);
            let class = out[xi];
            let (h, s, v) = propose::hsv_at(&l.data, w, xi, yi, range);
            let pair = (yi * w + (xi & !1)) * 2;
            let names = |f: &dyn Fn(Marker) -> bool| -> Vec<&str> {
                MARKERS
                    .into_iter()
                    .filter(|&m| f(m))
                    .map(marker_name)
                    .collect()
            };
            Ok(json!({
                "x": x,
                "y": y,
                "frame": l.count,
                "position": l.position,
                "yuv": [l.data[(yi * w + xi) * 2], l.data[pair + 1], l.data[pair + 3]],
                "hsv": [h, s, v],
                "class": class,
                "markers": names(&|m| class != 0 && classes[m as usize] == class),
                "in_range": names(&|m| settings.marker(m).hsv.contains(h, s, v)),
            }))
        })
    }

    /// The settings a save would write and the markers the current frame does not show with
    /// them (Err: no frame to check against).
    pub fn save_check(&self) -> (PerceptionSettings, Result<Vec<Marker>, Unavailable>) {
        // The view and the settings of the same tuning generation (a change between the two
        // reads is rare: read again).
        for _ in 0..3 {
            let v = match self.view() {
                Ok(v) => v,
                Err(u) => return (self.settings(), Err(u)),
            };
            let t = lock(&self.tuner);
            if v["generation"].as_u64() == Some(t.generation()) {
                let lost = MARKERS
                    .into_iter()
                    .filter(|&m| v["markers"][marker_name(m)]["found"] != json!(true))
                    .collect();
                return (*t.settings(), Ok(lost));
            }
        }
        (
            self.settings(),
            Err(Unavailable(
                "the tuning changed while it was checked: save again".into(),
            )),
        )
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
