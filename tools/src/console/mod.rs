//! `servo-tools console`: a local web page that shows what the firmware sees, tunes the
//! marker colours, and watches a run.
//!
//! Owns: the command line, the start-up order (config → listen rule → bind → token → frame
//! source → first frame → `console: http://ADDR:PORT/` as the first line on stdout, the
//! tests' sync point, then `token:`, one `open:` address per way in, `source:`, `config:`,
//! `feed:` → serve), the exit codes (2 bad usage, config, address or source; 1 the source
//! gave no first frame or the OS no token), and [`Console`], the state the HTTP workers
//! share. One concept per module: `source` (frames), `analysis` (perception on a frame),
//! `picture` (PNGs), `playback` (a recording's timeline), `tuning` (the settings and HTTP input), `checks` (overlapping ranges, lost markers),
//! `propose` (a click → a range),
//! `live` (the live view), `save` (the one file written), `run_view` (the feed of a running
//! `servo`), `listen` (the address rule), `access` (who may ask what: Host, Origin, token),
//! `media` (a body's media type), `http` (routes and the order of checks), `long_poll` (the
//! run view's waits, off the workers), `page` (the embedded page).
//! Never: opens the serial port, sends anything to the arm, or links any code that could:
//! no module here names `serialport`, `servo_hal::serial`, a `ByteLink` or the rig's PTY
//! (the test `tools/tests/console_http.rs` reads these sources and checks it). The feed is
//! only read. The only file written is the `--config` file, by "save".

mod access;
mod analysis;
mod checks;
mod http;
mod listen;
mod live;
mod long_poll;
mod media;
mod page;
mod picture;
mod playback;
mod propose;
mod run_view;
pub(crate) mod save;
mod source;
mod tuning;

use crate::failure::Failure;
use serde_json::{json, Value};
use source::SourceChoice;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// HTTP worker threads: a page holds one in the run view's long poll (`/api/run?after=N`)
/// and polls the live view on another; a few pages at once are served without waiting.
const WORKERS: usize = 8;

/// Why the live view has no picture with `--run-only`.
const RUN_ONLY: &str = "the live view is off (--run-only): the camera is left to servo";

/// Arguments of `servo-tools console`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The firmware's config file: camera, markers, feed socket; "save" writes its
    /// `[markers]` (and no other file). Without it: the firmware's defaults (the built-in
    /// rig) and no saving.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Address to serve on; port 0 = any free port. Only loopback unless --allow-remote.
    #[arg(long, value_name = "ADDR:PORT", default_value = listen::DEFAULT)]
    pub listen: SocketAddr,
    /// Allow a --listen address other than loopback (prints a warning); needs --allow-host.
    #[arg(long)]
    pub allow_remote: bool,
    /// A host name or address the page may be opened by, besides loopback (repeatable;
    /// without PORT: the port listened on). Any other Host is refused (DNS rebinding).
    #[arg(long = "allow-host", value_name = "NAME[:PORT]")]
    pub allow_host: Vec<access::AllowedHost>,
    /// Show this raw YUYV frame (as `servo-tools camera grab --raw` writes it, the config's
    /// camera size) instead of the config's camera.
    #[arg(long, value_name = "FILE", conflicts_with = "recording")]
    pub frame: Option<PathBuf>,
    /// Show the frames of this recording (the directory of `servo --record DIR`, or its
    /// run.srec) instead of the camera, with a timeline: play, pause, seek.
    #[arg(long, value_name = "DIR|FILE")]
    pub recording: Option<PathBuf>,
    /// Run view only: open no frame source, so the camera stays free for a `servo` that
    /// streams from it (a V4L2 device streams to one process at a time: the other gets
    /// EBUSY). Tuning then has no picture; saving still works.
    #[arg(long, conflicts_with_all = ["frame", "recording"])]
    pub run_only: bool,
    /// The feed socket of a running `servo` (`servo --console PATH`) for the run view;
    /// default: the config's `[console] socket`.
    #[arg(long, value_name = "PATH")]
    pub feed: Option<PathBuf>,
}

