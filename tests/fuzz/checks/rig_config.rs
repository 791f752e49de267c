//! Fuzz check of the rig's TOML configuration, `servo_hal::sim::config::RigConfig`.
//!
//! Owns: the invariants for one document: parsing (`servo_hal::strict_toml::from_str`: fixed
//! arrays of their exact length) and validation never
//! panic and agree with `RigConfig::from_toml_str`; errors name something; a valid
//! configuration is usable (the fake controller accepts its controller section, the frame
//! period is at least 1 µs, the fault schedule answers every frame) and writes back as TOML
//! that reads back to the same configuration. Shared by the cargo-fuzz target `rig_config`
//! (tests/fuzz) and the regression replay in `cargo test` (hal/tests/fuzz_regressions.rs).
//! Never: reads files or keeps state between inputs; a violated invariant is a panic.

use servo_hal::sim::config::{ConfigError, RigConfig};
use servo_hal::sim::controller::FakeController;

/// Check one input (non-UTF-8 inputs are skipped: a TOML document is text).
pub fn check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let parsed: Result<RigConfig, toml::de::Error> = servo_hal::strict_toml::from_str(text);
    let checked = match parsed {
        Ok(cfg) => cfg.validate().map(|()| cfg),
        Err(e) => Err(ConfigError::Parse {
            message: e.to_string(),
        }),
    };
    // A parse error's wording may differ (the loader adds the nearest key's name).
    match (RigConfig::from_toml_str(text), &checked) {
        (Err(ConfigError::Parse { .. }), Err(ConfigError::Parse { .. })) => {}
        (loaded, checked) => assert_eq!(
            &loaded, checked,
            "from_toml_str disagrees with strict_toml::from_str + validate"
        ),
    }
    let cfg = match checked {
        Ok(cfg) => cfg,
        Err(e) => {
            if let ConfigError::Invalid { key, .. } = &e {
                assert!(!key.is_empty(), "an invalid value names no key: {e}");
            }
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    if let Err(e) = FakeController::new(cfg.controller) {
        panic!("a valid rig config has a controller section the controller refuses: {e}");
    }
    assert!(cfg.frame_period_us() >= 1);
    for frame in [0, 1, 100, u32::MAX] {
        let c = cfg.faults.camera.conditions_at(frame);
        // Overlapping factors multiply, so the product may exceed 4; it is never NaN or < 0.
        assert!(
            c.lighting >= 0.0,
            "lighting {} at frame {frame}",
            c.lighting
        );
    }
    let written = match cfg.to_toml_string() {
        Ok(t) => t,
        Err(e) => panic!("a valid rig config cannot be written as TOML: {e}"),
    };
    match RigConfig::from_toml_str(&written) {
        Ok(back) => assert_eq!(back, cfg, "written TOML reads back differently:\n{written}"),
        Err(e) => panic!("the written TOML of a valid config does not read back: {e}\n{written}"),
    }
}
