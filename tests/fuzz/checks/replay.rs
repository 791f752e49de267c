//! Replay of a fuzz target's kept inputs in plain `cargo test`: the crash inputs kept as
//! regressions (`tests/fuzz/regressions/<target>/`) and the seed corpus
//! (`tests/fuzz/corpus/<target>/`), each through the target's check.
//!
//! Owns: finding those files and reporting every input whose check panics, by path.
//! Never: writes anything, or passes when the seed corpus is missing (a renamed directory
//! must not turn the replay into a no-op).

use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};

/// The regular files of `dir` (none if it does not exist), sorted, dotfiles skipped.
fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| !n.starts_with('.'))
        })
        .collect();
    v.sort();
    v
}

/// Runs `check` on every kept input of `target`; panics listing the inputs that failed.
pub fn replay(fuzz_dir: &Path, target: &str, check: impl Fn(&[u8])) {
    let corpus = files(&fuzz_dir.join("corpus").join(target));
    assert!(
        !corpus.is_empty(),
        "no seed corpus for {target} in {}",
        fuzz_dir.display()
    );
    let regressions = files(&fuzz_dir.join("regressions").join(target));
    let mut failed = Vec::new();
    for path in regressions.iter().chain(corpus.iter()) {
        let data = match std::fs::read(path) {
            Ok(d) => d,
            Err(e) => panic!("cannot read {}: {e}", path.display()),
        };
        if panic::catch_unwind(AssertUnwindSafe(|| check(&data))).is_err() {
            failed.push(path.display().to_string());
        }
    }
    assert!(
        failed.is_empty(),
        "{target}: {} of {} kept inputs fail their check: {failed:?}",
        failed.len(),
        regressions.len() + corpus.len()
    );
}
