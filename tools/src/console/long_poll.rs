//! Long polls held apart from the HTTP workers, a bounded number of them.
//!
//! Owns: [`LongPolls`], its own threads (as many as may be held at once) that each hold one
//! waiting request until its answer is ready, and the count of those held. A request that
//! would wait is handed over here and the HTTP worker goes back to the next request at once,
//! so no number of long polls can keep a plain request waiting; one more than there are
//! threads is given back to be answered at once (the caller says "busy").
//! Never: queues a job no thread is free for, or waits itself.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};

/// The most long polls held at once (four pages' run views each, and scripts).
pub const MAX_HELD: usize = 16;

/// Stack of a long-poll thread: it builds one JSON answer (the frame is a string on the heap).
const STACK: usize = 256 * 1024;

/// Gives the slot back when the job's answer is done (also if it unwinds).
struct Slot(Arc<AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A bounded set of threads answering jobs that wait.
pub struct LongPolls<T> {
    held: Arc<AtomicUsize>,
    threads: usize,
    jobs: Sender<T>,
}

impl<T: Send + 'static> LongPolls<T> {
    /// Starts `threads` threads that each run `answer` on one job at a time (fewer if the OS
    /// refuses some: the bound is the threads that run).
    pub fn start(threads: usize, answer: impl Fn(T) + Send + Sync + 'static) -> LongPolls<T> {
        let (jobs, queue) = mpsc::channel::<T>();
        let queue = Arc::new(Mutex::new(queue));
        let answer = Arc::new(answer);
        let held = Arc::new(AtomicUsize::new(0));
        let started = (0..threads)
            .filter(|i| {
                let (queue, answer, held) = (queue.clone(), answer.clone(), held.clone());
                std::thread::Builder::new()
                    .name(format!("console-poll-{i}"))
                    .stack_size(STACK)
                    .spawn(move || loop {
                        let next = queue.lock().unwrap_or_else(|p| p.into_inner()).recv();
                        let Ok(job) = next else { return };
                        let _slot = Slot(held.clone());
                        answer(job);
                    })
                    .is_ok()
            })
            .count();
        LongPolls {
            held,
            threads: started,
            jobs,
        }
    }

    /// Hands `job` to a free thread; gives it back when every thread holds one.
    pub fn hold(&self, job: T) -> Result<(), T> {
        let max = self.threads;
        if self
            .held
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < max).then_some(n + 1)
            })
            .is_err()
        {
            return Err(job);
        }
        self.jobs.send(job).map_err(|e| {
            self.held.fetch_sub(1, Ordering::SeqCst);
            e.0
        })
    }
}

impl<T> LongPolls<T> {
    /// Long polls held now.
    pub fn held(&self) -> usize {
        self.held.load(Ordering::SeqCst)
    }

    /// The most held at once.
    pub fn max(&self) -> usize {
        self.threads
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::sync_channel;

    #[test]
    fn no_more_than_the_threads_are_held_and_a_slot_is_given_back() {
        // Each job waits for its own release; `started` says it is being held.
        let (started_tx, started) = sync_channel::<u32>(8);
        let started_tx = Mutex::new(started_tx);
        let polls = LongPolls::start(3, move |(n, release): (u32, mpsc::Receiver<()>)| {
            started_tx.lock().unwrap().send(n).unwrap();
            let _ = release.recv();
        });
        assert_eq!(polls.max(), 3);
        let mut releases = Vec::new();
        for n in 0..3 {
            let (tx, rx) = mpsc::channel();
            assert!(polls.hold((n, rx)).is_ok());
            releases.push(tx);
        }
        let mut seen: Vec<u32> = (0..3).map(|_| started.recv().unwrap()).collect();
        seen.sort_unstable();
        assert_eq!(seen, [0, 1, 2]);
        assert_eq!(polls.held(), 3);
        let (_tx, rx) = mpsc::channel();
        let (back, _) = polls.hold((9, rx)).unwrap_err();
        assert_eq!(back, 9);
        // One answered: its slot is free again (held drops when its answer is done).
        releases.remove(0).send(()).unwrap();
        let (tx, rx) = mpsc::channel();
        let mut job = (10, rx);
        loop {
            match polls.hold(job) {
                Ok(()) => break,
                Err(j) => {
                    job = j;
                    std::thread::yield_now();
                }
            }
        }
        assert_eq!(started.recv().unwrap(), 10);
        releases.push(tx);
        assert_eq!(polls.held(), 3);
    }
}
