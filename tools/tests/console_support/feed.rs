//! A stand-in for a running `servo`: it listens on a feed socket and publishes real
//! `servo::feed` messages (hello, snapshots with a frame, the result line), as the firmware's
//! logger thread does.

use servo::feed::{
    write_message, FrameInfo, IterationError, MarkerPoint, Snapshot, FORMAT_YUYV, HELLO,
};
use std::io::Write;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};

pub struct FakeServo {
    listener: UnixListener,
    path: PathBuf,
    client: Option<UnixStream>,
    frame: Vec<u8>,
    width: u16,
    height: u16,
    history: Vec<IterationError>,
}

/// |e| at iteration i of the fake run: falling from 240 px to under 1.
pub fn error_at(i: u32) -> f32 {
    240.0 / (i as f32).powi(3)
}

impl FakeServo {
    /// Listens on `path`, publishing `frame` (YUYV, width × height) with every message.
    pub fn listen(path: &Path, frame: Vec<u8>, width: u16, height: u16) -> FakeServo {
        assert_eq!(frame.len(), usize::from(width) * usize::from(height) * 2);
        FakeServo {
            listener: UnixListener::bind(path).expect("bind the feed socket"),
            path: path.to_path_buf(),
            client: None,
            frame,
            width,
            height,
            history: Vec::new(),
        }
    }

    /// The console's connection (accepted on first use: the console retries until it is
    /// there, so accept is the sync point), greeted with the hello.
    fn client(&mut self) -> &mut UnixStream {
        if self.client.is_none() {
            let (mut s, _) = self.listener.accept().expect("the console connects");
            s.write_all(&HELLO).expect("hello");
            self.client = Some(s);
        }
        self.client.as_mut().expect("connected")
    }

    fn snapshot(&self, iteration: u32) -> Snapshot {
        let e = error_at(iteration.max(1));
        Snapshot {
            frame: Some(FrameInfo {
                seq: 100 + iteration,
                t_us: u64::from(iteration) * 33_333,
                width: self.width,
                height: self.height,
                format: FORMAT_YUYV.into(),
            }),
            state: if iteration == 0 {
                "acquire"
            } else {
                "approach"
            }
            .into(),
            iteration,
            error_px: Some([e * 0.8, e * 0.6]),
            markers: [
                Some(MarkerPoint {
                    cx: 495.3,
                    cy: 434.3,
                    area: 229,
                }),
                Some(MarkerPoint {
                    cx: 343.4,
                    cy: 167.9,
                    area: 643,
                }),
                Some(MarkerPoint {
                    cx: 174.1,
                    cy: 133.5,
                    area: 405,
                }),
            ],
            theta_deg: [0.0, 30.0 + iteration as f32, 90.0, 0.0, 0.0],
            last_command: (iteration > 0)
                .then(|| format!("MJ +0.00,+{iteration}.00,+0.00,+0.00,+0.00; ER")),
            history: self.history.clone(),
            fault: None,
            result: None,
        }
    }

    /// Publishes the snapshot after iteration `i` (its |e| joins the history).
    pub fn publish_iteration(&mut self, i: u32) {
        self.history.push(IterationError {
            iteration: i,
            error_px: error_at(i),
        });
        let s = self.snapshot(i);
        let frame = std::mem::take(&mut self.frame);
        write_message(self.client(), &s, &frame).expect("publish");
        self.frame = frame;
    }

    /// Publishes the last message (the result line, no frame) and closes the connection.
    pub fn publish_result(&mut self, line: &str) {
        let n = self.history.len() as u32;
        let mut s = self.snapshot(n);
        s.state = "done".into();
        s.result = Some(line.to_string());
        write_message(self.client(), &s, &[]).expect("publish the result");
        self.client = None;
    }
}

impl Drop for FakeServo {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
