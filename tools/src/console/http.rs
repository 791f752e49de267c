//! The console's HTTP side: the routes, the checks every request passes, and the answers.
//!
//! Owns: the routes (`/` and the page's embedded script and style; `GET /api/state`,
//! `/api/live`, `/api/pixel`, `/api/run`; `POST /api/tuning`, `/api/propose`, `/api/save`,
//! `/api/playback`), the order of
//! the request checks — [`access`](super::access) (Host, Origin, the token, one of each),
//! a POST's media type ([`media`](super::media): `application/json`, which no cross-site
//! form can send), a body of at most [`MAX_BODY`] bytes — the status codes (400 a bad field
//! or header, 403 a refused save or request, 404, 405, 409 a save the checks refuse
//! (overlapping ranges, a lost marker without `anyway`), 413, 415, 503 no frame or too many
//! long polls) with a JSON `{"error", "field"}`, the response headers (no caching; a content
//! security policy that allows nothing but this server and `data:` images), and the workers:
//! a run view's long poll that has to wait is handed to [`long_poll`](super::long_poll), so
//! the workers are always free for the next request.
//! Never: serves a file from disk, answers a request it did not check, or waits for the feed
//! on a worker.

use super::long_poll::{self, LongPolls};
use super::tuning::{self, InputError};
use super::{access, checks, media, page, save};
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
    /// `Retry-After` (seconds), for a 503 that will pass.
    pub retry_after: Option<u32>,
}

impl Reply {
    fn json(status: u16, v: &Value) -> Reply {
        Reply {
            status,
            content_type: "application/json",
            body: v.to_string().into_bytes(),
            retry_after: None,
        }
    }
    fn error(status: u16, field: &str, message: impl Into<String>) -> Reply {
        Reply::json(status, &json!({ "error": message.into(), "field": field }))
    }
    fn input(e: &InputError) -> Reply {
        Reply::error(400, &e.field, e.to_string())
    }
}

