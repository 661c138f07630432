//! [`super::connect_rig`] against the emulated rig (`rig emulate`'s emulator, in process) with a
//! 5 ms watchdog (2 ticks): the gap between connecting and the loop's first tick, however long,
//! must not trip the watchdog (the loop arms, immediately before its first exchange), and a
//! latched fault is still refused before anything starts unless `--clear-fault`.
//!
//! The slow start is made explicit (a sleep of 100 ms, 20 watchdogs long): before the loop armed
//! the rig itself, ARM went out inside `connect_rig` and the rig latched fault 1 two ticks into
//! any start slower than that, which on the viewer's path (plant, law, stores, thread, window)
//! and on a loaded machine it often was.

use super::{connect_rig, emulate};
use controller::bridge::{PtyEmulator, fault};
use controller::io::{Command, RigIo};
use render::live::{LoopConfig, LoopHandle, SerialConnection};
use sim::scenario::{LoadedScenario, SerialSection};
use std::path::Path;
use std::time::{Duration, Instant};

/// The rig's watchdog in these tests [ms]: 2 ticks.
const WATCHDOG_MS: f64 = 5.0;
/// A start much slower than the watchdog [ms].
const SLOW_START: Duration = Duration::from_millis(100);

fn paper() -> LoadedScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios/paper/05-vibration-suppression.toml");
    LoadedScenario::load(&path).expect("the paper scenario")
}

fn emulator(loaded: &LoadedScenario) -> (PtyEmulator, SerialSection) {
    let emu = emulate::spawn(loaded, None, 1, [false; 2], WATCHDOG_MS).expect("the emulator");
    let port = emu.path().display().to_string();
    (emu, SerialSection::new(port))
}

