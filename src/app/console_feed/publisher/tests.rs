//! The publisher against real sockets, in-process: what a console reads.
use std::os::unix::net::{UnixListener, UnixStream};

use super::*;
use crate::app::console_feed::handoff::Handoff;
use servo::control::State;
use servo::feed::Reader;
use servo_hal::link::{Frame, PixelFormat};

fn record(seq: u32, iteration: u32, batch: &[u8]) -> Record {
    let mut t = Telemetry::new(seq, u64::from(seq) * 33_333, State::Approach, [0.0; 5]);
    t.iteration = iteration;
    t.error_px = Some([3.0, 4.0 * seq as f32]);
    // A move (an iteration line), not the start batch's SP.
    if batch.starts_with(b"MJ ") {
        t.sent_deg = Some([0.0, 1.0, 0.0, 0.0, 0.0]);
    }
    Record::new(t, batch)
}

#[test]
fn history_and_last_command_are_as_of_the_snapshots_frame() {
    let mut run = RunState::default();
    run.record(&record(1, 0, b"SP 4\rER\r"));
    run.record(&record(2, 1, b"MJ 0,1,0,0,0\rER\r"));
    run.record(&record(3, 1, b""));
    run.record(&record(4, 2, b"MJ 0,2,0,0,0\rER\r"));
    let at3 = run.snapshot(run.telemetry(3).unwrap(), None);
    assert_eq!(at3.iteration, 1);
    assert_eq!(at3.last_command.as_deref(), Some("MJ 0,1,0,0,0; ER"));
    assert_eq!(at3.history.len(), 1);
    assert_eq!(at3.history[0].iteration, 1);
    assert_eq!(at3.history[0].error_px, (9.0f32 + 64.0).sqrt());
    let at4 = run.snapshot(run.latest().unwrap(), Some("result: x"));
    assert_eq!(at4.history.len(), 2);
    assert_eq!(at4.last_command.as_deref(), Some("MJ 0,2,0,0,0; ER"));
    assert_eq!(at4.result.as_deref(), Some("result: x"));
    assert_eq!(at4.state, "approach");
}

#[test]
fn a_reading_console_gets_whole_messages_and_the_result_while_a_stuck_one_is_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.sock");
    let listener = UnixListener::bind(&path).unwrap();
    listener.set_nonblocking(true).unwrap();
    // 640 × 480: a message does not fit in a socket's buffer.
    let (w, h) = (640u16, 480u16);
    let mut handoff = Handoff::new(usize::from(w) * usize::from(h) * 2);
    let (mut lp, side) = handoff.split(0);
    let result = OnceLock::new();
    let mut p = Publisher::new(listener, side, &result);
    let stuck = UnixStream::connect(&path).unwrap();
    let reader = {
        let path = path.clone();
        std::thread::spawn(move || {
            let mut r = Reader::new(UnixStream::connect(&path).unwrap()).unwrap();
            let mut got = Vec::new();
            while let Some((s, frame)) = r.next_message().unwrap() {
                got.push((s, frame.len()));
            }
            got
        })
    };
    // Both are accepted at the first pass (the reader may still be connecting: pass until).
    while p.clients.len() < 2 {
        p.after_records();
    }
    let data = vec![7u8; usize::from(w) * usize::from(h) * 2];
    for seq in 1..=20u32 {
        let batch: &[u8] = if seq % 2 == 0 {
            b"MJ 1,0,0,0,0\rER\r"
        } else {
            b""
        };
        p.record(&record(seq, seq / 2, batch));
        assert!(lp.offer(|| {
            Some(Frame {
                seq,
                t_us: u64::from(seq) * 33_333,
                width: w,
                height: h,
                format: PixelFormat::Yuyv,
                data: &data,
            })
        }));
        // A console that keeps up: the reader (accepted second) takes each message whole
        // before the next frame; the stuck one never does.
        p.after_records();
        while !p.clients[1].idle() {
            p.after_records();
        }
    }
    assert_eq!(
        p.clients.len(),
        2,
        "the stuck client is kept, not waited for"
    );
    assert!(!p.clients[0].idle());
    result
        .set(RunResult {
            ending: Ending::Converged,
            iterations: 10,
            frames: 20,
            error_px: Some([0.6, 0.8]),
            convergences: None,
        })
        .unwrap();
    p.finish();
    let got = reader.join().unwrap();
    assert!(got.len() >= 5, "{} messages", got.len());
    let (last, last_frame) = got.last().unwrap();
    assert_eq!(
        last.result.as_deref(),
        Some("result: converged iterations=10 error_px=1.0 frames=20")
    );
    assert_eq!(*last_frame, 0);
    let frames: Vec<u32> = got
        .iter()
        .filter_map(|(s, n)| s.frame.as_ref().filter(|_| *n > 0).map(|f| f.seq))
        .collect();
    assert!(frames.windows(2).all(|w| w[0] < w[1]), "{frames:?}");
    assert_eq!(frames.len(), 20, "{frames:?}");
    assert!(p.clients.is_empty(), "every connection closed");
    // The stuck client got the hello and at most the first message (cut when it was
    // dropped at the end), never a second one.
    let mut r = Reader::new(stuck).unwrap();
    if let Ok(Some((s, _))) = r.next_message() {
        assert_eq!(s.frame.map(|f| f.seq), Some(1));
        assert!(!matches!(r.next_message(), Ok(Some(_))));
    }
}
