//! The rig I/O capability that the loop talks to (docs/design.md §3).
//!
//! A law never knows which implementation it is talking to: the rapier scene, the linear or ARX
//! reference plant (crate `sim`), or the physical rig over the serial bridge.
//!
//! # Timing contract
//! One call of [`RigIo::exchange`] is one tick of period [`RigIo::dt_s`]:
//!
//! * The first call returns sample 0, taken at rest at t = 0, and applies nothing yet.
//! * Call k ≥ 1 passes the command computed from sample k − 1. The implementation holds that command
//!   and applies it from tick k on, for one whole tick (zero-order hold); over the interval
//!   [t(k − 1), t(k)] it applies the command it was handed at call k − 1. It then returns sample k.
//!
//! So a command computed from sample k first acts on the interval [t(k+1), t(k+2)] and first shows in
//! sample k + 2: one sample of computation delay on top of the ARX model's own one-sample delay.
//! This is the paper's d = 2, exactly as on the physical rig where the rig's timer is the clock
//! master and the host answers each sample with the command for the next tick.

use thiserror::Error;

/// Number of actuated axes of the rig: the main mass M1 and the secondary mass M2.
pub const AXES: usize = 2;

/// The paper's rig ticks at 400 Hz [Hz]: the rate of the loop, the simulated plants, the models
/// of Table 1 and the bridge; [`protocol::RATE_HZ`] (the one definition, which the firmware
/// shares) as an `f64`. A rig reports its own rate in its handshake; code that talks to one uses
/// [`RigIo::dt_s`].
pub const RATE_HZ: f64 = protocol::RATE_HZ as f64;

/// The tick period of the paper's rig [s]: 1 / [`RATE_HZ`] = 2.5 ms.
pub const TICK_S: f64 = 1.0 / RATE_HZ;

/// Ticks in one second of the paper's rig: [`RATE_HZ`] as a count (400).
pub const TICKS_PER_S: u64 = protocol::RATE_HZ as u64;

/// A value per axis: index 0 is the main mass (M1), index 1 the secondary mass (M2).
pub type Axes = [f64; AXES];

/// The command a law sends: one voltage per motor, in volts, for the next tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// Motor voltages [V]. The rig clamps and quantises them (DAC); the sample reports what it
    /// actually applied.
    pub volts: Axes,
}

impl Command {
    /// Zero volts on both motors.
    pub const ZERO: Command = Command { volts: [0.0; AXES] };
}

/// Health of the rig as reported with each sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RigStatus {
    /// A latched rig-side fault code (0 = none). See `docs/protocol.md` for the codes.
    pub fault_code: u8,
    /// Whether the rig is armed (the output stage follows commands). Simulated rigs are always armed.
    pub armed: bool,
    /// Per axis: the mass touches its end stop.
    pub end_stop: [bool; AXES],
    /// `rig_missed_cmds`: commands the rig expected but did not receive in time, as the rig
    /// counts them (cumulative since the rig booted; 0 for simulated rigs).
    pub missed_cmds: u32,
    /// `rig_late_ticks`: the rig's ticks whose processing started more than half a period after
    /// schedule, as the rig counts them (cumulative since the rig booted; 0 for simulated rigs).
    pub late_ticks: u32,
}

/// What the rig measured at one tick: what a controller sees.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Tick index, starting at 0.
    pub tick: u64,
    /// Rig time [s] at which the sample was taken.
    pub t_s: f64,
    /// Measured positions [m], quantised by the encoders, positive up, zero at the position where
    /// the rig booted (the static equilibrium for the simulated rigs).
    pub y_m: Axes,
    /// The voltages [V] actually applied over the interval that ended at this sample, after the
    /// rig's clamp and DAC quantisation. This is u(k − 1) of the ARX regressor.
    pub applied_v: Axes,
    /// Rig health.
    pub status: RigStatus,
}

