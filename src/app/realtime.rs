//! Real-time options: lock memory, SCHED_FIFO priority, CPU affinity.
//!
//! Owns: applying the `[realtime]` settings to the calling thread/process. Each one that the
//! system does not permit (no CAP_SYS_NICE, RLIMIT_MEMLOCK too small, no such CPU) yields a
//! warning line, never a failure: a lab PC without the systemd limits still runs.
use nix::sys::mman::{mlockall, MlockAllFlags};
pub use servo::config::RealtimeSettings;

/// Applies the settings to the calling thread; returns one warning per option refused.
pub fn apply(s: &RealtimeSettings) -> Vec<String> {
    let mut warnings = Vec::new();
    if s.lock_memory {
        if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            warnings.push(format!(
                "realtime.lock_memory: mlockall refused ({e}); raise LimitMEMLOCK"
            ));
        }
    }
    if s.fifo_priority > 0 {
        let param = nix::libc::sched_param {
            sched_priority: i32::from(s.fifo_priority),
        };
        // SAFETY: plain syscall wrapper on the calling thread (pid 0) with a valid param.
        let rc = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_FIFO, &param) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            warnings.push(format!(
                "realtime.fifo_priority: SCHED_FIFO {} refused ({e}); raise LimitRTPRIO",
                s.fifo_priority
            ));
        }
    }
    if let Some(cpu) = s.cpu {
        let mut set = nix::sched::CpuSet::new();
        let r = set
            .set(cpu)
            .and_then(|_| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set));
        if let Err(e) = r {
            warnings.push(format!("realtime.cpu: affinity to CPU {cpu} refused ({e})"));
        }
    }
    warnings
}

/// Niceness of the logger and recorder threads: below the loop's share of the CPU.
pub const BACKGROUND_NICE: i32 = 10;

/// Called first on a thread the loop spawned (the logger, the recorder's writer): undoes what
/// it inherited from [`apply`] (Linux threads inherit the scheduling policy and the CPU
/// affinity), so that formatting and compressing never run at the loop's real-time priority
/// or on its CPU. Normal scheduling at nice [`BACKGROUND_NICE`]; with `realtime.cpu`, every
/// other CPU (all of them if there is no other). Returns one warning per step refused.
pub fn background(s: &RealtimeSettings) -> Vec<String> {
    let mut warnings = Vec::new();
    if s.fifo_priority > 0 {
        let param = nix::libc::sched_param { sched_priority: 0 };
        // SAFETY: plain syscall wrapper on the calling thread (pid 0) with a valid param.
        let rc = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_OTHER, &param) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            warnings.push(format!("background thread: SCHED_OTHER refused ({e})"));
        }
    }
    // SAFETY: gettid has no preconditions; setpriority with PRIO_PROCESS and a thread id sets
    // that thread's niceness only (Linux), with plain integer arguments.
    let rc = unsafe {
        let tid = nix::libc::gettid();
        nix::libc::setpriority(
            nix::libc::PRIO_PROCESS,
            tid as nix::libc::id_t,
            BACKGROUND_NICE,
        )
    };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        warnings.push(format!(
            "background thread: nice {BACKGROUND_NICE} refused ({e})"
        ));
    }
    if let Some(cpu) = s.cpu {
        let mut set = nix::sched::CpuSet::new();
        let online = std::thread::available_parallelism().map_or(1, usize::from);
        let mut any = false;
        for other in (0..online.min(nix::sched::CpuSet::count())).filter(|&c| c != cpu) {
            any |= set.set(other).is_ok();
        }
        if !any {
            let _ = set.set(cpu);
        }
        if let Err(e) = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set) {
            warnings.push(format!("background thread: affinity refused ({e})"));
        }
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_background_thread_runs_niced_off_the_loops_cpu() {
        let s = RealtimeSettings {
            cpu: Some(0),
            ..RealtimeSettings::default()
        };
        let (nice, affinity) = std::thread::spawn(move || {
            let warnings = background(&s);
            assert!(warnings.is_empty(), "{warnings:?}");
            // SAFETY: as in `background`.
            let nice = unsafe {
                nix::libc::getpriority(
                    nix::libc::PRIO_PROCESS,
                    nix::libc::gettid() as nix::libc::id_t,
                )
            };
            let set = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).unwrap();
            (nice, set)
        })
        .join()
        .unwrap();
        assert_eq!(nice, BACKGROUND_NICE);
        let online = std::thread::available_parallelism().map_or(1, usize::from);
        if online > 1 {
            assert!(!affinity.is_set(0).unwrap(), "off the loop's CPU 0");
            assert!(affinity.is_set(1).unwrap());
        } else {
            assert!(affinity.is_set(0).unwrap());
        }
    }
}
