//! Per-frame path benchmark (DESIGN.md §8): one 640×480 YUYV frame rendered by the simulated
//! rig, through perception and the controller step (networks, guards, encode + re-parse),
//! against a baseline that only reads the frame's bytes, measured in the same run.
//!
//! Owns: the fixture (rendered frame + pipeline built once), the criterion benches and a
//! small per-call timing loop that reports median and p99 in µs and the ratio to the byte
//! read, which criterion's summary does not give.
//! Never: allocates inside the measured closures, or runs long (criterion's measurement time
//! is kept at 3 s per bench to spare shared CPUs).
//!
//! Run: `cargo bench --bench frame` (add `-- --quick` for a smoke run).
//! To add a step of the per-frame path (e.g. `controller.step`): put its state in `Fixture`,
//! call it in `per_frame_path`, and add one `bench_*` function to `criterion_group!`.

use std::hint::black_box;
use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use servo::control::{ControlSettings, Controller, State};
use servo::perception::{Features, Perception, PerceptionSettings};
use servo_hal::link::{Frame, PixelFormat};
use servo_hal::reply::ErReply;
use servo_hal::sim::camera::Camera;
use servo_hal::sim::kinematics::START_POSE;
use servo_hal::sim::render::{Conditions, RenderSettings, Renderer};
use servo_hal::sim::scene::{Scene, SceneConfig};

const WIDTH: u16 = 640;
const HEIGHT: u16 = 480;

/// The header of the benchmarked frame (the payload is the fixture's).
const HEADER: Frame<'static> = Frame {
    seq: 1,
    t_us: 33_333,
    width: WIDTH,
    height: HEIGHT,
    format: PixelFormat::Yuyv,
    data: &[],
};

/// Everything the per-frame path needs, built once.
struct Fixture {
    data: Vec<u8>,
    perception: Box<Perception>,
    /// A fresh controller, copied in when the running one reaches Done or Fault.
    fresh: Controller,
    controller: Controller,
    /// Frame counter: every call is the next frame, 30 Hz apart (the frame watchdog holds).
    seq: u32,
}

impl Fixture {
    fn new() -> Fixture {
        let scene = Scene::new(Camera::thesis(), SceneConfig::default()).expect("thesis scene");
        let mut renderer =
            Renderer::new(scene, RenderSettings::default(), 1).expect("default renderer");
        let mut data = vec![0u8; renderer.frame_len()];
        renderer
            .render(&START_POSE, 0, &Conditions::default(), &mut data)
            .expect("render");
        let mut slot: Box<MaybeUninit<Perception>> = Box::new(MaybeUninit::uninit());
        Perception::init_in_place(&mut slot, &PerceptionSettings::default())
            .expect("default settings");
        // SAFETY: `init_in_place` succeeded, so the slot is initialised, and
        // `MaybeUninit<Perception>` has the layout of `Perception`.
        let perception = unsafe { Box::from_raw(Box::into_raw(slot).cast::<Perception>()) };
        let settings = ControlSettings {
            settle_frames: 0,
            ..ControlSettings::default()
        };
        let fresh =
            Controller::new(&settings, &servo_models::DEFAULT).expect("default model loads");
        let mut fixture = Fixture {
            data,
            perception,
            controller: fresh.clone(),
            fresh,
            seq: 0,
        };
        assert!(
            fixture.step().all_seen(),
            "the rendered frame shows all markers"
        );
        for _ in 0..20 {
            fixture.step();
        }
        assert!(
            fixture.controller.iteration() > 0,
            "the controller moves on the rendered frame"
        );
        fixture
    }

    /// One pass of the per-frame path over the fixture's frame.
    fn step(&mut self) -> Features {
        self.seq = self.seq.wrapping_add(1);
        let frame = Frame {
            data: &self.data,
            seq: self.seq,
            t_us: u64::from(self.seq) * 33_333,
            ..HEADER
        };
        // The same frame every time: restart before dead reckoning walks into the limits.
        if matches!(self.controller.state(), State::Done | State::Fault)
            || self.controller.iteration() >= 8
        {
            self.controller = self.fresh.clone();
        }
        // The arm answers every ER at once: each other frame is a decision with an MJ.
        let reply = (!self.controller.is_idle()).then_some(ErReply { code: 0 });
        per_frame_path(&mut self.perception, &mut self.controller, &frame, reply)
    }
}

/// Baseline: read every byte of the frame once.
fn byte_sum(data: &[u8]) -> u64 {
    black_box(data).iter().map(|&b| u64::from(b)).sum()
}

/// The per-frame path measured against the budget: perception, then the controller step.
fn per_frame_path(
    perception: &mut Perception,
    controller: &mut Controller,
    frame: &Frame,
    reply: Option<ErReply>,
) -> Features {
    let features = perception.process(black_box(frame)).expect("valid frame");
    black_box(controller.step(&features, reply));
    black_box(features)
}

fn bench_byte_sum(c: &mut Criterion) {
    let fx = Fixture::new();
    c.bench_function("frame_byte_sum", |b| b.iter(|| byte_sum(&fx.data)));
}

fn bench_perception(c: &mut Criterion) {
    let mut fx = Fixture::new();
    c.bench_function("frame_perception_and_control", |b| b.iter(|| fx.step()));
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
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    targets = bench_byte_sum, bench_perception, bench_percentiles
}
criterion_main!(benches);
