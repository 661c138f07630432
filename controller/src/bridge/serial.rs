//! [`SerialRig`]: the physical rig (or the emulator) as a [`RigIo`], over the `serialport` crate.
//!
//! # Threads and blocking
//! A reader thread owns a clone of the port. It reads whatever bytes are there with a short
//! timeout (never `read_exact`, which loses bytes on a timeout), feeds them to the streaming
//! decoder and passes the frames, time-stamped on arrival, over a channel. The law's thread only
//! writes small frames (with a short write timeout) and waits on that channel, so
//! [`SerialRig::exchange`] returns within the stale limit (20 ms) whatever the link does.
//!
//! # One exchange
//! Call k writes the CMD answering sample k − 1 (clamped to the rig's clamp), then waits for
//! sample k. When several samples are waiting (the host was late) it returns the newest and counts
//! the others as skipped; sequence gaps count as lost samples.
//!
//! # Failures and what the loop sees
//! * a latched rig fault → [`RigIoError::Fault`] (the loop stops the law);
//! * no sample for 20 ms → the link is marked stale, DISARM is sent (0 V even if only the rig →
//!   host direction died), [`RigIoError::LinkStale`];
//! * a hang-up or an I/O error → [`RigIoError::Disconnected`].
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

use super::codec::{
    Ack, AckResult, DecodeStats, Decoder, Frame, Hello, HelloAck, HelloResult, Message, NO_LATENCY,
    PROTOCOL_VERSION, SCHEMA_HASH, SampleMsg, Status, encode_frame,
};
use super::link::{LinkState, LinkStats, LinkTick, RigInfo, SeqUnwrap, TimeUnwrap, to_io_sample};
use super::rig_side::fault;
use crate::io::{Command, RigIo, RigIoError, Sample};
use serialport::{ClearBuffer, SerialPort};
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Settings of a [`SerialRig`]. Defaults in the field docs.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialConfig {
    /// Baud rate. Default 1 000 000. A SAMPLE is 32 bytes on the wire, 12.8 kB/s at 400 Hz, so a
    /// UART needs at least 230 400 baud; ptys and USB CDC ignore it.
    pub baud: u32,
    /// No sample for this long marks the link stale [s]. Default 0.020.
    pub stale_after_s: f64,
    /// How long a blocking handshake waits for HELLO_ACK [s] (HELLO is resent every 100 ms).
    /// Default 0.5.
    pub handshake_timeout_s: f64,
    /// How long a control message waits for its ACK [s]. Default 0.2.
    pub ack_timeout_s: f64,
    /// An answer written later than this after its sample arrived counts as late [s].
    /// Default 0.002 (0.8 of the 2.5 ms tick).
    pub answer_budget_s: f64,
    /// Write timeout [s]; a write that times out drops the frame and counts it. Default 0.005.
    pub write_timeout_s: f64,
    /// Reader thread's read timeout [s]: how often it checks whether to stop. Default 0.005.
    pub read_timeout_s: f64,
    /// Reopen and re-handshake automatically after a disconnect (never re-arms). Default true.
    pub auto_reconnect: bool,
    /// Minimum time between automatic reconnect attempts [s]. Default 0.25.
    pub reconnect_interval_s: f64,
    /// ARM after a blocking connect or reconnect. Default true.
    pub arm_on_connect: bool,
}

