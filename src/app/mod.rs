//! The Linux side of the firmware: start-up, the loop, and everything around it.
//!
//! Owns: the order of start-up (config → every check → devices → handshake → loop), the
//! exit codes of DESIGN.md §6 (0 converged or cleanly stopped, 1 runtime fault, 2 bad usage
//! or config), and the result line.
//! Never: sends a byte to the arm before every check has passed.
pub mod alloc_count;
pub mod banner;
pub mod camera;
pub mod camera_clock;
pub mod console_feed;
pub mod episode;
pub mod latency;
pub mod logger;
pub mod notify;
pub mod realtime;
pub mod recorder;
pub mod rotation;
pub mod signals;
pub mod startup;
pub mod workbench;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use crate::Cli;
use episode::{LoopOptions, Summary};
use servo::config::{self, CameraBackend, Config, Pace};
use servo::runner::{Ending, RunOptions, Runner};

/// Bad usage or bad config.
const EXIT_CONFIG: u8 = 2;
/// Runtime fault.
const EXIT_FAULT: u8 = 1;

pub fn run(cli: Cli) -> ExitCode {
    let cfg = match effective_config(&cli) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    if cli.print_config {
        return match cfg.to_toml() {
            Ok(t) => {
                print!("{}", config::reference::annotate(&t));
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("servo: {e}");
                ExitCode::from(EXIT_CONFIG)
            }
        };
    }
    let mut latch = cfg
        .safety
        .fault_latch
        .as_deref()
        .map(servo::latch::Latch::new);
    if cli.clear_fault {
        return clear_fault(latch.as_ref());
    }
    let gate = if cli.dry_run {
        workbench::Gate::DryRun
    } else if cli.step {
        workbench::Gate::Step
    } else {
        workbench::Gate::Run
    };
    banner::print(cli.config.as_deref(), &cfg, gate);
    if cli.dry_run {
        // Nothing moves in a dry run: the latch is left as it is (a set one is only reported).
        if let Some(Err(e)) = latch.take().map(|l| l.check()) {
            eprintln!("servo: dry run: a real run would be refused: {e}");
        }
    }
    // Invariant 8: no start into motion while the last run's fault is latched.
    if let Some(l) = &latch {
        if let Err(e) = l.check() {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    }
    // `--record`: the file is made before anything is sent (a bad directory is exit 2).
    let record_plan = recorder::Plan::from_config(&cfg);
    let mut record_sink = match record_plan.as_ref().map(recorder::Sink::create).transpose() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    // `[console]`: the socket is bound before anything is sent (a bad path is exit 2); the
    // file is removed when `console_file` is dropped, on every return from here on.
    let console_plan = console_feed::Plan::for_this_run(&cfg, console_feed::under_systemd(), |w| {
        eprintln!("servo: warning: {w}")
    });
    let (console_listener, console_file) = match console_plan
        .as_ref()
        .map(|p| console_feed::socket::bind(&p.socket))
    {
        Some(Ok((l, f))) => (Some(l), Some(f)),
        Some(Err(e)) => {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
        None => (None, None),
    };
    let mut parts = match startup::open(&cfg, latch.as_ref(), cli.dry_run) {
        Ok(p) => p,
        Err(startup::StartError::Config(e)) => {
            eprintln!("servo: {e}");
            // Refused before the controller's first move (the latch was clear when this start
            // was allowed; at most the start move to a taught position was made): clear again.
            finish_latch(latch.as_ref(), None);
            return ExitCode::from(EXIT_CONFIG);
        }
        Err(startup::StartError::Runtime(e)) => {
            eprintln!("servo: {e}");
            finish_latch(latch.as_ref(), Some("handshake"));
            println!("result: failed reason=handshake frames=0");
            return ExitCode::from(EXIT_FAULT);
        }
    };
    for w in realtime::apply(&cfg.realtime) {
        eprintln!("servo: warning: {w}");
    }
    if let Err(e) = signals::install() {
        eprintln!("servo: warning: cannot install SIGINT/SIGTERM handlers: {e}");
    }

    let options = LoopOptions {
        pace_to_frame_time: cfg.camera.backend == CameraBackend::Builtin
            && cfg.sim.pace == Pace::Realtime,
        gate,
    };
    let latency = match latency::Latency::new() {
        Ok(l) => l,
        Err(e) => {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_FAULT);
        }
    };
    let mut queue: Box<heapless::spsc::Queue<logger::Record, { logger::QUEUE_LEN }>> =
        Box::default();
    let (mut producer, consumer) = queue.split();
    let done = AtomicBool::new(false);
    let output_failed = AtomicBool::new(false);
    if let (Some(plan), Some(sink)) = (&record_plan, record_sink.as_mut()) {
        let head = recorder::header(&cfg, plan, cli.dry_run, cli.max_frames, &parts.seams);
        if let Err(e) = head.and_then(|h| sink.head(&h)) {
            eprintln!("servo: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    }
    let mut record_queues = record_plan.as_ref().map(recorder::Queues::new);
    let (mut record_loop, record_writer) = match record_queues.as_mut() {
        Some(q) => {
            let (l, w) = q.split(record_plan.as_ref().is_some_and(|p| p.frames));
            (Some(l), Some(w))
        }
        None => (None, None),
    };
    let record_done = AtomicBool::new(false);
    // The console's buffers and its publisher (which runs on the logger thread).
    let mut handoff = console_plan
        .as_ref()
        .map(|p| console_feed::Handoff::new(p.frame_len));
    let run_result = OnceLock::new();
    let (mut console_loop, mut publisher) = match (handoff.as_mut(), &console_plan) {
        (Some(h), Some(plan)) => {
            let (l, p) = h.split(plan.period_us);
            let publisher = console_listener
                .map(|listener| console_feed::Publisher::new(listener, p, &run_result));
            (Some(l), publisher)
        }
        _ => (None, None),
    };
    if let Some(f) = &console_file {
        // The tests' sync point: a client may connect from here on.
        eprintln!("console: feed on {}", f.path().display());
    }
    let mut sinks = parts.sinks.take();
    if cli.step {
        if let Some(s) = sinks.as_mut() {
            s.iterations_said_by_prompt();
        }
    }
    let startup::Parts {
        _rig,
        seams,
        mut perception,
        controller,
        mut notifier,
        ..
    } = parts;
    let mut runner = Runner::new(
        seams,
        &mut perception,
        controller,
        RunOptions {
            camera_timeout_us: cfg.camera.timeout_ms.saturating_mul(1000),
            max_frames: cli.max_frames,
            camera: cfg.camera.limits(),
        },
    );
    let (summary, lost) = std::thread::scope(|s| {
        let rt = &cfg.realtime;
        let logger = s.spawn(|| {
            for w in realtime::background(rt) {
                eprintln!("servo: warning: logger: {w}");
            }
            let observer = publisher.as_mut().map(|p| p as &mut dyn logger::Observer);
            match sinks {
                Some(sinks) => logger::drain(sinks, consumer, &done, &output_failed, observer),
                None => Ok(()),
            }
        });
        let logger_thread = logger.thread().clone();
        let wake = move || logger_thread.unpark();
        let writer = match (record_writer, record_sink.take()) {
            (Some(w), Some(sink)) => Some(s.spawn(|| {
                for warning in realtime::background(rt) {
                    eprintln!("servo: warning: recorder: {warning}");
                }
                recorder::drain(w, sink, &record_done)
            })),
            _ => None,
        };
        let writer_thread = writer.as_ref().map(|w| w.thread().clone());
        let wake_writer = move || {
            if let Some(t) = &writer_thread {
                t.unpark();
            }
        };
        notifier.ready();
        let summary = episode::run(
            &mut runner,
            latency,
            episode::Outlets {
                records: &mut producer,
                wake_logger: &wake,
                notifier: &mut notifier,
                recorder: record_loop.as_mut().map(|l| (l, &wake_writer as &dyn Fn())),
                console: console_loop.as_mut(),
                output_failed: &output_failed,
            },
            &options,
        );
        // The console's last message carries the result line as printed.
        let _ = run_result.set(summary.result);
        notifier.stopping();
        done.store(true, Ordering::Release);
        wake();
        let lost = match logger.join() {
            Ok(r) => r.err(),
            Err(_) => Some(logger::OutputError {
                what: "logger",
                text: "the logger thread panicked".into(),
            }),
        };
        record_done.store(true, Ordering::Release);
        wake_writer();
        if let (Some(w), Some(l)) = (writer, &record_loop) {
            let missed = (l.missed_steps, l.missed_frames);
            match w.join() {
                Ok(Ok(sink)) => match recorder::finish(sink, l.steps(), missed, &summary.result) {
                    Ok(line) => eprintln!("{line}"),
                    Err(e) => eprintln!("servo: warning: {e}"),
                },
                Ok(Err(e)) => eprintln!("servo: warning: recording failed: {e}"),
                Err(_) => eprintln!("servo: warning: the recording's writer thread panicked"),
            }
        }
        (summary, lost)
    });
    drop(runner);
    drop(_rig);
    let fault = match summary.result.ending {
        Ending::Fault(reason) => Some(reason.as_str()),
        // The output's word (`transcript`, …) is the latch's reason.
        _ => lost.as_ref().map(|e| e.what),
    };
    finish_latch(latch.as_ref(), fault);
    let mut code = report(&summary);
    if let Some(e) = &lost {
        // The transcript is the lab's evidence of every byte the arm was sent: a run that
        // cannot keep it is not a clean run (exit 1, the latch keeps it), and was stopped by
        // the loop as soon as it knew (the move in flight finished, nothing sent after it).
        eprintln!(
            "servo: {e}: the output is incomplete; {}",
            if summary.stopped_for_output {
                "the run was stopped (no command sent after the move in flight)"
            } else {
                "the run had ended before the failure was known"
            }
        );
        code = ExitCode::from(EXIT_FAULT);
    }
    // Every connection was closed by the publisher; the socket file goes now.
    drop(console_file);
    code
}

/// `--clear-fault`: the operator has checked the arm; logged on stderr (the journal).
fn clear_fault(latch: Option<&servo::latch::Latch>) -> ExitCode {
    let Some(latch) = latch else {
        eprintln!("servo: --clear-fault: no fault latch is configured (safety.fault_latch)");
        return ExitCode::from(EXIT_CONFIG);
    };
    match latch.clear() {
        Ok(Some(held)) => {
            eprintln!(
                "servo: fault latch {} cleared by the operator (it held: {held})",
                latch.path().display()
            );
            ExitCode::SUCCESS
        }
        Ok(None) => {
            eprintln!(
                "servo: fault latch {} was not set: nothing to clear",
                latch.path().display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("servo: {e}");
            ExitCode::from(EXIT_CONFIG)
        }
    }
}

/// Keeps the latch with the fault's reason, or removes it after a clean end. A failure to
/// write it is reported: the operator must know the latch may not say what happened.
fn finish_latch(latch: Option<&servo::latch::Latch>, fault: Option<&str>) {
    if let Some(l) = latch {
        if let Err(e) = l.finish(fault) {
            eprintln!("servo: warning: {e}");
        }
    }
}

/// The config file (or the built-in default) with the command-line overrides applied, checked.
fn effective_config(cli: &Cli) -> Result<Config, String> {
    let mut cfg = match &cli.config {
        Some(path) => config::load(path).map_err(|e| e.to_string())?,
        None => Config::default(),
    };
    if cli.sim && cfg.camera.backend != CameraBackend::Builtin {
        return Err(format!(
            "--sim runs the built-in rig, but the config sets camera.backend = \"{}\"",
            config::backend_name(cfg.camera.backend)
        ));
    }
    if let Some(c) = cli.cube {
        if cfg.camera.backend != CameraBackend::Builtin {
            return Err(
                "--cube moves the built-in rig's cube: it needs camera.backend = \"builtin\""
                    .into(),
            );
        }
        cfg.sim.rig.scene.object.centre = c;
    }
    if cli.fast {
        cfg.sim.pace = Pace::Fast;
    }
    if let Some(t) = &cli.transcript {
        cfg.telemetry.transcript = Some(t.clone());
    }
    if let Some(t) = &cli.telemetry {
        cfg.telemetry.json = Some(t.clone());
    }
    if let Some(d) = &cli.record {
        cfg.record.dir = Some(d.clone());
    }
    if cli.replace_recording {
        cfg.record.replace = true;
    }
    if let Some(s) = &cli.console {
        cfg.console.socket = Some(s.clone());
    }
    cfg.check().map_err(|e| match &cli.config {
        Some(p) => format!("config {}: {e}", p.display()),
        None => e,
    })?;
    Ok(cfg)
}

/// Prints the result line (DESIGN.md §6) and the loop's own accounting; picks the exit code.
fn report(s: &Summary) -> ExitCode {
    if let Some(f) = &s.failure {
        eprintln!("servo: {f}");
    }
    if let Ending::Fault(servo::control::FaultReason::AcquireTimeout {
        missing,
        effector_candidates,
    }) = s.result.ending
    {
        let advice = servo::control::AcquireAdvice {
            missing,
            effector_candidates,
        };
        eprintln!("servo: {advice}");
    }
    let l = &s.latency;
    let c = &s.camera;
    eprintln!(
        "loop: frames={} allocations={} dropped_records={} latency_samples={} latency_p50_us={:.1} latency_p99_us={:.1} latency_max_us={:.1} bad_frames={} seq_gaps={} frames_dropped={}",
        s.result.frames, s.loop_allocations, s.dropped_records, l.samples, l.p50_us, l.p99_us, l.max_us, c.bad_frames, c.gaps, c.dropped
    );
    if l.clamped > 0 {
        eprintln!(
            "servo: warning: {} latencies above 10 s were clamped",
            l.clamped
        );
    }
    println!("{}", s.result);
    if s.result.ending.is_clean() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_FAULT)
    }
}
