//! The real serial link to the Movemaster controller (feature `std`): [`SerialLink`] implements
//! [`ByteLink`] over a `serialport::TTYPort`, and counts every byte written in a [`TxCounter`].
//!
//! Owns: opening and configuring the port from [`SerialSettings`], non-blocking and
//! poll-with-timeout reads, full writes, and the shared count of bytes written (the sim camera
//! link sends it with every frame request so the rig can sync on it).
//! Never: parses the command language, retries silently, or blocks in `read_available`.
//! Errors always name the device path.

use crate::link::ByteLink;
use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use serialport::{SerialPort, TTYPort};
use std::io;
use std::os::fd::{AsRawFd, BorrowedFd};
use std::string::String;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use std::{fmt, format};

/// Total bytes written to a serial link so far, shared between threads.
#[derive(Clone, Debug, Default)]
pub struct TxCounter(Arc<AtomicU64>);

impl TxCounter {
    /// A counter at zero.
    pub fn new() -> TxCounter {
        TxCounter::default()
    }
    /// Bytes written so far.
    pub fn total(&self) -> u64 {
        self.0.load(Ordering::SeqCst)
    }
    /// Count `n` more bytes written.
    pub fn add(&self, n: u64) {
        self.0.fetch_add(n, Ordering::SeqCst);
    }
}

/// Parity setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

/// Flow control setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FlowControl {
    /// None.
    None,
    /// XON/XOFF.
    Software,
    /// RTS/CTS.
    Hardware,
}

/// How to open the serial port. Defaults: 9600 baud, 8 data bits, even parity, 2 stop bits,
/// no flow control (the CR-E116 controller's usual setting). Note that a Linux PTY (the sim
/// rig) keeps baud and stop bits but forces 8 data bits and no parity; opening still succeeds.
#[derive(Clone, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SerialSettings {
    /// Device path, e.g. `/dev/ttyUSB0` or the rig's PTY slave.
    pub path: String,
    /// Baud rate.
    pub baud: u32,
    /// Data bits: 5..=8.
    pub data_bits: u8,
    /// Parity.
    pub parity: Parity,
    /// Stop bits: 1 or 2.
    pub stop_bits: u8,
    /// Flow control.
    pub flow_control: FlowControl,
    /// Longest time one `write_all` may wait for the port to accept bytes, ms.
    pub write_timeout_ms: u32,
}

impl Default for SerialSettings {
    fn default() -> Self {
        SerialSettings {
            path: String::new(),
            baud: 9600,
            data_bits: 8,
            parity: Parity::Even,
            stop_bits: 2,
            flow_control: FlowControl::None,
            write_timeout_ms: 2000,
        }
    }
}

impl SerialSettings {
    /// The defaults with `path`.
    pub fn with_path(path: impl Into<String>) -> SerialSettings {
        SerialSettings {
            path: path.into(),
            ..SerialSettings::default()
        }
    }

    /// Check the values; the error names the key (`serial.<key>`) and the path.
    pub fn validate(&self) -> Result<(), SerialError> {
        let bad = |key: &'static str, reason: String| {
            Err(SerialError::Settings {
                path: Arc::from(self.path.as_str()),
                key,
                reason,
            })
        };
        if self.path.is_empty() {
            return bad("serial.path", "is empty".into());
        }
        if self.baud == 0 {
            return bad("serial.baud", "must be > 0".into());
        }
        if !(5..=8).contains(&self.data_bits) {
            return bad(
                "serial.data_bits",
                format!("must be 5..=8, not {}", self.data_bits),
            );
        }
        if self.stop_bits != 1 && self.stop_bits != 2 {
            return bad(
                "serial.stop_bits",
                format!("must be 1 or 2, not {}", self.stop_bits),
            );
        }
        if self.write_timeout_ms == 0 {
            return bad("serial.write_timeout_ms", "must be > 0".into());
        }
        Ok(())
    }
}

/// What went wrong on the serial link; every variant names the device path.
#[derive(Debug)]
pub enum SerialError {
    /// A settings value is unusable.
    Settings {
        path: Arc<str>,
        key: &'static str,
        reason: String,
    },
    /// The port could not be opened or configured.
    Open {
        path: Arc<str>,
        source: serialport::Error,
    },
    /// A read or write failed.
    Io {
        path: Arc<str>,
        op: &'static str,
        source: io::Error,
    },
    /// The other end went away (hang-up, cable unplugged, PTY master closed).
    Disconnected { path: Arc<str> },
    /// `write_all` could not hand every byte to the port in time.
    WriteTimeout {
        path: Arc<str>,
        written: usize,
        total: usize,
    },
}

