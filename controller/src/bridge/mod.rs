//! The serial bridge to the physical rig (DESIGN.md §7; `docs/protocol.md` is the normative
//! description of the wire protocol).
//!
//! Pure, firmware-embeddable modules (no std I/O, no clock, no threads):
//! * [`codec`]: messages, COBS framing, CRC-16/IBM-3740 and the streaming [`codec::Decoder`];
//! * [`rig_side`]: the rig's half of the protocol ([`RigSide`]): arming, watchdog, soft limits,
//!   clamp and DAC, fault latch. Written once for the firmware and the emulator;
//! * [`link`]: host-side bookkeeping: [`RigInfo`], [`LinkStats`], [`LinkTick`], [`LinkState`];
//! * [`plant`]: deterministic plants ([`EmulatedPlant`], [`ArxPlant`], [`IntegratorPlant`]).
//!
//! With the `serial` feature, the OS side:
//! * `serial`: `SerialRig`, the rig as a [`crate::io::RigIo`] over the `serialport` crate;
//! * `emulator` (unix): `PtyEmulator`, a rig on a pty: [`RigSide`] + a plant, at 400 Hz of wall
//!   clock, with fault injection.

pub mod codec;
pub mod link;
pub mod plant;
pub mod rig_side;

#[cfg(all(feature = "serial", unix))]
pub mod emulator;
#[cfg(feature = "serial")]
pub mod serial;

pub use codec::{Decoder, Frame, Message, PROTOCOL_VERSION, SCHEMA_HASH};
pub use link::{LinkState, LinkStats, LinkTick, RigInfo};
pub use plant::{ArxPlant, EmulatedPlant, IntegratorPlant};
pub use rig_side::{ArmState, RigConfig, RigSide, TickOutput, fault};

#[cfg(all(feature = "serial", unix))]
pub use emulator::{EmulatorConfig, EmulatorStatus, LinkFaults, PtyEmulator};
#[cfg(feature = "serial")]
pub use serial::{BridgeError, EstopHandle, SerialConfig, SerialRig};
