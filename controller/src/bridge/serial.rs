//! [`SerialRig`]: the physical rig (or an emulator, or the QEMU firmware) as a [`RigIo`]: a thin
//! adapter of the `serialport` crate, the caller's thread and a monotonic clock around the
//! protocol crate's sans-IO [`HostSession`], which holds all of the protocol's logic (handshake,
//! arming, one CMD per SAMPLE, deadlines, stale detection, statistics, reconnect state).
//!
//! # Threads and blocking
//! There is no reader thread: the thread that calls [`RigIo::exchange`] reads the port itself,
//! blocking in `poll(2)` until bytes arrive or the stale deadline passes, so a SAMPLE reaches the
//! law with no thread hand-off. Bytes that arrive while the law computes wait in the kernel's
//! buffer. It reads whatever is there into its own buffer (never `read_exact`, which loses bytes
//! on a timeout) and feeds the session. Writes are small frames with a short write timeout, under
//! a lock that only [`EstopHandle`] (another thread's e-stop) also takes.
//!
//! # One exchange
//! Call k answers sample k − 1 with the command (clamped to the rig's clamp), then waits for
//! sample k. When several samples are waiting (the host was late) it returns the newest and
//! counts the others as skipped; sequence gaps count as lost samples.
//!
//! # Failures and what the loop sees
//! * a latched rig fault → [`RigIoError::Fault`] (the loop stops the law);
//! * no sample for 20 ms → the link is marked stale, DISARM is sent (0 V even if only the rig →
//!   host direction died), [`RigIoError::LinkStale`];
//! * a hang-up or an I/O error → [`RigIoError::Disconnected`].
//!
//! # Arming
//! [`SerialRig::arm`] arms at once; [`SerialRig::arm_at_next_exchange`] arms at the start of the
//! next [`RigIo::exchange`], on the loop's own thread. `rig run`, `rig view` and `rig commission`
//! arm the second way (or, commissioning, right before the first exchange): an armed rig's
//! watchdog counts from its first SAMPLE after ARM, and nothing answers it between `arm`'s return
//! and the loop's first call. [`SerialRig::latched_fault`] reads a latched fault without arming.
//!
//! # Reconnect policy
//! * [`SerialRig::reconnect`] (explicit, blocking up to the handshake timeout): reopen by path,
//!   re-handshake, and arm when [`SerialConfig::arm_on_connect`] is set.
//! * Automatic (when [`SerialConfig::auto_reconnect`], the default): while disconnected, each
//!   `exchange` call tries to reopen the port at most once per
//!   [`SerialConfig::reconnect_interval_s`] (250 ms) without blocking: it sends HELLO and later
//!   calls pick up the HELLO_ACK. It never arms: after any fault, stale link or reconnect the rig
//!   is disarmed (and usually latched by its watchdog), and [`SerialRig::rearm`] (FAULT_CLEAR +
//!   ARM) is an explicit decision of the caller.
//!
//! Open a USB adapter by a stable path (`/dev/serial/by-id/...`): after an unplug it can come
//! back under a new `/dev/ttyUSBn`. A hang-up is reported as BrokenPipe by `serialport` and can
//! drop the last bytes before it; nothing here depends on them.

use super::codec::{Ack, AckResult, DecodeStats, Message, MissPolicy, msg_type};
use super::host::{HostConfig, HostEvent, HostSession, SessionError, estop_frame};
use super::link::{LinkState, LinkStats, LinkTick, RigInfo, to_io_sample};
use super::rig_side::fault;
use crate::file_error::{FileError, FileOp};
use crate::io::{Command, RigIo, RigIoError, Sample};
use serialport::{ClearBuffer, SerialPort};
use std::io::{ErrorKind, Read, Write};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Settings of a [`SerialRig`]. Defaults in the field docs.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialConfig {
    /// Baud rate. Default 1 000 000. A SAMPLE is 34 bytes on the wire, 13.6 kB/s at 400 Hz, so a
    /// UART needs at least 230 400 baud; ptys and USB CDC ignore it.
    pub baud: u32,
    /// No sample for this long marks the link stale [s] (the host's stale time). Default 0.020;
    /// `[serial] stale_ms` and `--stale-ms` accept 5–500 ms.
    pub stale_after_s: f64,
    /// How long a blocking handshake waits for HELLO_ACK [s] (HELLO is resent every 100 ms).
    /// Default 1.5: a rig that answers returns at once; a port that is slow to come up (QEMU's
    /// pty notices a newly opened peer only once a second, a USB CDC device after enumeration)
    /// still gets in.
    pub handshake_timeout_s: f64,
    /// How long a control message waits for its ACK [s] (ARM is resent every 25 ms meanwhile).
    /// Default 0.2.
    pub ack_timeout_s: f64,
    /// An answer written later than this after its sample arrived counts as late [s].
    /// Default 0.002 (0.8 of the 2.5 ms tick).
    pub answer_budget_s: f64,
    /// Write timeout [s]; a write that times out drops the frame and counts it. Default 0.005.
    pub write_timeout_s: f64,
    /// Reopen and re-handshake automatically after a disconnect (never re-arms). Default true.
    pub auto_reconnect: bool,
    /// Minimum time between automatic reconnect attempts [s]. Default 0.25.
    pub reconnect_interval_s: f64,
    /// ARM after a blocking connect or reconnect. Default true.
    pub arm_on_connect: bool,
    /// Offer this protocol version and schema hash instead of this build's: only for tests of
    /// a rig's refusal. Default `None`.
    pub protocol: Option<(u16, u32)>,
    /// Per axis, +1 or −1: the commissioned `encoder_sign` (`rig commission`'s rig file). The
    /// loop's position is `y_m = encoder_sign · (counts − encoder_offset_counts) · m_per_count`,
    /// so a rig whose encoder is wired backwards reads "up" as positive. Default `[1, 1]`. The
    /// rig's own soft limits stay in its raw counts.
    pub encoder_sign: [i8; 2],
    /// Per axis, the raw count the loop reads as 0 m (before the sign) [counts]. Default `[0, 0]`
    /// (the rig's position at power-up).
    pub encoder_offset_counts: [i32; 2],
    /// What the armed rig does with a missed command (sent in ARM): hold the last voltages, or
    /// decay them to 0 V over the watchdog's ticks. Default [`MissPolicy::Hold`].
    pub miss_policy: MissPolicy,
    /// A test and debug hook: make the host late on purpose ([`AnswerDelay`]). Default `None`.
    pub answer_delay: Option<AnswerDelay>,
}

