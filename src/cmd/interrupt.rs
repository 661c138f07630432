//! Ctrl-C and SIGTERM during the procedure.
//!
//! They set a flag that the procedure polls every tick, so that it stops at 0 V and disarms
//! instead of dying armed (the rig's watchdog would then latch a fault). The handler is
//! installed only once the rig is about to move; before that the default (terminate) is right.

use anyhow::{Result, anyhow};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The outcome of the one `ctrlc::set_handler` a process may make.
static HANDLER: OnceLock<Result<(), String>> = OnceLock::new();

/// From now on Ctrl-C (and, with ctrlc's `termination` feature, SIGTERM and SIGHUP) only sets
/// the flag of [`interrupted`], which starts out clear. The handler is installed the first
/// time; later calls only clear the flag.
pub fn install() -> Result<()> {
    INTERRUPTED.store(false, Ordering::SeqCst);
    HANDLER
        .get_or_init(|| {
            ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst))
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|e| anyhow!("cannot catch Ctrl-C and SIGTERM: {e}"))
}

/// Whether Ctrl-C or SIGTERM came since [`install`].
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}
