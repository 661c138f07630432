//! One module per subcommand.

pub mod adaptation;
pub mod assets;
pub mod bench;
pub mod calibrate;
pub mod commission;
pub mod compare;
pub mod completions;
#[cfg(test)]
mod connect_tests;
pub mod design;
pub mod doctor;
pub mod emulate;
pub mod excite;
pub mod export;
pub mod frf;
pub mod identify;
pub mod interrupt;
pub mod man;
pub mod paper;
pub mod regress;
pub mod rejection;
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
        encoder_sign: s.encoder_sign,
        encoder_offset_counts: s.encoder_offset_counts,
        miss_policy: s.miss_policy.protocol(),
        ..controller::bridge::SerialConfig::default()
    }
}

/// The environment variable of the late-host hook ([`controller::bridge::AnswerDelay`]).
pub const ANSWER_DELAY_ENV: &str = "RIG_DEBUG_ANSWER_DELAY";

/// The late-host hook from [`ANSWER_DELAY_ENV`] (`AFTER:MS[:COUNT]`), if set; announced on
/// stderr, since it makes the run late on purpose.
fn answer_delay_from_env() -> anyhow::Result<Option<controller::bridge::AnswerDelay>> {
    let Some(v) = std::env::var_os(ANSWER_DELAY_ENV) else {
        return Ok(None);
    };
    let text = v.to_string_lossy();
    let d = controller::bridge::AnswerDelay::parse(&text)
        .map_err(|e| anyhow::anyhow!("{ANSWER_DELAY_ENV}: {e}"))?;
    eprintln!(
        "note: {ANSWER_DELAY_ENV}={text}: the host delays {} answer(s) by {:.1} ms on purpose, \
         after {} answers (a test hook)",
        d.answers,
        d.delay_s * 1e3,
        d.after_answers
    );
    Ok(Some(d))
}

/// Opens the rig of a `[serial]` section: handshake, a look at the rig's fault, and ARM deferred
/// to the loop's first exchange ([`SerialRig::arm_at_next_exchange`]): the loop arms the rig on
/// its own thread immediately before its first tick, so building the law, the twin, the recorder
/// or the viewer's window in between cannot trip the rig's watchdog (docs/protocol.md §11). A
/// latched fault is refused here, before anything starts, unless `clear_fault`: then it is
/// cleared (FAULT_CLEAR; the loop then arms), the user's explicit way back after a watchdog or
/// soft-limit trip. The refusal says how to clear it.
///
/// [`SerialRig::arm_at_next_exchange`]: controller::bridge::SerialRig::arm_at_next_exchange
pub fn connect_rig(
    s: &sim::scenario::SerialSection,
    clear_fault: bool,
) -> anyhow::Result<controller::bridge::SerialRig> {
    use controller::bridge::{BridgeError, SerialRig, SessionError};
    let mut cfg = serial_config(s);
    cfg.arm_on_connect = false;
    cfg.answer_delay = answer_delay_from_env()?;
    let hint = |e: BridgeError| -> anyhow::Error {
        let latched = matches!(
            e.session(),
            Some(SessionError::Refused { fault, .. } | SessionError::Fault { code: fault })
                if *fault != 0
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
    let code = rig.latched_fault().map_err(hint)?;
    if clear_fault {
        rig.fault_clear().map_err(hint)?;
    } else if code != 0 {
        return Err(hint(BridgeError::Session {
            path: s.port.clone(),
            error: SessionError::Fault { code },
        }));
    }
    rig.arm_at_next_exchange();
    Ok(rig)
}