/// The true physical state of a simulated plant, for traces (never seen by a law).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrueState {
    /// True positions [m] relative to the static equilibrium, positive up.
    pub x_m: Axes,
    /// True velocities [m/s].
    pub v_m_per_s: Axes,
    /// Eccentric wheel angles [rad].
    pub wheel_angle_rad: Axes,
    /// Disturbance force on each mass [N] over the last tick (wheel reaction or random excitation).
    pub disturbance_n: Axes,
}

/// The state of the link to a physical rig: the protocol's host-side vocabulary, re-exported so
/// code above the bridge names it from here (one enum, [`protocol::LinkState`]).
pub use protocol::LinkState;

/// The link's health at one tick, for traces and the status line (physical rigs only). The
/// counters are the host's, cumulative over the session; their names are those of
/// docs/design.md §11 ("Timing vocabulary").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkInfo {
    /// The link's state.
    pub health: LinkState,
    /// Round trip measured by the rig for the command that started at this tick [µs], if any.
    pub rtt_us: Option<u32>,
    /// Arrival jitter of this sample against the rig's tick interval [µs].
    pub jitter_us: u32,
    /// The host's whole answer to this sample: from its arrival (decoded) to its command
    /// handed to the port, the law's compute included [µs]; `None` when the host did not
    /// answer this sample (yet).
    pub answer_us: Option<u32>,
    /// `frame_errors`: frames rejected so far (CRC, length, COBS, unknown type).
    pub frame_errors: u64,
    /// `link_lost_samples`: samples lost on the link so far (sequence gaps).
    pub link_lost_samples: u64,
    /// Reconnections so far.
    pub reconnects: u64,
    /// `host_late_ticks`: samples the host answered after its answer budget, or never answered
    /// because a newer one was already waiting, so far.
    pub host_late_ticks: u64,
    /// The rig's watchdog (HELLO_ACK `watchdog_ticks` × the tick period) [µs]; 0 before the
    /// first handshake.
    pub watchdog_us: u64,
    /// The host's stale time: no sample for this long stops the law [µs].
    pub stale_us: u64,
}

/// The link statistics of a whole session with a rig behind a serial link, as numbers: what
/// `rig run` writes into `metrics.json` as `link`. Counter names are those of docs/design.md
/// §11 ("Timing vocabulary"); every duration carries its unit in its name.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LinkSummary {
    /// SAMPLE frames received.
    pub samples: u64,
    /// CMD frames sent.
    pub commands_sent: u64,
    /// `host_late_ticks` = `host_late_answers` + `host_skipped_samples`.
    pub host_late_ticks: u64,
    /// Answers written after the host's answer budget.
    pub host_late_answers: u64,
    /// Samples never answered because a newer one was already waiting.
    pub host_skipped_samples: u64,
    /// `rig_missed_cmds` of the last SAMPLE received (the rig's count since it booted).
    pub rig_missed_cmds: u64,
    /// `rig_late_ticks` of the last SAMPLE received (the rig's count since it booted).
    pub rig_late_ticks: u64,
    /// Samples lost on the link (sequence gaps).
    pub link_lost_samples: u64,
    /// Frames the host's decoder rejected.
    pub frame_errors: u64,
    /// Times the link went stale.
    pub stale_events: u64,
    /// Times the port was lost.
    pub disconnects: u64,
    /// Re-handshakes after a disconnect.
    pub reconnects: u64,
    /// Round trips the rig measured (commands that started on time).
    pub rtt_count: u64,
    /// Median rig-measured round trip [µs].
    pub rtt_median_us: u64,
    /// 99th percentile of the round trip [µs].
    pub rtt_p99_us: u64,
    /// Longest round trip [µs].
    pub rtt_max_us: u64,
    /// Median of the host's whole answer (a sample's arrival to its command handed to the
    /// port) [µs].
    pub host_answer_median_us: u64,
    /// 99th percentile of the host's whole answer [µs].
    pub host_answer_p99_us: u64,
    /// Longest host answer [µs].
    pub host_answer_max_us: u64,
    /// The rig's watchdog [ticks] (HELLO_ACK).
    pub watchdog_ticks: u32,
    /// The rig's watchdog [ms].
    pub watchdog_ms: f64,
    /// The host's stale time [ms].
    pub stale_ms: f64,
}