impl fmt::Display for SerialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SerialError::Settings { path, key, reason } => {
                write!(f, "serial port {path}: {key} {reason}")
            }
            SerialError::Open { path, source } => {
                write!(f, "serial port {path}: cannot open: {source}")
            }
            SerialError::Io { path, op, source } => write!(f, "serial port {path}: {op}: {source}"),
            SerialError::Disconnected { path } => write!(f, "serial port {path}: disconnected"),
            SerialError::WriteTimeout {
                path,
                written,
                total,
            } => {
                write!(
                    f,
                    "serial port {path}: write timed out after {written} of {total} bytes"
                )
            }
        }
    }
}

impl std::error::Error for SerialError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SerialError::Open { source, .. } => Some(source),
            SerialError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A serial port opened for the Movemaster link.
#[derive(Debug)]
pub struct SerialLink {
    port: TTYPort,
    /// Shared, not owned: an error names the port by cloning this, and the link's errors
    /// are made on the per-frame path (a cable unplugged mid-run), which must not allocate.
    path: Arc<str>,
    write_timeout: Duration,
    tx: TxCounter,
    stale: StaleInput,
}

/// What was waiting in the port's input when it was opened, and was thrown away.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StaleInput {
    /// Bytes discarded.
    pub count: usize,
    /// The first of them (up to 32), for the operator's message.
    pub first: [u8; 32],
}

impl StaleInput {
    /// The first discarded bytes.
    pub fn shown(&self) -> &[u8] {
        &self.first[..self.count.min(self.first.len())]
    }
}

/// Most bytes read away at open; what is left after them is flushed unread (a line that
/// keeps talking would otherwise keep the open busy).
const STALE_READ_MAX: usize = 4096;

impl SerialLink {
    /// Open and configure the port described by `settings`.
    pub fn open(settings: &SerialSettings) -> Result<SerialLink, SerialError> {
        settings.validate()?;
        let data_bits = match settings.data_bits {
            5 => serialport::DataBits::Five,
            6 => serialport::DataBits::Six,
            7 => serialport::DataBits::Seven,
            _ => serialport::DataBits::Eight,
        };
        let parity = match settings.parity {
            Parity::None => serialport::Parity::None,
            Parity::Even => serialport::Parity::Even,
            Parity::Odd => serialport::Parity::Odd,
        };
        let stop_bits = match settings.stop_bits {
            1 => serialport::StopBits::One,
            _ => serialport::StopBits::Two,
        };
        let flow_control = match settings.flow_control {
            FlowControl::None => serialport::FlowControl::None,
            FlowControl::Software => serialport::FlowControl::Software,
            FlowControl::Hardware => serialport::FlowControl::Hardware,
        };
        let write_timeout = Duration::from_millis(u64::from(settings.write_timeout_ms));
        let port = serialport::new(settings.path.as_str(), settings.baud)
            .data_bits(data_bits)
            .parity(parity)
            .stop_bits(stop_bits)
            .flow_control(flow_control)
            .timeout(write_timeout)
            .open_native()
            .map_err(|source| SerialError::Open {
                path: Arc::from(settings.path.as_str()),
                source,
            })?;
        let mut link = SerialLink {
            port,
            path: Arc::from(settings.path.as_str()),
            write_timeout,
            tx: TxCounter::new(),
            stale: StaleInput::default(),
        };
        link.stale = link.discard_stale_input()?;
        Ok(link)
    }

    /// What was in the input when the port was opened (discarded: see [`SerialLink::open`]).
    pub fn stale_input(&self) -> StaleInput {
        self.stale
    }