/// What the HTTP workers share.
pub struct Console {
    pub live: live::Live,
    pub run: Arc<run_view::RunView>,
    /// The file "save" writes (`--config`).
    pub config: Option<PathBuf>,
    pub source: String,
    pub listen: SocketAddr,
    pub feed: Option<PathBuf>,
    /// Who may ask what (Host, Origin, the token).
    pub access: access::Access,
    /// The timeline of a `--recording`.
    pub playback: Option<Arc<playback::Playback>>,
}

impl Console {
    /// `/api/state`: what this console shows and where it saves.
    pub fn state_json(&self) -> Value {
        let (w, h) = self.live.size();
        json!({
            "config": self.config.as_ref().map(|p| p.display().to_string()),
            "source": self.source,
            "feed": self.feed.as_ref().map(|p| p.display().to_string()),
            "listen": self.listen.to_string(),
            "width": w,
            "height": h,
            "tuning": self.live.tuning_json(),
            "playback": self.playback.as_ref().map(|p| p.to_json()),
        })
    }
}

/// Runs `servo-tools console`.
pub fn run(args: Args) -> ExitCode {
    match start(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("servo-tools console: {}", f.line);
            ExitCode::from(f.code)
        }
    }
}

fn start(args: Args) -> Result<(), Failure> {
    let cfg = crate::camera::load(args.config.as_deref())?;
    listen::check(args.listen, args.allow_remote, &args.allow_host).map_err(Failure::input)?;
    let (server, bound) = listen::bind(args.listen).map_err(Failure::input)?;
    if let Some(w) = listen::warning(bound, &args.allow_host) {
        eprintln!("{w}");
    }
    let token = access::Token::draw().map_err(Failure::runtime)?;
    let choice = match (&args.frame, &args.recording) {
        (Some(f), _) => SourceChoice::FrameFile(f.clone()),
        (None, Some(d)) => SourceChoice::Recording(d.clone()),
        (None, None) => SourceChoice::Camera,
    };
    // The config's own camera may be the one a running servo streams from.
    let hint = match choice {
        SourceChoice::Camera => {
            " (if servo is running on this camera, watch its run with `servo-tools console --run-only`)"
        }
        _ => "",
    };
    let (slot, source, playback) = if args.run_only {
        (
            source::FrameSlot::off(RUN_ONLY),
            "none (--run-only)".to_string(),
            None,
        )
    } else {
        let s = source::start(&cfg, &choice).map_err(|e| Failure::input(format!("{e}{hint}")))?;
        let first = Duration::from_millis(u64::from(cfg.camera.first_frame_timeout_ms.max(5000)));
        s.slot
            .wait_first(first)
            .map_err(|e| Failure::runtime(format!("{}: {e}{hint}", s.name)))?;
        (s.slot, s.name, s.playback)
    };
    let live = live::Live::new(slot, cfg.perception_settings())
        .map_err(|e| Failure::input(e.to_string()))?;
    let feed = args
        .feed
        .clone()
        .or_else(|| run_view::configured_socket(&cfg));
    let run = run_view::RunView::start(feed.clone(), cfg.perception_settings().yuv_range);
    let console = Arc::new(Console {
        live,
        run,
        config: args.config.clone(),
        source,
        listen: bound,
        feed,
        access: access::Access::new(args.allow_host.clone(), bound.port(), token),
        playback,
    });
    let mut out = std::io::stdout().lock();
    // The first line is the sync point of whoever started the console (tests, scripts).
    let _ = writeln!(out, "console: http://{bound}/");
    let token = console.access.token().as_str();
    let _ = writeln!(out, "token: {token}");
    for a in listen::open_addresses(bound, &args.allow_host) {
        let _ = writeln!(out, "open: http://{a}/?token={token}");
    }
    let _ = writeln!(out, "source: {}", console.source);
    let _ = writeln!(
        out,
        "config: {}",
        console
            .config
            .as_ref()
            .map_or("none (defaults; save disabled)".into(), |p| p
                .display()
                .to_string())
    );
    let _ = writeln!(
        out,
        "feed: {}",
        console
            .feed
            .as_ref()
            .map_or("none (give --feed PATH or [console] socket)".into(), |p| p
                .display()
                .to_string())
    );
    let _ = out.flush();
    drop(out);
    http::serve(Arc::new(server), console, WORKERS);
    Err(Failure::runtime("the HTTP server stopped"))
}
