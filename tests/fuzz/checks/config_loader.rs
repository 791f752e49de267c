//! Fuzz check of the `servo` TOML config loader (`src/config/`, `servo::config::parse`,
//! feature `std`: the binary's and `servo-tools arm`'s).
//!
//! Owns: the invariants for one document: parsing and checking never panic; an error is one
//! line naming the origin; an accepted config can be printed (`--print-config`), and the
//! printed text is accepted again and prints the same (so what `--print-config` shows is a
//! config file that loads). Shared by the cargo-fuzz target `config_loader` (tests/fuzz) and
//! the regression replay in `cargo test` (tests/config_fuzz_regressions.rs).
//! Never: reads files or keeps state between inputs; a violated invariant is a panic.

use servo::config;

/// The origin named in error messages.
const ORIGIN: &str = "fuzz";

/// Check one input (non-UTF-8 inputs are skipped: a TOML document is text).
pub fn check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let cfg = match config::parse(text, ORIGIN) {
        Ok(cfg) => cfg,
        Err(e) => {
            let message = e.to_string();
            assert!(
                message.starts_with(&format!("config {ORIGIN}")),
                "error does not name the origin: {message}"
            );
            assert!(
                !message.contains('\n'),
                "error is not one line: {message:?}"
            );
            return;
        }
    };
    let printed = match cfg.to_toml() {
        Ok(t) => t,
        Err(e) => panic!("an accepted config cannot be printed: {e}"),
    };
    let again = match config::parse(&printed, ORIGIN) {
        Ok(c) => c,
        Err(e) => panic!("the printed config is refused: {e}\n{printed}"),
    };
    match again.to_toml() {
        Ok(t) => assert_eq!(t, printed, "printing the printed config changes it"),
        Err(e) => panic!("the re-read config cannot be printed: {e}"),
    }
}