    /// serialport does not flush on open (Linux): a reply to an earlier run's `ER`, or line
    /// noise, would be read as this run's first reply. Reads away what is there (a
    /// zero-timeout poll first, which on a PTY also moves what the other side already wrote
    /// into the input queue), then flushes the kernel's input buffer (tcflush TCIFLUSH).
    /// Bytes still on the wire after this are not caught: the handshake's ER reply check is
    /// the next line of defence.
    fn discard_stale_input(&mut self) -> Result<StaleInput, SerialError> {
        let mut stale = StaleInput::default();
        let mut buf = [0u8; 256];
        while stale.count < STALE_READ_MAX {
            let n = self.read_now(&mut buf, Duration::ZERO)?;
            if n == 0 {
                break;
            }
            let have = stale.count.min(stale.first.len());
            let take = (stale.first.len() - have).min(n);
            stale.first[have..have + take].copy_from_slice(&buf[..take]);
            stale.count += n;
        }
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(|source| SerialError::Open {
                path: self.path.clone(),
                source,
            })?;
        Ok(stale)
    }

    /// The device path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// A handle on the count of bytes written (shared, cheap to clone).
    pub fn tx_counter(&self) -> TxCounter {
        self.tx.clone()
    }

    /// The underlying port (for settings queries).
    pub fn port(&self) -> &TTYPort {
        &self.port
    }

    fn io_error(&self, op: &'static str, source: io::Error) -> SerialError {
        match source.kind() {
            io::ErrorKind::BrokenPipe | io::ErrorKind::UnexpectedEof => SerialError::Disconnected {
                path: self.path.clone(),
            },
            _ if source.raw_os_error() == Some(nix::libc::EIO) => SerialError::Disconnected {
                path: self.path.clone(),
            },
            _ => SerialError::Io {
                path: self.path.clone(),
                op,
                source,
            },
        }
    }

    /// Waits up to `timeout` for the port to be ready for `events`; false on timeout.
    ///
    /// Hand-written over nix's `poll` on a one-element array on the stack, because
    /// serialport's own read/write wait allocates a Vec per call, and the firmware reads and
    /// writes the link on its per-frame path, which must not allocate.
    fn wait(&self, events: PollFlags, timeout: Duration) -> Result<bool, SerialError> {
        // Round up to whole milliseconds (poll's unit) so a short timeout still waits.
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
        let fd = self.port.as_raw_fd();
        // SAFETY: `fd` belongs to `self.port`, which outlives this call.
        let borrowed = unsafe { BorrowedFd::borrow_raw(fd) };
        let mut fds = [PollFd::new(borrowed, events)];
        loop {
            match poll(
                &mut fds,
                PollTimeout::try_from(ms).unwrap_or(PollTimeout::MAX),
            ) {
                Ok(0) => return Ok(false),
                Ok(_) => {
                    let r = fds[0].revents().unwrap_or(PollFlags::empty());
                    if r.intersects(PollFlags::POLLNVAL) {
                        return Err(SerialError::Disconnected {
                            path: self.path.clone(),
                        });
                    }
                    // POLLHUP/POLLERR: let the read or write report what happened.
                    return Ok(true);
                }
                Err(nix::errno::Errno::EINTR) => continue,
                Err(e) => return Err(self.io_error("poll", io::Error::from(e))),
            }
        }
    }

