//! The console's HTTP side: the routes, the checks every request passes, and the answers.
//!
//! Owns: the routes (`/` and the page's embedded script and style; `GET /api/state`,
//! `/api/live`, `/api/run`; `POST /api/tuning`, `/api/propose`, `/api/save`), the request
//! checks — a loopback console answers only requests addressed to a loopback host (no DNS
//! rebinding), a POST must be `application/json` (no cross-site form can send one) from no
//! other origin, a body is at most [`MAX_BODY`] bytes — the status codes (400 a bad field,
//! 403 a refused save or request, 404, 405, 413, 415, 503 no frame) with a JSON
//! `{"error", "field"}`, and the response headers (no caching; a content security policy
//! that allows nothing but this server and `data:` images).
//! Never: serves a file from disk, or answers a request it did not check.

use super::page;
use super::save;
use super::tuning::{self, InputError};
use super::{live::TuneError, Console};
use serde_json::{json, Value};
use std::io::Read;
use std::sync::Arc;
use tiny_http::{Header, Method, Request, Response, Server};

/// The largest request body accepted (bytes).
pub const MAX_BODY: u64 = 64 * 1024;

/// What the console answers.
pub struct Reply {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Vec<u8>,
}

impl Reply {
    fn json(status: u16, v: &Value) -> Reply {
        Reply {
            status,
            content_type: "application/json",
            body: v.to_string().into_bytes(),
        }
    }
    fn error(status: u16, field: &str, message: impl Into<String>) -> Reply {
        Reply::json(status, &json!({ "error": message.into(), "field": field }))
    }
    fn input(e: &InputError) -> Reply {
        Reply::error(400, &e.field, e.to_string())
    }
}

fn header(req: &Request, name: &'static str) -> Option<String> {
    req.headers()
        .iter()
        .find(|h| h.field.equiv(name))
        .map(|h| h.value.as_str().to_string())
}

/// The host part of a `Host` header (`127.0.0.1:8080` → `127.0.0.1`, `[::1]:80` → `::1`).
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or("");
    }
    host.rsplit_once(':').map_or(host, |(h, _)| h)
}