/// The host made late on purpose, for tests of the late-host path (and to see, on a real rig,
/// what a stall of a given length costs): the loop thread sleeps `delay_s` inside
/// [`RigIo::submit`], between the law's command and its CMD on the wire, for `answers`
/// consecutive answers from the `after_answers`-th on (counted from the loop's first
/// `submit`). The host's own clock measures the sleep like any other lateness: it is in
/// `host_answer_s`, counts in `host_late_ticks` over the 2 ms budget, and the rig misses the
/// commands it stands for. `rig run` and `rig view --port` read it from
/// `RIG_DEBUG_ANSWER_DELAY=AFTER:MS[:COUNT]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnswerDelay {
    /// Answers before the first delayed one.
    pub after_answers: u64,
    /// Each delayed answer's extra wait [s].
    pub delay_s: f64,
    /// Consecutive answers delayed (at least 1).
    pub answers: u64,
}

impl AnswerDelay {
    /// Reads `AFTER:MS[:COUNT]` (`600:30` delays the 601st answer by 30 ms; `600:5:4` the
    /// 601st to the 604th by 5 ms each). The error names the part that is wrong.
    pub fn parse(text: &str) -> Result<Self, String> {
        let parts: Vec<&str> = text.trim().split(':').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(format!(
                "`{text}`: expected AFTER:MS or AFTER:MS:COUNT (answers before the first \
                 delayed one, the delay in ms, how many answers)"
            ));
        }
        let after_answers = parts[0]
            .trim()
            .parse::<u64>()
            .map_err(|e| format!("`{text}`: AFTER `{}` is not a whole number: {e}", parts[0]))?;
        let ms = parts[1]
            .trim()
            .parse::<f64>()
            .map_err(|e| format!("`{text}`: MS `{}` is not a number: {e}", parts[1]))?;
        if !(ms.is_finite() && ms > 0.0 && ms <= 1000.0) {
            return Err(format!("`{text}`: MS {ms} is outside 0 < MS ≤ 1000"));
        }
        let answers = match parts.get(2) {
            None => 1,
            Some(c) => match c.trim().parse::<u64>() {
                Ok(n) if (1..=100_000).contains(&n) => n,
                _ => {
                    return Err(format!(
                        "`{text}`: COUNT `{c}` is not a whole number from 1 to 100000"
                    ));
                }
            },
        };
        Ok(AnswerDelay {
            after_answers,
            delay_s: ms * 1e-3,
            answers,
        })
    }

    /// The wait before answer number `n` (0 for the first): `delay_s` inside the window, else 0.
    pub fn wait_s(&self, n: u64) -> f64 {
        if n >= self.after_answers && n - self.after_answers < self.answers {
            self.delay_s
        } else {
            0.0
        }
    }
}

impl Default for SerialConfig {
    fn default() -> Self {
        SerialConfig {
            baud: 1_000_000,
            stale_after_s: 0.020,
            handshake_timeout_s: 1.5,
            ack_timeout_s: 0.2,
            answer_budget_s: 0.002,
            write_timeout_s: 0.005,
            auto_reconnect: true,
            reconnect_interval_s: 0.25,
            arm_on_connect: true,
            protocol: None,
            encoder_sign: [1, 1],
            encoder_offset_counts: [0, 0],
            miss_policy: MissPolicy::Hold,
            answer_delay: None,
        }
    }
}

