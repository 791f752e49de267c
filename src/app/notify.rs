//! systemd notification: `READY=1` after start-up and `WATCHDOG=1` from the loop.
//!
//! Owns: the connection to `$NOTIFY_SOCKET` and the watchdog interval from `$WATCHDOG_USEC`.
//! The socket is connected once at start-up so that a watchdog ping on the per-frame path is
//! one `send` of a static message: no allocation (sd-notify's `notify` builds a String and
//! reconnects on every call, so it is used only off the loop, for READY=1).
//! Never: fails the program because systemd is absent; no socket means no notifications.
use std::os::unix::net::UnixDatagram;

pub struct SystemdNotifier {
    socket: Option<UnixDatagram>,
    /// Half the watchdog interval, in µs of frame time; None when no watchdog is asked for.
    ping_every_us: Option<u64>,
    last_ping_us: Option<u64>,
}

impl SystemdNotifier {
    /// Reads `$NOTIFY_SOCKET` and `$WATCHDOG_USEC` (honouring `$WATCHDOG_PID`).
    pub fn from_env() -> std::io::Result<Self> {
        let socket = match std::env::var_os("NOTIFY_SOCKET") {
            Some(path) => {
                let s = UnixDatagram::unbound()?;
                s.connect(&path)?;
                Some(s)
            }
            None => None,
        };
        let mut usec = 0u64;
        let ping_every_us = if sd_notify::watchdog_enabled(false, &mut usec) && usec > 0 {
            Some(usec / 2)
        } else {
            None
        };
        Ok(SystemdNotifier {
            socket,
            ping_every_us,
            last_ping_us: None,
        })
    }

    pub fn ready(&self) {
        self.send(b"READY=1\n");
    }

    pub fn stopping(&self) {
        self.send(b"STOPPING=1\n");
    }

    /// Called once per loop turn with a monotonic time in µs; pings at half the interval.
    pub fn tick(&mut self, now_us: u64) {
        let Some(period) = self.ping_every_us else {
            return;
        };
        let due = match self.last_ping_us {
            None => true,
            Some(last) => now_us.saturating_sub(last) >= period,
        };
        if due {
            self.send(b"WATCHDOG=1\n");
            self.last_ping_us = Some(now_us);
        }
    }

    fn send(&self, msg: &'static [u8]) {
        if let Some(s) = &self.socket {
            // A lost notification is systemd's business (it restarts us on a missed
            // watchdog); it must never stop the loop.
            let _ = s.send(msg);
        }
    }
}
