//! Who may ask `servo-tools console` what, over plain HTTP: a DNS-rebinding page is refused
//! and a change needs the token printed at start (also from an allowed host), a POST's media
//! type is parsed, a request has one Host (and one of each header the checks read), and the
//! run view's long polls cannot keep a plain request waiting.
mod console_support;

use console_support::feed::FakeServo;
use console_support::{
    answer, exchange, get, grab_rig_frame, raw_request, refused, request, send, start, wait_run,
};
use serde_json::{json, Value};

const CONFIG: &str = "\
[camera]
backend = \"builtin\"

[markers.effector]
hue = [330.0, 30.0]   # the red disc
saturation = [0.46, 1.0]
value = [0.12, 1.0]
min_area = 20
";

/// A tuning of the effector other than the config's.
fn tuning() -> Value {
    json!({"marker": "effector", "hue": [335, 25], "saturation": [0.5, 1], "value": [0.12, 1], "min_area": 25, "roi": null})
}

/// A POST as a browser's page at `host` sends it (Host and Origin), with `token` if any.
fn post_as(addr: &str, host: &str, token: Option<&str>, path: &str, body: &Value) -> Value {
    let origin = format!("http://{host}");
    let mut headers = vec![
        ("Host", host),
        ("Origin", origin.as_str()),
        ("Content-Type", "application/json"),
    ];
    if let Some(t) = token {
        headers.push(("X-Console-Token", t));
    }
    let a = request(addr, "POST", path, &headers, body.to_string().as_bytes());
    json!({"status": a.status, "body": a.json()})
}

