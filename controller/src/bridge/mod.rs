//! The serial bridge to the physical rig (docs/design.md §11; `docs/protocol.md` is the normative
//! description of the wire protocol).
//!
//! The wire format and both state machines live in the `no_std` crate `protocol`, which the
//! firmware embeds unchanged; they are re-exported here:
//! * [`codec`]: messages, COBS framing, CRC-16/IBM-3740 and the streaming [`codec::Decoder`];
//! * [`rig_side`]: the rig's half of the protocol ([`RigSide`]);
//! * [`host`]: the host's half as a sans-IO session ([`HostSession`]);
//! * [`link`]: host-side bookkeeping ([`RigInfo`], [`LinkStats`], [`LinkTick`], [`LinkState`]) and
//!   the conversion of a SAMPLE into the loop's [`crate::io::Sample`].
//!
//! Deterministic plants for the emulator live in [`plant`] ([`EmulatedPlant`], [`ArxPlant`],
//! [`IntegratorPlant`]). With the `serial` feature, the OS side:
//! * `serial`: `SerialRig`, a [`HostSession`] around a serial port, as a [`crate::io::RigIo`];
//! * `emulator` (unix): `PtyEmulator`, a rig on a pty: [`RigSide`] + a plant, at 400 Hz of wall
//!   clock, with fault injection.

pub use protocol::{codec, host, rig_side};

pub mod link;
pub mod plant;

#[cfg(all(feature = "serial", unix))]
pub mod emulator;

#[cfg(feature = "serial")]
pub mod serial;

pub use codec::{Decoder, Frame, Message, PROTOCOL_VERSION, SCHEMA_HASH};
pub use host::{HostConfig, HostEvent, HostSession, SessionError};
pub use link::{LinkState, LinkStats, LinkTick, RigInfo};
pub use plant::{ArxPlant, EmulatedPlant, IntegratorPlant};
pub use rig_side::{ArmState, RigConfig, RigSide, TickOutput, fault};

#[cfg(all(feature = "serial", unix))]
pub use emulator::{EmulatorConfig, EmulatorStatus, LinkFaults, PtyEmulator};
#[cfg(feature = "serial")]
pub use serial::{AnswerDelay, BridgeError, EstopHandle, SerialConfig, SerialRig};
