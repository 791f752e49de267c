//! The whole simulated rig through its real transports: the camera socket with
//! `CameraLinkClient` and the PTY with `SerialLink` (+ `TxCounter`, so that the frame request
//! carries the serial byte count: sync point 1). Every wait is a bounded read or frame
//! timeout, never a sleep.
#![cfg(feature = "sim")]
#![forbid(unsafe_code)]

use servo_hal::camera_link::{CameraLinkClient, CameraLinkError, ClientOptions, HEADER_LEN};
use servo_hal::link::{ByteLink, FrameSource, PixelFormat};
use servo_hal::reply::{parse_er, LineAssembler};
use servo_hal::serial::{SerialLink, SerialSettings};
use servo_hal::sim::config::{ClockMode, LightingFault, OcclusionFault, RigConfig};
use servo_hal::sim::kinematics::{tool_point, START_POSE};
use servo_hal::sim::render::rgb_to_yuv;
use servo_hal::sim::rig::Rig;
use servo_hal::sim::scene::{Scene, SceneMarker, GREY, RED};

/// Bound of every frame wait (never reached when things work).
const FRAME_TIMEOUT_US: u32 = 5_000_000;

fn lockstep() -> RigConfig {
    RigConfig {
        clock: ClockMode::Lockstep,
        ..RigConfig::default()
    }
}

fn start(cfg: RigConfig) -> Rig {
    match Rig::start(cfg) {
        Ok(r) => r,
        Err(e) => panic!("rig starts: {e}"),
    }
}

fn camera(rig: &Rig, link: Option<&SerialLink>) -> CameraLinkClient {
    let options = ClientOptions {
        tx_counter: link.map(|l| l.tx_counter()),
        ..ClientOptions::default()
    };
    match CameraLinkClient::connect_with(rig.camera_path(), options) {
        Ok(c) => c,
        Err(e) => panic!("camera connects: {e}"),
    }
}

fn serial(rig: &Rig) -> SerialLink {
    let path = rig.serial_path().to_string_lossy().into_owned();
    match SerialLink::open(&SerialSettings::with_path(path)) {
        Ok(l) => l,
        Err(e) => panic!("serial opens: {e}"),
    }
}

/// Pixel count and centroid (u, v) of the pixels nearer (in Y, U, V: each pixel's Y with its
/// pair's chroma) to the effector's red than to the grey background.
fn red_blob(data: &[u8]) -> (f64, f64, f64) {
    let red = rgb_to_yuv(RED).map(f64::from);
    let grey = rgb_to_yuv(GREY).map(f64::from);
    let d = |p: [f64; 3], q: [f64; 3]| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>();
    let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (k, q) in data.chunks_exact(4).enumerate() {
        for (half, y) in [q[0], q[2]].into_iter().enumerate() {
            let p = [f64::from(y), f64::from(q[1]), f64::from(q[3])];
            // V above the grey's keeps the green cube and the blue mark out.
            if p[2] > grey[2] + 10.0 && d(p, red) < d(p, grey) {
                let i = 2 * k + half;
                n += 1.0;
                su += (i % 640) as f64;
                sv += (i / 640) as f64;
            }
        }
    }
    (n, su / n, sv / n)
}

fn red_pixels(data: &[u8]) -> usize {
    red_blob(data).0 as usize
}

#[test]
fn lockstep_frames_advance_one_period_each_and_have_the_configured_size() {
    let rig = start(lockstep());
    let period = rig.config().frame_period_us();
    assert_eq!(period, 33_333);
    let mut cam = camera(&rig, None);
    for k in 1..=5u32 {
        let f = match cam.next_frame(FRAME_TIMEOUT_US) {
            Ok(f) => f,
            Err(e) => panic!("frame {k}: {e}"),
        };
        assert_eq!(f.seq, k);
        assert_eq!(f.t_us, u64::from(k) * period);
        assert_eq!((f.width, f.height, f.format), (640, 480, PixelFormat::Yuyv));
        assert_eq!(f.data.len(), 640 * 480 * 2);
        assert!(f.is_consistent());
        assert!(red_pixels(f.data) > 150, "the effector disc is drawn");
    }
    assert_eq!(rig.t_us(), 5 * period);
    assert_eq!(rig.camera_stats().frames_served, 5);
}