/// Errors a rig can report to the loop. The loop stops the law on any of them.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RigIoError {
    /// No sample arrived within the stale-link timeout.
    #[error("link stale: no sample from the rig for {elapsed_ms:.1} ms (limit {limit_ms:.1} ms)")]
    LinkStale {
        /// Time since the last sample [ms].
        elapsed_ms: f64,
        /// The stale limit [ms].
        limit_ms: f64,
    },
    /// The link to the rig is gone (port closed, unplugged).
    #[error("rig disconnected: {0}")]
    Disconnected(String),
    /// The rig reports a latched fault.
    #[error("rig fault {code}: {text}")]
    Fault {
        /// Fault code (see `docs/protocol.md`).
        code: u8,
        /// Human-readable meaning of the code.
        text: String,
    },
    /// The plant's numerical state became invalid (a simulated plant only).
    #[error("plant state invalid: {0}")]
    InvalidState(String),
    /// Any other I/O problem, with its description.
    #[error("rig I/O: {0}")]
    Other(String),
    /// The host was told to stop (Ctrl-C or SIGTERM during `rig run`): the law stops, the rig
    /// is disarmed.
    #[error("interrupted: {0}")]
    Interrupted(String),
}

/// The end codes a trace's last row carries when the rig stopped a run (`rig_fault_code`,
/// docs/protocol.md §10): the rig's own fault code (1–255) when it reported one, else one of
/// these host-side codes (≥ 256, so they never collide with a rig's), for ends the host detected.
pub mod end_code {
    /// No sample within the host's stale time ([`super::RigIoError::LinkStale`]).
    pub const LINK_STALE: u16 = 256;
    /// The port is gone, or a reconnect has not completed
    /// ([`super::RigIoError::Disconnected`]).
    pub const DISCONNECTED: u16 = 257;
    /// The host was interrupted: Ctrl-C or SIGTERM ([`super::RigIoError::Interrupted`]).
    pub const INTERRUPTED: u16 = 258;
    /// A simulated plant's state became invalid ([`super::RigIoError::InvalidState`]).
    pub const PLANT_INVALID: u16 = 259;
    /// Any other I/O error of the rig ([`super::RigIoError::Other`]).
    pub const OTHER: u16 = 260;
}

impl RigIoError {
    /// The end code of a run this error stopped ([`end_code`]): a rig fault's own code, else a
    /// host-side code ≥ 256. A fault with code 0 (never sent by a rig) reads as
    /// [`end_code::OTHER`].
    pub fn end_code(&self) -> u16 {
        match self {
            RigIoError::Fault { code, .. } if *code != 0 => u16::from(*code),
            RigIoError::Fault { .. } | RigIoError::Other(_) => end_code::OTHER,
            RigIoError::LinkStale { .. } => end_code::LINK_STALE,
            RigIoError::Disconnected(_) => end_code::DISCONNECTED,
            RigIoError::Interrupted(_) => end_code::INTERRUPTED,
            RigIoError::InvalidState(_) => end_code::PLANT_INVALID,
        }
    }

    /// A word for the end, for a trace's `event` column: `watchdog`, `estop`, `soft_limit_m1`,
    /// `soft_limit_m2`, `encoder`, `driver`, `estop_button`, `fault_N` (other rig codes),
    /// `link_stale`, `disconnected`, `interrupted`, `plant_invalid`, `other`.
    pub fn end_name(&self) -> String {
        match self.end_code() {
            1 => "watchdog".into(),
            2 => "estop".into(),
            3 => "soft_limit_m1".into(),
            4 => "soft_limit_m2".into(),
            5 => "encoder".into(),
            6 => "driver".into(),
            7 => "estop_button".into(),
            end_code::LINK_STALE => "link_stale".into(),
            end_code::DISCONNECTED => "disconnected".into(),
            end_code::INTERRUPTED => "interrupted".into(),
            end_code::PLANT_INVALID => "plant_invalid".into(),
            end_code::OTHER => "other".into(),
            c => format!("fault_{c}"),
        }
    }

