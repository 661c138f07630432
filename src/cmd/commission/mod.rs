//! `rig commission --port PATH`: the first day with a physical rig (or its emulator, or the QEMU
//! firmware). It connects disarmed, prints and checks the rig's constants, refuses a latched
//! fault without `--clear-fault`, asks whether the rig is clear to move, and then, axis by axis
//! and open loop at the rig's own 400 Hz (the rig is the clock master: each
//! [`RigIo::exchange`] returns the next sample):
//!
//! then jogs each axis, finds its dead band and measures its static gain
//! ([`sim::commission`], where the procedure lives and is described and tested).
//!
//! It then writes a rig file (TOML, keys documented in its header) and prints a summary. Any
//! fault, stale link, Ctrl-C or error stops the procedure at once; in every case the rig is left
//! disarmed at 0 V (an explicit DISARM, and `SerialRig`'s Drop sends another).
//!
//! This module is the command's flow around the library: connect disarmed, check the constants,
//! plan, precheck, confirm on the terminal (or `--yes`), install the Ctrl-C handler
//! ([`interrupt`]), arm and run the procedure, disarm, and write the rig file and summary. It is
//! tested end to end against the emulator (`tests/commission.rs`).

mod args;

use super::interrupt;
use anyhow::{Context, Result, anyhow, bail};
pub use args::CommissionArgs;
use controller::bridge::{SerialRig, fault};
use controller::io::{Command, RigIo};
use sim::commission::{
    Measured, Plan, Severity, check_constants, constants_text, precheck, rig_file_text,
    run_procedure, summary_text, utc_rfc3339,
};
use sim::scenario::SerialSection;
use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Runs `rig commission`.
pub fn run(args: &CommissionArgs) -> Result<()> {
    args.request().validate()?;
    let started = Instant::now();
    let serial = SerialSection {
        stale_ms: args.stale_ms,
        baud: args.baud,
        ..SerialSection::new(args.port.clone())
    };
    let mut cfg = super::serial_config(&serial);
    cfg.arm_on_connect = false;
    let mut rig = SerialRig::connect(args.port.clone(), cfg)
        .with_context(|| format!("connecting to the rig on {}", args.port))?;
    let outcome = commission(&mut rig, args);
    // 0 V and disarmed, whatever happened (SerialRig's Drop sends DISARM once more).
    let disarmed = rig.disarm();
    let disarm_note = format!(
        "{}\n{}",
        final_state(&mut rig, &args.port, disarmed),
        link_text(&rig.link_stats())
    );
    drop(rig);
    let measured = match outcome {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{disarm_note}");
            return Err(e.context("commissioning stopped"));
        }
    };
    println!("{disarm_note}");
    finish(args, &serial, &measured, started)
}

/// The link's health over the session, in one line, in docs/design.md §11's names.
fn link_text(l: &controller::bridge::LinkStats) -> String {
    format!(
        "link: {} samples, link_lost_samples {}, host_late_ticks {}, rig_missed_cmds {} (since \
         the rig booted; {} in this session's samples), rig_late_ticks {}, frame_errors {}",
        l.samples,
        l.link_lost_samples,
        l.host_late_ticks(),
        l.rig_missed_cmds,
        l.rig_missed_cmds_seen,
        l.rig_late_ticks,
        l.frame_errors()
    )
}

/// The rig's state after DISARM, from the samples that follow it, in words.
fn final_state(
    rig: &mut SerialRig,
    port: &str,
    disarmed: Result<(), controller::bridge::BridgeError>,
) -> String {
    if let Err(e) = disarmed {
        return format!(
            "could not confirm DISARM on {port} ({e}); the rig's watchdog sets 0 V within 10 ms of \
             the last command"
        );
    }
    // The first sample after DISARM may still report the last period's voltage.
    let mut last = None;
    for _ in 0..3 {
        match rig.exchange(&Command::ZERO) {
            Ok(s) => last = Some(s),
            Err(controller::io::RigIoError::Fault { code, .. }) => {
                return format!(
                    "rig on {port}: at 0 V with fault {code} latched ({}): the next run needs \
                     --clear-fault",
                    fault::text(code)
                );
            }
            Err(e) => return format!("rig on {port}: DISARM acknowledged; no sample since ({e})"),
        }
    }
    match last {
        Some(s) if s.status.armed => {
            format!("rig on {port}: still ARMED after DISARM: switch off its motor supply")
        }
        Some(s) => format!(
            "rig on {port}: disarmed, applying {:+.3} V / {:+.3} V",
            s.applied_v[0], s.applied_v[1]
        ),
        None => format!("rig on {port}: DISARM acknowledged"),
    }
}

