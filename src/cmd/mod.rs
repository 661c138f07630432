//! One module per subcommand.

pub mod adaptation;
pub mod assets;
pub mod bench;
pub mod commission;
pub mod compare;
pub mod design;
pub mod emulate;
pub mod export;
pub mod identify;
pub mod paper;
pub mod regress;
pub mod run;
pub mod sweep;
pub mod transmissibility;
pub mod view;

/// The bridge's settings from a scenario's `[serial]` section (the other settings keep the
/// bridge's defaults).
pub fn serial_config(s: &sim::scenario::SerialSection) -> controller::bridge::SerialConfig {
    controller::bridge::SerialConfig {
        baud: s.baud,
        stale_after_s: s.stale_ms * 1e-3,
        ..controller::bridge::SerialConfig::default()
    }
}

/// Opens the rig of a `[serial]` section: handshake, then ARM. With `clear_fault`, a latched
/// fault is cleared first (FAULT_CLEAR, then ARM), the user's explicit way back after a watchdog
/// or soft-limit trip. A refused ARM because of a latched fault says how to clear it.
pub fn connect_rig(
    s: &sim::scenario::SerialSection,
    clear_fault: bool,
) -> anyhow::Result<controller::bridge::SerialRig> {
    use controller::bridge::{BridgeError, SerialRig, SessionError};
    let mut cfg = serial_config(s);
    cfg.arm_on_connect = !clear_fault;
    let hint = |e: BridgeError| -> anyhow::Error {
        let latched = matches!(
            e.session(),
            Some(SessionError::Refused { fault, .. }) if *fault != 0
        );
        let e = anyhow::Error::new(e).context(format!("connecting to the rig on {}", s.port));
        if latched {
            e.context(
                "the rig has a latched fault: fix its cause, then run again with --clear-fault \
                 (FAULT_CLEAR, then ARM)",
            )
        } else {
            e
        }
    };
    let mut rig = SerialRig::connect(s.port.clone(), cfg).map_err(hint)?;
    if clear_fault {
        rig.rearm().map_err(hint)?;
    }
    Ok(rig)
}