impl SerialConfig {
    /// The session's timing in µs.
    pub fn host_config(&self) -> HostConfig {
        HostConfig {
            stale_after_us: us(self.stale_after_s),
            handshake_timeout_us: us(self.handshake_timeout_s),
            ack_timeout_us: us(self.ack_timeout_s),
            answer_budget_us: us(self.answer_budget_s),
            reconnect_interval_us: us(self.reconnect_interval_s),
            protocol_version: self
                .protocol
                .map_or(super::codec::PROTOCOL_VERSION, |p| p.0),
            schema_hash: self.protocol.map_or(super::codec::SCHEMA_HASH, |p| p.1),
            first_seq: process_seq_seed(),
            miss_policy: self.miss_policy,
            ..HostConfig::default()
        }
    }
}

/// Errors of the serial bridge.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BridgeError {
    /// The port could not be opened or configured.
    #[error("cannot open {path}: {message}")]
    Open {
        /// The port path.
        path: String,
        /// The OS's reason.
        message: String,
    },
    /// A read or write failed: the port is gone. The port's path and the OS's error.
    #[error(transparent)]
    Io(#[from] FileError),
    /// The session refused or failed (handshake timeout, protocol mismatch, axes, a refused or
    /// unacknowledged control message, not connected).
    #[error("{path}: {error}")]
    Session {
        /// The port path.
        path: String,
        /// What the session said.
        error: SessionError,
    },
}

impl BridgeError {
    /// The session's error, if this is one.
    pub fn session(&self) -> Option<&SessionError> {
        match self {
            BridgeError::Session { error, .. } => Some(error),
            _ => None,
        }
    }
}

impl From<BridgeError> for RigIoError {
    fn from(e: BridgeError) -> Self {
        match &e {
            BridgeError::Open { .. } | BridgeError::Io(_) => {
                RigIoError::Disconnected(e.to_string())
            }
            BridgeError::Session {
                error: SessionError::NotConnected,
                ..
            } => RigIoError::Disconnected(e.to_string()),
            BridgeError::Session {
                error: SessionError::Refused { fault, .. },
                ..
            } if *fault != 0 => RigIoError::Fault {
                code: *fault,
                text: e.to_string(),
            },
            _ => RigIoError::Other(e.to_string()),
        }
    }
}

type SharedWriter = Arc<Mutex<Option<Box<dyn SerialPort>>>>;

/// Sends ESTOP from any thread (a UI's e-stop button), through the rig's current port.
#[derive(Clone)]
pub struct EstopHandle {
    writer: SharedWriter,
    path: String,
}

impl EstopHandle {
    /// Writes ESTOP now (seq 0xFFFF). The rig latches fault 2 and goes to 0 V.
    pub fn estop(&self) -> Result<(), BridgeError> {
        match write_bytes(&self.writer, &estop_frame()) {
            Ok(_) => Ok(()),
            Err(WriteError::NotConnected) => Err(BridgeError::Session {
                path: self.path.clone(),
                error: SessionError::NotConnected,
            }),
            Err(WriteError::Io(e)) => Err(FileError::new(&self.path, FileOp::Write, e).into()),
        }
    }
}

enum WriteError {
    NotConnected,
    Io(std::io::Error),
}

/// Writes bytes under the writer lock. `Ok(false)` when the write timed out (frame dropped).
fn write_bytes(writer: &SharedWriter, bytes: &[u8]) -> Result<bool, WriteError> {
    let mut guard = writer
        .lock()
        .map_err(|_| WriteError::Io(std::io::Error::other("writer lock poisoned")))?;
    let port = guard.as_mut().ok_or(WriteError::NotConnected)?;
    match port.write_all(bytes) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == ErrorKind::TimedOut => Ok(false),
        Err(e) => Err(WriteError::Io(e)),
    }
}

/// The rig over a serial port. See the module docs for threads, failures and reconnects.
pub struct SerialRig {
    path: String,
    cfg: SerialConfig,
    session: HostSession,
    /// The port the calling thread reads (the writer is a clone of it).
    reader: Option<Box<dyn SerialPort>>,
    writer: SharedWriter,
    epoch: Instant,
    /// Decode counters of closed connections.
    decode_base: DecodeStats,
    last_error: Option<String>,
    /// ARM at the start of the next [`RigIo::exchange`] ([`SerialRig::arm_at_next_exchange`]).
    arm_pending: bool,
    /// The host's answer time to the sample the loop took last [µs], once answered
    /// ([`crate::io::LinkInfo::answer_us`]).
    answered_us: Option<u32>,
    /// Calls of [`RigIo::submit`] so far (the [`AnswerDelay`] hook counts them).
    submits: u64,
    buf: Box<[u8; 4096]>,
}

impl SerialRig {
    /// Opens `path`, handshakes, and arms when [`SerialConfig::arm_on_connect`] is set. Blocks up
    /// to the handshake timeout (and the ACK timeout for ARM).
    pub fn connect(path: impl Into<String>, cfg: SerialConfig) -> Result<Self, BridgeError> {
        let mut rig = Self::unconnected(path, cfg);
        rig.reconnect()?;
        Ok(rig)
    }