#[test]
fn a_move_is_seen_in_the_frames_and_er_arrives_at_the_same_frame_every_run() {
    let run = || {
        let rig = start(lockstep());
        let mut link = serial(&rig);
        let mut cam = camera(&rig, Some(&link));
        let first_red = red_pixels(
            cam.next_frame(FRAME_TIMEOUT_US)
                .map(|f| f.data)
                .unwrap_or(&[]),
        );
        link.write_all(b"SP 10\rMJ 0,10,0,0,0\rER\r").unwrap();
        let mut lines = LineAssembler::<64>::new();
        let mut buf = [0u8; 64];
        let mut er_frame = None;
        let mut seq = 0;
        for _ in 0..200 {
            let f = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
            seq = f.seq;
            let n = link.read_available(&mut buf).unwrap();
            let mut got = None;
            lines.feed(&buf[..n], |line| {
                if let Ok(line) = line {
                    got = Some(parse_er(line));
                }
            });
            if let Some(er) = got {
                assert_eq!(er.map(|e| e.code), Ok(0));
                er_frame = Some(seq);
                break;
            }
        }
        let er_frame = er_frame.unwrap_or_else(|| panic!("no ER reply within {seq} frames"));
        let joints = rig.joints();
        assert!(
            (joints[1] - (START_POSE[1] + 10.0)).abs() < 1e-9,
            "{joints:?}"
        );
        // The next frame shows the effector where the projection of the new pose says.
        let f = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
        let scene = Scene::new(rig.config().camera, rig.config().scene).unwrap();
        let want = scene
            .expected_blob(SceneMarker::Effector, tool_point(&joints))
            .unwrap();
        let start = scene
            .expected_blob(SceneMarker::Effector, tool_point(&START_POSE))
            .unwrap();
        let (n, u, v) = red_blob(f.data);
        assert!(
            (u - want.u).abs() < 0.5 && (v - want.v).abs() < 0.5,
            "({u}, {v}) vs {want:?}"
        );
        assert!((n - want.area).abs() < 0.03 * want.area, "{n} vs {want:?}");
        assert!(
            (want.v - start.v).abs() > 10.0,
            "the disc moved: {start:?} → {want:?}"
        );
        let transcript: Vec<String> = rig.transcript().iter().map(|e| e.to_string()).collect();
        assert_eq!(rig.sync_stats().rx_sync_timeouts, 0);
        (first_red, er_frame, transcript)
    };
    let (red_a, frame_a, transcript_a) = run();
    let (red_b, frame_b, transcript_b) = run();
    assert!(red_a > 150);
    assert_eq!(red_a, red_b);
    assert!(
        frame_a > 2,
        "the move takes simulated time: ER at frame {frame_a}"
    );
    assert_eq!(frame_a, frame_b, "ER at the same frame in both runs");
    assert_eq!(transcript_a, transcript_b);
    assert_eq!(transcript_a.len(), 3);
}

#[test]
fn the_webcam_stream_habits_over_the_socket_are_the_rigs_schedule() {
    use servo_hal::sim::config::FrameRange;
    use servo_hal::sim::webcam::FrameFate;
    let mut cfg = lockstep();
    cfg.render.noise = 0;
    cfg.faults.camera.drop_probability = 0.2;
    cfg.faults.camera.flag_probability = 0.1;
    cfg.faults.camera.half_rate.push(FrameRange {
        from_frame: 10,
        to_frame: Some(14),
    });
    let schedule = cfg
        .faults
        .camera
        .habits(cfg.seed)
        .schedule(cfg.frame_period_us(), 60);
    let rig = start(cfg);
    let mut cam = camera(&rig, None);
    let mut seen = Vec::new();
    for _ in 0..30 {
        match cam.next_frame(FRAME_TIMEOUT_US) {
            Ok(f) => seen.push((f.seq, Some(f.t_us), FrameFate::Deliver)),
            Err(e @ CameraLinkError::FlaggedBuffer { seq }) => {
                assert!(CameraLinkClient::is_bad_frame(&e));
                seen.push((seq, None, FrameFate::Flag));
            }
            Err(e) => panic!("{e}"),
        }
    }
    let served: Vec<(u32, Option<u64>, FrameFate)> = schedule
        .into_iter()
        .filter(|s| s.2 != FrameFate::Drop)
        .map(|(k, t, fate)| (k, (fate == FrameFate::Deliver).then_some(t), fate))
        .take(30)
        .collect();
    assert_eq!(seen, served);
    let stats = rig.camera_stats();
    let last = seen.last().map_or(0, |s| s.0);
    assert_eq!(stats.frames_dropped, u64::from(last) - 30, "{stats:?}");
    assert_eq!(
        stats.frames_flagged,
        seen.iter().filter(|s| s.2 == FrameFate::Flag).count() as u64
    );
    assert!(
        stats.frames_dropped > 0 && stats.frames_flagged > 0,
        "{stats:?}"
    );
}