impl Default for SerialConfig {
    fn default() -> Self {
        SerialConfig {
            baud: 1_000_000,
            stale_after_s: 0.020,
            handshake_timeout_s: 0.5,
            ack_timeout_s: 0.2,
            answer_budget_s: 0.002,
            write_timeout_s: 0.005,
            read_timeout_s: 0.005,
            auto_reconnect: true,
            reconnect_interval_s: 0.25,
            arm_on_connect: true,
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
    /// A read or write failed: the port is gone.
    #[error("serial I/O on {path}: {message}")]
    Io {
        /// The port path.
        path: String,
        /// The OS's reason.
        message: String,
    },
    /// No HELLO_ACK arrived.
    #[error(
        "no HELLO_ACK from {path} within {waited_ms} ms: is a rig speaking this protocol there?"
    )]
    HandshakeTimeout {
        /// The port path.
        path: String,
        /// How long we waited [ms].
        waited_ms: u64,
    },
    /// The rig speaks another protocol version or schema.
    #[error(
        "protocol mismatch on {path}: this host speaks version {host_version} (schema \
         {host_schema:#010x}), the rig speaks version {rig_version} (schema {rig_schema:#010x})"
    )]
    ProtocolMismatch {
        /// The port path.
        path: String,
        /// Our version.
        host_version: u16,
        /// Our schema hash.
        host_schema: u32,
        /// The rig's version.
        rig_version: u16,
        /// The rig's schema hash.
        rig_schema: u32,
    },
    /// The rig has a number of axes other than 2.
    #[error("the rig on {path} reports {axes} axes; this host drives 2")]
    Axes {
        /// The port path.
        path: String,
        /// Reported axes.
        axes: u8,
    },
    /// The rig refused a control message.
    #[error("the rig refused {what}: {reason} (fault {fault}: {fault_text})")]
    Refused {
        /// The message.
        what: &'static str,
        /// The rig's reason.
        reason: &'static str,
        /// The rig's fault code.
        fault: u8,
        /// Its meaning.
        fault_text: &'static str,
    },
    /// A control message got no ACK.
    #[error("no ACK for {what} within {waited_ms} ms")]
    AckTimeout {
        /// The message.
        what: &'static str,
        /// How long we waited [ms].
        waited_ms: u64,
    },
    /// No port is open.
    #[error("not connected to {path}")]
    NotConnected {
        /// The port path.
        path: String,
    },
}

impl From<BridgeError> for RigIoError {
    fn from(e: BridgeError) -> Self {
        match e {
            BridgeError::Open { .. }
            | BridgeError::Io { .. }
            | BridgeError::NotConnected { .. } => RigIoError::Disconnected(e.to_string()),
            BridgeError::Refused { fault, .. } if fault != 0 => RigIoError::Fault {
                code: fault,
                text: e.to_string(),
            },
            _ => RigIoError::Other(e.to_string()),
        }
    }
}

enum ReaderEvent {
    Frame(Frame, Instant),
    Closed(String),
}

type SharedWriter = Arc<Mutex<Option<Box<dyn SerialPort>>>>;

struct Conn {
    rx: Receiver<ReaderEvent>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    decode: Arc<Mutex<DecodeStats>>,
}

impl Drop for Conn {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn reader_thread(
    mut port: Box<dyn SerialPort>,
    tx: Sender<ReaderEvent>,
    stop: Arc<AtomicBool>,
    decode: Arc<Mutex<DecodeStats>>,
) {
    let mut decoder = Decoder::new_unsynced();
    let mut buf = [0u8; 1024];
    let mut frames = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match port.read(&mut buf) {
            Ok(0) => {
                let _ = tx.send(ReaderEvent::Closed("end of file on the port".into()));
                return;
            }
            Ok(n) => {
                let at = Instant::now();
                decoder.push(&buf[..n], |f| frames.push(f));
                if let Ok(mut d) = decode.lock() {
                    *d = *decoder.stats();
                }
                for f in frames.drain(..) {
                    if tx.send(ReaderEvent::Frame(f, at)).is_err() {
                        return;
                    }
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::Interrupted | ErrorKind::WouldBlock
                ) => {}
            Err(e) => {
                let _ = tx.send(ReaderEvent::Closed(format!("{e} ({:?})", e.kind())));
                return;
            }
        }
    }
}

/// Sends ESTOP from any thread (a UI's e-stop button), through the rig's current port.
#[derive(Clone)]
pub struct EstopHandle {
    writer: SharedWriter,
    path: String,
}

impl EstopHandle {
    /// Writes ESTOP now (seq 0xFFFF). The rig latches fault 2 and goes to 0 V.
    pub fn estop(&self) -> Result<(), BridgeError> {
        write_frame(
            &self.writer,
            &self.path,
            &Frame::new(0xFFFF, Message::Estop),
            true,
        )
        .map(|_| ())
    }
}

/// Writes one frame, optionally preceded by a 0x00 that ends any partial frame at the receiver.
/// `Ok(false)` when the write timed out (frame dropped).
fn write_frame(
    writer: &SharedWriter,
    path: &str,
    frame: &Frame,
    leading_delimiter: bool,
) -> Result<bool, BridgeError> {
    let mut bytes = Vec::with_capacity(64);
    if leading_delimiter {
        bytes.push(0);
    }
    encode_frame(frame, &mut bytes);
    let mut guard = writer.lock().map_err(|_| BridgeError::Io {
        path: path.to_string(),
        message: "writer lock poisoned".into(),
    })?;
    let port = guard.as_mut().ok_or_else(|| BridgeError::NotConnected {
        path: path.to_string(),
    })?;
    match port.write_all(&bytes) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == ErrorKind::TimedOut => Ok(false),
        Err(e) => Err(BridgeError::Io {
            path: path.to_string(),
            message: format!("{e} ({:?})", e.kind()),
        }),
    }
}