    /// What to try next after this error stopped a run: one or two sentences for a user at the
    /// rig, naming the command that checks or clears it (`rig doctor`, `--clear-fault`,
    /// docs/real-rig.md's troubleshooting table). Keyed by [`RigIoError::end_code`].
    pub fn advice(&self) -> &'static str {
        match self.end_code() {
            1 => {
                "the rig got no command for its whole watchdog (4 ticks = 10 ms by default): the \
                 host answered too late. Check the machine with `rig doctor --port PORT` (real-time \
                 priority, USB adapter latency_timer, CPU governor), close CPU-heavy programs, then \
                 rerun with --clear-fault."
            }
            2 => {
                "an ESTOP message stopped the rig (the viewer's E-stop, or another program on the \
                 port). Make the rig safe, then rerun with --clear-fault."
            }
            3 | 4 => {
                "a mass left its soft travel limits while armed: lower the reference or the gains, \
                 check the encoder sign (`rig commission` writes it into the rig file), move the \
                 mass back to mid-travel, then rerun with --clear-fault."
            }
            5 => "the rig's firmware saw an encoder error: check the encoder cable and its supply.",
            6 => {
                "the motor driver reported a fault (over-current or over-temperature): let it \
                 cool, check the motor wiring and the supply, then rerun with --clear-fault."
            }
            7 => {
                "the e-stop button on the rig was pressed: make the rig safe, release the button, \
                 then rerun with --clear-fault."
            }
            0x80..=0xFF => {
                "a firmware-specific fault (docs/firmware.md lists the codes: 0x80/0x81 are the \
                 end-stop switches of M1/M2): fix its cause, then rerun with --clear-fault."
            }
            end_code::LINK_STALE => {
                "no sample arrived for the stale time: the rig stopped sending or the link stalled \
                 (USB adapter latency_timer, a loose cable, the rig reset, a host descheduled for \
                 20 ms). Run `rig doctor --port PORT`; if the rig reset, rerun."
            }
            end_code::DISCONNECTED => {
                "the port went away (cable unplugged, the rig reset or powered off, the emulator \
                 ended). Plug it back and rerun; name the port by /dev/serial/by-id/… so it is \
                 found again under a new /dev/ttyUSB number."
            }
            end_code::INTERRUPTED => "the run was interrupted (Ctrl-C or SIGTERM): nothing to fix.",
            end_code::PLANT_INVALID => {
                "the simulated plant's state became invalid (it diverged): lower the gains or \
                 check the scenario's [plant] section."
            }
            _ => "an I/O error of the port: check the port (`rig doctor --port PORT`) and rerun.",
        }
    }
}

/// What to try after the rig's watchdog (fault 1) stopped a run, told apart by what the host saw
/// over the session ([`LinkSummary`]): a host that answered late (`host_late_ticks` > 0) is the
/// machine's fault; a host that answered every sample in time while the rig still missed its
/// commands means the commands were lost or delayed on the way (the link's own errors, the USB
/// adapter's latency_timer, a broken RX wire, the rig's receive path).
pub fn watchdog_advice(link: &LinkSummary) -> String {
    if link.host_late_ticks > 0 {
        format!(
            "the rig got no command for its whole watchdog ({} ticks = {:.1} ms), and the host \
             answered {} sample(s) late over the session (host_late_ticks): this machine did not \
             keep the pace. Check it with `rig doctor --port PORT` (real-time priority, USB \
             adapter latency_timer, CPU governor), close CPU-heavy programs, then rerun with \
             --clear-fault.",
            link.watchdog_ticks, link.watchdog_ms, link.host_late_ticks
        )
    } else if link.frame_errors > 0 || link.link_lost_samples > 0 {
        format!(
            "the rig got no command for its whole watchdog ({} ticks = {:.1} ms) although the \
             host answered every sample in time (host_late_ticks 0): the link corrupted or lost \
             frames (frame_errors {}, link_lost_samples {}). Check the cable and the baud rate, \
             and the USB adapter with `rig doctor --port PORT`, then rerun with --clear-fault.",
            link.watchdog_ticks, link.watchdog_ms, link.frame_errors, link.link_lost_samples
        )
    } else {
        format!(
            "the rig got no command for its whole watchdog ({} ticks = {:.1} ms) although the \
             host answered every sample in time (host_late_ticks 0) and saw no link error: the \
             commands were lost or held on the way to the rig (its RX wire, the USB adapter's \
             latency_timer, the rig's receive path). Check with `rig doctor --port PORT` and the \
             cable, then rerun with --clear-fault.",
            link.watchdog_ticks, link.watchdog_ms
        )
    }
}