    /// A rig object with no port open yet: [`SerialRig::reconnect`] opens it (or the automatic
    /// policy does, from `exchange`).
    pub fn unconnected(path: impl Into<String>, cfg: SerialConfig) -> Self {
        SerialRig {
            path: path.into(),
            session: HostSession::new(cfg.host_config()),
            cfg,
            reader: None,
            writer: Arc::new(Mutex::new(None)),
            epoch: Instant::now(),
            decode_base: DecodeStats::default(),
            last_error: None,
            arm_pending: false,
            answered_us: None,
            submits: 0,
            buf: Box::new([0; 4096]),
        }
    }

    /// The port path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The settings.
    pub fn config(&self) -> &SerialConfig {
        &self.cfg
    }

    /// The protocol session (read-only: its state, statistics and rig info).
    pub fn session(&self) -> &HostSession {
        &self.session
    }

    /// The link state, for a status display.
    pub fn link_state(&self) -> LinkState {
        self.session.state()
    }

    /// What the rig reported in its last HELLO_ACK.
    pub fn rig_info(&self) -> Option<&RigInfo> {
        self.session.rig_info()
    }

    /// The link statistics, decode counters of all connections included.
    pub fn link_stats(&self) -> LinkStats {
        let mut s = self.session.stats().clone();
        s.decode = self.decode_totals();
        s
    }

    /// The rig's watchdog [µs]: HELLO_ACK's `watchdog_ticks` × the tick period; 0 before the
    /// first handshake.
    pub fn watchdog_us(&self) -> u64 {
        self.session
            .rig_info()
            .map_or(0, |i| (i.watchdog_s() * 1e6).round() as u64)
    }

    /// The figures of the latest sample (cheap, `Copy`: one trace row per tick).
    pub fn last_link_tick(&self) -> LinkTick {
        self.session.stats().last
    }

    /// The last connection error, if the link is down.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// A handle that sends ESTOP from another thread.
    pub fn estop_handle(&self) -> EstopHandle {
        EstopHandle {
            writer: self.writer.clone(),
            path: self.path.clone(),
        }
    }

    fn decode_totals(&self) -> DecodeStats {
        let mut d = self.decode_base;
        d += self.session.decode_stats();
        d
    }

    fn now_us(&self) -> u64 {
        self.epoch.elapsed().as_micros() as u64
    }

    fn session_error(&self, error: SessionError) -> BridgeError {
        BridgeError::Session {
            path: self.path.clone(),
            error,
        }
    }

    /// Drops the port (if any), reopens it by path, handshakes, and arms when
    /// [`SerialConfig::arm_on_connect`] is set. Blocking, up to the handshake and ACK timeouts.
    pub fn reconnect(&mut self) -> Result<(), BridgeError> {
        self.close("reconnect requested", false);
        self.open_port()?;
        self.wait_handshake()?;
        if self.cfg.arm_on_connect {
            self.arm()?;
        }
        Ok(())
    }

    /// Closes the port, keeping the statistics. The rig's watchdog will stop it.
    pub fn close_port(&mut self) {
        self.close("closed by the host", false);
    }

    fn close(&mut self, why: &str, count_disconnect: bool) {
        if self.reader.is_some() {
            self.decode_base += self.session.decode_stats();
        }
        self.reader = None;
        // A deferred ARM belongs to this connection: a reconnect never arms by itself.
        self.arm_pending = false;
        if let Ok(mut w) = self.writer.lock() {
            *w = None;
        }
        if self.session.state() != LinkState::Disconnected {
            self.last_error = Some(why.to_string());
        }
        let now = self.now_us();
        self.session.connection_lost(now, count_disconnect);
    }

    fn lose(&mut self, why: String) {
        self.close(&why, true);
    }

    /// Opens the port and sends HELLO (non-blocking beyond the open).
    fn open_port(&mut self) -> Result<(), BridgeError> {
        let open_err = |e: serialport::Error| BridgeError::Open {
            path: self.path.clone(),
            message: e.to_string(),
        };
        let opened = serialport::new(&self.path, self.cfg.baud)
            .timeout(secs(self.cfg.write_timeout_s))
            .open()
            .and_then(|port| {
                // Stale bytes from before we opened are of no use.
                let _ = port.clear(ClearBuffer::Input);
                let reader = port.try_clone()?;
                Ok((port, reader))
            });
        let (port, reader) = match opened {
            Ok(p) => p,
            Err(e) => {
                let now = self.now_us();
                self.session.open_failed(now);
                return Err(open_err(e));
            }
        };
        if let Ok(mut w) = self.writer.lock() {
            *w = Some(port);
        }
        self.reader = Some(reader);
        let now = self.now_us();
        self.session.start(now);
        self.flush()
    }