struct Received {
    seq: u16,
    msg: SampleMsg,
    at: Instant,
}

struct LastSample {
    tick: u64,
    t_us: u64,
    at: Instant,
}

/// The rig over a serial port. See the module docs for threads, failures and reconnects.
pub struct SerialRig {
    path: String,
    cfg: SerialConfig,
    writer: SharedWriter,
    conn: Option<Conn>,
    state: LinkState,
    info: Option<RigInfo>,
    stats: LinkStats,
    /// Decode counters of closed connections.
    decode_base: DecodeStats,
    seq: SeqUnwrap,
    time: TimeUnwrap,
    origin: Option<(u64, u64)>,
    last: Option<LastSample>,
    to_answer: Option<(u16, Instant)>,
    /// Arrival of the newest sample, or the moment the session (re)started.
    last_arrival: Instant,
    host_seq: u16,
    samples: VecDeque<Received>,
    hello_ack: Option<HelloAck>,
    acks: VecDeque<(u16, Ack)>,
    handshake_started: Option<Instant>,
    last_hello: Option<Instant>,
    handshake_error: Option<BridgeError>,
    last_attempt: Option<Instant>,
    ever_up: bool,
    need_delimiter: bool,
    last_error: Option<String>,
    /// The host armed the rig and has not seen it disarm since.
    host_armed: bool,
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
            cfg,
            writer: Arc::new(Mutex::new(None)),
            conn: None,
            state: LinkState::Disconnected,
            info: None,
            stats: LinkStats::default(),
            decode_base: DecodeStats::default(),
            seq: SeqUnwrap::default(),
            time: TimeUnwrap::default(),
            origin: None,
            last: None,
            to_answer: None,
            last_arrival: Instant::now(),
            host_seq: 0,
            samples: VecDeque::new(),
            hello_ack: None,
            acks: VecDeque::new(),
            handshake_started: None,
            last_hello: None,
            handshake_error: None,
            last_attempt: None,
            ever_up: false,
            need_delimiter: true,
            last_error: None,
            host_armed: false,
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

    /// The link state, for a status display.
    pub fn link_state(&self) -> LinkState {
        self.state
    }

    /// What the rig reported in its last HELLO_ACK.
    pub fn rig_info(&self) -> Option<&RigInfo> {
        self.info.as_ref()
    }

    /// The link statistics, decode counters of all connections included.
    pub fn link_stats(&self) -> LinkStats {
        let mut s = self.stats.clone();
        s.decode = self.decode_totals();
        s
    }

    /// The figures of the latest sample (cheap, `Copy`: one trace row per tick).
    pub fn last_link_tick(&self) -> LinkTick {
        self.stats.last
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
        if let Some(c) = &self.conn
            && let Ok(cur) = c.decode.lock()
        {
            add_decode(&mut d, &cur);
        }
        d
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
        if let Some(c) = self.conn.take() {
            if let Ok(d) = c.decode.lock() {
                add_decode(&mut self.decode_base, &d);
            }
            drop(c);
            if count_disconnect {
                self.stats.disconnects += 1;
            }
        }
        if let Ok(mut w) = self.writer.lock() {
            *w = None;
        }
        if self.state != LinkState::Disconnected {
            self.last_error = Some(why.to_string());
        }
        self.state = LinkState::Disconnected;
        self.host_armed = false;
        self.to_answer = None;
        self.samples.clear();
        self.handshake_started = None;
    }

