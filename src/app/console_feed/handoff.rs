//! The frames' way from the loop to the console publisher: a few preallocated buffers that
//! go round through two wait-free SPSC queues (`free` → loop → `filled` → publisher → `free`).
//!
//! Owns: [`Handoff`] (the buffers, sized once at start-up from the camera's frame size, and
//! the `connected` flag the publisher sets), its loop end [`LoopSide::offer`] and its
//! publisher end [`PublisherSide`].
//! Never: blocks, allocates or formats on the loop; looks at the frame when nobody is
//! connected (one atomic load per frame); copies a frame that is not due (frame time since
//! the last copied one below the period) or when no buffer is free (counted, not waited for).
//!
//! Self-contained (std, heapless and `servo_hal::link::Frame` only): the frame bench
//! (`src/benches/frame.rs`) includes this file to measure the loop end as the binary runs it.
use std::sync::atomic::{AtomicBool, Ordering};

use heapless::spsc::{Consumer, Producer, Queue};
use servo_hal::link::Frame;

/// Frame buffers between the loop and the publisher.
pub const BUFFERS: usize = 3;
/// A heapless queue of N holds N − 1.
const SLOTS: usize = BUFFERS + 1;

/// One preallocated frame buffer with the frame it holds.
pub struct FrameSlot {
    pub seq: u32,
    pub t_us: u64,
    pub width: u16,
    pub height: u16,
    len: usize,
    buf: Box<[u8]>,
}

impl FrameSlot {
    /// The frame's bytes (empty: the frame did not fit and was not copied).
    pub fn data(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

/// The buffers and the queues, made before the loop.
pub struct Handoff {
    filled: Queue<FrameSlot, SLOTS>,
    free: Queue<FrameSlot, SLOTS>,
    connected: AtomicBool,
}

impl Handoff {
    /// [`BUFFERS`] buffers of `frame_len` bytes (camera width × height × 2).
    pub fn new(frame_len: usize) -> Handoff {
        let mut h = Handoff {
            filled: Queue::new(),
            free: Queue::new(),
            connected: AtomicBool::new(false),
        };
        for _ in 0..BUFFERS {
            let slot = FrameSlot {
                seq: 0,
                t_us: 0,
                width: 0,
                height: 0,
                len: 0,
                buf: vec![0u8; frame_len].into_boxed_slice(),
            };
            // The queue has a slot more than the buffers.
            let _ = h.free.enqueue(slot);
        }
        h
    }

    /// The loop's end (a frame at most every `period_us` of frame time) and the publisher's.
    pub fn split(&mut self, period_us: u64) -> (LoopSide<'_>, PublisherSide<'_>) {
        let (filled_tx, filled_rx) = self.filled.split();
        let (free_tx, free_rx) = self.free.split();
        let connected = &self.connected;
        (
            LoopSide {
                connected,
                filled: filled_tx,
                free: free_rx,
                period_us,
                last_t_us: None,
                copied: 0,
                busy: 0,
            },
            PublisherSide {
                connected,
                filled: filled_rx,
                free: free_tx,
            },
        )
    }
}

/// The loop's end (see the module doc).
pub struct LoopSide<'q> {
    connected: &'q AtomicBool,
    filled: Producer<'q, FrameSlot, SLOTS>,
    free: Consumer<'q, FrameSlot, SLOTS>,
    period_us: u64,
    last_t_us: Option<u64>,
    /// Frames copied for the publisher.
    pub copied: u64,
    /// Frames that were due while every buffer was still with the publisher.
    pub busy: u64,
}

impl LoopSide<'_> {
    /// After the step's serial write: when a client is connected and a frame is due, copies
    /// the frame `frame` lends (called only then) into a free buffer and hands it over.
    /// Returns whether it did (then wake the publisher).
    #[inline]
    pub fn offer<'f>(&mut self, frame: impl FnOnce() -> Option<Frame<'f>>) -> bool {
        if !self.connected.load(Ordering::Relaxed) {
            return false;
        }
        self.offer_connected(frame)
    }

    #[inline(never)]
    fn offer_connected<'f>(&mut self, frame: impl FnOnce() -> Option<Frame<'f>>) -> bool {
        let Some(frame) = frame() else {
            return false;
        };
        if let Some(last) = self.last_t_us {
            // A frame time that went backwards is not waited for (the run faults on it).
            if frame.t_us >= last && frame.t_us - last < self.period_us {
                return false;
            }
        }
        let Some(mut slot) = self.free.dequeue() else {
            self.busy += 1;
            return false;
        };
        let n = frame.data.len();
        slot.len = 0;
        if n <= slot.buf.len() {
            slot.buf[..n].copy_from_slice(frame.data);
            slot.len = n;
        }
        slot.seq = frame.seq;
        slot.t_us = frame.t_us;
        slot.width = frame.width;
        slot.height = frame.height;
        self.last_t_us = Some(frame.t_us);
        self.copied += 1;
        // Every buffer came from the free queue, so the filled one has room.
        self.filled.enqueue(slot).is_ok()
    }
}