    /// Writes every frame the session queued; a hard error drops the connection.
    fn flush(&mut self) -> Result<(), BridgeError> {
        while let Some(frame) = self.session.pop_tx() {
            match write_bytes(&self.writer, &frame) {
                Ok(true) => {}
                Ok(false) => self.session.write_timed_out(),
                Err(WriteError::NotConnected) => {
                    return Err(self.session_error(SessionError::NotConnected));
                }
                Err(WriteError::Io(e)) => {
                    self.lose(format!("{e} ({:?})", e.kind()));
                    return Err(FileError::new(&self.path, FileOp::Write, e).into());
                }
            }
        }
        Ok(())
    }

    /// Reads once, waiting up to `timeout` for bytes, feeds them to the session and writes what
    /// it answers at once (the 0 V answers while arming). False when nothing was read.
    fn read_once(&mut self, timeout: Duration) -> bool {
        let Some(port) = self.reader.as_mut() else {
            return false;
        };
        if port.set_timeout(timeout).is_err() {
            self.lose("cannot set the read timeout".into());
            return false;
        }
        let got = match port.read(&mut self.buf[..]) {
            Ok(0) => Err("end of file on the port".to_string()),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::Interrupted | ErrorKind::WouldBlock
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(format!("port closed: {e} ({:?})", e.kind())),
        };
        match got {
            Ok(0) => false,
            Ok(n) => {
                let now = self.now_us();
                self.session.on_bytes(now, &self.buf[..n]);
                let _ = self.flush();
                true
            }
            Err(why) => {
                self.lose(why);
                false
            }
        }
    }

    /// Reads everything already waiting, runs the session's timers and writes what it queued.
    fn pump(&mut self) {
        while self.read_once(Duration::ZERO) {}
        let now = self.now_us();
        self.session.poll(now);
        let _ = self.flush();
    }

    /// Waits until `deadline_us`, or an earlier timer of the session, for bytes; runs the timers.
    fn wait_until(&mut self, deadline_us: u64) {
        let now = self.now_us();
        let until = self
            .session
            .next_timer_us()
            .map_or(deadline_us, |t| t.min(deadline_us));
        self.read_once(Duration::from_micros(until.saturating_sub(now)));
        let now = self.now_us();
        self.session.poll(now);
        let _ = self.flush();
    }

    /// Takes events until `pick` returns a result; other events only record errors.
    fn next_event<T>(&mut self, mut pick: impl FnMut(&HostEvent) -> Option<T>) -> Option<T> {
        while let Some(ev) = self.session.pop_event() {
            if let Some(t) = pick(&ev) {
                return Some(t);
            }
            match ev {
                HostEvent::HandshakeFailed(e) | HostEvent::ArmFailed(e) => {
                    self.last_error = Some(self.session_error(e).to_string());
                }
                HostEvent::Stale => self.last_error = Some("link stale".into()),
                _ => {}
            }
        }
        None
    }

    fn wait_handshake(&mut self) -> Result<(), BridgeError> {
        loop {
            let got = self.next_event(|ev| match ev {
                HostEvent::Up => Some(Ok(())),
                HostEvent::HandshakeFailed(e) => Some(Err(*e)),
                _ => None,
            });
            match got {
                Some(Ok(())) => {
                    self.last_error = None;
                    return Ok(());
                }
                Some(Err(e)) => {
                    let err = self.session_error(e);
                    self.close(&err.to_string(), false);
                    self.last_error = Some(err.to_string());
                    return Err(err);
                }
                None => {}
            }
            if self.reader.is_none() {
                let why = self
                    .last_error
                    .clone()
                    .unwrap_or_else(|| "the port closed during the handshake".into());
                let e = std::io::Error::new(ErrorKind::ConnectionAborted, why);
                return Err(FileError::new(&self.path, FileOp::Read, e).into());
            }
            let now = self.now_us();
            self.wait_until(now + 10_000);
        }
    }

    /// Arms the rig, blocking up to the ACK timeout. Meanwhile every sample is answered with 0 V
    /// (ARM is resent every 25 ms; a lost ACK is recovered from the rig's samples), and the 0 V
    /// answers go on until the next `exchange`, which returns the next sample.
    pub fn arm(&mut self) -> Result<(), BridgeError> {
        self.pump();
        let now = self.now_us();
        self.session.arm(now).map_err(|e| self.session_error(e))?;
        self.flush()?;
        loop {
            let got = self.next_event(|ev| match ev {
                HostEvent::Armed { .. } => Some(Ok(())),
                HostEvent::ArmFailed(e) => Some(Err(*e)),
                _ => None,
            });
            match got {
                Some(Ok(())) => return Ok(()),
                Some(Err(e)) => return Err(self.session_error(e)),
                None => {}
            }
            if self.reader.is_none() {
                return Err(self.session_error(SessionError::NotConnected));
            }
            let now = self.now_us();
            self.wait_until(now + 5_000);
        }
    }

