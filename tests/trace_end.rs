//! A trace records its own end (issue 14 §3): `rig run` against an emulated rig on a pty.
//!
//! * A run the rig stops (its watchdog, a stale link, a disconnect, an interrupt, a latched
//!   fault) ends its trace with an end row: `rig_fault_code` the end code (the rig's fault code,
//!   or the host's ≥ 256) and `link_state` as it was at the end, agreeing with `metrics.json`.
//! * `duration_s` is rig time: under 32 % lost samples the trace still ends at t_s = duration_s.
//! * `kill -9` loses at most the last 50 ms of rows (wall clock) plus a stated tolerance.
//!
//! Wall-clock tests on a shared 2-core machine: they run one at a time, and an attempt that one
//! of the machine's own stalls stopped before the injected fault is retried (every attempt's
//! figures are printed). The facts asserted are the trace's, whatever stopped the run.

mod common;
use common::{assets, rig};

use controller::arx::ArxModel;
use controller::bridge::{ArmState, ArxPlant, EmulatorConfig, PtyEmulator, RigConfig};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The wall-clock tests run one at a time: two rigs at 400 Hz on two cores starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn tmp(name: &str) -> PathBuf {
    common::tmp("trace-end", name)
}

/// One tick of the rig [s].
const TICK_S: f64 = 0.0025;

use common::emulate;

/// The short fixed-RST scenario (`common::short_linear_scenario_text`) named `serial`, against
/// the rig on `port`, with `serial_extra` lines added to its `[serial]` table.
fn serial_scenario(dir: &Path, port: &str, duration_s: f64, serial_extra: &str) -> PathBuf {
    let text = common::short_linear_scenario_text(duration_s)
        .replace("name = \"short\"", "name = \"serial\"");
    let p = dir.join("serial.toml");
    std::fs::write(
        &p,
        format!("{text}\n[serial]\nport = \"{port}\"\n{serial_extra}\n"),
    )
    .unwrap();
    p
}

/// What a finished `rig run` left: its trace and metrics.json.
struct Ran {
    trace: sim::trace::TraceReader,
    text: String,
    stopped: String,
    link: serde_json::Value,
    ok: bool,
    /// `rig run`'s standard output (the summary; empty with `--quiet`).
    stdout: String,
}

