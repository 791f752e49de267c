//! "Save": the tuned markers written into the config file the console was started with.
//!
//! Owns: the only write the console makes. The file is read again at save time (edits made
//! meanwhile are kept), parsed with `toml_edit`, and only the `[markers.<name>]` keys whose
//! value changed are set (a key keeps its place, its spacing and its trailing comment; a
//! missing key is added to its marker's table; a ROI taken away is removed); nothing else of
//! the file changes, byte for byte. The result must load with the firmware's own loader
//! (`servo::config::parse_for_measuring`: what `servo --config FILE --print-config` runs,
//! the arm's measured values, which may come later, aside) and read back
//! as exactly the tuned settings, else nothing is written. The write is atomic: a temporary
//! file in the same directory (same permissions), synced, renamed over the config, and the
//! directory synced.
//! Never: writes any other file (a request naming another path is refused), or writes a
//! file the firmware would refuse.

use servo::config::MarkersConfig;
use servo::perception::{marker_name, MarkerSpec, PerceptionSettings, MARKERS};
use std::io::Write;
use std::path::{Path, PathBuf};
use toml_edit::{Array, DocumentMut, Item, Table, TableLike, Value};

/// Why a save was refused (`forbidden`: the request named another file or there is none).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SaveError {
    pub forbidden: bool,
    pub message: String,
}

fn refused(message: String) -> SaveError {
    SaveError {
        forbidden: true,
        message,
    }
}

fn failed(message: String) -> SaveError {
    SaveError {
        forbidden: false,
        message,
    }
}

/// What a save did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Saved {
    pub path: PathBuf,
    /// `markers.<name>.<key>` of every key set, added or removed.
    pub changed: Vec<String>,
    pub bytes: usize,
}

/// Checks that `requested` (None: the console's own file) is the file the console was
/// started with.
pub fn check_target(config: Option<&Path>, requested: Option<&Path>) -> Result<PathBuf, SaveError> {
    let Some(config) = config else {
        return Err(refused(
            "save refused: the console was started without --config FILE, so there is no config file to save to (start it with --config FILE)".into(),
        ));
    };
    let own = config
        .canonicalize()
        .map_err(|e| failed(format!("config {}: cannot resolve: {e}", config.display())))?;
    if let Some(req) = requested {
        let same = req.canonicalize().map(|r| r == own).unwrap_or(false);
        if !same {
            return Err(refused(format!(
                "save refused: {} is not the config this console was started with ({}): the console saves only to its --config file",
                req.display(),
                config.display()
            )));
        }
    }
    Ok(own)
}

/// f32 as the config writes it: the shortest decimal that reads back to the same f32.
fn written(x: f32) -> Value {
    Value::from(x.to_string().parse::<f64>().unwrap_or(f64::from(x)))
}

fn array(values: impl IntoIterator<Item = Value>) -> Value {
    let mut a: Array = values.into_iter().collect();
    a.fmt();
    Value::Array(a)
}

/// Sets `key` in `table` to `new`, keeping the key's place and the old value's decor.
fn set(table: &mut dyn TableLike, key: &str, mut new: Value) {
    match table.get_mut(key) {
        Some(Item::Value(old)) => {
            *new.decor_mut() = old.decor().clone();
            *old = new;
        }
        _ => {
            table.insert(key, Item::Value(new));
        }
    }
}

/// The `[markers.<name>]` table of `doc`, made (as `[markers.<name>]` at the end) if
/// missing; true when it was made (then every key must be written: the loader requires
/// `hue`, `saturation`, `value` and `min_area` in a marker's table).
fn marker_table<'d>(
    doc: &'d mut DocumentMut,
    name: &str,
) -> Result<(&'d mut dyn TableLike, bool), String> {
    let root = doc.as_table_mut();
    if !root.contains_key("markers") {
        let mut t = Table::new();
        t.set_implicit(true);
        root.insert("markers", Item::Table(t));
    }
    let markers = root
        .get_mut("markers")
        .and_then(Item::as_table_like_mut)
        .ok_or("`markers` is not a table")?;
    let made = !markers.contains_key(name);
    if made {
        markers.insert(name, Item::Table(Table::new()));
    }
    let table = markers
        .get_mut(name)
        .and_then(Item::as_table_like_mut)
        .ok_or_else(|| format!("`markers.{name}` is not a table"))?;
    Ok((table, made))
}

