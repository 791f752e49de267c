//! The hardware-in-the-loop harness: the real `servo` binary against the simulated rig.
//!
//! Owns: the harness's parts, one concept each, and what the test files use of them:
//! - `scenario`: a scenario, the firmware's default control settings, and the `servo` config
//!   that states the scenario to the firmware;
//! - `run`: one run (the rig in-process, the binary against it) and everything both sides saw;
//! - `child`: the `servo` child process, spawned with a bound on its run time;
//! - `sync`: the bounded waits on the rig's world;
//! - `output`: the result and `loop:` lines the binary prints, parsed;
//! - `account`: the firmware's own transcript and telemetry as the shared checker's events
//!   (for runs without a rig transcript: the built-in rig);
//! - `checks`: the checks every scenario gets (DESIGN.md §4 invariants 1–6, 9, 10 and the
//!   agreement of both sides), and the assertions the scenarios make with a run's output;
//! - `evidence`: invariant 10 (no motion after two moves that disagreed with the model)
//!   re-derived from the firmware's telemetry.
//!
//! Never: sleeps to synchronise (the sync points are the world's condvar and the child's exit,
//! read through a channel), or loosens a check for a scenario (faults change what is
//! expected, not what is checked).
#![allow(dead_code)] // Each test binary uses a part of the harness.
#![allow(unused_imports)] // The same: each uses a part of what is re-exported here.

mod account;
mod checks;
mod child;
mod evidence;
mod output;
mod run;
mod scenario;
mod sync;

pub use account::{Account, Event};
pub use checks::{
    check, check_received, check_received_on, decisions_off_motion, expect_converged_as_measured,
    expect_ending, expect_invariant_9_caught, fail, speed_acknowledged_before_motion,
    start_moves_end, Delivery, FaultAt, Stream,
};
pub use child::{spawn_bounded, spawn_watching, Exited, StdoutLines, CHILD_BOUND};
pub use evidence::{check_evidence, EvidenceBreach};
pub use output::{Latency, LoopLine, ResultLine};
pub use run::{is_motion, run, run_watching, run_with, Run};
pub use scenario::{scenario_control, Scenario};
pub use sync::{when_transcript, DRAIN_BOUND};
