//! Per-frame path benchmark (DESIGN.md §8): one 640×480 YUYV frame rendered by the simulated
//! rig, through the runner's step — perception, the reply intake, the controller step
//! (networks, guards, encode + re-parse) and the write to an arm that answers at once —
//! against a baseline that only reads the frame's bytes, measured in the same run.
//!
//! Owns: the fixture (rendered frame + pipeline built once), the criterion benches and a
//! small per-call timing loop that reports median and p99 in µs and the ratio to the byte
//! read, which criterion's summary does not give.
//! Never: allocates inside the measured closures, or runs long (criterion's measurement time
//! is kept at 3 s per bench to spare shared CPUs).
//!
//! The console's loop side (`[console]`, issue 13) is the binary's own code: its module
//! `src/app/console_feed/handoff.rs` is self-contained and included here as is.
//!
//! Run: `cargo bench --bench frame` (add `-- --quick` for a smoke run).
//! To bench another host edge: put its state in `Fixture`, call it in `per_frame_path`, and
//! add one `bench_*` function to `criterion_group!`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use servo::control::{ControlSettings, Controller, State};
use servo::perception::{Perception, PerceptionSettings};
use servo::runner::{RunOptions, Runner, Seams, Step};
use servo_hal::link::{ByteLink, Frame, FrameSource, PixelFormat};
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::START_POSE;
use servo_hal::sim::render::{Conditions, RenderSettings, Renderer};
use servo_hal::sim::scene::{Scene, SceneConfig};

/// The binary's frame hand-over to the console publisher (`servo --console`).
#[allow(dead_code)]
#[path = "../app/console_feed/handoff.rs"]
mod handoff;

const WIDTH: u16 = 640;
const HEIGHT: u16 = 480;

/// The fixture's frame, served again and again, 30 Hz apart (the frame watchdog holds).
struct SameFrame {
    data: Vec<u8>,
    seq: u32,
}

impl FrameSource for SameFrame {
    type Error = std::convert::Infallible;
    fn next_frame(&mut self, _timeout_us: u32) -> Result<Frame<'_>, Self::Error> {
        self.seq = self.seq.wrapping_add(1);
        Ok(Frame {
            seq: self.seq,
            t_us: u64::from(self.seq) * 33_333,
            width: WIDTH,
            height: HEIGHT,
            format: PixelFormat::Yuyv,
            data: &self.data,
        })
    }
}

/// An arm that answers every ER at once (the next read returns `0\r`) and drops the rest.
#[derive(Default)]
struct PromptArm {
    owed: usize,
}

impl ByteLink for PromptArm {
    type Error = std::convert::Infallible;
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), Self::Error> {
        self.owed += bytes.windows(3).filter(|w| w == b"ER\r").count();
        Ok(())
    }
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        if self.owed == 0 || buf.len() < 2 {
            return Ok(0);
        }
        self.owed -= 1;
        buf[..2].copy_from_slice(b"0\r");
        Ok(2)
    }
    fn read_timeout(&mut self, buf: &mut [u8], _timeout_us: u32) -> Result<usize, Self::Error> {
        self.read_available(buf)
    }
}

type BenchRunner = Runner<'static, SameFrame, PromptArm>;

/// Everything the per-frame path needs, built once.
struct Fixture {
    data: Vec<u8>,
    /// A fresh controller, swapped in when the running one has moved 8 times, or ended.
    fresh: Controller,
    runner: Option<BenchRunner>,
}

const OPTIONS: RunOptions = RunOptions {
    camera_timeout_us: 0,
    max_frames: None,
    camera: servo::runner::CameraLimits::STRICT,
};

impl Fixture {
    fn new() -> Fixture {
        let scene = Scene::new(Camera::thesis(), SceneConfig::default()).expect("thesis scene");
        let mut renderer =
            Renderer::new(scene, RenderSettings::default(), 1).expect("default renderer");
        let mut data = vec![0u8; renderer.frame_len()];
        renderer
            .render(&START_POSE, 0, &Conditions::default(), &mut data)
            .expect("render");
        let perception = servo_hal::boxed::new_in_place(|slot| {
            Perception::init_in_place(slot, &PerceptionSettings::default())
        })
        .expect("default settings");
        let settings = ControlSettings {
            settle_frames: 0,
            ..ControlSettings::default()
        };
        let fresh =
            Controller::new(&settings, &servo_models::DEFAULT).expect("default model loads");
        let seams = Seams::new(
            SameFrame {
                data: data.clone(),
                seq: 0,
            },
            PromptArm::default(),
        );
        // The bench's one pipeline lives as long as the process.
        let perception: &'static mut Perception = Box::leak(perception);
        let runner = Runner::new(seams, perception, fresh.clone(), OPTIONS);
        let mut fixture = Fixture {
            data,
            fresh,
            runner: Some(runner),
        };
        assert!(
            fixture.step().all_seen(),
            "the rendered frame shows all markers"
        );
        for _ in 0..20 {
            fixture.step();
        }
        let runner = fixture.runner.as_ref().expect("runner");
        assert!(
            runner.controller().iteration() > 0,
            "the controller moves on the rendered frame"
        );
        fixture
    }

    /// One pass of the per-frame path (`Runner::step`) over the fixture's frame.
    fn step(&mut self) -> servo::perception::Features {
        let runner = self.runner.as_mut().expect("runner");
        // The same frame every time: restart before dead reckoning walks into the limits.
        let c = runner.controller();
        if matches!(c.state(), State::Done | State::Fault) || c.iteration() >= 8 {
            let (seams, perception, _) = self.runner.take().expect("runner").into_parts();
            self.runner = Some(Runner::new(seams, perception, self.fresh.clone(), OPTIONS));
        }
        per_frame_path(self.runner.as_mut().expect("runner"))
    }
}