/// The checks every request passes before it is routed: [`access`](super::access) (Host,
/// Origin, token, one of each), then a POST's media type.
fn check(console: &Console, req: &Request) -> Result<(), Reply> {
    let refused = |r: access::Refused| Reply::error(r.status, r.field, r.message);
    console
        .access
        .check(req.method(), req.headers())
        .map_err(refused)?;
    if *req.method() == Method::Post {
        let ct = access::single(req.headers(), "Content-Type").map_err(refused)?;
        media::check_json(ct.unwrap_or_default())
            .map_err(|e| Reply::error(415, "Content-Type", e))?;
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

/// The `x=X&y=Y` of `/api/pixel` (image pixels).
fn pixel_query(url: &str) -> Result<(u16, u16), InputError> {
    let query = url.split_once('?').map_or("", |(_, q)| q);
    let (mut x, mut y) = (None, None);
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let n = || {
            v.parse::<u16>()
                .map_err(|_| InputError::new(k, format!("{v:?} is not a pixel coordinate")))
        };
        match k {
            "x" => x = Some(n()?),
            "y" => y = Some(n()?),
            _ => return Err(InputError::new(k, "unknown query (expected x=X&y=Y)")),
        }
    }
    match (x, y) {
        (Some(x), Some(y)) => Ok((x, y)),
        (None, _) => Err(InputError::new("x", "missing (x=X&y=Y, image pixels)")),
        (_, None) => Err(InputError::new("y", "missing (x=X&y=Y, image pixels)")),
    }
}

fn tune_error(e: TuneError) -> Reply {
    match e {
        TuneError::Input(e) => Reply::input(&e),
        TuneError::Unavailable(u) => Reply::error(503, "frame", u.0),
    }
}

/// What a routed request gets: an answer now, or a wait for a run view newer than update N.
pub enum Routed {
    Now(Reply),
    Wait(u64),
}

/// Routes one checked request; `polls` for the count of held long polls in `/api/state`.
pub fn route<T>(console: &Console, polls: &LongPolls<T>, req: &mut Request) -> Routed {
    if let Err(r) = check(console, req) {
        return Routed::Now(r);
    }
    let path = req.url().split('?').next().unwrap_or("").to_string();
    let method = req.method().clone();
    let get = method == Method::Get || method == Method::Head;
    let post = method == Method::Post;
    Routed::Now(match path.as_str() {
        "/" | "/console.js" | "/console.css" if get => {
            let (content_type, bytes) = page::asset(&path).unwrap_or(("text/plain", b""));
            Reply {
                status: 200,
                content_type,
                body: bytes.to_vec(),
                retry_after: None,
            }
        }
        "/api/state" if get => {
            let mut state = console.state_json();
            state["long_polls"] = json!({ "held": polls.held(), "max": polls.max() });
            Reply::json(200, &state)
        }
        "/api/live" if get => match console.live.view() {
            Ok(v) => Reply::json(200, &v),
            Err(u) => Reply::error(503, "frame", u.0),
        },
        "/api/pixel" if get => match pixel_query(req.url()) {
            Ok((x, y)) => match console.live.pixel(x, y) {
                Ok(v) => Reply::json(200, &v),
                Err(e) => tune_error(e),
            },
            Err(e) => Reply::input(&e),
        },
        "/api/playback" if post => match (&console.playback, object(req)) {
            (_, Err(r)) => r,
            (None, Ok(_)) => Reply::error(
                404,
                "path",
                "no timeline: the console shows no recording (start it with --recording DIR)",
            ),
            (Some(p), Ok(o)) => match p.control(&o) {
                Ok(v) => Reply::json(200, &v),
                Err(e) => Reply::input(&e),
            },
        },
        "/api/run" if get => match after(req.url()) {
            Ok(Some(n)) if console.run.updates() <= n => return Routed::Wait(n),
            Ok(_) => Reply::json(200, &console.run.to_json(None)),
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
        | "/api/pixel" | "/api/tuning" | "/api/propose" | "/api/save" | "/api/playback" => {
            Reply::error(405, "method", format!("{method} is not allowed on {path}"))
        }
        _ => Reply::error(404, "path", format!("no such page: {path}")),
    })
}

/// What a saved value means for a running servo.
const APPLIES: &str = "servo reads it when it next starts: a running servo keeps the markers \
    it started with until it is restarted";

fn save_reply(console: &Console, o: &serde_json::Map<String, Value>) -> Reply {
    if let Err(e) = tuning::only(o, &["path", "anyway"]) {
        return Reply::input(&e);
    }
    let requested = match o.get("path") {
        None | Some(Value::Null) => None,
        Some(Value::String(p)) => Some(std::path::PathBuf::from(p)),
        Some(v) => return Reply::error(400, "path", format!("{v} is not a file path")),
    };
    let anyway = match o.get("anyway") {
        None | Some(Value::Null) => false,
        Some(Value::Bool(b)) => *b,
        Some(v) => return Reply::error(400, "anyway", format!("{v} is not true or false")),
    };
    let target = match save::check_target(console.config.as_deref(), requested.as_deref()) {
        Ok(t) => t,
        Err(e) => return Reply::error(if e.forbidden { 403 } else { 500 }, "path", e.message),
    };
    let (settings, lost) = console.live.save_check();
    // Two markers sharing colours are refused whatever: one of them loses pixels.
    let overlaps = checks::overlaps(&settings);
    if !overlaps.is_empty() {
        return Reply::error(
            409,
            "markers",
            format!("not saved: {}", overlaps.join("; ")),
        );
    }
    let checked = match lost {
        Ok(lost) => match checks::lost_sentence(&lost) {
            Some(l) if !anyway => {
                return Reply::error(
                    409,
                    "anyway",
                    format!(
                        "not saved: {l}, and servo would not see it either; if it is out of \
                         view on purpose, save anyway"
                    ),
                )
            }
            Some(l) => format!(" (saved anyway: {l})"),
            None => " (every marker is seen in the current frame)".to_string(),
        },
        Err(u) => format!(" (not checked against a frame: {})", u.0),
    };
    match save::save(&target, &settings) {
        Ok(s) => Reply::json(
            200,
            &json!({
                "saved": s.path.display().to_string(),
                "changed": s.changed,
                "bytes": s.bytes,
                "message": if s.changed.is_empty() {
                    format!("{} already holds these markers: nothing changed", s.path.display())
                } else {
                    format!(
                        "saved {} ({} changed){checked}; {APPLIES}",
                        s.path.display(),
                        s.changed.join(", ")
                    )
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

fn respond(req: Request, reply: Reply) {
    let mut response = Response::from_data(reply.body).with_status_code(reply.status);
    let retry = reply.retry_after.map(|s| s.to_string());
    for (name, value) in [
        ("Content-Type", Some(reply.content_type)),
        ("Cache-Control", Some("no-store")),
        ("X-Content-Type-Options", Some("nosniff")),
        ("Content-Security-Policy", Some(CSP)),
        ("Retry-After", retry.as_deref()),
    ] {
        if let Some(h) = value.and_then(|v| static_header(name, v)) {
            response.add_header(h);
        }
    }
    // A client that went away is no failure of the console.
    let _ = req.respond(response);
}

/// Answers requests on `workers` threads until the server fails; a long poll that waits is
/// held on one of [`long_poll::MAX_HELD`] threads of its own.
pub fn serve(server: Arc<Server>, console: Arc<Console>, workers: usize) {
    let polls = {
        let console = console.clone();
        Arc::new(LongPolls::start(
            long_poll::MAX_HELD,
            move |(req, after): (Request, u64)| {
                respond(req, Reply::json(200, &console.run.to_json(Some(after))));
            },
        ))
    };
    let threads: Vec<_> = (0..workers.max(1))
        .filter_map(|i| {
            let (server, console, polls) = (server.clone(), console.clone(), polls.clone());
            std::thread::Builder::new()
                .name(format!("console-http-{i}"))
                .spawn(move || {
                    while let Ok(mut req) = server.recv() {
                        match route(&console, &polls, &mut req) {
                            Routed::Now(reply) => respond(req, reply),
                            Routed::Wait(after) => {
                                if let Err((req, _)) = polls.hold((req, after)) {
                                    respond(req, busy(polls.max()));
                                }
                            }
                        }
                    }
                })
                .ok()
        })
        .collect();
    for t in threads {
        let _ = t.join();
    }
}

/// The answer to a long poll beyond the ones held.
fn busy(max: usize) -> Reply {
    let mut r = Reply::error(
        503,
        "after",
        format!("{max} long polls are waiting already, the most this console holds: ask again in a second (or without after=N, answered at once)"),
    );
    r.retry_after = Some(1);
    r
}
