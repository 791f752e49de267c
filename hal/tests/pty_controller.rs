//! The fake Movemaster controller behind a real pseudo-terminal, seen by a client that opens
//! the PTY slave with the `serialport` crate (9600 8E2, as for the real CR-E116 controller).
//! Simulated time is driven by hand with `World::advance_frame`; every wait is a bounded
//! poll/read timeout or a condvar, never a sleep.
#![cfg(feature = "sim")]
#![forbid(unsafe_code)]

use serialport::{DataBits, Parity, SerialPort, StopBits, TTYPort};
use servo_hal::link::ByteLink;
use servo_hal::reply::{parse_er, parse_wh, LineAssembler};
use servo_hal::serial::{SerialError, SerialLink, SerialSettings};
use servo_hal::sim::controller::{
    ControllerConfig, ControllerFaults, Outcome, ER_CODE_COMMAND, ER_CODE_RANGE,
};
use servo_hal::sim::kinematics::START_POSE;
use servo_hal::sim::serial_server::{SerialServer, SerialServerOptions};
use servo_hal::sim::world::{lock_world, wait_for_rx, SharedWorld, World};
use std::io::{Read, Write};
use std::time::Duration;

const FRAME_US: u64 = 33_333;
/// Bound of every wait in these tests (never reached when things work).
const BOUND: Duration = Duration::from_secs(5);

struct Rig {
    world: SharedWorld,
    /// Kept alive for the test's duration (dropping it stops the PTY).
    _server: SerialServer,
    port: TTYPort,
    sent: u64,
    lines: LineAssembler<64>,
}

impl Rig {
    fn start(cfg: ControllerConfig) -> Rig {
        let world = World::new(cfg)
            .expect("valid controller config")
            .into_shared();
        let server = SerialServer::start(world.clone(), SerialServerOptions::default())
            .expect("PTY server starts");
        let path = server.slave_path().to_string_lossy().into_owned();
        let port = serialport::new(path.as_str(), 9600)
            .data_bits(DataBits::Eight)
            .parity(Parity::Even)
            .stop_bits(StopBits::Two)
            .timeout(BOUND)
            .open_native()
            .expect("client opens the PTY slave as 8E2");
        Rig {
            world,
            _server: server,
            port,
            sent: 0,
            lines: LineAssembler::new(),
        }
    }

    /// Write bytes and wait until the controller has them (sync point 1).
    fn send(&mut self, bytes: &[u8]) {
        self.port.write_all(bytes).expect("client write");
        self.sent += bytes.len() as u64;
        let (world, reached) = wait_for_rx(&self.world, self.sent, BOUND);
        drop(world);
        assert!(reached, "controller did not receive {} bytes", self.sent);
    }

    /// Serve one frame: time advances one frame period.
    fn frame(&mut self) -> u32 {
        let tick = lock_world(&self.world)
            .advance_frame(FRAME_US)
            .expect("advance_frame");
        assert!(
            tick.landed,
            "replies of frame {} not readable on the slave",
            tick.frame
        );
        tick.frame
    }

    /// Complete reply lines readable right now (zero-timeout reads).
    fn replies_now(&mut self) -> Vec<Vec<u8>> {
        let mut got = Vec::new();
        self.port.set_timeout(Duration::ZERO).expect("set timeout");
        let mut buf = [0u8; 64];
        loop {
            match self.port.read(&mut buf) {
                Ok(n) => self
                    .lines
                    .feed(&buf[..n], |r| got.push(r.expect("reply fits").to_vec())),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => break,
                Err(e) => panic!("client read: {e}"),
            }
        }
        got
    }

    /// The next reply line, waiting (bounded) for it.
    fn reply(&mut self) -> Vec<u8> {
        self.port.set_timeout(BOUND).expect("set timeout");
        let mut buf = [0u8; 1];
        loop {
            let n = self.port.read(&mut buf).expect("a reply within the bound");
            for &b in &buf[..n] {
                if let Some(r) = self.lines.push(b) {
                    return r.expect("reply fits").to_vec();
                }
            }
        }
    }

    fn er(&mut self) -> i32 {
        let line = self.reply();
        parse_er(&line)
            .unwrap_or_else(|e| panic!("ER reply {line:?}: {e}"))
            .code
    }
}

