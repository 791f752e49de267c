//! Where the console listens: loopback unless asked otherwise, out loud.
//!
//! Owns: the `--listen` rule — a loopback address (127.0.0.0/8 or ::1) is taken as is; any
//! other needs `--allow-remote` and then prints a warning on stderr (whoever reaches that
//! address sees the camera and can rewrite the config's markers) — binding (port 0 = any
//! free port) and the address actually bound.
//! Never: binds a non-loopback address without `--allow-remote`.

use std::net::SocketAddr;
use tiny_http::Server;

/// The default `--listen`.
pub const DEFAULT: &str = "127.0.0.1:8090";

/// Checks `addr` against the rule; Ok(Some(warning)) for an allowed remote address.
pub fn check(addr: SocketAddr, allow_remote: bool) -> Result<Option<String>, String> {
    if addr.ip().is_loopback() {
        return Ok(None);
    }
    if !allow_remote {
        return Err(format!(
            "--listen {addr}: not a loopback address; the console binds 127.0.0.1 unless --allow-remote is given (anyone who can reach {addr} would see the camera and could rewrite the config's markers)"
        ));
    }
    Ok(Some(format!(
        "warning: --allow-remote: listening on {addr}: anyone who can reach it sees the camera and can rewrite the markers of the config file (the console can never move the arm)"
    )))
}

/// Binds `addr`; returns the server and the address it listens on.
pub fn bind(addr: SocketAddr) -> Result<(Server, SocketAddr), String> {
    let server = Server::http(addr).map_err(|e| format!("--listen {addr}: cannot listen: {e}"))?;
    let bound = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| format!("--listen {addr}: not an IP listener"))?;
    Ok((server, bound))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_is_taken_and_anything_else_needs_the_flag() {
        for a in ["127.0.0.1:0", "127.0.0.2:8090", "[::1]:8090"] {
            assert_eq!(check(a.parse().unwrap(), false), Ok(None), "{a}");
        }
        for a in ["0.0.0.0:8090", "[::]:8090", "198.51.100.7:80"] {
            let e = check(a.parse().unwrap(), false).unwrap_err();
            assert!(
                e.contains("--allow-remote") && e.contains("loopback"),
                "{e}"
            );
            let w = check(a.parse().unwrap(), true).unwrap().unwrap();
            assert!(w.starts_with("warning:"), "{w}");
        }
    }

    #[test]
    fn port_zero_binds_a_free_port_on_loopback() {
        let (_server, bound) = bind("127.0.0.1:0".parse().unwrap()).unwrap();
        assert!(bound.ip().is_loopback());
        assert_ne!(bound.port(), 0);
        let e = bind(bound).map(|_| ()).unwrap_err();
        assert!(e.contains("cannot listen"), "{e}");
    }
}