/// Baseline: read every byte of the frame once.
fn byte_sum(data: &[u8]) -> u64 {
    black_box(data).iter().map(|&b| u64::from(b)).sum()
}

/// The per-frame path measured against the budget: the runner's step (frame, perception,
/// reply intake, controller, write).
fn per_frame_path(runner: &mut BenchRunner) -> servo::perception::Features {
    match black_box(runner.step()) {
        Step::Frame(report) => report.features,
        Step::Ended(e) => panic!("the bench run ended: {e:?}"),
    }
}

fn bench_byte_sum(c: &mut Criterion) {
    let fx = Fixture::new();
    c.bench_function("frame_byte_sum", |b| b.iter(|| byte_sum(&fx.data)));
}

fn bench_perception(c: &mut Criterion) {
    let mut fx = Fixture::new();
    c.bench_function("frame_runner_step", |b| b.iter(|| fx.step()));
}

/// Median and p99 of single calls, µs.
fn percentiles(mut f: impl FnMut(), calls: usize) -> (f64, f64) {
    for _ in 0..calls / 10 {
        f();
    }
    let mut times: Vec<Duration> = Vec::with_capacity(calls);
    for _ in 0..calls {
        let t = Instant::now();
        f();
        times.push(t.elapsed());
    }
    times.sort_unstable();
    let at = |q: f64| times[((calls as f64 - 1.0) * q).round() as usize].as_secs_f64() * 1e6;
    (at(0.5), at(0.99))
}

/// Prints median and p99 of the per-frame path and of the byte read, and their ratio.
fn bench_percentiles(_c: &mut Criterion) {
    let mut fx = Fixture::new();
    let calls = 3000;
    let data = fx.data.clone();
    let (sum_med, sum_p99) = percentiles(
        || {
            black_box(byte_sum(&data));
        },
        calls,
    );
    let (path_med, path_p99) = percentiles(
        || {
            fx.step();
        },
        calls,
    );
    println!(
        "per-frame path 640x480: median {path_med:.1} µs, p99 {path_p99:.1} µs; \
         byte sum: median {sum_med:.1} µs, p99 {sum_p99:.1} µs; \
         ratio of medians {:.2} ({calls} timed single calls each)",
        path_med / sum_med
    );
    // The recorder's loop side (`servo --record` with `record.frames`): after the write, the
    // step's record is filled and the frame copied into a preallocated buffer. The path with
    // it, against the path alone, same run.
    let mut slot = vec![0u8; data.len()].into_boxed_slice();
    let (rec_med, rec_p99) = percentiles(
        || {
            let features = fx.step();
            let mut r = servo::record::StepRecord::new(u64::from(features.seq));
            r.perception = servo::record::PerceptionOutcome::Features(features);
            slot.copy_from_slice(black_box(&data));
            black_box((&r, &slot));
        },
        calls,
    );
    println!(
        "per-frame path + recorder loop side (step record + frame copy): median {rec_med:.1} µs, \
         p99 {rec_p99:.1} µs; ratio to the path alone: medians {:.2}, p99 {:.2}",
        rec_med / path_med,
        rec_p99 / path_p99
    );
}

/// The console's loop side after the step (`[console]`): nobody connected (one atomic load),
/// and a client connected at the default 5 Hz of frame time (every 7th frame of the 30 Hz
/// fixture, 200 ms of frame time after the last, copied into a preallocated buffer, handed
/// over and given back, as the publisher does). Each against the path alone, same run.
fn bench_console_percentiles(_c: &mut Criterion) {
    let mut fx = Fixture::new();
    let calls = 3000;
    let (path_med, path_p99) = percentiles(
        || {
            fx.step();
        },
        calls,
    );
    let mut h = handoff::Handoff::new(usize::from(WIDTH) * usize::from(HEIGHT) * 2);
    let (mut feed, mut publisher) = h.split(200_000);
    let mut with = |connected: bool| {
        publisher.set_connected(connected);
        percentiles(
            || {
                fx.step();
                let camera = fx.runner.as_ref().expect("runner").seams().camera();
                let offered = feed.offer(|| {
                    Some(Frame {
                        seq: camera.seq,
                        t_us: u64::from(camera.seq) * 33_333,
                        width: WIDTH,
                        height: HEIGHT,
                        format: PixelFormat::Yuyv,
                        data: &camera.data,
                    })
                });
                // The publisher's side, on the bench thread: the buffer straight back.
                if black_box(offered) {
                    if let Some(slot) = publisher.take() {
                        black_box(slot.data().len());
                        publisher.give_back(slot);
                    }
                }
            },
            calls,
        )
    };
    let (none_med, none_p99) = with(false);
    let (client_med, client_p99) = with(true);
    println!(
        "per-frame path + console loop side: nobody connected median {none_med:.1} µs, \
         p99 {none_p99:.1} µs (ratio to the path alone: medians {:.3}, p99 {:.3}); a client \
         connected (5 Hz of frame time: a 600 kB copy every 7th frame) median \
         {client_med:.1} µs, p99 {client_p99:.1} µs (ratios {:.3}, {:.3}); path alone \
         median {path_med:.1} µs, p99 {path_p99:.1} µs ({calls} timed single calls each)",
        none_med / path_med,
        none_p99 / path_p99,
        client_med / path_med,
        client_p99 / path_p99
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    targets = bench_byte_sum, bench_perception, bench_percentiles, bench_console_percentiles
}
criterion_main!(benches);