    /// Arms the rig at the start of the next [`RigIo::exchange`], on the thread that calls it,
    /// instead of now. An armed rig needs an answer every tick from then on (its watchdog trips
    /// after `watchdog_ticks` missed commands, 10 ms by default), and only a thread inside this
    /// object's calls can answer: [`SerialRig::arm`] answers 0 V while it waits for the ACK, but
    /// between its return and the loop's first `exchange` nobody reads the port. Deferred, ARM,
    /// its 0 V answers and the loop's first sample follow each other inside one call, so however
    /// long the caller takes to build its law, twin, recorder or window, and on whichever thread
    /// it built them, nothing can outlast the watchdog before the loop runs. A refused ARM (a
    /// latched fault) is that exchange's error. Cleared when the connection closes.
    pub fn arm_at_next_exchange(&mut self) {
        self.arm_pending = true;
    }

    /// Whether ARM waits for the next exchange ([`SerialRig::arm_at_next_exchange`]).
    pub fn arm_is_pending(&self) -> bool {
        self.arm_pending
    }

    /// The fault code (0: none) in the rig's newest SAMPLE, waiting up to the stale time for one
    /// on this connection if none has arrived yet. Arms nothing and answers nothing: the way to
    /// see a latched fault before deciding whether to clear it.
    pub fn latched_fault(&mut self) -> Result<u8, BridgeError> {
        let start = self.now_us();
        let limit = self.session.config().stale_after_us;
        loop {
            self.pump();
            if let Some(code) = self.session.rig_fault() {
                return Ok(code);
            }
            if self.reader.is_none() {
                return Err(self.session_error(SessionError::NotConnected));
            }
            let now = self.now_us();
            let waited = now.saturating_sub(start);
            if waited >= limit {
                return Err(self.session_error(SessionError::Stale {
                    elapsed_us: waited,
                    limit_us: limit,
                }));
            }
            self.wait_until(start + limit);
        }
    }

    /// Sends a DISARM or FAULT_CLEAR and waits for its ACK.
    fn control(&mut self, msg: Message) -> Result<Ack, BridgeError> {
        self.pump();
        let now = self.now_us();
        let t = msg.msg_type();
        let seq = self
            .session
            .control(now, msg)
            .map_err(|e| self.session_error(e))?;
        self.flush()?;
        loop {
            let got = self.next_event(|ev| match *ev {
                HostEvent::Acked { seq: s, ack } if s == seq => Some(Ok(ack)),
                HostEvent::AckTimedOut { seq: s, .. } if s == seq => Some(Err(())),
                _ => None,
            });
            match got {
                Some(Ok(ack)) => return Ok(ack),
                Some(Err(())) => {
                    return Err(self.session_error(SessionError::AckTimeout {
                        msg_type: t,
                        waited_us: us(self.cfg.ack_timeout_s),
                    }));
                }
                None => {}
            }
            if self.reader.is_none() {
                return Err(self.session_error(SessionError::NotConnected));
            }
            let now = self.now_us();
            self.wait_until(now + 5_000);
        }
    }

    /// Disarms the rig: 0 V, no fault (blocking up to the ACK timeout).
    pub fn disarm(&mut self) -> Result<(), BridgeError> {
        self.control(Message::Disarm).map(|_| ())
    }

    /// Clears a latched fault; the rig stays disarmed (blocking up to the ACK timeout).
    pub fn fault_clear(&mut self) -> Result<(), BridgeError> {
        let a = self.control(Message::FaultClear)?;
        if a.result != AckResult::Ok {
            return Err(self.session_error(SessionError::Refused {
                msg_type: msg_type::FAULT_CLEAR,
                result: a.result,
                fault: a.fault,
            }));
        }
        Ok(())
    }

    /// FAULT_CLEAR then ARM: the explicit way back after a fault, a stale link or a reconnect.
    pub fn rearm(&mut self) -> Result<(), BridgeError> {
        self.fault_clear()?;
        self.arm()
    }

    /// Sends ESTOP now, without waiting: the rig latches fault 2 at once and the next `exchange`
    /// returns [`RigIoError::Fault`].
    pub fn estop(&mut self) -> Result<(), BridgeError> {
        let now = self.now_us();
        self.session
            .control(now, Message::Estop)
            .map_err(|e| self.session_error(e))?;
        self.flush()
    }

    fn down_error(&self) -> RigIoError {
        let why = self
            .last_error
            .clone()
            .unwrap_or_else(|| "not connected".to_string());
        match self.session.state() {
            LinkState::Handshaking => RigIoError::Disconnected(format!(
                "{}: reconnecting, waiting for HELLO_ACK ({why})",
                self.path
            )),
            _ => RigIoError::Disconnected(format!("{}: {why}", self.path)),
        }
    }

    /// A fault code's meaning; the watchdog's with this rig's own figure from HELLO_ACK (the
    /// protocol's text can only give the default).
    fn fault_text(&self, code: u8) -> String {
        match (code, self.session.rig_info()) {
            (fault::WATCHDOG, Some(i)) => format!(
                "watchdog: the host missed {} consecutive commands ({:.1} ms, this rig's \
                 watchdog_ticks)",
                i.hello.watchdog_ticks,
                i.watchdog_s() * 1e3
            ),
            _ => fault::text(code).to_string(),
        }
    }

