//! The host's view of a SAMPLE: conversion into the loop's [`Sample`]. The link bookkeeping
//! itself (rig info, unwrapping, statistics) is the protocol crate's, re-exported here.

use crate::io::{RigStatus, Sample};
use protocol::codec::{SampleMsg, Status};
pub use protocol::link::*;
use protocol::rig_side::fault;

/// Converts a SAMPLE into the loop's [`Sample`]: counts to metres, mV to V, tick and time
/// relative to the session's first sample.
pub fn to_io_sample(info: &RigInfo, msg: &SampleMsg, tick: u64, t_s: f64) -> Sample {
    let y_m = [0, 1].map(|i| f64::from(msg.counts[i]) * info.m_per_count);
    let applied_v = msg.applied_mv.map(|mv| f64::from(mv) * 1e-3);
    Sample {
        tick,
        t_s,
        y_m,
        applied_v,
        status: RigStatus {
            fault_code: msg.fault,
            armed: msg.status.has(Status::ARMED),
            end_stop: [
                msg.status.has(Status::LIMIT_M1),
                msg.status.has(Status::LIMIT_M2),
            ],
            missed_cmds: u32::from(msg.missed_cmds),
            late_ticks: u32::from(msg.late_ticks),
        },
    }
}

/// The human-readable meaning of a fault code (re-exported for hosts).
pub fn fault_text(code: u8) -> &'static str {
    fault::text(code)
}
