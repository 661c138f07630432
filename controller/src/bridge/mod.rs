//! The serial bridge to the physical rig (DESIGN.md §7, `docs/protocol.md`).
//!
//! * [`codec`]: messages, COBS framing, CRC and the streaming decoder. Pure.
//! * [`rig_side`]: the rig's half of the protocol (arming, watchdog, soft limits, clamp, fault
//!   latch), written once for the firmware and the emulator. Pure: fed bytes and ticks.

pub mod codec;
pub mod rig_side;