    fn loop_error(&self, e: SessionError) -> RigIoError {
        match e {
            SessionError::Fault { code } => RigIoError::Fault {
                code,
                text: self.fault_text(code),
            },
            SessionError::HostLimit { axis, .. } => RigIoError::Fault {
                code: if axis == 0 {
                    fault::SOFT_LIMIT_M1
                } else {
                    fault::SOFT_LIMIT_M2
                },
                text: e.to_string(),
            },
            SessionError::Stale {
                elapsed_us,
                limit_us,
            } => RigIoError::LinkStale {
                elapsed_ms: elapsed_us as f64 * 1e-3,
                limit_ms: limit_us as f64 * 1e-3,
            },
            SessionError::NotConnected => self.down_error(),
            other => RigIoError::Other(format!("{}: {other}", self.path)),
        }
    }

    fn deliver(&mut self) -> Option<Result<Sample, RigIoError>> {
        let r = self.session.take_sample()?;
        Some(match r {
            Ok(s) => match self.session.rig_info() {
                Some(info) => {
                    let mut msg = s.msg;
                    for i in 0..2 {
                        let raw =
                            i64::from(msg.counts[i]) - i64::from(self.cfg.encoder_offset_counts[i]);
                        let signed = if self.cfg.encoder_sign[i] < 0 {
                            -raw
                        } else {
                            raw
                        };
                        msg.counts[i] = i32::try_from(signed).unwrap_or(if signed < 0 {
                            i32::MIN
                        } else {
                            i32::MAX
                        });
                    }
                    Ok(to_io_sample(info, &msg, s.tick, s.t_us as f64 * 1e-6))
                }
                None => Err(self.down_error()),
            },
            Err(e) => {
                let _ = self.flush();
                Err(self.loop_error(e))
            }
        })
    }
}

impl RigIo for SerialRig {
    fn dt_s(&self) -> f64 {
        self.session
            .rig_info()
            .map_or(crate::io::TICK_S, |i| i.dt_s)
    }

    fn recover(&mut self) -> Result<(), RigIoError> {
        SerialRig::rearm(self).map_err(|e| RigIoError::Other(e.to_string()))
    }

    fn is_clock_master(&self) -> bool {
        true
    }

    fn link(&self) -> Option<crate::io::LinkInfo> {
        let stats = self.session.stats();
        let last = stats.last;
        Some(crate::io::LinkInfo {
            health: self.session.state(),
            rtt_us: last.rtt_us,
            jitter_us: last.arrival_jitter_us,
            answer_us: self.answered_us,
            frame_errors: self.decode_totals().errors(),
            link_lost_samples: stats.link_lost_samples,
            reconnects: stats.reconnects,
            host_late_ticks: stats.host_late_ticks(),
            watchdog_us: self.watchdog_us(),
            stale_us: self.session.config().stale_after_us,
        })
    }

    fn link_summary(&self) -> Option<crate::io::LinkSummary> {
        let s = self.link_stats();
        let rtt = s.rtt.summary();
        let watchdog_ticks = self
            .session
            .rig_info()
            .map_or(0, |i| u32::from(i.hello.watchdog_ticks));
        Some(crate::io::LinkSummary {
            samples: s.samples,
            commands_sent: s.commands_sent,
            host_late_ticks: s.host_late_ticks(),
            host_late_answers: s.host_late_answers,
            host_skipped_samples: s.host_skipped_samples,
            rig_missed_cmds: s.rig_missed_cmds,
            rig_late_ticks: s.rig_late_ticks,
            link_lost_samples: s.link_lost_samples,
            frame_errors: s.frame_errors(),
            stale_events: s.stale_events,
            disconnects: s.disconnects,
            reconnects: s.reconnects,
            rtt_count: rtt.count,
            rtt_median_us: rtt.median_us,
            rtt_p99_us: rtt.p99_us,
            rtt_max_us: rtt.max_us,
            host_answer_median_us: s.answer.quantile_us(0.5),
            host_answer_p99_us: s.answer.quantile_us(0.99),
            host_answer_max_us: s.answer.max_us(),
            watchdog_ticks,
            watchdog_ms: self.watchdog_us() as f64 * 1e-3,
            stale_ms: self.session.config().stale_after_us as f64 * 1e-3,
        })
    }

