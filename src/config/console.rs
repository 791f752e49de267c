//! `[console]` of the servo config: where `servo` publishes its run for the operator's
//! console (`servo --console SOCKET` sets `socket`; the wire format is `servo::feed`'s).
//!
//! Owns: [`ConsoleConfig`] (the Unix socket's path and the publishing rate) and its checks,
//! each naming its key.
//! Never: binds or touches the socket (the binary does, at start-up, naming it in the error).
use std::path::PathBuf;
use std::prelude::rust_2021::*;

use serde::{Deserialize, Serialize};

/// Highest publishing rate (snapshots per second of frame time): the issue's ≤ 5 Hz.
pub const MAX_RATE_HZ: u8 = 5;

/// `[console]`: the run published to a local socket for `servo-tools console` to read.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConsoleConfig {
    /// The Unix stream socket servo listens on (made at start-up, removed at exit); unset =
    /// nothing is published unless `--console SOCKET`.
    pub socket: Option<PathBuf>,
    /// Snapshots (the latest frame with the controller's state) per second of frame time,
    /// 1..=5.
    pub rate_hz: u8,
}

impl Default for ConsoleConfig {
    fn default() -> Self {
        ConsoleConfig {
            socket: None,
            rate_hz: MAX_RATE_HZ,
        }
    }
}

impl ConsoleConfig {
    pub fn check(&self) -> Result<(), String> {
        if !(1..=MAX_RATE_HZ).contains(&self.rate_hz) {
            return Err(format!(
                "console.rate_hz: {} is out of range (1..={MAX_RATE_HZ})",
                self.rate_hz
            ));
        }
        if let Some(s) = &self.socket {
            if s.as_os_str().is_empty() {
                return Err(
                    "console.socket: must not be empty (leave it out for no publishing)".into(),
                );
            }
            // sun_path holds 108 bytes with its terminating NUL.
            if s.as_os_str().len() > 107 {
                return Err(format!(
                    "console.socket: {} is {} bytes long: a Unix socket path has at most 107",
                    s.display(),
                    s.as_os_str().len()
                ));
            }
        }
        Ok(())
    }

    /// Frame time (µs) between two published frames.
    pub fn period_us(&self) -> u64 {
        1_000_000 / u64::from(self.rate_hz.max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_bad_key_is_named() {
        let ok = ConsoleConfig::default();
        assert_eq!(ok.check(), Ok(()));
        assert_eq!(ok.period_us(), 200_000);
        let e = |c: ConsoleConfig| c.check().unwrap_err();
        for bad in [0, 6] {
            assert!(e(ConsoleConfig {
                rate_hz: bad,
                ..ok.clone()
            })
            .starts_with(&format!("console.rate_hz: {bad} is out of range")));
        }
        assert!(e(ConsoleConfig {
            socket: Some(PathBuf::new()),
            ..ok.clone()
        })
        .starts_with("console.socket: must not be empty"));
        assert!(e(ConsoleConfig {
            socket: Some(PathBuf::from("/tmp/".to_string() + &"s".repeat(120))),
            ..ok.clone()
        })
        .starts_with("console.socket: "));
        let parsed = crate::config::parse(
            "[console]\nsocket = \"/run/servo/c.sock\"\nrate_hz = 2\n",
            "t",
        )
        .unwrap();
        assert_eq!(
            parsed.console.socket,
            Some(PathBuf::from("/run/servo/c.sock"))
        );
        assert_eq!(parsed.console.rate_hz, 2);
        let bad = crate::config::parse("[console]\nrate_hz = 9\n", "t").unwrap_err();
        assert!(bad.to_string().contains("console.rate_hz: 9"), "{bad}");
        let bad = crate::config::parse("[console]\nport = 80\n", "t").unwrap_err();
        assert!(bad.to_string().contains("port"), "{bad}");
    }
}