    fn lose(&mut self, why: String) {
        self.close(&why, true);
        self.last_attempt = Some(Instant::now());
    }

    /// Opens the port, starts the reader and sends HELLO (non-blocking beyond the open).
    fn open_port(&mut self) -> Result<(), BridgeError> {
        self.last_attempt = Some(Instant::now());
        let open_err = |e: serialport::Error| BridgeError::Open {
            path: self.path.clone(),
            message: e.to_string(),
        };
        let port = serialport::new(&self.path, self.cfg.baud)
            .timeout(secs(self.cfg.write_timeout_s))
            .open()
            .map_err(open_err)?;
        // Stale bytes from before we opened are of no use.
        let _ = port.clear(ClearBuffer::Input);
        let mut reader = port.try_clone().map_err(open_err)?;
        reader
            .set_timeout(secs(self.cfg.read_timeout_s))
            .map_err(open_err)?;
        let (tx, rx) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let decode = Arc::new(Mutex::new(DecodeStats::default()));
        let thread = {
            let (stop, decode) = (stop.clone(), decode.clone());
            std::thread::Builder::new()
                .name("serial-rig-reader".into())
                .spawn(move || reader_thread(reader, tx, stop, decode))
                .map_err(|e| BridgeError::Open {
                    path: self.path.clone(),
                    message: format!("cannot start the reader thread: {e}"),
                })?
        };
        if let Ok(mut w) = self.writer.lock() {
            *w = Some(port);
        }
        self.conn = Some(Conn {
            rx,
            stop,
            thread: Some(thread),
            decode,
        });
        self.state = LinkState::Handshaking;
        self.hello_ack = None;
        self.acks.clear();
        self.samples.clear();
        self.need_delimiter = true;
        self.handshake_started = Some(Instant::now());
        self.handshake_error = None;
        self.last_hello = Some(Instant::now());
        self.send(Message::Hello(Hello::CURRENT), self.host_seq)?;
        Ok(())
    }

    fn next_seq(&mut self) -> u16 {
        self.host_seq = self.host_seq.wrapping_add(1);
        self.host_seq
    }

    /// Writes a frame; a hard error drops the connection.
    fn send(&mut self, msg: Message, seq: u16) -> Result<(), BridgeError> {
        let frame = Frame::new(seq, msg);
        match write_frame(&self.writer, &self.path, &frame, self.need_delimiter) {
            Ok(true) => {
                self.need_delimiter = false;
                Ok(())
            }
            Ok(false) => {
                self.stats.write_timeouts += 1;
                // The frame may be half written: end it at the receiver with the next write.
                self.need_delimiter = true;
                Ok(())
            }
            Err(e) => {
                self.lose(e.to_string());
                Err(e)
            }
        }
    }

    /// Handles every event already waiting, without blocking.
    fn pump(&mut self) {
        loop {
            let ev = match &self.conn {
                None => return,
                Some(c) => c.rx.try_recv(),
            };
            match ev {
                Ok(ev) => self.dispatch(ev),
                Err(TryRecvError::Empty) => return,
                Err(TryRecvError::Disconnected) => {
                    self.lose("reader thread ended".into());
                    return;
                }
            }
        }
    }

    /// Waits up to `timeout` for one event and handles it. False on timeout or no connection.
    fn pump_wait(&mut self, timeout: Duration) -> bool {
        let ev = match &self.conn {
            None => return false,
            Some(c) => c.rx.recv_timeout(timeout),
        };
        match ev {
            Ok(ev) => {
                self.dispatch(ev);
                true
            }
            Err(RecvTimeoutError::Timeout) => false,
            Err(RecvTimeoutError::Disconnected) => {
                self.lose("reader thread ended".into());
                false
            }
        }
    }

    fn dispatch(&mut self, ev: ReaderEvent) {
        match ev {
            ReaderEvent::Closed(why) => self.lose(format!("port closed: {why}")),
            ReaderEvent::Frame(f, at) => match f.msg {
                Message::Sample(msg) => {
                    if matches!(self.state, LinkState::Up | LinkState::Stale) {
                        self.samples.push_back(Received {
                            seq: f.seq,
                            msg,
                            at,
                        });
                    }
                }
                Message::HelloAck(a) => {
                    self.hello_ack = Some(a);
                    if self.state == LinkState::Handshaking {
                        // The automatic path completes here; the blocking one checks the result.
                        let _ = self.accept_hello_ack();
                    }
                }
                Message::Ack(a) => {
                    self.acks.push_back((f.seq, a));
                    if self.acks.len() > 16 {
                        self.acks.pop_front();
                    }
                }
                // Host → rig types coming back (an echoing line) are ignored.
                _ => {}
            },
        }
    }

