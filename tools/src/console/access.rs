//! Who may ask the console what: the checks on a request's addressing and authority.
//!
//! Owns: the one-of-each rule (a request without a `Host`, or with two `Host`, `Origin`,
//! `Content-Type` or `X-Console-Token` headers, is a 400: a server "MUST respond with a 400
//! (Bad Request)" to a request without Host or with more than one, RFC 9112 §3.2, and a
//! second copy of the others is as ambiguous), the Host rule (a loopback host, or one given
//! with `--allow-host NAME[:PORT]`: any other name is what a DNS-rebinding page sends, 403),
//! the Origin rule (a browser's change comes from this console's own page, 403), the token
//! (drawn from the OS at start and printed on stdout, never served: every request that is
//! not a GET or HEAD carries it in [`TOKEN_HEADER`], else 403), and [`AllowedHost`].
//! Never: routes or answers a request, reads its body, or puts the token in an answer.

use rand::RngCore;
use std::fmt;
use std::net::IpAddr;
use std::str::FromStr;
use tiny_http::{Header, Method};

/// The header every change carries the token in.
pub const TOKEN_HEADER: &str = "X-Console-Token";

/// A refused request: status, the header at fault, and why.
#[derive(Debug, PartialEq, Eq)]
pub struct Refused {
    pub status: u16,
    pub field: &'static str,
    pub message: String,
}

fn refused(status: u16, field: &'static str, message: String) -> Refused {
    Refused {
        status,
        field,
        message,
    }
}

/// A host name or address the page may be opened by (`--allow-host NAME[:PORT]`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AllowedHost {
    /// Lower case; an IPv6 address without its brackets.
    name: String,
    /// None: the port the console listens on.
    port: Option<u16>,
}

impl AllowedHost {
    /// `name:port` as a browser's address bar writes it (`port` when none was given).
    pub fn address(&self, port: u16) -> String {
        let port = self.port.unwrap_or(port);
        if self.name.contains(':') {
            format!("[{}]:{port}", self.name)
        } else {
            format!("{}:{port}", self.name)
        }
    }
}

/// A `Host` value split: (name in lower case, IPv6 without brackets; port if given).
fn split_host(host: &str) -> Option<(String, Option<u16>)> {
    let (name, port) = if let Some(rest) = host.strip_prefix('[') {
        let (v6, after) = rest.split_once(']')?;
        v6.parse::<std::net::Ipv6Addr>().ok()?;
        let port = match after {
            "" => None,
            p => Some(p.strip_prefix(':')?),
        };
        (v6, port)
    } else {
        match host.rsplit_once(':') {
            Some((n, p)) => (n, Some(p)),
            None => (host, None),
        }
    };
    let port = match port {
        None => None,
        Some(p) if !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()) => Some(p.parse().ok()?),
        Some(_) => return None,
    };
    let ip = name.parse::<IpAddr>().is_ok();
    let dns = !name.is_empty()
        && name.len() <= 253
        && name.split('.').all(|label| {
            !label.is_empty()
                && label.len() <= 63
                && !label.starts_with('-')
                && !label.ends_with('-')
                && label
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-')
        });
    (ip || dns).then(|| (name.to_ascii_lowercase(), port))
}

impl FromStr for AllowedHost {
    type Err = String;
    fn from_str(s: &str) -> Result<AllowedHost, String> {
        split_host(s)
            .map(|(name, port)| AllowedHost { name, port })
            .ok_or_else(|| {
                format!(
                    "{s:?} is not NAME[:PORT]: a host name or IP address as the browser's address bar shows it (lab-pc.local, 192.168.1.20:8090, [fd00::20])"
                )
            })
    }
}

