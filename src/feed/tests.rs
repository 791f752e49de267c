use std::io::Cursor;
use std::prelude::rust_2021::*;
use std::vec;

use super::*;

fn snapshot(frame: Option<(u16, u16)>) -> Snapshot {
    Snapshot {
        frame: frame.map(|(width, height)| FrameInfo {
            seq: 7,
            t_us: 233_333,
            width,
            height,
            format: FORMAT_YUYV.into(),
        }),
        state: "approach".into(),
        iteration: 3,
        error_px: Some([12.5, -4.0]),
        markers: [
            Some(MarkerPoint {
                cx: 300.25,
                cy: 200.5,
                area: 310,
            }),
            None,
            Some(MarkerPoint {
                cx: 100.0,
                cy: 400.0,
                area: 900,
            }),
        ],
        theta_deg: [0.0, 30.0, 90.0, 0.0, 0.0],
        last_command: Some("MJ +0.00,+1.25,+2.50,+0.00,+0.00".into()),
        history: vec![
            IterationError {
                iteration: 1,
                error_px: 300.0,
            },
            IterationError {
                iteration: 2,
                error_px: 40.0,
            },
        ],
        fault: None,
        result: None,
    }
}

fn feed(messages: &[(Snapshot, Vec<u8>)]) -> Vec<u8> {
    let mut bytes = HELLO.to_vec();
    for (s, f) in messages {
        encode_message(s, f, &mut bytes).unwrap();
    }
    bytes
}

#[test]
fn messages_read_back_as_written_with_and_without_a_frame() {
    let with = snapshot(Some((4, 2)));
    let frame: Vec<u8> = (0..16).collect();
    let mut last = snapshot(None);
    last.result = Some("result: converged iterations=3 error_px=0.4 frames=50".into());
    let bytes = feed(&[(with.clone(), frame.clone()), (last.clone(), Vec::new())]);
    let mut r = Reader::new(Cursor::new(bytes)).unwrap();
    assert_eq!(r.next_message().unwrap(), Some((with, frame)));
    assert_eq!(r.next_message().unwrap(), Some((last, Vec::new())));
    assert_eq!(r.next_message().unwrap(), None);
}

#[test]
fn a_frame_of_the_wrong_size_is_not_encoded() {
    let mut out = Vec::new();
    let e = encode_message(&snapshot(Some((4, 2))), &[0; 15], &mut out).unwrap_err();
    assert!(e.to_string().contains("frame of 15 bytes"), "{e}");
    assert!(out.is_empty());
}

#[test]
fn another_stream_or_version_is_refused_at_the_hello() {
    let e = Reader::new(Cursor::new(b"SRVFEED\x02".to_vec()))
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("not a servo feed of version 1"),
        "{e}"
    );
    assert!(Reader::new(Cursor::new(b"SRV".to_vec())).is_err());
}

#[test]
fn lengths_are_bounded_before_anything_is_allocated() {
    let mut bytes = HELLO.to_vec();
    bytes.extend_from_slice(&(MAX_HEADER + 1).to_le_bytes());
    let e = Reader::new(Cursor::new(bytes))
        .unwrap()
        .next_message()
        .unwrap_err();
    assert!(e.to_string().contains("header of 262145 bytes"), "{e}");

    // A frame length that disagrees with the header's frame.
    let mut bytes = feed(&[(snapshot(Some((4, 2))), vec![0; 16])]);
    let at = bytes.len() - 16 - 4;
    bytes[at..at + 4].copy_from_slice(&1_000_000u32.to_le_bytes());
    let e = Reader::new(Cursor::new(bytes))
        .unwrap()
        .next_message()
        .unwrap_err();
    assert!(e.to_string().contains("1000000 bytes"), "{e}");
}

#[test]
fn a_feed_cut_inside_a_message_or_a_bad_header_is_an_error_naming_it() {
    let bytes = feed(&[(snapshot(Some((4, 2))), vec![0; 16])]);
    for cut_at in [HELLO.len() + 2, HELLO.len() + 10, bytes.len() - 3] {
        let e = Reader::new(Cursor::new(bytes[..cut_at].to_vec()))
            .unwrap()
            .next_message()
            .unwrap_err();
        assert!(e.to_string().contains("ended inside a message"), "{e}");
    }
    let mut bad = HELLO.to_vec();
    let header = br#"{"state":"acquire"}"#;
    bad.extend_from_slice(&(header.len() as u32).to_le_bytes());
    bad.extend_from_slice(header);
    bad.extend_from_slice(&0u32.to_le_bytes());
    let e = Reader::new(Cursor::new(bad))
        .unwrap()
        .next_message()
        .unwrap_err();
    assert!(e.to_string().contains("bad snapshot header"), "{e}");
}

#[test]
fn a_frame_format_or_size_out_of_bounds_is_refused() {
    let mut s = snapshot(Some((4, 2)));
    s.frame.as_mut().unwrap().format = "MJPG".into();
    assert!(s.validate().unwrap_err().contains("frame.format"));
    let s = snapshot(Some((0, 2)));
    assert!(s.validate().unwrap_err().contains("frame.width is 0"));
    let mut s = snapshot(None);
    s.history = vec![s.history[0]; MAX_HISTORY + 1];
    assert!(s.validate().unwrap_err().contains("history has 4001"));
}
