//! Where the console listens: loopback unless asked otherwise, out loud.
//!
//! Owns: the `--listen` rule — a loopback address (127.0.0.0/8 or ::1) is taken as is; any
//! other needs `--allow-remote` and at least one `--allow-host NAME[:PORT]` (the names the
//! page is opened by: a console that answered any name could be driven through DNS
//! rebinding), and then prints a warning on stderr (whoever reaches that address under those
//! names sees the camera and the run) — binding (port 0 = any free port), the address
//! actually bound, and the addresses a browser opens the console by.
//! Never: binds a non-loopback address without `--allow-remote` and `--allow-host`.

use super::access::AllowedHost;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use tiny_http::Server;

/// The default `--listen`.
pub const DEFAULT: &str = "127.0.0.1:8090";

/// Checks `addr` against the rule (before binding it).
pub fn check(addr: SocketAddr, allow_remote: bool, hosts: &[AllowedHost]) -> Result<(), String> {
    if addr.ip().is_loopback() {
        return Ok(());
    }
    if !allow_remote {
        return Err(format!(
            "--listen {addr}: not a loopback address; the console binds 127.0.0.1 unless --allow-remote is given (anyone who can reach {addr} would see the camera)"
        ));
    }
    if hosts.is_empty() {
        return Err(format!(
            "--listen {addr} --allow-remote: add --allow-host NAME[:PORT] for each name or address the page is opened by (e.g. --allow-host lab-pc.local --allow-host 192.168.1.20; repeatable): a console that answers any host name can be driven by any web page through DNS rebinding"
        ));
    }
    Ok(())
}

/// The warning for a console bound to `bound`, a remote address (None for loopback).
pub fn warning(bound: SocketAddr, hosts: &[AllowedHost]) -> Option<String> {
    if bound.ip().is_loopback() {
        return None;
    }
    let names: Vec<String> = hosts.iter().map(|h| h.address(bound.port())).collect();
    Some(format!(
        "warning: --allow-remote: listening on {bound}: anyone who can reach it as {} sees the camera and the run; changes need the token printed at start (the console can never move the arm)",
        names.join(", ")
    ))
}

/// The addresses (`host:port`) a browser opens the console by: the loopback one where the
/// bound address takes loopback connections, then each `--allow-host`.
pub fn open_addresses(bound: SocketAddr, hosts: &[AllowedHost]) -> Vec<String> {
    let local = match bound.ip() {
        ip if ip.is_loopback() => Some(bound),
        IpAddr::V4(ip) if ip.is_unspecified() => {
            Some(SocketAddr::new(Ipv4Addr::LOCALHOST.into(), bound.port()))
        }
        IpAddr::V6(ip) if ip.is_unspecified() => {
            Some(SocketAddr::new(Ipv6Addr::LOCALHOST.into(), bound.port()))
        }
        _ => None,
    };
    local
        .map(|a| a.to_string())
        .into_iter()
        .chain(hosts.iter().map(|h| h.address(bound.port())))
        .collect()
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
    fn loopback_is_taken_and_anything_else_needs_the_flags() {
        let lab: Vec<AllowedHost> = vec!["lab-pc.local".parse().unwrap()];
        for a in ["127.0.0.1:0", "127.0.0.2:8090", "[::1]:8090"] {
            assert_eq!(check(a.parse().unwrap(), false, &[]), Ok(()), "{a}");
            assert_eq!(warning(a.parse().unwrap(), &lab), None, "{a}");
        }
        for a in ["0.0.0.0:8090", "[::]:8090", "198.51.100.7:8090"] {
            let e = check(a.parse().unwrap(), false, &lab).unwrap_err();
            assert!(
                e.contains("--allow-remote") && e.contains("loopback"),
                "{e}"
            );
            let e = check(a.parse().unwrap(), true, &[]).unwrap_err();
            assert!(e.contains("add --allow-host NAME[:PORT]"), "{e}");
            assert_eq!(check(a.parse().unwrap(), true, &lab), Ok(()));
            let w = warning(a.parse().unwrap(), &lab).unwrap();
            assert!(
                w.starts_with("warning:") && w.contains("as lab-pc.local:8090 "),
                "{w}"
            );
        }
    }

    #[test]
    fn the_open_addresses_are_loopback_where_it_answers_and_each_allowed_host() {
        let hosts: Vec<AllowedHost> = vec![
            "lab-pc.local".parse().unwrap(),
            "10.0.0.5:9000".parse().unwrap(),
        ];
        let open = |a: &str| open_addresses(a.parse().unwrap(), &hosts);
        assert_eq!(
            open("0.0.0.0:8090"),
            ["127.0.0.1:8090", "lab-pc.local:8090", "10.0.0.5:9000"]
        );
        assert_eq!(open("[::]:8090")[0], "[::1]:8090");
        assert_eq!(open("127.0.0.1:8090")[0], "127.0.0.1:8090");
        assert_eq!(
            open("10.0.0.5:8090"),
            ["lab-pc.local:8090", "10.0.0.5:9000"]
        );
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