    fn accept_hello_ack(&mut self) -> Result<(), BridgeError> {
        let Some(a) = self.hello_ack else {
            return Ok(());
        };
        if a.result != HelloResult::Ok
            || a.protocol_version != PROTOCOL_VERSION
            || a.schema_hash != SCHEMA_HASH
        {
            let e = BridgeError::ProtocolMismatch {
                path: self.path.clone(),
                host_version: PROTOCOL_VERSION,
                host_schema: SCHEMA_HASH,
                rig_version: a.protocol_version,
                rig_schema: a.schema_hash,
            };
            self.close(&e.to_string(), false);
            self.last_error = Some(e.to_string());
            self.handshake_error = Some(e.clone());
            return Err(e);
        }
        if a.axes != 2 {
            let e = BridgeError::Axes {
                path: self.path.clone(),
                axes: a.axes,
            };
            self.close(&e.to_string(), false);
            self.last_error = Some(e.to_string());
            self.handshake_error = Some(e.clone());
            return Err(e);
        }
        self.info = Some(RigInfo::from_hello_ack(&a));
        self.state = LinkState::Up;
        self.handshake_started = None;
        self.seq = SeqUnwrap::default();
        self.time = TimeUnwrap::default();
        self.origin = None;
        self.last = None;
        self.to_answer = None;
        self.samples.clear();
        self.last_arrival = Instant::now();
        self.last_error = None;
        if self.ever_up {
            self.stats.reconnects += 1;
        }
        self.ever_up = true;
        Ok(())
    }

    fn wait_handshake(&mut self) -> Result<(), BridgeError> {
        let start = Instant::now();
        let timeout = secs(self.cfg.handshake_timeout_s);
        let mut last_hello = start;
        while self.state == LinkState::Handshaking {
            if let Some(_a) = self.hello_ack {
                return self.accept_hello_ack();
            }
            let now = Instant::now();
            if now >= start + timeout {
                let e = BridgeError::HandshakeTimeout {
                    path: self.path.clone(),
                    waited_ms: timeout.as_millis() as u64,
                };
                self.stats.failed_attempts += 1;
                self.close(&e.to_string(), false);
                return Err(e);
            }
            if now >= last_hello + Duration::from_millis(100) {
                last_hello = now;
                let seq = self.host_seq;
                self.send(Message::Hello(Hello::CURRENT), seq)?;
            }
            self.pump_wait(Duration::from_millis(10).min(start + timeout - now));
        }
        if let Some(e) = self.handshake_error.take() {
            return Err(e);
        }
        match self.state {
            LinkState::Up => Ok(()),
            _ => Err(match self.last_error.clone() {
                Some(message) => BridgeError::Io {
                    path: self.path.clone(),
                    message,
                },
                None => BridgeError::NotConnected {
                    path: self.path.clone(),
                },
            }),
        }
    }

    /// Sends a control message and waits for its ACK.
    fn control(&mut self, msg: Message) -> Result<Ack, BridgeError> {
        if !matches!(self.state, LinkState::Up | LinkState::Stale) {
            return Err(BridgeError::NotConnected {
                path: self.path.clone(),
            });
        }
        let what = msg.name();
        let t = msg.msg_type();
        let seq = self.next_seq();
        self.send(msg, seq)?;
        let start = Instant::now();
        let timeout = secs(self.cfg.ack_timeout_s);
        loop {
            if let Some(i) = self
                .acks
                .iter()
                .position(|(s, a)| *s == seq && a.acked_type == t)
                && let Some((_, a)) = self.acks.remove(i)
            {
                return Ok(a);
            }
            let now = Instant::now();
            if now >= start + timeout {
                return Err(BridgeError::AckTimeout {
                    what,
                    waited_ms: timeout.as_millis() as u64,
                });
            }
            if !self.pump_wait(start + timeout - now) && self.conn.is_none() {
                return Err(BridgeError::NotConnected {
                    path: self.path.clone(),
                });
            }
        }
    }

