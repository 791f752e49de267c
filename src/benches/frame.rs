//! Per-frame path benchmark (DESIGN.md §8): one 640×480 YUYV frame rendered by the simulated
//! rig, through perception (and, once added, the controller step), against a baseline that
//! only reads the frame's bytes, measured in the same run.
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
use servo::perception::{Features, Perception, PerceptionSettings};
use servo_hal::link::{Frame, PixelFormat};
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
        let mut fixture = Fixture { data, perception };
        assert!(
            fixture.step().all_seen(),
            "the rendered frame shows all markers"
        );
        fixture
    }

    /// One pass of the per-frame path over the fixture's frame.
    fn step(&mut self) -> Features {
        let frame = Frame {
            data: &self.data,
            ..HEADER
        };
        per_frame_path(&mut self.perception, &frame)
    }
}

/// Baseline: read every byte of the frame once.
fn byte_sum(data: &[u8]) -> u64 {
    black_box(data).iter().map(|&b| u64::from(b)).sum()
}

/// The per-frame path measured against the budget: perception (+ control step, to be added).
fn per_frame_path(perception: &mut Perception, frame: &Frame) -> Features {
    let features = perception.process(black_box(frame)).expect("valid frame");
    black_box(features)
}

fn bench_byte_sum(c: &mut Criterion) {
    let fx = Fixture::new();
    c.bench_function("frame_byte_sum", |b| b.iter(|| byte_sum(&fx.data)));
}

fn bench_perception(c: &mut Criterion) {
    let mut fx = Fixture::new();
    c.bench_function("frame_perception", |b| b.iter(|| fx.step()));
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
