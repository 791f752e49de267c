use super::chunk::{chunks, file_header, write_chunk, ChunkKind};
use super::step::*;
use crate::perception::{Blob, Features, FrameError};
use std::string::ToString;
use std::vec::Vec;

fn sample() -> StepRecord {
    let mut s = StepRecord::new(7);
    s.stop_requested = true;
    s.bad_pulls = 3;
    s.pull = Pull::Frame {
        seq: 41,
        t_us: 1_366_666,
        width: 640,
        height: 480,
    };
    let mut f = Features {
        seq: 41,
        t_us: 1_366_666,
        ..Features::default()
    };
    f.markers[1] = Some(Blob {
        area: 812,
        cx: 401.25,
        cy: -0.0,
        x_min: 1,
        y_min: 2,
        x_max: 3,
        y_max: 4,
    });
    f.overflow.runs = 9;
    s.perception = PerceptionOutcome::Features(f);
    s.read = ReadOutcome::Bytes;
    s.rx.extend_from_slice(b"0\r\n").unwrap();
    s.release = ReleaseMark::SendAfterPause;
    s.write = WriteOutcome::Ok;
    s.tx.extend_from_slice(b"MJ +0.0,+1.2,-0.4,+0.0,+0.0\rER\r")
        .unwrap();
    s.frame = FrameMark::Missed;
    s
}

#[test]
fn a_step_record_reads_back_as_written_and_rejects_every_cut_and_extra_byte() {
    let mut out = Vec::new();
    for s in [sample(), StepRecord::new(0), {
        let mut r = StepRecord::new(u64::MAX);
        r.perception = PerceptionOutcome::Refused(FrameError::Length {
            expected: 614_400,
            got: 3,
        });
        r.pull = Pull::Timeout;
        r.read = ReadOutcome::Error;
        r.write = WriteOutcome::Error;
        r
    }] {
        s.encode(&mut out);
        assert_eq!(StepRecord::decode(&out), Ok(s));
        for cut in 0..out.len() {
            assert!(StepRecord::decode(&out[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = out.clone();
        longer.push(0);
        assert!(StepRecord::decode(&longer)
            .unwrap_err()
            .contains("after the record"));
    }
}

#[test]
fn a_flipped_byte_anywhere_in_a_chunk_is_named() {
    let mut file = file_header().to_vec();
    let mut payload = Vec::new();
    sample().encode(&mut payload);
    write_chunk(&mut file, ChunkKind::Step, 0, &payload).unwrap();
    let path = std::path::Path::new("x/run.srec");
    assert_eq!(chunks(path, &file).unwrap().len(), 1);
    for at in 12..file.len() {
        let mut bad = file.clone();
        bad[at] ^= 0x10;
        let e = chunks(path, &bad)
            .err()
            .unwrap_or_else(|| panic!("flip at {at} accepted"));
        let text = e.to_string();
        assert!(text.starts_with("recording x/run.srec: chunk 0"), "{text}");
        assert!(
            text.contains("checksum") || text.contains("truncated") || text.contains("exceed"),
            "{at}: {text}"
        );
    }
    let e = chunks(path, &file[..file.len() - 1]).err().unwrap();
    assert!(
        e.to_string()
            .contains("chunk 0 (STEP) at byte 12: truncated"),
        "{e}"
    );
    let mut v3 = file.clone();
    v3[8] = 3;
    assert!(chunks(path, &v3)
        .err()
        .unwrap()
        .to_string()
        .contains("format version 3: this build reads versions 1 and 2"));
    let e = chunks(path, b"PNG\x89 not a recording").err().unwrap();
    assert!(e.to_string().contains("not a servo recording"), "{e}");
}

#[test]
fn the_model_hash_tells_models_apart() {
    let a = super::model_sha256(&servo_models::DEFAULT);
    let mut other = servo_models::DEFAULT;
    other.plane.b_out[0] += 1e-6;
    assert_eq!(a.len(), 64);
    assert_ne!(a, super::model_sha256(&other));
    assert_eq!(a, super::model_sha256(&servo_models::DEFAULT));
}