    fn refused(what: &'static str, a: &Ack) -> BridgeError {
        BridgeError::Refused {
            what,
            reason: a.result.text(),
            fault: a.fault,
            fault_text: fault::text(a.fault),
        }
    }

    /// Arms the rig (blocking up to the ACK timeout). The next `exchange` starts a new loop
    /// session: it answers nothing and returns the next sample.
    pub fn arm(&mut self) -> Result<(), BridgeError> {
        let a = self.control(Message::Arm)?;
        if a.result != AckResult::Ok {
            return Err(Self::refused("ARM", &a));
        }
        self.host_armed = true;
        // Samples that came in while waiting are received, not lost: account, don't answer.
        while let Some(r) = self.samples.pop_front() {
            self.account(&r, 0);
        }
        self.to_answer = None;
        self.last_arrival = Instant::now();
        if self.state == LinkState::Stale {
            self.state = LinkState::Up;
        }
        Ok(())
    }

    /// Disarms the rig: 0 V, no fault (blocking up to the ACK timeout).
    pub fn disarm(&mut self) -> Result<(), BridgeError> {
        self.host_armed = false;
        self.control(Message::Disarm).map(|_| ())
    }

    /// Clears a latched fault; the rig stays disarmed (blocking up to the ACK timeout).
    pub fn fault_clear(&mut self) -> Result<(), BridgeError> {
        self.control(Message::FaultClear).map(|_| ())
    }

    /// FAULT_CLEAR then ARM: the explicit way back after a fault, a stale link or a reconnect.
    pub fn rearm(&mut self) -> Result<(), BridgeError> {
        self.fault_clear()?;
        self.arm()
    }

    /// Sends ESTOP now, without waiting: the rig latches fault 2 at once and the next `exchange`
    /// returns [`RigIoError::Fault`].
    pub fn estop(&mut self) -> Result<(), BridgeError> {
        let seq = self.next_seq();
        self.send(Message::Estop, seq)
    }