/// Writes the file, prints the summary, and fails when a problem was found.
fn finish(
    args: &CommissionArgs,
    serial: &SerialSection,
    m: &Measured,
    started: Instant,
) -> Result<()> {
    let path = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("commission-{}.toml", m.info.hello.rig_serial)));
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder {}", dir.display()))?;
    }
    std::fs::write(&path, rig_file_text(m, serial, &utc_rfc3339(secs)))
        .with_context(|| format!("writing the rig file {}", path.display()))?;
    print!("{}", summary_text(m));
    let all = m.all_findings();
    if !all.is_empty() {
        println!("\nfindings:");
        for f in &all {
            println!("  {}: {}", f.severity.label(), f.text);
        }
    }
    println!(
        "\nrig file: {}\ncommissioning took {:.1} s",
        path.display(),
        started.elapsed().as_secs_f64()
    );
    let problems = all
        .iter()
        .filter(|f| f.severity >= Severity::Problem)
        .count();
    if problems > 0 {
        bail!(
            "commissioning found {problems} problem(s), listed above and in {}: fix them before \
             running closed-loop scenarios on this rig",
            path.display()
        );
    }
    Ok(())
}

/// Everything between the handshake and the DISARM.
fn commission(rig: &mut SerialRig, args: &CommissionArgs) -> Result<Measured> {
    let port = args.port.as_str();
    let info = *rig
        .rig_info()
        .ok_or_else(|| anyhow!("{port}: no HELLO_ACK after the handshake"))?;
    println!("{}", constants_text(port, &info));
    let mut findings = check_constants(&info);
    let (plan, notes) = Plan::new(&args.request(), &info);
    findings.extend(notes);
    for f in &findings {
        println!("  {}: {}", f.severity.label(), f.text);
    }
    let refusals: Vec<&str> = findings
        .iter()
        .filter(|f| f.severity == Severity::Refusal)
        .map(|f| f.text.as_str())
        .collect();
    if !refusals.is_empty() {
        bail!(
            "the rig on {port} reports constants the procedure cannot use: {}; nothing was moved",
            refusals.join("; ")
        );
    }
    let pre = precheck(rig, port, &plan)?;
    for f in &pre.warnings {
        println!("  {}: {}", f.severity.label(), f.text);
    }
    findings.extend(pre.warnings);
    let latched = pre.latched;
    if let Some(code) = latched
        && !args.clear_fault
    {
        bail!(
            "the rig on {port} has a latched fault {code} ({}): fix its cause, then run again \
             with --clear-fault (FAULT_CLEAR, then ARM); nothing was moved",
            fault::text(code)
        );
    }
    if !confirm(args, &plan)? {
        bail!("not confirmed: nothing was moved");
    }
    if let Some(code) = latched {
        rig.fault_clear()
            .with_context(|| format!("clearing fault {code} on {port} (--clear-fault)"))?;
        println!(
            "fault {code} ({}) cleared (--clear-fault)",
            fault::text(code)
        );
    }
    interrupt::install()
        .context("not arming the rig without a Ctrl-C handler: nothing was moved")?;
    // This thread keeps the rig's deadline from here on: SCHED_FIFO while it drives the rig.
    let _rt = controller::realtime::RealtimeScope::enter(
        "the commissioning loop",
        controller::realtime::DEFAULT_PRIORITY,
    );
    rig.arm()
        .with_context(|| format!("arming the rig on {port}"))?;
    // Armed: from here on the rig needs an answer every tick (its watchdog trips after 10 ms).
    let reports = run_procedure(rig, &plan, &interrupt::interrupted, &mut |l: &str| {
        println!("{l}")
    })?;
    Ok(Measured {
        info,
        plan,
        reports,
        findings,
    })
}

/// The person's go-ahead: `--yes`, or "y" on a terminal. No terminal and no `--yes` is an error.
fn confirm(args: &CommissionArgs, plan: &Plan) -> Result<bool> {
    if args.yes {
        return Ok(true);
    }
    let stdin = std::io::stdin();
    if !stdin.is_terminal() {
        bail!(
            "no terminal to ask \"Is the rig clear to move?\" and no --yes: nothing was moved. \
             Check that both masses can move ±{:.0} mm, nothing and nobody is in the way and the \
             e-stop is at hand, then run again with --yes",
            plan.max_travel_m * 1e3
        );
    }
    print!(
        "\nThe motors will be driven open loop with up to ±{:.2} V, one axis at a time, up to \
         {:.0} mm of travel.\nIs the rig clear to move? [y/N] ",
        plan.jog_v,
        plan.max_travel_m * 1e3
    );
    std::io::stdout().flush().context("writing the question")?;
    let mut line = String::new();
    stdin
        .lock()
        .read_line(&mut line)
        .context("reading the answer")?;
    Ok(matches!(
        line.trim().to_ascii_lowercase().as_str(),
        "y" | "yes"
    ))
}
