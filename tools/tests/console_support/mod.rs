//! Shared by the console's tests: start `servo-tools console` and talk HTTP to it.
#![allow(dead_code)]

pub mod feed;

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};

pub const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");

/// A running console; killed when dropped.
pub struct Console {
    pub child: Child,
    /// `127.0.0.1:PORT`
    pub addr: String,
    /// The token it printed (`token: HEX`): every change sends it.
    pub token: String,
    /// The lines printed after the first (token, open addresses, source, config, feed).
    pub banner: Vec<String>,
    pub stderr: Option<ChildStderr>,
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the console with `args` (plus `--listen 127.0.0.1:0` unless a --listen is given)
/// and waits for its first line, `console: http://ADDR/`.
pub fn start(args: &[&str]) -> Console {
    let mut cmd = Command::new(TOOLS);
    cmd.arg("console").args(args);
    if !args.contains(&"--listen") {
        cmd.args(["--listen", "127.0.0.1:0"]);
    }
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start servo-tools console");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let mut first = String::new();
    out.read_line(&mut first).expect("read the first line");
    let addr = match first
        .trim()
        .strip_prefix("console: http://")
        .and_then(|r| r.strip_suffix('/'))
    {
        Some(a) => a.to_string(),
        None => {
            let _ = child.kill();
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            panic!("first line {first:?}, stderr: {err}");
        }
    };
    // The banner ends with its `feed:` line.
    let mut banner: Vec<String> = Vec::new();
    while !banner.last().is_some_and(|l| l.starts_with("feed: ")) {
        let mut l = String::new();
        assert_ne!(out.read_line(&mut l).expect("banner line"), 0, "{banner:?}");
        banner.push(l.trim_end().to_string());
    }
    let token = banner
        .iter()
        .find_map(|l| l.strip_prefix("token: "))
        .unwrap_or_else(|| panic!("no token line: {banner:?}"))
        .to_string();
    let stderr = child.stderr.take();
    Console {
        child,
        addr,
        token,
        banner,
        stderr,
    }
}

/// Runs the console expecting it to exit; returns (code, stderr).
pub fn refused(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(TOOLS)
        .arg("console")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run servo-tools console");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// An HTTP answer.
pub struct Answer {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Answer {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// One HTTP/1.1 request (Connection: close) with the given extra headers (and a `Host` of
/// `addr` unless one is given).
pub fn request(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Answer {
    answer(send(addr, &raw_request(addr, method, path, headers, body)))
}

/// The bytes of [`request`]'s request.
pub fn raw_request(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Vec<u8> {
    let mut head = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        head.push_str(&format!("Host: {addr}\r\n"));
    }
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
    let mut raw = head.into_bytes();
    raw.extend_from_slice(body);
    raw
}

/// Sends `raw` (a whole request, as is) and reads the answer.
pub fn exchange(addr: &str, raw: &[u8]) -> Answer {
    answer(send(addr, raw))
}

/// Connects and sends `raw`; the answer is for [`answer`] to read.
pub fn send(addr: &str, raw: &[u8]) -> TcpStream {
    let mut s = TcpStream::connect(addr).expect("connect to the console");
    s.write_all(raw).expect("send");
    s
}

/// Reads an answer to its end (the request said Connection: close).
pub fn answer(mut s: TcpStream) -> Answer {
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read the answer");
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("an HTTP head");
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .and_then(|l| l.split(' ').nth(1))
        .and_then(|c| c.parse().ok())
        .expect("a status line");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let mut body = raw[split + 4..].to_vec();
    if headers
        .iter()
        .any(|(k, v)| k.eq_ignore_ascii_case("transfer-encoding") && v.contains("chunked"))
    {
        body = dechunk(&body);
    }
    Answer {
        status,
        headers,
        body,
    }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let Some(eol) = b.windows(2).position(|w| w == b"\r\n") else {
            return out;
        };
        let size =
            usize::from_str_radix(String::from_utf8_lossy(&b[..eol]).trim(), 16).unwrap_or(0);
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + size]);
        b = &b[eol + 2 + size + 2..];
    }
}

pub fn get(addr: &str, path: &str) -> Answer {
    request(addr, "GET", path, &[], b"")
}

/// A POST from the console's own client: JSON, with its token.
pub fn post(c: &Console, path: &str, body: &Value) -> Answer {
    request(
        &c.addr,
        "POST",
        path,
        &[
            ("Content-Type", "application/json"),
            ("X-Console-Token", &c.token),
        ],
        body.to_string().as_bytes(),
    )
}

/// The newest `/api/run` for which `done` holds, waiting on the run view's long poll (an
/// answer comes with each change of the view, or after 10 s without one).
pub fn wait_run(addr: &str, done: impl Fn(&Value) -> bool) -> Value {
    let mut r = get(addr, "/api/run").json();
    for _ in 0..100 {
        if done(&r) {
            return r;
        }
        r = get(addr, &format!("/api/run?after={}", r["updates"])).json();
    }
    panic!("the run view never got there: {r}");
}

/// A raw frame of the built-in rig (as `servo-tools camera grab --raw` writes it) and grab's
/// printed centroids: (name, x, y).
pub fn grab_rig_frame(dir: &Path) -> (std::path::PathBuf, Vec<(String, f64, f64)>) {
    let raw = dir.join("rig.yuyv");
    let png = dir.join("rig.png");
    let out = Command::new(TOOLS)
        .args(["camera", "grab", "--out"])
        .arg(&png)
        .arg("--raw")
        .arg(&raw)
        .output()
        .expect("servo-tools camera grab");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    let found = stdout
        .lines()
        .filter_map(|l| {
            let (name, rest) = l.split_once(": centroid (")?;
            let (xy, _) = rest.split_once(')')?;
            let (x, y) = xy.split_once(", ")?;
            Some((name.to_string(), x.parse().ok()?, y.parse().ok()?))
        })
        .collect();
    (raw, found)
}