#[test]
fn camera_faults_occlusion_lighting_truncation_and_stall() {
    let mut cfg = lockstep();
    cfg.render.noise = 0;
    cfg.faults.camera.occlude.push(OcclusionFault {
        marker: SceneMarker::Effector,
        from_frame: 2,
        to_frame: Some(2),
    });
    cfg.faults.camera.lighting.push(LightingFault {
        factor: 0.5,
        from_frame: 3,
        to_frame: Some(3),
    });
    cfg.faults.camera.truncated_frame_at = Some(4);
    cfg.faults.camera.stall_at_frame = Some(6);
    let rig = start(cfg);
    let mut cam = camera(&rig, None);
    let f1 = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    let (red1, y1) = (red_pixels(f1.data), f1.data[0]);
    assert!(red1 > 150);
    let f2 = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    assert_eq!(
        (f2.seq, red_pixels(f2.data)),
        (2, 0),
        "effector hidden on frame 2"
    );
    let f3 = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    assert_eq!(f3.seq, 3);
    assert!(
        f3.data[0] < y1 - 40,
        "half the light: Y {} vs {y1}",
        f3.data[0]
    );
    match cam.next_frame(FRAME_TIMEOUT_US) {
        Err(CameraLinkError::Truncated { expected, got }) => {
            assert_eq!(expected, HEADER_LEN + 640 * 480 * 2);
            assert_eq!(got, HEADER_LEN + 640 * 480);
        }
        other => panic!(
            "frame 4 should be truncated, got {:?}",
            other.map(|f| f.seq)
        ),
    }
    // The rig accepts a new client after the disconnect.
    let mut cam = camera(&rig, None);
    let f5 = cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    assert_eq!(f5.seq, 5);
    assert!(red_pixels(f5.data) > 150);
    // Frame 6 never comes.
    match cam.next_frame(200_000) {
        Err(CameraLinkError::Timeout { .. }) => {}
        other => panic!("frame 6 should stall, got {:?}", other.map(|f| f.seq)),
    }
    assert_eq!(rig.camera_stats().requests_unanswered, 1);
    assert_eq!(
        rig.t_us(),
        5 * rig.config().frame_period_us(),
        "a stalled camera stops time"
    );
}

#[test]
fn realtime_answers_er_after_the_move_without_a_camera_client() {
    let cfg = RigConfig {
        clock: ClockMode::Realtime,
        ..RigConfig::default()
    };
    let rig = start(cfg);
    let mut link = serial(&rig);
    // 2° at SP 30 (180 deg/s) + 1 ms: about 12 ms of wall-clock time.
    link.write_all(b"SP 30\rMJ 2,0,0,0,0\rER\r").unwrap();
    let mut lines = LineAssembler::<64>::new();
    let mut buf = [0u8; 64];
    let mut code = None;
    for _ in 0..100 {
        let n = link.read_timeout(&mut buf, 100_000).unwrap();
        lines.feed(&buf[..n], |line| {
            if let Ok(line) = line {
                code = Some(parse_er(line).map(|e| e.code));
            }
        });
        if code.is_some() {
            break;
        }
    }
    assert_eq!(code, Some(Ok(0)));
    assert!((rig.joints()[0] - 2.0).abs() < 1e-9);
    assert!(rig.t_us() > 0, "simulated time follows the wall clock");
    // Frames come at the frame rate, numbered by wall-clock frame index.
    let mut cam = camera(&rig, None);
    let a = cam
        .next_frame(FRAME_TIMEOUT_US)
        .map(|f| (f.seq, f.t_us))
        .unwrap();
    let b = cam
        .next_frame(FRAME_TIMEOUT_US)
        .map(|f| (f.seq, f.t_us))
        .unwrap();
    assert!(b.0 > a.0);
    assert_eq!(
        b.1 - a.1,
        u64::from(b.0 - a.0) * rig.config().frame_period_us()
    );
}

#[test]
fn unplug_fault_closes_the_serial_side() {
    let mut cfg = lockstep();
    cfg.faults.serial.unplug_at_command = Some(1);
    let rig = start(cfg);
    let mut link = serial(&rig);
    let mut cam = camera(&rig, Some(&link));
    link.write_all(b"SP 10\rWH\r").unwrap();
    // The frame request carries tx_total, so both commands are in when the frame is served.
    cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    assert_eq!(rig.transcript().len(), 2);
    let mut buf = [0u8; 64];
    let mut failed = false;
    for _ in 0..50 {
        match link.read_timeout(&mut buf, 100_000) {
            Err(_) => {
                failed = true;
                break;
            }
            Ok(_) if rig.serial_unplugged() => {
                // Reads after the hang-up fail; writes too.
                failed = link.read_timeout(&mut buf, 100_000).is_err()
                    || link.write_all(b"ER\r").is_err();
                if failed {
                    break;
                }
            }
            Ok(_) => {}
        }
    }
    assert!(rig.serial_unplugged());
    assert!(failed, "the client sees the cable pulled");
}

#[test]
fn shutdown_removes_the_socket_and_its_directory() {
    let mut rig = start(lockstep());
    let path = rig.camera_path().to_path_buf();
    assert!(path.exists());
    let dir = path.parent().map(|p| p.to_path_buf()).unwrap();
    let mut cam = camera(&rig, None);
    cam.next_frame(FRAME_TIMEOUT_US).unwrap();
    rig.shutdown();
    assert!(!path.exists());
    assert!(!dir.exists());
    assert!(matches!(
        cam.next_frame(FRAME_TIMEOUT_US),
        Err(CameraLinkError::Closed { .. })
    ));
}

#[test]
fn a_bad_config_is_refused_with_its_key() {
    let mut cfg = lockstep();
    cfg.camera.fx = 0.0;
    match Rig::start(cfg) {
        Err(e) => assert!(e.to_string().contains("camera.fx"), "{e}"),
        Ok(_) => panic!("fx = 0 accepted"),
    }
}