    fn resend_hello_if_due(&mut self) {
        if self
            .last_hello
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            self.last_hello = Some(Instant::now());
            let seq = self.host_seq;
            let _ = self.send(Message::Hello(Hello::CURRENT), seq);
        }
    }

    fn maybe_auto_reconnect(&mut self) {
        if !self.cfg.auto_reconnect {
            return;
        }
        let due = self
            .last_attempt
            .is_none_or(|t| t.elapsed() >= secs(self.cfg.reconnect_interval_s));
        if !due {
            return;
        }
        if let Err(e) = self.open_port() {
            self.stats.failed_attempts += 1;
            self.last_error = Some(e.to_string());
        }
    }

    fn down_error(&self) -> RigIoError {
        let why = self
            .last_error
            .clone()
            .unwrap_or_else(|| "not connected".to_string());
        match self.state {
            LinkState::Handshaking => RigIoError::Disconnected(format!(
                "{}: reconnecting, waiting for HELLO_ACK ({why})",
                self.path
            )),
            _ => RigIoError::Disconnected(format!("{}: {why}", self.path)),
        }
    }

    /// Book-keeps one received sample (gaps, jitter, RTT, rig misses).
    fn account(&mut self, r: &Received, skipped: u32) -> (u64, u64) {
        let tick = self.seq.unwrap(r.seq);
        let t_us = self.time.unwrap(r.msg.t_us);
        let dt_us = self.info.map_or(2500.0, |i| i.dt_s * 1e6);
        let mut lt = LinkTick {
            skipped,
            rig_cmd_missed: r.msg.status.has(Status::CMD_MISSED),
            ..LinkTick::default()
        };
        if let Some(prev) = &self.last {
            let dtick = tick.saturating_sub(prev.tick);
            if dtick > 1 {
                self.stats.seq_gaps += 1;
                self.stats.samples_lost += dtick - 1;
                lt.gap = (dtick - 1) as u32;
            }
            if dtick >= 1 {
                let rig_dt = t_us.saturating_sub(prev.t_us) as f64;
                let host_dt = r.at.saturating_duration_since(prev.at).as_secs_f64() * 1e6;
                let aj = (host_dt - rig_dt).abs().round() as u64;
                let rj = (rig_dt - dt_us * dtick as f64).abs().round() as u64;
                self.stats.arrival_jitter.record(aj);
                self.stats.rig_jitter.record(rj);
                lt.arrival_jitter_us = aj as u32;
                lt.rig_jitter_us = rj as u32;
            }
        }
        if r.msg.cmd_latency_us != NO_LATENCY {
            self.stats.rtt.record(u64::from(r.msg.cmd_latency_us));
            lt.rtt_us = Some(u32::from(r.msg.cmd_latency_us));
        }
        if lt.rig_cmd_missed {
            self.stats.rig_missed_commands += 1;
        }
        self.stats.rig_missed_total = r.msg.missed_commands;
        self.stats.samples += 1;
        lt.answer_us = self.stats.last.answer_us;
        self.stats.last = lt;
        self.last = Some(LastSample {
            tick,
            t_us,
            at: r.at,
        });
        self.last_arrival = r.at;
        (tick, t_us)
    }

    fn deliver(&mut self) -> Option<Result<Sample, RigIoError>> {
        let n = self.samples.len();
        if n == 0 {
            return None;
        }
        let mut newest = None;
        let mut i = 0;
        while let Some(r) = self.samples.pop_front() {
            let skipped = if i + 1 == n { (n - 1) as u32 } else { 0 };
            let (tick, t_us) = self.account(&r, skipped);
            newest = Some((r, tick, t_us));
            i += 1;
        }
        self.stats.samples_skipped += (n - 1) as u64;
        let (r, tick, t_us) = newest?;
        let info = self.info?;
        let (tick0, t0) = *self.origin.get_or_insert((tick, t_us));
        let sample = to_io_sample(
            &info,
            &r.msg,
            tick.saturating_sub(tick0),
            t_us.saturating_sub(t0) as f64 * 1e-6,
        );
        if r.msg.fault != fault::NONE {
            self.to_answer = None;
            self.host_armed = false;
            return Some(Err(RigIoError::Fault {
                code: r.msg.fault,
                text: fault::text(r.msg.fault).to_string(),
            }));
        }
        // Armed by us, disarmed without a fault: another HELLO, or the rig rebooted.
        if self.host_armed && !sample.status.armed {
            self.host_armed = false;
            self.to_answer = None;
            return Some(Err(RigIoError::Other(format!(
                "{}: the rig disarmed without a fault (rebooted, or another host said HELLO); \
                 re-arm explicitly",
                self.path
            ))));
        }
        // The host checks the soft limits too: a rig that should have tripped and did not.
        if sample.status.armed {
            for axis in 0..2 {
                let [lo, hi] = info.limits_m[axis];
                if sample.y_m[axis] < lo || sample.y_m[axis] > hi {
                    let seq = self.next_seq();
                    let _ = self.send(Message::Disarm, seq);
                    self.to_answer = None;
                    self.host_armed = false;
                    let code = if axis == 0 {
                        fault::SOFT_LIMIT_M1
                    } else {
                        fault::SOFT_LIMIT_M2
                    };
                    return Some(Err(RigIoError::Fault {
                        code,
                        text: format!(
                            "host-side check: axis {axis} at {:.4} m is outside [{lo:.4}, {hi:.4}] m \
                             and the rig did not trip; DISARM sent",
                            sample.y_m[axis]
                        ),
                    }));
                }
            }
        }
        self.to_answer = Some((r.seq, r.at));
        Some(Ok(sample))
    }
}

impl RigIo for SerialRig {
    fn dt_s(&self) -> f64 {
        self.info.map_or(0.0025, |i| i.dt_s)
    }

    fn recover(&mut self) -> Result<(), RigIoError> {
        SerialRig::rearm(self).map_err(|e| RigIoError::Other(e.to_string()))
    }

    fn is_clock_master(&self) -> bool {
        true
    }

