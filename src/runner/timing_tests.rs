//! The runner's handshake against scripted seams (issue 24): one reply per `ER` however the
//! bytes are split, and a reply waiting before a request.

extern crate std;

use std::string::ToString;
use std::vec::Vec;

use servo_hal::mock::{CameraStep, LinkStep, ScriptedCamera, ScriptedLink};

use super::tests::*;
use super::*;

/// Exactly one reply per `ER`: a second `0\r` (a stray, or a duplicate) is
/// `unexpected_reply` whether it comes in the same read as the expected one, in the next
/// read, or split across both — the same verdict for every way the bytes arrive.
#[test]
fn a_second_reply_to_one_er_is_unexpected_however_the_bytes_are_split() {
    let splits: [&[&str]; 5] = [
        &["0\r0\r"],
        &["0\r", "0\r"],
        &["0\r0", "\r"],
        &["0", "\r0\r"],
        &["0\r", "", "0\r"],
    ];
    for reads in splits {
        let mut p = perception();
        let mut link = std::vec![nothing(), LinkStep::write("SP 4\rER\r")];
        link.extend(reads.iter().map(|r| LinkStep::read(*r)));
        let frames_needed = 1 + reads.len() as u32;
        let mut r = runner(
            frames(frames_needed, &scene(0.0)),
            link,
            &mut p,
            Nudge,
            None,
        );
        while let Step::Frame(_) = r.step() {}
        assert_eq!(
            r.ending(),
            Some(Ending::Fault(FaultReason::UnexpectedReply)),
            "{reads:?}"
        );
        let text = r.failure().map(|f| f.to_string()).unwrap_or_default();
        assert!(
            text.starts_with("serial: unexpected reply"),
            "{reads:?}: {text}"
        );
        assert_eq!(r.controller().state(), State::Fault);
        used_up(r);
    }
}

/// A reply waiting on the link before a request goes out was asked by nobody: the request
/// refuses it instead of taking it for its own answer, and writes nothing.
#[test]
fn a_request_does_not_take_a_reply_that_was_waiting_before_it() {
    let link = std::vec![LinkStep::read("0\r")];
    let mut s = Seams::new(ScriptedCamera::new(frames(1, &[])), ScriptedLink::new(link));
    assert_eq!(
        s.request(b"MJ 0,2,0,0,0\r", 1_000_000, 0, 0, 1000),
        Err(FaultReason::UnexpectedReply)
    );
    assert_eq!(
        s.failure().map(|f| f.to_string()).unwrap_or_default(),
        "serial: unexpected reply: 0 with no ER outstanding (one reply per ER: a stray or duplicated reply)"
    );
    let (camera, link) = s.into_parts();
    assert_eq!(camera.remaining(), 1, "no frame pulled");
    link.done();
}

/// Every `ER` written asks for one reply, and each reply answers one.
#[test]
fn the_seams_count_each_er_written_and_each_reply() {
    let link = std::vec![
        LinkStep::write("SP 4\rER\r"),
        LinkStep::read("0\r"),
        LinkStep::write("MJ 0,1,0,0,0\rER\r"),
    ];
    let mut s = Seams::new(ScriptedCamera::new(Vec::new()), ScriptedLink::new(link));
    assert_eq!(s.write(b"SP 4\rER\r"), Ok(()));
    assert_eq!(s.replies_due(), 1);
    assert_eq!(
        s.poll_reply(),
        Ok(Some(servo_hal::reply::ErReply { code: 0 }))
    );
    assert_eq!(s.replies_due(), 0);
    assert_eq!(s.write(b"MJ 0,1,0,0,0\rER\r"), Ok(()));
    assert_eq!(s.replies_due(), 1);
}