/// Waits up to a second for the emulator's status to satisfy `f`.
fn wait_status(emu: &PtyEmulator, f: impl Fn(&controller::bridge::EmulatorStatus) -> bool) {
    let until = Instant::now() + Duration::from_secs(1);
    while !f(&emu.status()) {
        assert!(Instant::now() < until, "{:?}", emu.status());
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_slow_start_after_connecting_leaves_the_rig_disarmed_and_the_first_exchange_arms_it() {
    let loaded = paper();
    let (emu, serial) = emulator(&loaded);
    let mut rig = connect_rig(&serial, false).expect("connect");
    assert_eq!(
        rig.rig_info().map(|i| i.hello.watchdog_ticks),
        Some(2),
        "a 5 ms watchdog is 2 ticks"
    );
    std::thread::sleep(SLOW_START);
    // Nothing answered the rig for 100 ms: it must not have been armed meanwhile.
    let st = emu.status();
    assert_eq!(
        st.fault,
        fault::NONE,
        "fault latched during the start: {st:?}"
    );
    assert_eq!(st.rig.missed_cmds, 0, "{st:?}");
    // The loop's first exchange arms and returns an armed sample at once.
    let s = rig
        .exchange(&Command::ZERO)
        .expect("the first exchange arms");
    assert!(s.status.armed, "{s:?}");
    assert_eq!(s.status.fault_code, fault::NONE);
    assert!(!rig.arm_is_pending());
    // A few ticks of the loop: the rig applies what it is sent.
    let cmd = Command { volts: [0.5, 0.0] };
    let mut last = s;
    for _ in 0..8 {
        last = rig.exchange(&cmd).expect("an armed exchange");
    }
    assert!(last.status.armed);
    assert!((last.applied_v[0] - 0.5).abs() < 0.1, "{last:?}");
    println!(
        "after a {SLOW_START:?} start: rig_missed_cmds {} at the first armed sample",
        s.status.missed_cmds
    );
}

#[test]
fn the_viewers_loop_arms_the_rig_itself_after_a_slow_start() {
    let loaded = paper();
    let (emu, serial) = emulator(&loaded);
    let rig = connect_rig(&serial, false).expect("connect");
    std::thread::sleep(SLOW_START);
    // As `rig view --port` does, without a window.
    let mut cfg = LoopConfig::new(loaded);
    cfg.serial = Some(SerialConnection {
        port: serial.port.clone(),
        rig: Box::new(rig),
    });
    let handle = LoopHandle::spawn(cfg).expect("the loop");
    let until = Instant::now() + Duration::from_secs(5);
    loop {
        let snap = handle.snapshot();
        assert_eq!(snap.stopped, None, "the loop stopped at tick {}", snap.tick);
        if snap.tick >= 100 {
            break;
        }
        assert!(Instant::now() < until, "only {} ticks in 5 s", snap.tick);
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = emu.status();
    assert_eq!(st.fault, fault::NONE, "{st:?}");
    assert_eq!(st.state, controller::bridge::ArmState::Armed, "{st:?}");
    drop(handle);
}

#[test]
fn a_latched_fault_is_refused_before_arming_unless_cleared() {
    let loaded = paper();
    let (emu, serial) = emulator(&loaded);
    emu.trip(fault::WATCHDOG);
    wait_status(&emu, |s| s.fault == fault::WATCHDOG);
    let Err(e) = connect_rig(&serial, false) else {
        panic!("a latched fault must be refused without --clear-fault");
    };
    let text = format!("{e:#}");
    assert!(
        text.contains("--clear-fault") && text.contains("watchdog"),
        "{text}"
    );
    // Refused without touching the rig: the fault is still latched.
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.status().fault, fault::WATCHDOG);
    // --clear-fault: cleared at once, armed by the first exchange, however late it comes.
    let mut rig = connect_rig(&serial, true).expect("cleared");
    wait_status(&emu, |s| s.fault == fault::NONE);
    std::thread::sleep(SLOW_START);
    assert_eq!(emu.status().fault, fault::NONE);
    let s = rig.exchange(&Command::ZERO).expect("armed");
    assert!(
        s.status.armed && s.status.fault_code == fault::NONE,
        "{s:?}"
    );
}

/// Waits up to `limit` (a fail-safe, not a timing claim) for the loop's snapshot to satisfy `f`.
fn wait_snapshot(
    handle: &LoopHandle,
    limit: Duration,
    what: &str,
    f: impl Fn(&render::live::LiveSnapshot) -> bool,
) -> render::live::LiveSnapshot {
    let until = Instant::now() + limit;
    loop {
        let snap = handle.snapshot();
        if f(&snap) {
            return snap;
        }
        assert!(
            Instant::now() < until,
            "{what}: not within {limit:?}: tick {}, stopped {:?}, {:?}",
            snap.tick,
            snap.stopped,
            snap.arm_wait
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn the_viewers_loop_held_for_the_window_leaves_the_rig_disarmed_until_the_window_starts() {
    use render::live::{ArmWait, LoopCommand};
    let loaded = paper();
    let (emu, serial) = emulator(&loaded);
    let rig = connect_rig(&serial, false).expect("connect");
    // As `rig view --port` does, without a window, and with a hold only the window's go can end
    // (an hour: the timeout is not what this test is about).
    let mut cfg = LoopConfig::new(loaded);
    cfg.serial = Some(SerialConnection {
        port: serial.port.clone(),
        rig: Box::new(rig),
    });
    cfg.arm_after_window = Some(Duration::from_secs(3600));
    let handle = LoopHandle::spawn(cfg).expect("the loop");
    // Held: the loop reads the rig's samples (its watchdog would trip on the first missed
    // answer of an armed rig after 5 ms; a disarmed rig runs none) and makes no exchange.
    let before = emu.status().frames_sent;
    wait_snapshot(
        &handle,
        Duration::from_secs(20),
        "HELD samples while held",
        |_| emu.status().frames_sent >= before + HELD,
    );
    let snap = handle.snapshot();
    assert!(
        matches!(snap.arm_wait, ArmWait::Waiting { .. }),
        "{:?}",
        snap.arm_wait
    );
    assert_eq!(snap.tick, 0, "no tick while held");
    assert_eq!(snap.stopped, None);
    let st = emu.status();
    assert_eq!(st.state, controller::bridge::ArmState::Disarmed, "{st:?}");
    assert_eq!(st.fault, fault::NONE, "{st:?}");
    assert_eq!(
        st.rig.missed_cmds, 0,
        "a disarmed rig counts no missed commands: {st:?}"
    );
    // A reset (which re-arms a serial rig) is refused while held, and arms nothing.
    assert!(handle.commands().send(LoopCommand::Reset));
    let until = Instant::now() + Duration::from_secs(10);
    let reply = loop {
        match handle.wait_event(until.saturating_duration_since(Instant::now())) {
            Some(e @ render::live::LoopEvent::Rejected(_)) => break e,
            Some(render::live::LoopEvent::Applied(a)) => panic!("reset applied while held: {a}"),
            Some(_) => {}
            None => panic!("no reply to the reset within 10 s"),
        }
    };
    assert!(format!("{reply:?}").contains("not armed yet"), "{reply:?}");
    assert_eq!(emu.status().state, controller::bridge::ArmState::Disarmed);
    // The window's go: the loop arms at its first exchange and runs.
    assert!(handle.commands().send(LoopCommand::WindowStarted));
    let snap = wait_snapshot(
        &handle,
        Duration::from_secs(10),
        "100 ticks after the go",
        |s| s.stopped.is_some() || s.tick >= 100,
    );
    assert_eq!(snap.stopped, None, "stopped at tick {}", snap.tick);
    assert!(
        matches!(
            snap.arm_wait,
            ArmWait::Released {
                by_window: true,
                ..
            }
        ),
        "{:?}",
        snap.arm_wait
    );
    let st = emu.status();
    assert_eq!(st.state, controller::bridge::ArmState::Armed, "{st:?}");
    assert_eq!(st.fault, fault::NONE, "{st:?}");
    // The samples read while held were dropped, not counted as the host's late ticks (counted,
    // they alone would be HELD − 1; a loop that really skipped that many in its first ticks
    // would have tripped the 2-tick watchdog long before).
    let late = host_late_ticks(&snap.link).expect("the link's figures");
    assert!(
        late < HELD / 2,
        "host_late_ticks {late} after a hold of {HELD} samples"
    );
    drop(handle);
}

/// Samples the rig sends while the test holds the loop (half a second).
const HELD: u64 = 200;

/// `host_late_ticks` from the link's figures in a snapshot.
fn host_late_ticks(link: &render::live::LinkStatus) -> Option<u64> {
    let render::live::LinkStatus::Serial {
        detail: Some(d), ..
    } = link
    else {
        return None;
    };
    let rest = &d[d.find("host_late_ticks ")? + "host_late_ticks ".len()..];
    rest.split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}