/// The capability the 400 Hz loop needs from a rig. See the module docs for the timing contract.
pub trait RigIo {
    /// Tick period [s]. [`TICK_S`] (400 Hz) for the paper's rig.
    fn dt_s(&self) -> f64;

    /// Hands over the command computed from the previous sample and returns the next sample.
    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError>;

    /// Hands over the command computed from the last sample *now*, ahead of the next
    /// [`RigIo::exchange`] (which then sends nothing new). [`crate::ControlLoop`] calls it right
    /// after the law, before the recorder, so that a rig behind a link gets its answer as early
    /// as possible: the recorder, the viewer's stores and a shadow twin are then off the
    /// deadline's path. A no-op for simulated plants, whose `exchange` applies the command at the
    /// same virtual instant either way (traces are unchanged).
    fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
        let _ = command;
        Ok(())
    }

    /// The true state of a simulated plant, for traces. `None` for a physical rig.
    fn true_state(&self) -> Option<TrueState> {
        None
    }

    /// The link's health, for a rig behind a serial link. `None` for simulated plants.
    fn link(&self) -> Option<LinkInfo> {
        None
    }

    /// The link statistics of the session so far, for a rig behind a serial link (more work
    /// than [`RigIo::link`]: quantiles of histograms; call it once, at the end). `None` for
    /// simulated plants.
    fn link_summary(&self) -> Option<LinkSummary> {
        None
    }

    /// The positions [m] a shadow twin (a simulator run in lockstep on the applied voltages)
    /// predicts for the last sample. `None` without a twin.
    fn shadow_m(&self) -> Option<Axes> {
        None
    }

    /// Brings a rig that stopped (a latched fault, a stale link, a reconnect) back to a state in
    /// which exchanges work again: for the serial rig, FAULT_CLEAR then ARM. A no-op for
    /// simulated plants.
    fn recover(&mut self) -> Result<(), RigIoError> {
        Ok(())
    }

    /// True when the rig's own timer is the clock master (a physical rig): `exchange` waits for
    /// its next sample, so callers must not pace the loop themselves. False for simulated plants
    /// (virtual time).
    fn is_clock_master(&self) -> bool {
        false
    }

    /// Spends up to `wait` without a tick, before the loop's first exchange, while the rig is not
    /// armed (the viewer holds its first exchange until the window has started). A rig behind a
    /// link reads what it sends meanwhile (its disarmed samples) and discards it, so that nothing
    /// backs up in the link and the first exchange answers a sample that arrives after it; it
    /// answers nothing and arms nothing. On a rig the host has armed it is an error (nothing
    /// would answer its watchdog). Default: sleeps `wait` (a simulated plant has nothing to read).
    fn idle(&mut self, wait: std::time::Duration) -> Result<(), RigIoError> {
        std::thread::sleep(wait);
        Ok(())
    }
}

/// `RigIo` for a pointer to a rig: every method forwards to the rig.
macro_rules! forward_rig_io {
    ($($pointer:ty),*) => {$(
        impl<T: RigIo + ?Sized> RigIo for $pointer {
            fn dt_s(&self) -> f64 {
                (**self).dt_s()
            }
            fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
                (**self).exchange(command)
            }
            fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
                (**self).submit(command)
            }
            fn true_state(&self) -> Option<TrueState> {
                (**self).true_state()
            }
            fn link(&self) -> Option<LinkInfo> {
                (**self).link()
            }
            fn link_summary(&self) -> Option<LinkSummary> {
                (**self).link_summary()
            }
            fn shadow_m(&self) -> Option<Axes> {
                (**self).shadow_m()
            }
            fn recover(&mut self) -> Result<(), RigIoError> {
                (**self).recover()
            }
            fn is_clock_master(&self) -> bool {
                (**self).is_clock_master()
            }
            fn idle(&mut self, wait: std::time::Duration) -> Result<(), RigIoError> {
                (**self).idle(wait)
            }
        }
    )*};
}

