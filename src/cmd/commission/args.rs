//! The arguments of `rig commission`.

use clap::Args;
use std::path::PathBuf;

/// Arguments of `rig commission`.
#[derive(Args, Debug)]
pub struct CommissionArgs {
    /// The rig's serial port: /dev/ttyUSB0, a stable /dev/serial/by-id/... name, or the path
    /// `rig emulate` prints.
    #[arg(long)]
    pub port: String,
    /// Do not ask "Is the rig clear to move?" (needed without a terminal, e.g. in CI).
    #[arg(long)]
    pub yes: bool,
    /// Clear a latched rig fault first (FAULT_CLEAR, then ARM), once its cause is fixed.
    #[arg(long)]
    pub clear_fault: bool,
    /// Jog voltage [V], at most 3 V and the rig's clamp.
    #[arg(long, default_value_t = 1.5)]
    pub jog_v: f64,
    /// Jog duration [s], at most 1 s.
    #[arg(long, default_value_t = 0.4)]
    pub jog_s: f64,
    /// Stop a jog (or a gain step) when an axis moves more than this from where it started [mm],
    /// in (0, 100].
    #[arg(long, default_value_t = 10.0)]
    pub max_travel_mm: f64,
    /// Hold time of each 0 V settle and of each static-gain voltage [s], in [0.3, 10].
    #[arg(long, default_value_t = 1.0)]
    pub settle_s: f64,
    /// Commission this axis only (1 = M1, 2 = M2). Default: both, M1 first.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub axis: Option<u8>,
    /// The rig file to write. Default: commission-<rig serial>.toml in the current folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No sample for this long marks the link stale [ms], in [5, 500].
    #[arg(long, default_value_t = 20.0)]
    pub stale_ms: f64,
    /// Baud rate of a UART, in [230400, 12000000]; ptys and USB CDC ignore it.
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
}

impl CommissionArgs {
    /// The procedure's request ([`sim::commission::CommissionRequest`]) from the flags.
    pub fn request(&self) -> sim::commission::CommissionRequest {
        sim::commission::CommissionRequest {
            jog_v: self.jog_v,
            jog_s: self.jog_s,
            max_travel_mm: self.max_travel_mm,
            settle_s: self.settle_s,
            axis: self.axis,
            stale_ms: self.stale_ms,
            baud: self.baud,
        }
    }
}