#[test]
fn er_is_answered_only_after_the_simulated_move() {
    let mut rig = Rig::start(ControllerConfig::default());
    // 10° at SP 10 (5 + 175·10/30 deg/s) + 1 ms overhead = 158 895 µs: ends in frame 5.
    let end_us = ControllerConfig::default()
        .speed_model
        .motion_time_us(10.0, 10);
    assert_eq!(end_us, 158_895);
    rig.send(b"MJ 10,0,0,0,0\rER\r");
    assert!(
        rig.replies_now().is_empty(),
        "ER answered before any time passed"
    );
    for k in 1..=4 {
        assert_eq!(rig.frame(), k);
        assert!(
            rig.replies_now().is_empty(),
            "ER answered at frame {k}, move ends at {end_us} µs"
        );
        let w = lock_world(&rig.world);
        assert!(w.controller().is_moving(w.t_us()));
        let j = w.joints();
        assert!(j[0] > 0.0 && j[0] < 10.0, "frame {k}: {j:?}");
    }
    assert_eq!(rig.frame(), 5);
    assert_eq!(rig.replies_now(), vec![b"0".to_vec()]);
    assert_eq!(
        lock_world(&rig.world).joints(),
        [10.0, 30.0, 90.0, 0.0, 0.0]
    );
    let t = lock_world(&rig.world).transcript().to_vec();
    assert_eq!(t.len(), 2);
    assert_eq!(
        (t[0].line.as_str(), t[0].frame, t[0].t_us),
        ("MJ 10,0,0,0,0", 0, 0)
    );
    assert_eq!(t[0].outcome, Outcome::Moved { end_us });
    assert_eq!(t[1].executed_us, Some(end_us));
}

#[test]
fn out_of_range_mj_is_refused_and_er_stays_non_zero_until_rs() {
    let mut rig = Rig::start(ControllerConfig::default());
    // E = 90 + 50 = 140 > 135: refused, no motion, so ER is answered at once.
    rig.send(b"MJ 0,0,50,0,0\rER\r");
    assert_eq!(rig.er(), ER_CODE_RANGE);
    rig.frame();
    assert_eq!(lock_world(&rig.world).joints(), START_POSE);
    rig.send(b"ER\r");
    assert_eq!(rig.er(), ER_CODE_RANGE);
    // A valid move is refused too while the error is latched.
    rig.send(b"MJ 1,0,0,0,0\rER\r");
    assert_eq!(rig.er(), ER_CODE_RANGE);
    rig.frame();
    assert_eq!(lock_world(&rig.world).joints(), START_POSE);
    rig.send(b"RS\rER\r");
    assert_eq!(rig.er(), 0);
    rig.send(b"MJ 1,0,0,0,0\rER\r");
    for _ in 0..3 {
        rig.frame();
    }
    assert_eq!(rig.replies_now(), vec![b"0".to_vec()]);
    assert_eq!(lock_world(&rig.world).joints()[0], 1.0);
}

#[test]
fn garbage_lines_are_answered_as_errors_and_wh_reports_the_pose() {
    let mut rig = Rig::start(ControllerConfig::default());
    rig.send(b"WH\r");
    let wh = parse_wh(&rig.reply()).expect("WH reply parses");
    assert!((wh.values[0] - 657.01).abs() < 0.006 && (wh.values[2] - 340.20).abs() < 0.006);
    rig.send(b"hello world\r\xff\xfe\x00\rmj 1,0,0,0,0\rER\r");
    assert_eq!(rig.er(), ER_CODE_COMMAND);
    rig.send(b"RS\rER\r");
    assert_eq!(rig.er(), 0);
    let t = lock_world(&rig.world).transcript().to_vec();
    let refused = t
        .iter()
        .filter(|e| {
            matches!(
                e.outcome,
                Outcome::Refused {
                    code: ER_CODE_COMMAND,
                    ..
                }
            )
        })
        .count();
    assert_eq!(refused, 3);
}