    fn link(&self) -> Option<crate::io::LinkInfo> {
        use crate::io::LinkHealth;
        let last = self.stats.last;
        Some(crate::io::LinkInfo {
            health: match self.state {
                LinkState::Disconnected => LinkHealth::Disconnected,
                LinkState::Handshaking => LinkHealth::Handshaking,
                LinkState::Up => LinkHealth::Up,
                LinkState::Stale => LinkHealth::Stale,
            },
            rtt_us: last.rtt_us,
            jitter_us: last.arrival_jitter_us,
            frame_errors: self.decode_totals().errors(),
            samples_lost: self.stats.samples_lost,
            reconnects: self.stats.reconnects,
            missed_deadlines: self.stats.missed_deadlines(),
        })
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        self.pump();
        if self.state == LinkState::Handshaking
            && self.hello_ack.is_none()
            && self
                .handshake_started
                .is_some_and(|t| t.elapsed() >= secs(self.cfg.handshake_timeout_s))
        {
            self.stats.failed_attempts += 1;
            self.close("handshake timed out", false);
        }
        match self.state {
            LinkState::Disconnected => {
                self.maybe_auto_reconnect();
                self.pump();
                if self.state != LinkState::Up {
                    return Err(self.down_error());
                }
            }
            LinkState::Handshaking => {
                self.resend_hello_if_due();
                return Err(self.down_error());
            }
            LinkState::Up | LinkState::Stale => {}
        }
        let info = self.info.ok_or_else(|| self.down_error())?;
        if let Some((seq, arrived)) = self.to_answer.take() {
            let mv = info.command_mv(&command.volts);
            self.send(Message::Cmd(super::codec::Cmd { volts_mv: mv }), seq)
                .map_err(RigIoError::from)?;
            self.stats.commands_sent += 1;
            let answer = arrived.elapsed();
            let answer_us = answer.as_micros() as u64;
            self.stats.answer.record(answer_us);
            self.stats.last.answer_us = answer_us as u32;
            if answer.as_secs_f64() > self.cfg.answer_budget_s {
                self.stats.late_answers += 1;
            }
        }
        let stale = secs(self.cfg.stale_after_s);
        let deadline = if self.state == LinkState::Stale {
            Instant::now() + stale
        } else {
            self.last_arrival + stale
        };
        loop {
            if let Some(r) = self.deliver() {
                if self.state == LinkState::Stale {
                    self.state = LinkState::Up;
                }
                return r;
            }
            if self.conn.is_none() {
                return Err(self.down_error());
            }
            let now = Instant::now();
            if now >= deadline {
                // Last look: a descheduled host may find samples already waiting.
                self.pump();
                if let Some(r) = self.deliver() {
                    if self.state == LinkState::Stale {
                        self.state = LinkState::Up;
                    }
                    return r;
                }
                if self.conn.is_none() {
                    return Err(self.down_error());
                }
                let elapsed_ms = now
                    .saturating_duration_since(self.last_arrival)
                    .as_secs_f64()
                    * 1e3;
                if self.state != LinkState::Stale {
                    self.stats.stale_events += 1;
                    self.state = LinkState::Stale;
                    // 0 V now, even if only the rig → host direction is dead.
                    self.host_armed = false;
                    let seq = self.next_seq();
                    let _ = self.send(Message::Disarm, seq);
                }
                self.to_answer = None;
                return Err(RigIoError::LinkStale {
                    elapsed_ms,
                    limit_ms: self.cfg.stale_after_s * 1e3,
                });
            }
            self.pump_wait(deadline - now);
        }
    }
}

impl Drop for SerialRig {
    fn drop(&mut self) {
        // Leave the rig at 0 V when the host goes away in order.
        if matches!(self.state, LinkState::Up | LinkState::Stale) {
            let seq = self.next_seq();
            let _ = self.send(Message::Disarm, seq);
        }
        self.close("dropped", false);
    }
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(if s.is_finite() && s > 0.0 { s } else { 0.0 })
}

fn add_decode(into: &mut DecodeStats, d: &DecodeStats) {
    into.frames += d.frames;
    into.cobs_errors += d.cobs_errors;
    into.crc_errors += d.crc_errors;
    into.length_errors += d.length_errors;
    into.unknown_type += d.unknown_type;
    into.field_errors += d.field_errors;
    into.oversize += d.oversize;
    into.unsynced_bytes += d.unsynced_bytes;
}