fn is_loopback_host(host: &str) -> bool {
    let name = host_name(host);
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// The checks every request passes before it is routed.
fn check(console: &Console, req: &Request) -> Result<(), Reply> {
    let host = header(req, "Host").unwrap_or_default();
    if console.listen.ip().is_loopback() && !is_loopback_host(&host) {
        return Err(Reply::error(
            403,
            "Host",
            format!("this console serves only this machine, not Host {host:?}"),
        ));
    }
    if *req.method() == Method::Post {
        let ct = header(req, "Content-Type").unwrap_or_default();
        if !ct.to_ascii_lowercase().starts_with("application/json") {
            return Err(Reply::error(
                415,
                "Content-Type",
                format!("a POST body must be application/json, not {ct:?}"),
            ));
        }
        if let Some(origin) = header(req, "Origin") {
            if origin != format!("http://{host}") {
                return Err(Reply::error(
                    403,
                    "Origin",
                    format!("requests from {origin} are refused: only this console's own page may change it"),
                ));
            }
        }
    }
    Ok(())
}

fn body(req: &mut Request) -> Result<Vec<u8>, Reply> {
    let mut buf = Vec::new();
    req.as_reader()
        .take(MAX_BODY + 1)
        .read_to_end(&mut buf)
        .map_err(|e| Reply::error(400, "body", format!("cannot read the body: {e}")))?;
    if buf.len() as u64 > MAX_BODY {
        return Err(Reply::error(
            413,
            "body",
            format!("larger than {MAX_BODY} bytes"),
        ));
    }
    Ok(buf)
}

fn object(req: &mut Request) -> Result<serde_json::Map<String, Value>, Reply> {
    let b = body(req)?;
    tuning::object(&b).map_err(|e| Reply::input(&e))
}

/// The `after=N` of a query (`/api/run?after=N`): wait for an update newer than N. It is
/// the only parameter there is.
fn after(url: &str) -> Result<Option<u64>, InputError> {
    let Some((_, query)) = url.split_once('?') else {
        return Ok(None);
    };
    match query.split_once('=') {
        Some(("after", v)) => v
            .parse()
            .map(Some)
            .map_err(|_| InputError::new("after", format!("{v:?} is not a whole number"))),
        _ => Err(InputError::new(query, "unknown query (expected after=N)")),
    }
}

fn tune_error(e: TuneError) -> Reply {
    match e {
        TuneError::Input(e) => Reply::input(&e),
        TuneError::Unavailable(u) => Reply::error(503, "frame", u.0),
    }
}

/// Routes one checked request.
pub fn route(console: &Console, req: &mut Request) -> Reply {
    if let Err(r) = check(console, req) {
        return r;
    }
    let path = req.url().split('?').next().unwrap_or("").to_string();
    let method = req.method().clone();
    let get = method == Method::Get || method == Method::Head;
    let post = method == Method::Post;
    match path.as_str() {
        "/" | "/console.js" | "/console.css" if get => {
            let (content_type, bytes) = page::asset(&path).unwrap_or(("text/plain", b""));
            Reply {
                status: 200,
                content_type,
                body: bytes.to_vec(),
            }
        }
        "/api/state" if get => Reply::json(200, &console.state_json()),
        "/api/live" if get => match console.live.view() {
            Ok(v) => Reply::json(200, &v),
            Err(u) => Reply::error(503, "frame", u.0),
        },
        "/api/run" if get => match after(req.url()) {
            Ok(n) => Reply::json(200, &console.run.to_json(n)),
            Err(e) => Reply::input(&e),
        },
        "/api/tuning" if post => match object(req) {
            Ok(o) => match console.live.tune(&o) {
                Ok(v) => Reply::json(200, &v),
                Err(e) => tune_error(e),
            },
            Err(r) => r,
        },
        "/api/propose" if post => match object(req) {
            Ok(o) => match console.live.propose(&o) {
                Ok(v) => Reply::json(200, &v),
                Err(e) => tune_error(e),
            },
            Err(r) => r,
        },
        "/api/save" if post => match object(req) {
            Ok(o) => save_reply(console, &o),
            Err(r) => r,
        },
        "/" | "/console.js" | "/console.css" | "/api/state" | "/api/live" | "/api/run"
        | "/api/tuning" | "/api/propose" | "/api/save" => {
            Reply::error(405, "method", format!("{method} is not allowed on {path}"))
        }
        _ => Reply::error(404, "path", format!("no such page: {path}")),
    }
}

fn save_reply(console: &Console, o: &serde_json::Map<String, Value>) -> Reply {
    if let Err(e) = tuning::only(o, &["path"]) {
        return Reply::input(&e);
    }
    let requested = match o.get("path") {
        None | Some(Value::Null) => None,
        Some(Value::String(p)) => Some(std::path::PathBuf::from(p)),
        Some(v) => return Reply::error(400, "path", format!("{v} is not a file path")),
    };
    let target = match save::check_target(console.config.as_deref(), requested.as_deref()) {
        Ok(t) => t,
        Err(e) => return Reply::error(if e.forbidden { 403 } else { 500 }, "path", e.message),
    };
    match save::save(&target, &console.live.settings()) {
        Ok(s) => Reply::json(
            200,
            &json!({
                "saved": s.path.display().to_string(),
                "changed": s.changed,
                "bytes": s.bytes,
                "message": if s.changed.is_empty() {
                    format!("{} already holds these markers: nothing changed", s.path.display())
                } else {
                    format!("saved {} ({} changed)", s.path.display(), s.changed.join(", "))
                },
            }),
        ),
        Err(e) => Reply::error(if e.forbidden { 403 } else { 500 }, "path", e.message),
    }
}

fn static_header(name: &str, value: &str) -> Option<Header> {
    Header::from_bytes(name.as_bytes(), value.as_bytes()).ok()
}

/// The content security policy: this server only, and `data:` images (the frames).
const CSP: &str = "default-src 'self'; img-src 'self' data:; script-src 'self'; \
                   style-src 'self'; connect-src 'self'; frame-ancestors 'none'; form-action 'none'";

/// Answers requests on `workers` threads until the server fails.
pub fn serve(server: Arc<Server>, console: Arc<Console>, workers: usize) {
    let threads: Vec<_> = (0..workers.max(1))
        .filter_map(|i| {
            let (server, console) = (server.clone(), console.clone());
            std::thread::Builder::new()
                .name(format!("console-http-{i}"))
                .spawn(move || {
                    while let Ok(mut req) = server.recv() {
                        let reply = route(&console, &mut req);
                        let mut response =
                            Response::from_data(reply.body).with_status_code(reply.status);
                        for (name, value) in [
                            ("Content-Type", reply.content_type),
                            ("Cache-Control", "no-store"),
                            ("X-Content-Type-Options", "nosniff"),
                            ("Content-Security-Policy", CSP),
                        ] {
                            if let Some(h) = static_header(name, value) {
                                response.add_header(h);
                            }
                        }
                        // A client that went away is no failure of the console.
                        let _ = req.respond(response);
                    }
                })
                .ok()
        })
        .collect();
    for t in threads {
        let _ = t.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts_are_told_from_others() {
        for h in [
            "127.0.0.1:8080",
            "localhost:1",
            "LOCALHOST",
            "[::1]:80",
            "127.3.2.1",
        ] {
            assert!(is_loopback_host(h), "{h}");
        }
        for h in [
            "",
            "evil.example:8080",
            "198.51.100.5:8080",
            "[fe80::1]:80",
            "127.0.0.1.evil.example",
        ] {
            assert!(!is_loopback_host(h), "{h}");
        }
    }
}