/// Writes `settings`' markers into `text` (a config the firmware loads): the new text and
/// the keys changed.
pub fn edit(
    text: &str,
    origin: &str,
    settings: &PerceptionSettings,
) -> Result<(String, Vec<String>), String> {
    // The arm's measured values may still be missing: marker tuning comes before them.
    let current = servo::config::parse_for_measuring(text, origin)
        .map(|(cfg, _)| cfg)
        .map_err(|e| format!("the config does not load as it is now, not saved: {e}"))?;
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| format!("config {origin}: not TOML: {e}"))?;
    let mut changed = Vec::new();
    let old = marker_specs(&current.markers);
    for m in MARKERS {
        let (was, now) = (old[m as usize], settings.markers[m as usize]);
        if was == now {
            continue;
        }
        let name = marker_name(m);
        let (table, made) =
            marker_table(&mut doc, name).map_err(|e| format!("config {origin}: {e}"))?;
        let mut note = |key: &str| changed.push(format!("markers.{name}.{key}"));
        let (a, b) = (was.hsv, now.hsv);
        if made || (a.h_min, a.h_max) != (b.h_min, b.h_max) {
            set(table, "hue", array([written(b.h_min), written(b.h_max)]));
            note("hue");
        }
        if made || (a.s_min, a.s_max) != (b.s_min, b.s_max) {
            set(
                table,
                "saturation",
                array([written(b.s_min), written(b.s_max)]),
            );
            note("saturation");
        }
        if made || (a.v_min, a.v_max) != (b.v_min, b.v_max) {
            set(table, "value", array([written(b.v_min), written(b.v_max)]));
            note("value");
        }
        if made || was.min_area != now.min_area {
            set(table, "min_area", Value::from(i64::from(now.min_area)));
            note("min_area");
        }
        if was.roi != now.roi || (made && now.roi.is_some()) {
            match now.roi {
                Some(r) => set(
                    table,
                    "roi",
                    array([r.x0, r.y0, r.x1, r.y1].map(|c| Value::from(i64::from(c)))),
                ),
                None => {
                    table.remove("roi");
                }
            }
            note("roi");
        }
    }
    let out = doc.to_string();
    let back = servo::config::parse_for_measuring(&out, origin)
        .map(|(cfg, _)| cfg)
        .map_err(|e| format!("the saved config would not load, not saved: {e}"))?;
    if marker_specs(&back.markers) != settings.markers {
        return Err(format!(
            "config {origin}: the markers would read back differently from the tuned ones, not saved"
        ));
    }
    Ok((out, changed))
}

/// The core's specs of a config's `[markers]`.
fn marker_specs(m: &MarkersConfig) -> [MarkerSpec; 3] {
    let cfg = servo::config::Config {
        markers: m.clone(),
        ..servo::config::Config::default()
    };
    cfg.perception_settings().markers
}

/// Saves `settings`' markers into `path` (already checked with [`check_target`]).
pub fn save(path: &Path, settings: &PerceptionSettings) -> Result<Saved, SaveError> {
    let origin = path.display().to_string();
    let text = servo::files::read_text(path, servo::files::CONFIG)
        .map_err(|e| failed(format!("config {origin}: {e}")))?;
    let (out, changed) = edit(&text, &origin, settings).map_err(failed)?;
    if changed.is_empty() {
        return Ok(Saved {
            path: path.to_path_buf(),
            changed,
            bytes: text.len(),
        });
    }
    write_atomically(path, out.as_bytes()).map_err(|e| {
        failed(format!(
            "config {origin}: cannot write: {e} (the file is unchanged)"
        ))
    })?;
    Ok(Saved {
        path: path.to_path_buf(),
        changed,
        bytes: out.len(),
    })
}

/// Replaces the file at `path` with `bytes`: a temporary file in the same directory (same
/// permissions), synced, renamed over it, and the directory synced. Also `arm jog`'s `floor`.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let permissions = std::fs::metadata(path)?.permissions();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".save")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().set_permissions(permissions)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests;