#[test]
fn a_rebinding_page_is_refused_and_a_change_needs_the_token_from_an_allowed_host() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("lab.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let mut c = start(&[
        "--config",
        config.to_str().unwrap(),
        "--listen",
        "0.0.0.0:0",
        "--allow-remote",
        "--allow-host",
        "lab-pc.example",
    ]);
    let port = c.addr.rsplit(':').next().unwrap().to_string();
    let local = format!("127.0.0.1:{port}");
    let (lab, evil) = (
        format!("lab-pc.example:{port}"),
        format!("rebind.evil.example:{port}"),
    );
    // It answers on loopback too.
    assert_eq!(get(&local, "/api/state").status, 200);
    // The ways in, each with the token; the token is on stdout only, never in an answer.
    for a in [&local, &lab] {
        let open = format!("open: http://{a}/?token={}", c.token);
        assert!(c.banner.contains(&open), "{open} in {:?}", c.banner);
    }
    for path in ["/", "/console.js", "/api/state"] {
        let a = request(&local, "GET", path, &[("Host", &lab)], b"");
        assert_eq!(a.status, 200, "{path}");
        assert!(
            !String::from_utf8_lossy(&a.body).contains(&c.token),
            "{path}"
        );
    }

    // The rebinding page: Host and Origin both its own name. Refused, token or not, and it
    // does not see the camera either.
    for token in [None, Some(c.token.as_str())] {
        for path in ["/api/tuning", "/api/save"] {
            let body = if path == "/api/save" {
                json!({})
            } else {
                tuning()
            };
            let r = post_as(&local, &evil, token, path, &body);
            assert_eq!(r["status"], json!(403), "{path}: {r}");
            assert_eq!(r["body"]["field"], json!("Host"), "{r}");
        }
    }
    let seen = request(&local, "GET", "/api/live", &[("Host", &evil)], b"");
    assert_eq!(seen.status, 403);
    // The allowed host's page without the token, or with another: refused too.
    let wrong = format!("{}0", &c.token[..31]);
    for token in [None, Some(wrong.as_str())] {
        let r = post_as(&local, &lab, token, "/api/tuning", &tuning());
        assert_eq!(r["status"], json!(403), "{r}");
        assert_eq!(r["body"]["field"], json!("X-Console-Token"), "{r}");
        assert!(
            r["body"]["error"].as_str().unwrap().contains("token"),
            "{r}"
        );
    }
    assert_eq!(std::fs::read_to_string(&config).unwrap(), CONFIG);
    let state = request(&local, "GET", "/api/state", &[("Host", &lab)], b"").json();
    assert_eq!(
        state["tuning"]["markers"]["effector"]["hue"],
        json!([330.0, 30.0])
    );

    // The allowed host with the token: the tuning is taken and saved.
    let r = post_as(&local, &lab, Some(&c.token), "/api/tuning", &tuning());
    assert_eq!(r["status"], json!(200), "{r}");
    let r = post_as(&local, &lab, Some(&c.token), "/api/save", &json!({}));
    assert_eq!(r["status"], json!(200), "{r}");
    let saved = std::fs::read_to_string(&config).unwrap();
    assert!(
        saved.contains("hue = [335.0, 25.0]   # the red disc"),
        "{saved}"
    );
    // The warning came before the first line, naming the port bound (not the 0 asked for)
    // under the allowed name.
    let _ = c.child.kill();
    let mut err = String::new();
    std::io::Read::read_to_string(c.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(err.starts_with("warning: --allow-remote"), "{err}");
    assert!(err.contains(&format!("as {lab} ")), "{err}");
    drop(c);

    // --allow-remote alone does not start: it says what to add.
    let (code, err) = refused(&["--listen", "0.0.0.0:0", "--allow-remote"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("add --allow-host NAME[:PORT]"), "{err}");
    let (code, err) = refused(&["--allow-host", "http://lab-pc"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--allow-host") && err.contains("NAME[:PORT]"),
        "{err}"
    );
}

#[test]
fn a_post_s_media_type_is_parsed_not_matched_by_prefix() {
    let c = start(&[]);
    let body = tuning().to_string();
    let send = |ct: &str| {
        request(
            &c.addr,
            "POST",
            "/api/tuning",
            &[("Content-Type", ct), ("X-Console-Token", &c.token)],
            body.as_bytes(),
        )
    };
    for ok in [
        "application/json",
        "Application/JSON",
        "application/json; charset=utf-8",
        "application/json;charset=\"UTF-8\"",
    ] {
        assert_eq!(send(ok).status, 200, "{ok}");
    }
    for bad in [
        "application/jsonx",
        "application/json-patch+json",
        "application/json garbage",
        "application/json; charset=latin-1",
        "text/plain; application/json",
        "text/json",
    ] {
        let a = send(bad);
        assert_eq!(
            (a.status, a.json()["field"].as_str()),
            (415, Some("Content-Type")),
            "{bad}"
        );
    }
}

#[test]
fn a_request_has_one_host_and_one_of_each_header_the_checks_read() {
    let c = start(&[]);
    let body = tuning().to_string();
    let local = format!("Host: {}\r\n", c.addr);
    let token = format!("X-Console-Token: {}\r\n", c.token);
    let json = "Content-Type: application/json\r\n";
    let own = format!("Origin: http://{}\r\n", c.addr);
    let send = |headers: &[&str]| {
        let raw = format!(
            "POST /api/tuning HTTP/1.1\r\nConnection: close\r\n{}Content-Length: {}\r\n\r\n{body}",
            headers.concat(),
            body.len()
        );
        exchange(&c.addr, raw.as_bytes())
    };
    assert_eq!(send(&[&local, &own, &token, json]).status, 200);
    for (headers, field) in [
        (vec![local.as_str(), "Host: evil.example\r\n"], "Host"),
        (vec!["Host: evil.example\r\n", local.as_str()], "Host"),
        (vec![], "Host"),
        (
            vec![&local, &own, "Origin: http://evil.example\r\n"],
            "Origin",
        ),
        (
            vec![&local, json, "Content-Type: text/plain\r\n"],
            "Content-Type",
        ),
        (
            vec![&local, &token, "X-Console-Token: 0\r\n"],
            "X-Console-Token",
        ),
    ] {
        let mut all = headers.clone();
        for h in [token.as_str(), json] {
            if !all.contains(&h) {
                all.push(h);
            }
        }
        let a = send(&all);
        assert_eq!(
            (a.status, a.json()["field"].as_str()),
            (400, Some(field)),
            "{all:?}"
        );
    }
    // A GET too: the first of two Hosts is not taken.
    let raw = format!(
        "GET /api/state HTTP/1.1\r\nConnection: close\r\n{local}Host: evil.example\r\n\r\n"
    );
    assert_eq!(exchange(&c.addr, raw.as_bytes()).status, 400);
}

/// The run view's long polls the console holds at most (`long_poll::MAX_HELD`); it has 8
/// HTTP workers.
const HELD: u64 = 16;

/// Sends `n` long polls for something newer than update `after`; their answers are read
/// later (each request is on its way when this returns).
fn long_polls(addr: &str, n: u64, after: &Value) -> Vec<std::net::TcpStream> {
    let path = format!("/api/run?after={after}");
    (0..n)
        .map(|_| send(addr, &raw_request(addr, "GET", &path, &[], b"")))
        .collect()
}

fn held(addr: &str) -> Value {
    get(addr, "/api/state").json()["long_polls"]["held"].clone()
}

#[test]
fn long_polls_cannot_keep_a_plain_get_waiting() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, _) = grab_rig_frame(dir.path());
    let socket = dir.path().join("feed.sock");
    let c = start(&["--feed", socket.to_str().unwrap()]);
    let mut servo = FakeServo::listen(&socket, std::fs::read(&raw).unwrap(), 640, 480);
    servo.publish_iteration(1);
    let now = wait_run(&c.addr, |r| r["snapshot"]["iteration"] == json!(1))["updates"].clone();

    // More long polls than the console has HTTP workers, then a plain GET: it is answered
    // while they wait, and they are answered by the next update (a long poll that had to
    // give up first, 10 s later, so that a worker was free for the GET, has no update).
    let waiting = long_polls(&c.addr, 12, &now);
    assert_eq!(get(&c.addr, "/api/live").status, 200);
    servo.publish_iteration(2);
    for s in waiting {
        let r = answer(s).json();
        assert_eq!(
            r["snapshot"]["iteration"],
            json!(2),
            "a long poll answered without the update: {}",
            r["status"]
        );
        assert!(r["updates"].as_u64() > now.as_u64(), "{}", r["updates"]);
    }

    // At most HELD are held (the sync point: the console's own count); one more is
    // answered at once, busy, with when to ask again.
    let now = wait_run(&c.addr, |r| r["snapshot"]["iteration"] == json!(2))["updates"].clone();
    while held(&c.addr) != json!(0) {}
    let waiting = long_polls(&c.addr, HELD, &now);
    while held(&c.addr) != json!(HELD) {}
    let state = get(&c.addr, "/api/state").json();
    assert_eq!(state["long_polls"]["max"], json!(HELD), "{state}");
    let busy = get(&c.addr, &format!("/api/run?after={now}"));
    assert_eq!(
        (busy.status, busy.json()["field"].as_str()),
        (503, Some("after")),
        "{}",
        String::from_utf8_lossy(&busy.body)
    );
    assert_eq!(busy.header("Retry-After"), Some("1"));
    assert_eq!(get(&c.addr, "/api/live").status, 200);
    assert_eq!(held(&c.addr), json!(HELD));
    servo.publish_iteration(3);
    for s in waiting {
        assert_eq!(answer(s).json()["snapshot"]["iteration"], json!(3));
    }
}