fn same_name(a: &str, b: &str) -> bool {
    match (a.parse::<IpAddr>(), b.parse::<IpAddr>()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

fn is_loopback_name(name: &str) -> bool {
    name == "localhost" || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// The console's secret for changes: 128 bits from the OS, as 32 hex digits.
pub struct Token(String);

impl Token {
    pub fn draw() -> Result<Token, String> {
        let mut bytes = [0u8; 16];
        rand::rngs::OsRng
            .try_fill_bytes(&mut bytes)
            .map_err(|e| format!("cannot draw the console's token from the OS: {e}"))?;
        Ok(Token(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is the token, in a time that does not depend on where they differ.
    fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(..)")
    }
}

/// The rules a request passes before it is routed.
#[derive(Debug)]
pub struct Access {
    allowed: Vec<AllowedHost>,
    /// The port the console listens on.
    port: u16,
    token: Token,
}

/// The value of the one `name` header, None without one; two or more are refused.
pub fn single<'a>(headers: &'a [Header], name: &'static str) -> Result<Option<&'a str>, Refused> {
    let mut found = headers.iter().filter(|h| h.field.equiv(name));
    let first = found.next();
    if found.next().is_some() {
        return Err(refused(
            400,
            name,
            format!("the request has more than one {name} header: send one"),
        ));
    }
    Ok(first.map(|h| h.value.as_str()))
}

impl Access {
    pub fn new(allowed: Vec<AllowedHost>, port: u16, token: Token) -> Access {
        Access {
            allowed,
            port,
            token,
        }
    }

    pub fn token(&self) -> &Token {
        &self.token
    }

    fn host_allowed(&self, name: &str, port: Option<u16>) -> bool {
        is_loopback_name(name)
            || self.allowed.iter().any(|a| {
                same_name(&a.name, name) && port.unwrap_or(80) == a.port.unwrap_or(self.port)
            })
    }

    /// The checks on a request's headers; the body is for the caller.
    pub fn check(&self, method: &Method, headers: &[Header]) -> Result<(), Refused> {
        let host = single(headers, "Host")?.ok_or_else(|| {
            refused(
                400,
                "Host",
                "the request has no Host header: send one".into(),
            )
        })?;
        let origin = single(headers, "Origin")?;
        single(headers, "Content-Type")?;
        let token = single(headers, TOKEN_HEADER)?;
        let Some((name, port)) = split_host(host) else {
            return Err(refused(
                400,
                "Host",
                format!("Host {host:?} is not NAME[:PORT]"),
            ));
        };
        if !self.host_allowed(&name, port) {
            return Err(refused(
                403,
                "Host",
                format!(
                    "this console answers only requests addressed to this machine or to a host given with --allow-host, not Host {host:?}"
                ),
            ));
        }
        if matches!(method, Method::Get | Method::Head) {
            return Ok(());
        }
        if let Some(origin) = origin {
            if !origin.eq_ignore_ascii_case(&format!("http://{host}")) {
                return Err(refused(
                    403,
                    "Origin",
                    format!("requests from {origin} are refused: only this console's own page may change it"),
                ));
            }
        }
        if !token.is_some_and(|t| self.token.matches(t)) {
            return Err(refused(
                403,
                TOKEN_HEADER,
                format!(
                    "{}: a change needs the token the console printed at start: open the `open:` address it printed (it carries ?token=…), or send the token in the {TOKEN_HEADER} header",
                    if token.is_some() { "wrong token" } else { "no token" }
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(list: &[(&str, &str)]) -> Vec<Header> {
        list.iter()
            .map(|(k, v)| Header::from_bytes(k.as_bytes(), v.as_bytes()).unwrap())
            .collect()
    }

    /// Asserts that `a` takes a GET addressed to each of `taken` and refuses each of
    /// `refused` with `status`.
    fn hosts(a: &Access, taken: &[&str], refused: &[&str], status: u16) {
        for h in taken {
            assert_eq!(
                a.check(&Method::Get, &headers(&[("Host", h)])),
                Ok(()),
                "{h}"
            );
        }
        for h in refused {
            let e = a.check(&Method::Get, &headers(&[("Host", h)])).unwrap_err();
            assert_eq!((e.status, e.field), (status, "Host"), "{h:?}");
        }
    }

    fn access(allowed: &[&str]) -> Access {
        Access::new(
            allowed.iter().map(|a| a.parse().unwrap()).collect(),
            8090,
            Token::draw().unwrap(),
        )
    }

    #[test]
    fn loopback_hosts_are_told_from_others() {
        let a = access(&[]);
        let loopback = [
            "127.0.0.1:8080",
            "localhost:1",
            "LOCALHOST",
            "[::1]:80",
            "127.3.2.1",
        ];
        let others = [
            "evil.example:8080",
            "198.51.100.5:8080",
            "[fe80::1]:80",
            "127.0.0.1.evil.example",
        ];
        hosts(&a, &loopback, &others, 403);
        let malformed = ["", "127.0.0.1:", "127.0.0.1:80x", "[::1", "a b", "x:99999"];
        hosts(&a, &[], &malformed, 400);
    }

    #[test]
    fn an_allowed_host_is_matched_by_name_and_port() {
        let a = access(&["Lab-PC.local", "192.168.1.20:9000", "[fd00::20]"]);
        let allowed = [
            "lab-pc.local:8090",
            "LAB-PC.LOCAL:8090",
            "192.168.1.20:9000",
            "[fd00:0::20]:8090",
        ];
        let others = [
            "lab-pc.local:8091",
            "lab-pc.local",
            "lab-pc.local.evil.example:8090",
            "192.168.1.20:8090",
            "[fd00::21]:8090",
        ];
        hosts(&a, &allowed, &others, 403);
        assert_eq!(
            "Lab-PC.local".parse::<AllowedHost>().unwrap().address(8090),
            "lab-pc.local:8090"
        );
        assert_eq!(
            "[fd00::20]".parse::<AllowedHost>().unwrap().address(1),
            "[fd00::20]:1"
        );
        for bad in ["", "*", "http://lab-pc", "lab pc", "lab-pc:", "-x.example"] {
            assert!(bad.parse::<AllowedHost>().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn a_change_needs_the_token_and_one_of_each_header() {
        let a = access(&[]);
        let t = a.token().as_str().to_string();
        assert_eq!(t.len(), 32);
        assert_ne!(t, Token::draw().unwrap().as_str());
        let host = ("Host", "127.0.0.1:8090");
        assert_eq!(
            a.check(&Method::Post, &headers(&[host, (TOKEN_HEADER, &t)])),
            Ok(())
        );
        // The real token with its last character changed (never the token itself: a fixed
        // replacement character would equal it whenever the token ends in that character).
        let last = if t.ends_with('0') { '1' } else { '0' };
        let wrong = format!("{}{last}", &t[..t.len() - 1]);
        assert_ne!(wrong, t);
        for h in [vec![host], vec![host, (TOKEN_HEADER, wrong.as_str())]] {
            let e = a.check(&Method::Post, &headers(&h)).unwrap_err();
            assert_eq!((e.status, e.field), (403, TOKEN_HEADER), "{h:?}");
            assert!(!e.message.contains(&t), "{}", e.message);
        }
        let e = a.check(&Method::Put, &headers(&[host])).unwrap_err();
        assert_eq!(e.field, TOKEN_HEADER);
        for name in ["Host", "Origin", "Content-Type", TOKEN_HEADER] {
            let mut h = vec![host, ("Origin", "http://127.0.0.1:8090")];
            h.push((TOKEN_HEADER, &t));
            h.push(("Content-Type", "application/json"));
            h.push((name, "x"));
            let e = a.check(&Method::Post, &headers(&h)).unwrap_err();
            assert_eq!((e.status, e.field), (400, name), "{name}");
        }
        let e = a.check(&Method::Get, &headers(&[])).unwrap_err();
        assert_eq!((e.status, e.field), (400, "Host"));
    }
}