#[test]
fn transcript_records_every_command_with_its_frame() {
    let mut rig = Rig::start(ControllerConfig::default());
    let script: [&[u8]; 6] = [
        b"SP 30\r",
        b"DJ 1,2.5\r\n",
        b"ER\r",
        b"HE 3\r",
        b"WH\r",
        b"GC\rER\r",
    ];
    let mut want = Vec::new();
    for (k, cmd) in script.iter().enumerate() {
        rig.send(cmd);
        let frame = lock_world(&rig.world).frame();
        for line in cmd
            .split(|&b| b == b'\r' || b == b'\n')
            .filter(|l| !l.is_empty())
        {
            want.push((String::from_utf8_lossy(line).into_owned(), frame));
        }
        // Two frames between commands: every move above finishes within them, except GC.
        assert_eq!(rig.frame(), 2 * k as u32 + 1);
        rig.frame();
    }
    for _ in 0..12 {
        rig.frame();
    }
    let t = lock_world(&rig.world).transcript().to_vec();
    let got: Vec<(String, u32)> = t.iter().map(|e| (e.line.clone(), e.frame)).collect();
    assert_eq!(got, want);
    assert!(t.iter().all(|e| e.outcome != Outcome::Queued), "{t:?}");
    assert!(lock_world(&rig.world).gripper_closed());
    let replies = rig.replies_now();
    // ER (idle, after DJ finished), WH, ER (after GC finished).
    assert_eq!(replies.len(), 3, "{replies:?}");
    assert_eq!(
        lock_world(&rig.world).controller().stored_position(3),
        Some([2.5, 30.0, 90.0, 0.0, 0.0])
    );
}

#[test]
fn fault_hooks_reach_the_client() {
    let faults = ControllerFaults {
        garbage_reply_at_command: Some(1),
        ignore_er_after_command: Some(3),
        ..Default::default()
    };
    let mut rig = Rig::start(ControllerConfig {
        faults,
        ..Default::default()
    });
    rig.send(b"ER\r");
    assert_eq!(rig.er(), 0);
    rig.send(b"ER\r");
    assert!(parse_er(&rig.reply()).is_err(), "garbage expected");
    rig.send(b"ER\r");
    assert_eq!(rig.er(), 0);
    rig.send(b"ER\r");
    for _ in 0..3 {
        rig.frame();
    }
    assert!(rig.replies_now().is_empty());
    assert_eq!(
        lock_world(&rig.world).transcript()[3].outcome,
        Outcome::NotAnswered
    );
}

#[test]
fn serial_link_talks_to_the_rig_and_sees_the_unplug() {
    let world = World::new(ControllerConfig::default())
        .expect("config")
        .into_shared();
    let mut server =
        SerialServer::start(world.clone(), SerialServerOptions::default()).expect("server");
    let settings = SerialSettings::with_path(server.slave_path().to_string_lossy().into_owned());
    let mut link = SerialLink::open(&settings).expect("SerialLink opens the PTY as 8E2");
    let tx = link.tx_counter();
    link.write_all(b"ER\r").expect("write");
    assert_eq!(tx.total(), 3);
    let (w, reached) = wait_for_rx(&world, tx.total(), BOUND);
    assert!(reached);
    drop(w);
    let mut buf = [0u8; 8];
    // The reply was written before wait_for_rx returned: a non-blocking read sees it.
    assert_eq!(
        link.read_available(&mut buf).map_err(|e| e.to_string()),
        Ok(2)
    );
    assert_eq!(&buf[..2], b"0\r");
    assert_eq!(
        link.read_available(&mut buf).map_err(|e| e.to_string()),
        Ok(0)
    );
    server.unplug().expect("unplug");
    assert!(!server.is_running());
    match link.read_timeout(&mut buf, 2_000_000) {
        Err(SerialError::Disconnected { path }) => assert_eq!(&*path, settings.path),
        other => panic!("expected a disconnect, got {other:?}"),
    }
}

#[test]
fn client_may_reconnect_and_shutdown_is_clean() {
    let world = World::new(ControllerConfig::default())
        .expect("config")
        .into_shared();
    let server =
        SerialServer::start(world.clone(), SerialServerOptions::default()).expect("server");
    let settings = SerialSettings::with_path(server.slave_path().to_string_lossy().into_owned());
    for round in 1..=2u64 {
        let mut link = SerialLink::open(&settings).expect("open (again)");
        link.write_all(b"WH\r").expect("write");
        let mut buf = [0u8; 64];
        let mut lines = LineAssembler::<64>::new();
        let mut got = None;
        while got.is_none() {
            let n = link.read_timeout(&mut buf, 5_000_000).expect("read");
            assert!(n > 0, "no WH reply within the bound");
            lines.feed(&buf[..n], |r| got = r.ok().map(<[u8]>::to_vec));
        }
        assert!(parse_wh(&got.unwrap_or_default()).is_ok());
        assert_eq!(lock_world(&world).rx_total(), 3 * round);
    }
    server.shutdown().expect("clean shutdown");
    assert!(!lock_world(&world).has_pty());
}