/// The publisher's end.
pub struct PublisherSide<'q> {
    connected: &'q AtomicBool,
    filled: Consumer<'q, FrameSlot, SLOTS>,
    free: Producer<'q, FrameSlot, SLOTS>,
}

impl PublisherSide<'_> {
    /// Whether the loop copies frames at all (some client is connected).
    pub fn set_connected(&self, on: bool) {
        self.connected.store(on, Ordering::Relaxed);
    }

    /// The next frame the loop handed over.
    pub fn take(&mut self) -> Option<FrameSlot> {
        self.filled.dequeue()
    }

    /// A buffer back to the loop.
    pub fn give_back(&mut self, slot: FrameSlot) {
        // The free queue has room for every buffer.
        let _ = self.free.enqueue(slot);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo_hal::link::PixelFormat;

    fn frame(seq: u32, t_us: u64, data: &[u8]) -> Frame<'_> {
        Frame {
            seq,
            t_us,
            width: 2,
            height: 1,
            format: PixelFormat::Yuyv,
            data,
        }
    }

    #[test]
    fn frames_are_copied_only_for_a_client_when_due_and_while_a_buffer_is_free() {
        let mut h = Handoff::new(4);
        let (mut l, mut p) = h.split(200_000);
        let data = [1u8, 2, 3, 4];
        let mut asked = 0;
        // Nobody connected: the frame is not even asked for.
        assert!(!l.offer(|| {
            asked += 1;
            Some(frame(1, 0, &data))
        }));
        assert_eq!(asked, 0);
        p.set_connected(true);
        assert!(l.offer(|| Some(frame(2, 33_333, &data))));
        // Not due: 100 ms of frame time later.
        assert!(!l.offer(|| Some(frame(5, 133_333, &data))));
        assert!(l.offer(|| Some(frame(8, 233_333, &data))));
        assert!(l.offer(|| Some(frame(14, 433_333, &data))));
        // Three buffers with the publisher: the next due frame finds none.
        assert!(!l.offer(|| Some(frame(20, 633_333, &data))));
        assert_eq!((l.copied, l.busy), (3, 1));
        let s = p.take().unwrap();
        assert_eq!((s.seq, s.t_us, s.width, s.height), (2, 33_333, 2, 1));
        assert_eq!(s.data(), &data);
        p.give_back(s);
        assert!(l.offer(|| Some(frame(21, 666_666, &data))));
        // A frame larger than the buffers is handed over empty.
        let s = p.take().unwrap();
        p.give_back(s);
        let big = [0u8; 8];
        assert!(l.offer(|| Some(frame(30, 1_000_000, &big))));
        let seqs: Vec<(u32, usize)> = std::iter::from_fn(|| p.take())
            .map(|s| (s.seq, s.data().len()))
            .collect();
        assert_eq!(seqs, [(14, 4), (21, 4), (30, 0)]);
    }
}