    /// Answers the sample the loop took last, at once (the next exchange then sends nothing for
    /// it): the recorder and the viewer's work come after the CMD is on the wire.
    fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
        if let Some(d) = self.cfg.answer_delay {
            let wait_s = d.wait_s(self.submits);
            if wait_s > 0.0 {
                std::thread::sleep(secs(wait_s));
            }
        }
        self.submits += 1;
        let now = self.now_us();
        if self.session.answer(now, command.volts) {
            self.answered_us = Some(self.session.stats().last.answer_us);
            self.flush().map_err(RigIoError::from)?;
        }
        Ok(())
    }

    /// Reads the port until `wait` has passed and drops the samples (a disarmed rig streams its
    /// SAMPLEs and needs no answer; its watchdog and `missed_cmds` only count while armed), so
    /// the kernel's and the rig's buffers do not fill (a full pty stalls `rig emulate`'s writes,
    /// and QEMU's serial model) and the next exchange arms and returns a fresh sample. Refused
    /// on a rig this host has armed: nobody would answer it meanwhile. A hang-up is reported as
    /// [`RigIoError::Disconnected`].
    fn idle(&mut self, wait: Duration) -> Result<(), RigIoError> {
        if self.session.host_armed() {
            return Err(RigIoError::Other(format!(
                "{}: the host cannot idle on an armed rig (its watchdog needs an answer every tick)",
                self.path
            )));
        }
        let deadline = self.now_us().saturating_add(wait.as_micros() as u64);
        loop {
            self.pump();
            let _ = self.next_event(|_| None::<()>);
            if self.reader.is_none() || self.session.state() == LinkState::Disconnected {
                return Err(self.down_error());
            }
            if self.now_us() >= deadline {
                break;
            }
            self.wait_until(deadline);
        }
        self.session.discard_samples();
        Ok(())
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        // A new sample: not answered yet.
        self.answered_us = None;
        self.pump();
        let _ = self.next_event(|_| None::<()>);
        match self.session.state() {
            LinkState::Disconnected => {
                let now = self.now_us();
                if self.cfg.auto_reconnect && self.session.reconnect_due(now) {
                    if let Err(e) = self.open_port() {
                        self.last_error = Some(e.to_string());
                    }
                    self.pump();
                }
                return Err(self.down_error());
            }
            LinkState::Handshaking => return Err(self.down_error()),
            LinkState::Stale => {
                let now = self.now_us();
                self.session.restart_stale_clock(now);
            }
            LinkState::Up => {}
        }
        if self.arm_pending {
            // Deferred ARM: from its ACK to the sample returned below, this call answers every
            // sample (0 V), so the loop's first tick follows without a gap.
            self.arm_pending = false;
            self.arm().map_err(RigIoError::from)?;
        }
        let now = self.now_us();
        if self.session.answer(now, command.volts) {
            self.flush().map_err(RigIoError::from)?;
        }
        loop {
            if let Some(r) = self.deliver() {
                return r;
            }
            if self.reader.is_none() {
                return Err(self.down_error());
            }
            let deadline = self.session.stale_deadline_us();
            let now = self.now_us();
            if now >= deadline {
                // Last look: a descheduled host may find samples already waiting.
                self.pump();
                if let Some(r) = self.deliver() {
                    return r;
                }
                if self.reader.is_none() {
                    return Err(self.down_error());
                }
                let e = self.session.mark_stale(self.now_us());
                let _ = self.flush();
                return Err(self.loop_error(e));
            }
            self.wait_until(deadline);
        }
    }
}

impl Drop for SerialRig {
    fn drop(&mut self) {
        // Leave the rig at 0 V when the host goes away in order.
        if matches!(self.session.state(), LinkState::Up | LinkState::Stale) {
            let now = self.now_us();
            if self.session.control(now, Message::Disarm).is_ok() {
                let _ = self.flush();
            }
        }
        self.close("dropped", false);
    }
}

/// A first seq that differs between host processes (the wall clock's sub-second nanoseconds and
/// the process id), so a HELLO_ACK that answers an earlier host's HELLO is never taken for ours.
fn process_seq_seed() -> u16 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    (nanos ^ (nanos >> 16) ^ std::process::id().rotate_left(7)) as u16
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(if s.is_finite() && s > 0.0 { s } else { 0.0 })
}

fn us(s: f64) -> u64 {
    secs(s).as_micros() as u64
}

#[cfg(test)]
mod tests {
    use super::AnswerDelay;

    #[test]
    fn an_answer_delay_reads_after_ms_and_count_and_names_what_is_wrong() {
        let d = AnswerDelay::parse("600:5:4").expect("valid");
        assert_eq!((d.after_answers, d.answers), (600, 4));
        assert!((d.delay_s - 0.005).abs() < 1e-12);
        assert_eq!(d.wait_s(599), 0.0);
        assert_eq!(d.wait_s(600), 0.005);
        assert_eq!(d.wait_s(603), 0.005);
        assert_eq!(d.wait_s(604), 0.0);
        assert_eq!(AnswerDelay::parse(" 10:30 ").map(|d| d.answers), Ok(1));
        for (bad, names) in [
            ("600", "expected AFTER:MS"),
            ("x:5", "AFTER `x`"),
            ("1:-5", "MS -5"),
            ("1:abc", "MS `abc`"),
            ("1:5:0", "COUNT `0`"),
            ("1:5:2:3", "expected AFTER:MS"),
        ] {
            let e = AnswerDelay::parse(bad).expect_err(bad);
            assert!(e.contains(names), "{bad}: {e}");
        }
    }
}