fn read_run(out: &Path, ok: bool) -> Ran {
    let p = out.join("serial/trace.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("serial/metrics.json")).unwrap())
            .unwrap();
    Ran {
        trace: sim::trace::TraceReader::open(&p).unwrap(),
        text,
        stopped: m["stopped"].as_str().unwrap_or_default().to_string(),
        link: m["link"].clone(),
        ok,
        stdout: String::new(),
    }
}

fn run_scenario(sc: &Path, out: &Path) -> Ran {
    run_scenario_with(sc, out, &["--quiet"])
}

fn run_scenario_with(sc: &Path, out: &Path, extra: &[&str]) -> Ran {
    let o = rig()
        .args(["run", "--no-plots"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .arg(sc)
        .output()
        .unwrap();
    let mut r = read_run(out, o.status.success());
    r.stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    r
}

fn last(trace: &sim::trace::TraceReader, name: &str) -> f64 {
    *trace.require(name).unwrap().last().unwrap()
}

/// The end row's facts: the last row has no sample, the end code and link state given, one
/// tick after the previous row, and the host's counters of `metrics.json`'s `link`.
fn assert_end_row(r: &Ran, code: f64, link_states: &[f64]) {
    let t = &r.trace;
    let end = t.end_row().unwrap_or_else(|| {
        panic!(
            "the trace ends with an end row (stopped: {}); its last lines:\n{}",
            r.stopped,
            r.text.lines().rev().take(2).collect::<Vec<_>>().join("\n")
        )
    });
    assert_eq!(end + 1, t.len());
    assert!(end > 0, "rows before the end");
    assert_eq!(last(t, "rig_fault_code"), code, "stopped: {}", r.stopped);
    let state = last(t, "link_state");
    assert!(
        link_states.contains(&state),
        "link_state {state}, expected one of {link_states:?} (stopped: {})",
        r.stopped
    );
    let tick = t.require("tick").unwrap();
    assert_eq!(tick[end], tick[end - 1] + 1.0);
    let ts = t.require("t_s").unwrap();
    assert!((ts[end] - ts[end - 1] - TICK_S).abs() < 1e-9);
    // Every row before it is a sample, with no fault and the link up.
    assert!(
        t.require("y1_m").unwrap()[..end]
            .iter()
            .all(|v| v.is_finite())
    );
    assert!(
        t.require("rig_fault_code").unwrap()[..end]
            .iter()
            .all(|c| *c == 0.0)
    );
    // The trace agrees with metrics.json: the same counters, taken at the end.
    for k in [
        "link_lost_samples",
        "frame_errors",
        "reconnects",
        "host_late_ticks",
    ] {
        assert_eq!(
            last(t, k),
            r.link[k].as_f64().unwrap(),
            "{k}: trace and metrics.json"
        );
    }
    assert!(!r.ok, "a stopped run fails");
}

/// The end code a stop's text (`metrics.json`'s `stopped`) gives, when it names one.
fn code_of(stopped: &str) -> Option<f64> {
    if stopped.contains("link stale") {
        Some(256.0)
    } else if stopped.contains("disconnected") {
        Some(257.0)
    } else if stopped.contains("interrupted") {
        Some(258.0)
    } else {
        let (_, rest) = stopped.split_once("rig fault ")?;
        rest.split(':').next()?.trim().parse().ok()
    }
}

/// Stall, watchdog and disconnect: a fresh emulator per attempt, its fault injected at
/// `at_s`; `want` names the stop (`metrics.json`'s text) the injection gives, and `check` the
/// end row. An attempt that something else stopped first (this machine's own stall: a 2-core
/// machine under load can hold a process off the CPU for tens of ms) is retried, up to three
/// times; every attempt's trace must still end with the end row of whatever stopped it. The
/// emulators run with a watchdog longer than the rig's 10 ms default where the fault allows,
/// so that such a stall seldom trips it (CI at stop 29 saw one trip the 10 ms watchdog at
/// 1.15 s, before a disconnect injected at 1.5 s).
fn injected(
    name: &str,
    emulate_args: &[&str],
    serial_extra: &str,
    want: &str,
    check: impl Fn(&Ran),
) {
    let _one = lock();
    for attempt in 1..=3 {
        let t = tmp(&format!("{name}{attempt}"));
        let (_emu, path) = emulate(emulate_args, &t.join("rig"));
        let sc = serial_scenario(&t, &path, 10.0, serial_extra);
        let r = run_scenario(&sc, &t.join("o"));
        let rows = r.trace.len();
        eprintln!(
            "{name} attempt {attempt}: {rows} rows, stopped: {}; last row: {}",
            r.stopped,
            r.text.lines().last().unwrap_or_default()
        );
        // Whatever stopped it, the trace ends with the end row of that stop.
        if !r.stopped.is_empty() {
            assert!(r.trace.end_row().is_some(), "an end row for: {}", r.stopped);
            if let Some(c) = code_of(&r.stopped) {
                assert_eq!(last(&r.trace, "rig_fault_code"), c, "{}", r.stopped);
            }
        }
        if !r.stopped.contains(want) {
            continue;
        }
        check(&r);
        return;
    }
    panic!("three attempts stopped by something else than the injected fault ({want})");
}

/// An 80 ms link stall past the host's 20 ms stale time (the rig's watchdog 40 ms, so the host
/// sees the stale link first): code 256, link state 3 (stale).
#[test]
fn a_stale_link_ends_the_trace_with_code_256_and_link_state_stale() {
    injected(
        "stale",
        &[
            "--duration-s",
            "30",
            "--stall-at-s",
            "1.5",
            "--stall-ms",
            "80",
            "--watchdog-ms",
            "40",
        ],
        "",
        "link stale",
        |r| assert_end_row(r, 256.0, &[3.0]),
    );
}

/// A 60 ms link stall with a 100 ms stale time and a 25 ms watchdog: the rig misses its
/// commands and latches fault 1, which the next sample reports; the link itself stays up (2).
#[test]
fn the_rigs_watchdog_ends_the_trace_with_code_1_and_the_link_up() {
    injected(
        "watchdog",
        &[
            "--duration-s",
            "30",
            "--stall-at-s",
            "1.5",
            "--stall-ms",
            "60",
            "--watchdog-ms",
            "25",
        ],
        "stale_ms = 100",
        "rig fault 1",
        |r| {
            assert_end_row(r, 1.0, &[2.0]);
            // The fault's text gives this rig's watchdog (HELLO_ACK's), not the default's.
            assert!(
                r.stopped
                    .contains("missed 10 consecutive commands (25.0 ms"),
                "{}",
                r.stopped
            );
        },
    );
}

/// An unplug (the pty goes away for 2 s): code 257, the link down (0) or re-handshaking (1).
#[test]
fn a_disconnect_ends_the_trace_with_code_257_and_the_link_down() {
    injected(
        "disconnect",
        &[
            "--duration-s",
            "30",
            "--disconnect-at-s",
            "1.5",
            "--disconnect-ms",
            "2000",
            "--watchdog-ms",
            "40",
        ],
        "stale_ms = 100",
        "disconnected",
        |r| assert_end_row(r, 257.0, &[0.0, 1.0]),
    );
}

/// SIGINT (Ctrl-C) to `rig run`: the loop stops in order, code 258, the link still up.
#[test]
fn ctrl_c_ends_the_trace_with_code_258_and_the_link_up() {
    let _one = lock();
    let t = tmp("interrupt");
    let (_emu, path) = emulate(&["--duration-s", "30"], &t.join("rig"));
    let sc = serial_scenario(&t, &path, 20.0, "stale_ms = 100");
    let mut host = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(t.join("o"))
        .arg(&sc)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // The child is not reaped yet, so its pid is still its own.
    let sent = std::process::Command::new("kill")
        .args(["-INT", &host.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = host.wait().unwrap();
    let r = read_run(&t.join("o"), status.success());
    eprintln!("interrupt: {} rows, stopped: {}", r.trace.len(), r.stopped);
    if !r.stopped.contains("interrupted") {
        // The machine's own stall stopped it first: then that end is in the trace.
        assert!(r.trace.end_row().is_some(), "{}", r.stopped);
        return;
    }
    assert_end_row(&r, 258.0, &[2.0]);
}

/// `duration_s` is rig time: with 32 % of the rig's frames dropped, a 3 s run ends with the
/// sample of tick 1200 (or the first one after it that arrived), not after 1201 received
/// samples (which reached t_s ≈ 3/0.68 = 4.4 s before the fix). A 50 ms watchdog and a 100 ms
/// stale time keep the lost samples from stopping the run (4 lost in a row are 1 % likely).
#[test]
fn duration_is_rig_time_under_32_percent_lost_samples() {
    let _one = lock();
    for attempt in 1..=3 {
        let t = tmp(&format!("drop{attempt}"));
        let (_emu, path) = emulate(
            &[
                "--duration-s",
                "30",
                "--drop-percent",
                "32",
                "--watchdog-ms",
                "50",
            ],
            &t.join("rig"),
        );
        let sc = serial_scenario(&t, &path, 3.0, "stale_ms = 100");
        let r = run_scenario_with(&sc, &t.join("o"), &[]);
        let ts = r.trace.require("t_s").unwrap();
        let end_t = *ts.last().unwrap();
        let lost = r.link["link_lost_samples"].as_f64().unwrap_or(0.0);
        let samples = r.link["samples"].as_f64().unwrap_or(0.0);
        eprintln!(
            "drop attempt {attempt}: {} rows, last t_s {end_t} s, {lost} lost of {} ({:.1} %), \
             stopped: {}",
            r.trace.len(),
            samples + lost,
            100.0 * lost / (samples + lost).max(1.0),
            r.stopped
        );
        if !r.ok {
            continue;
        }
        // The drops happened (about 32 %), and the run still lasted 3 s of rig time: it ends
        // at the first sample at or after tick 1200 (10 lost in a row: 1e-5 likely).
        let share = lost / (samples + lost);
        assert!((0.25..0.40).contains(&share), "lost share {share}");
        assert!(
            (3.0 - 1e-9..=3.0 + 10.0 * TICK_S).contains(&end_t),
            "the trace ends at t_s = {end_t} s, not 3 s"
        );
        assert!(r.trace.end_row().is_none(), "a complete run has no end row");
        // Fewer rows than ticks: the lost samples are gaps in `tick`, not extra rows.
        let rows = r.trace.len() as f64;
        assert!(rows < 1201.0 * 0.8, "{rows} rows");
        assert!(last(&r.trace, "tick") >= 1200.0);
        // The summary line says the rig's time, not rows × T (which would be about 2 s here).
        assert!(
            r.stdout.contains(&format!("({end_t:.2} s of rig time)")),
            "{}",
            r.stdout
        );
        return;
    }
    panic!("three attempts failed");
}

/// The rig on a pty, in this process, so that the test can read the rig's own state.
fn in_process_rig(name: &Path) -> PtyEmulator {
    let model = ArxModel::from_toml_file(&assets().join("models/table1.toml")).unwrap();
    let cfg = RigConfig {
        counts_per_rev: 1600,
        um_per_rev: 1600,
        dac_bits: 12,
        limit_lo_counts: [-50_000; 2],
        limit_hi_counts: [50_000; 2],
        ..RigConfig::default()
    };
    PtyEmulator::spawn(
        ArxPlant::new(model, cfg.m_per_count()),
        EmulatorConfig {
            rig: cfg,
            link_path: Some(name.to_path_buf()),
            seed: 7,
            ..EmulatorConfig::default()
        },
    )
    .unwrap()
}

/// `kill -9` loses at most 50 ms of trace.
///
/// How the test knows what the killed host had done: the rig runs in this process
/// ([`PtyEmulator`]), and its own state is the side channel. (1) Polling the rig every
/// millisecond, the test notes the rig time at which it first reports Armed: the host's loop
/// starts with the next samples, so this is the trace's t_s = 0 within a few ticks (the trace's
/// times are rig time since its first sample). (2) After SIGKILL and 200 ms (the watchdog has
/// latched), `last_cmd_applied_us` is the rig time of the last tick that applied a fresh command:
/// that CMD answered the sample one tick earlier, which the host therefore had stepped and
/// submitted, so the host completed (up to its recorder call) the tick at t_s =
/// last_cmd_applied − 2.5 ms − armed. The trace must hold every row up to 50 ms (the flush
/// interval) before that, with a tolerance of 15 ms: 10 ms for the origin (the poll's 1 ms, the
/// ARM's round trip and the arming CMDs) and 5 ms (two ticks) for the row in the recorder at the
/// kill and the last row's own tick. Three kills at unrelated moments (before the fix, flushing
/// every 100 rows lost up to 250 ms: at least one of three kills fails then, 98 % likely).
#[test]
fn kill_9_loses_at_most_50_ms_of_trace() {
    let _one = lock();
    let t = tmp("kill9");
    let link = t.join("rig");
    let emu = in_process_rig(&link);
    let sc = serial_scenario(&t, &link.display().to_string(), 30.0, "");
    let mut worst_s: f64 = 0.0;
    for (round, wait_ms) in [1300u64, 1717, 1451].into_iter().enumerate() {
        let out = t.join(format!("o{round}"));
        let mut host = rig()
            .args(["run", "--quiet", "--no-plots", "--clear-fault", "--out"])
            .arg(&out)
            .arg(&sc)
            .spawn()
            .unwrap();
        // (1) The rig time at which the rig reports Armed.
        let started = Instant::now();
        let armed_us = loop {
            let s = emu.status();
            if s.state == ArmState::Armed && s.fault == 0 {
                break s.t_us;
            }
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "the host never armed the rig"
            );
            std::thread::sleep(Duration::from_millis(1));
        };
        std::thread::sleep(Duration::from_millis(wait_ms));
        host.kill().unwrap(); // SIGKILL
        let _ = host.wait();
        std::thread::sleep(Duration::from_millis(200));
        // (2) The last command the rig applied, and the tick the host had stepped for it.
        let s = emu.status();
        let applied_us = s.last_cmd_applied_us.expect("the rig applied commands");
        let host_t_s = (applied_us as f64 - armed_us as f64) * 1e-6 - TICK_S;
        let trace = sim::trace::TraceReader::open(&out.join("serial/trace.csv")).unwrap();
        let ts = trace.require("t_s").unwrap();
        let last_t = ts.last().copied().unwrap_or(0.0);
        let lost_s = host_t_s - last_t;
        worst_s = worst_s.max(lost_s);
        eprintln!(
            "kill {round} after {wait_ms} ms armed: host stepped t_s ≈ {host_t_s:.4} s, trace \
             holds {} rows up to t_s {last_t:.4} s: {:.1} ms lost (fault {} after)",
            trace.len(),
            lost_s * 1e3,
            s.fault
        );
        assert!(trace.end_row().is_none(), "a killed host writes no end row");
        assert!(
            lost_s <= 0.050 + 0.015,
            "kill {round}: {:.1} ms of trace lost (the host stepped t_s ≈ {host_t_s:.4} s, the \
             trace ends at {last_t:.4} s)",
            lost_s * 1e3
        );
        // The side channel is sane: the trace holds nothing after what the rig saw answered.
        assert!(
            last_t <= host_t_s + 0.015,
            "{last_t} s in the trace, {host_t_s} s answered"
        );
    }
    eprintln!("kill -9: worst loss {:.1} ms", worst_s * 1e3);
}