    fn read_now(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, SerialError> {
        if !self.wait(PollFlags::POLLIN, timeout)? {
            return Ok(0);
        }
        match nix::unistd::read(self.port.as_raw_fd(), buf) {
            Ok(0) => Err(SerialError::Disconnected {
                path: self.path.clone(),
            }),
            Ok(n) => Ok(n),
            Err(nix::errno::Errno::EAGAIN) | Err(nix::errno::Errno::EINTR) => Ok(0),
            Err(e) => Err(self.io_error("read", io::Error::from(e))),
        }
    }
}

impl ByteLink for SerialLink {
    type Error = SerialError;

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        let deadline = std::time::Instant::now() + self.write_timeout;
        let mut written = 0;
        while written < bytes.len() {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() || !self.wait(PollFlags::POLLOUT, left)? {
                return Err(SerialError::WriteTimeout {
                    path: self.path.clone(),
                    written,
                    total: bytes.len(),
                });
            }
            // SAFETY: the fd belongs to `self.port`, which outlives this call.
            let fd = unsafe { BorrowedFd::borrow_raw(self.port.as_raw_fd()) };
            match nix::unistd::write(fd, &bytes[written..]) {
                Ok(0) => {
                    return Err(SerialError::Disconnected {
                        path: self.path.clone(),
                    })
                }
                Ok(n) => {
                    written += n;
                    self.tx.add(n as u64);
                }
                Err(nix::errno::Errno::EINTR) | Err(nix::errno::Errno::EAGAIN) => {}
                Err(e) => return Err(self.io_error("write", io::Error::from(e))),
            }
        }
        Ok(())
    }

    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        // A zero-timeout poll + read, not FIONREAD: on a Linux PTY, FIONREAD lags bytes the
        // other side already wrote (a kernel work item moves them), while poll/read flush that
        // work first, so this sees every byte written before the call.
        self.read_timeout(buf, 0)
    }

    fn read_timeout(&mut self, buf: &mut [u8], timeout_us: u32) -> Result<usize, SerialError> {
        if buf.is_empty() {
            return Ok(0);
        }
        self.read_now(buf, Duration::from_micros(u64::from(timeout_us)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::SerialPort;
    use std::io::{Read, Write};
    use std::string::ToString;

    #[test]
    fn settings_errors_name_key_and_path() {
        let mut s = SerialSettings::with_path("/dev/ttyX9");
        assert!(s.validate().is_ok());
        s.stop_bits = 3;
        let e = s.validate().map(|_| ()).map_err(|e| e.to_string());
        assert_eq!(
            e,
            Err("serial port /dev/ttyX9: serial.stop_bits must be 1 or 2, not 3".into())
        );
        assert!(SerialSettings::default().validate().is_err());
    }

    #[test]
    fn open_error_names_the_path() {
        let r = SerialLink::open(&SerialSettings::with_path("/nonexistent/tty-servo-test"));
        match r {
            Err(e) => assert!(e.to_string().contains("/nonexistent/tty-servo-test"), "{e}"),
            Ok(_) => panic!("opened a nonexistent port"),
        }
    }

    #[test]
    fn tx_counter_is_shared() {
        let a = TxCounter::new();
        let b = a.clone();
        a.add(3);
        b.add(4);
        assert_eq!(a.total(), 7);
    }

    #[test]
    fn stale_input_is_discarded_at_open_and_reported() {
        let (mut master, slave) = match TTYPort::pair() {
            Ok(p) => p,
            Err(e) => panic!("pty pair: {e}"),
        };
        let path = slave.name().unwrap_or_default();
        // A reply of an earlier run, waiting in the port (the slave stays open, as a
        // controller's line would).
        assert!(master.write_all(b"0\r7\r").is_ok());
        let mut link = match SerialLink::open(&SerialSettings::with_path(path)) {
            Ok(l) => l,
            Err(e) => panic!("{e}"),
        };
        let stale = link.stale_input();
        assert_eq!((stale.count, stale.shown()), (4, &b"0\r7\r"[..]));
        let mut buf = [0u8; 8];
        assert_eq!(link.read_timeout(&mut buf, 20_000).ok(), Some(0));
        // What comes after the open is read as usual.
        assert!(master.write_all(b"0\r").is_ok());
        assert_eq!(link.read_timeout(&mut buf, 2_000_000).ok(), Some(2));
        drop(slave);
    }

    #[test]
    fn link_over_a_pty_pair_counts_and_reads() {
        let (mut master, slave) = match TTYPort::pair() {
            Ok(p) => p,
            Err(e) => panic!("pty pair: {e}"),
        };
        let path = slave.name().unwrap_or_default();
        drop(slave);
        let mut link = match SerialLink::open(&SerialSettings::with_path(path.clone())) {
            Ok(l) => l,
            Err(e) => panic!("{e}"),
        };
        let tx = link.tx_counter();
        let mut buf = [0u8; 16];
        assert_eq!(
            link.read_available(&mut buf).map_err(|e| e.to_string()),
            Ok(0)
        );
        assert!(link.write_all(b"ER\r").is_ok());
        assert_eq!(tx.total(), 3);
        let mut got = [0u8; 3];
        master.set_timeout(Duration::from_secs(2)).ok();
        assert!(master.read_exact(&mut got).is_ok());
        assert_eq!(&got, b"ER\r");
        assert!(master.write_all(b"0\r").is_ok());
        let mut n = 0;
        while n < 2 {
            match link.read_timeout(&mut buf[n..], 2_000_000) {
                Ok(0) => panic!("timed out"),
                Ok(k) => n += k,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(&buf[..2], b"0\r");
        assert_eq!(
            link.read_timeout(&mut buf, 1_000)
                .map_err(|e| e.to_string()),
            Ok(0)
        );
    }
}
