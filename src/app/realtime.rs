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