forward_rig_io!(&mut T, Box<T>);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn end_codes_keep_the_rigs_fault_codes_and_put_the_hosts_above_them() {
        let fault = |code| RigIoError::Fault {
            code,
            text: String::new(),
        };
        // The rig's codes (docs/protocol.md §10) pass through unchanged.
        for code in 1..=255u8 {
            assert_eq!(fault(code).end_code(), u16::from(code));
        }
        assert_eq!(fault(1).end_name(), "watchdog");
        assert_eq!(fault(2).end_name(), "estop");
        assert_eq!(fault(200).end_name(), "fault_200");
        let stale = RigIoError::LinkStale {
            elapsed_ms: 20.0,
            limit_ms: 20.0,
        };
        assert_eq!(stale.end_code(), 256);
        assert_eq!(stale.end_name(), "link_stale");
        assert_eq!(RigIoError::Disconnected("x".into()).end_code(), 257);
        assert_eq!(RigIoError::Interrupted("x".into()).end_code(), 258);
        assert_eq!(RigIoError::InvalidState("x".into()).end_code(), 259);
        assert_eq!(RigIoError::Other("x".into()).end_code(), 260);
        assert_eq!(fault(0).end_code(), 260);
    }

    #[test]
    fn every_end_says_what_to_try_next() {
        let fault = |code| RigIoError::Fault {
            code,
            text: String::new(),
        };
        // The fixes a user needs: the rig's faults are cleared with --clear-fault, a late host
        // is checked with `rig doctor`.
        assert!(fault(1).advice().contains("rig doctor"));
        for code in [1, 2, 3, 4, 6, 7, 0x80] {
            assert!(fault(code).advice().contains("--clear-fault"), "{code}");
        }
        assert!(fault(7).advice().contains("button"));
        // The watchdog's advice tells a late host from commands lost on the way.
        let mut l = LinkSummary {
            watchdog_ticks: 4,
            watchdog_ms: 10.0,
            ..Default::default()
        };
        let lost = watchdog_advice(&l);
        assert!(
            lost.contains("host_late_ticks 0") && lost.contains("on the way"),
            "{lost}"
        );
        assert!(!lost.contains("did not keep the pace"), "{lost}");
        l.frame_errors = 3;
        let corrupt = watchdog_advice(&l);
        assert!(
            corrupt.contains("frame_errors 3") && corrupt.contains("baud"),
            "{corrupt}"
        );
        l.host_late_ticks = 12;
        let late = watchdog_advice(&l);
        assert!(
            late.contains("12 sample(s) late") && late.contains("did not keep the pace"),
            "{late}"
        );
        for a in [&lost, &corrupt, &late] {
            assert!(
                a.contains("rig doctor") && a.contains("4 ticks = 10.0 ms"),
                "{a}"
            );
        }
        let stale = RigIoError::LinkStale {
            elapsed_ms: 20.0,
            limit_ms: 20.0,
        };
        assert!(stale.advice().contains("rig doctor"));
        assert!(
            RigIoError::Disconnected("x".into())
                .advice()
                .contains("/dev/serial/by-id")
        );
        // No two ends share advice unless they share the cause.
        assert_ne!(fault(1).advice(), stale.advice());
        assert_ne!(fault(2).advice(), fault(7).advice());
    }

    #[test]
    fn the_tick_is_two_and_a_half_milliseconds() {
        assert_eq!(TICK_S, 0.0025);
        assert_eq!(1.0 / TICK_S, RATE_HZ);
    }
}
