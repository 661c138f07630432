//! A host made late on purpose (issue 24): `rig run` against `rig emulate` on a pty, with
//! `RIG_DEBUG_ANSWER_DELAY` making the loop thread sleep between the law's command and its CMD
//! on the wire (`controller::bridge::AnswerDelay`), 1.5 s into the run. The host's own clock
//! measures the sleep, so the late-host path runs as it would after a real stall:
//!
//! * late by two periods and more (6 ms, under the watchdog): the answer is in `host_answer_s`
//!   and `metrics.json`'s `host_answer_max_us`, counted in `host_late_ticks` (over the 2 ms
//!   budget), the rig misses the commands of the ticks it slept through (`rig_missed_cmds`),
//!   and the run goes on to its end;
//! * late past the rig's watchdog (60 ms against 25 ms): the rig latches fault 1, the trace ends
//!   with code 1, and `--quiet` prints why with the host's late count.
//!
//! Wall-clock tests on a shared 2-core machine: they run one at a time, the emulator's watchdog
//! is long where the case allows, and an attempt that the machine's own stall stopped before
//! the delay (or, in the watchdog case, by something else than the watchdog) is retried with a
//! fresh emulator, up to three times. A machine stall can only add to the counts asserted as
//! lower bounds.

mod common;
use common::{emulate, rig};
use std::path::{Path, PathBuf};

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The short fixed-RST scenario named `serial` against `port`, for `duration_s`.
fn scenario(dir: &Path, port: &str, duration_s: f64) -> PathBuf {
    let text = common::short_linear_scenario_text(duration_s)
        .replace("name = \"short\"", "name = \"serial\"");
    let p = dir.join("serial.toml");
    std::fs::write(
        &p,
        format!("{text}\n[serial]\nport = \"{port}\"\nstale_ms = 100\n"),
    )
    .unwrap();
    p
}

struct Ran {
    ok: bool,
    stderr: String,
    metrics: serde_json::Value,
    trace: sim::trace::TraceReader,
    trace_path: PathBuf,
}

/// `rig run --quiet --no-plots` of a fresh emulator (`emulate_args`) with the host delay
/// `delay` (`AFTER:MS`).
fn run(name: &str, emulate_args: &[&str], delay: &str, duration_s: f64) -> Ran {
    let t = common::tmp("host-late", name);
    let (_emu, port) = emulate(emulate_args, &t.join("rig"));
    let sc = scenario(&t, &port, duration_s);
    let out = t.join("o");
    let o = rig()
        .env("RIG_DEBUG_ANSWER_DELAY", delay)
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let metrics = std::fs::read_to_string(out.join("serial/metrics.json"))
        .unwrap_or_else(|e| panic!("metrics.json ({e}); stderr:\n{stderr}"));
    Ran {
        ok: o.status.success(),
        metrics: serde_json::from_str(&metrics).unwrap(),
        trace: sim::trace::TraceReader::open(&out.join("serial/trace.csv")).unwrap(),
        trace_path: out.join("serial/trace.csv"),
        stderr,
    }
}

fn n(v: &serde_json::Value) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("{v} is not a whole number"))
}

/// The trace's longest `host_answer_s` [s] and its row.
fn longest_answer(t: &sim::trace::TraceReader) -> (f64, usize) {
    t.require("host_answer_s")
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .fold((0.0, 0), |m, (i, v)| if *v > m.0 { (*v, i) } else { m })
}

/// 6 ms late once, 1.5 s in (answer 600), against a 40 ms watchdog: counted, and the run ends
/// at its duration.
#[test]
fn a_host_late_by_two_periods_is_counted_and_the_rig_misses_its_commands() {
    let _one = lock();
    for attempt in 1..=3 {
        let r = run(
            &format!("periods{attempt}"),
            &["--duration-s", "30", "--watchdog-ms", "40"],
            "600:6",
            3.0,
        );
        let link = &r.metrics["link"];
        let (longest_s, row) = longest_answer(&r.trace);
        eprintln!(
            "attempt {attempt}: ok {}, stopped {}, longest answer {:.2} ms at row {row}, link {link}",
            r.ok,
            r.metrics["stopped"],
            longest_s * 1e3
        );
        if !r.ok {
            // The machine's own stall stopped it (the delay alone cannot: 6 ms < 40 ms).
            assert!(r.stderr.contains("end code"), "{}", r.stderr);
            continue;
        }
        assert!(
            r.stderr.contains("RIG_DEBUG_ANSWER_DELAY"),
            "the hook says so"
        );
        // The delayed answer, on the host's own clock: at least the 6 ms slept, at its row
        // (the loop's 601st answer; rows before the first answer and lost samples move it a
        // few rows).
        assert!(longest_s >= 0.006, "longest host_answer_s {longest_s}");
        assert!(
            (590..=640).contains(&row),
            "the longest answer at row {row}"
        );
        assert!(n(&link["host_answer_max_us"]) >= 6000);
        // Over the 2 ms budget: a late answer (and the sample skipped while the host slept).
        assert!(n(&link["host_late_answers"]) >= 1, "{link}");
        assert!(n(&link["host_late_ticks"]) >= 1, "{link}");
        // The rig ticked twice while the host slept: it missed at least the first command.
        assert!(n(&link["rig_missed_cmds"]) >= 1, "{link}");
        // The trace's last row agrees with metrics.json.
        let late = *r.trace.require("host_late_ticks").unwrap().last().unwrap();
        assert_eq!(late, link["host_late_ticks"].as_f64().unwrap());
        // Not a stop: the run reached its duration.
        assert!(r.metrics["stopped"].is_null());
        let t_s = r.trace.require("t_s").unwrap();
        assert!(t_s.last().is_some_and(|t| *t >= 2.99), "{:?}", t_s.last());
        // The viewer's replay of this trace (View ▸ Timing) shows the figures the bridge
        // measured itself: its histograms of the trace's columns against metrics.json's.
        let replay = render::live::Replay::open(&r.trace_path).expect("the trace replays");
        let v = replay.timing.expect("a rig trace has the timing columns");
        let answer = v.answer.expect("host_answer_s").run;
        let rtt = v.rtt.expect("rtt_s").run;
        assert_eq!(answer.max_us, n(&link["host_answer_max_us"]));
        assert_eq!(rtt.max_us, n(&link["rtt_max_us"]));
        for (got, want) in [
            (answer.median_us, &link["host_answer_median_us"]),
            (answer.p99_us, &link["host_answer_p99_us"]),
            (rtt.median_us, &link["rtt_median_us"]),
            (rtt.p99_us, &link["rtt_p99_us"]),
        ] {
            // The bridge also timed the arming's few 0 V answers, before the trace's rows: a
            // rank may move by a bin (1 µs below 2048 µs, 64 µs above).
            let bin = if got.max(n(want)) < 2048 { 2 } else { 64 };
            assert!(
                got.abs_diff(n(want)) <= bin,
                "replay {got} µs, metrics.json {want}"
            );
        }
        assert!(
            answer.over_period >= 1,
            "the 6 ms answer is over the period"
        );
        let (counters, _) = v.counters.expect("the counters of the last row");
        assert_eq!(counters.host_late_ticks, n(&link["host_late_ticks"]));
        assert_eq!(counters.rig_missed_cmds, n(&link["rig_missed_cmds"]));
        assert_eq!(
            v.watchdog_us,
            Some(40_000),
            "from metrics.json beside the trace"
        );
        return;
    }
    panic!("three attempts stopped by this machine's own stalls");
}

/// 60 ms late once, 1.5 s in, against a 25 ms watchdog (10 ticks): the rig latches fault 1 and
/// the run ends with code 1, its reason printed under `--quiet` with the host's late count.
#[test]
fn a_host_late_past_the_watchdog_trips_it_and_the_run_says_why() {
    let _one = lock();
    for attempt in 1..=3 {
        let r = run(
            &format!("watchdog{attempt}"),
            &["--duration-s", "30", "--watchdog-ms", "25"],
            "600:60",
            10.0,
        );
        let link = &r.metrics["link"];
        let (longest_s, row) = longest_answer(&r.trace);
        let end = r.trace.end_row();
        eprintln!(
            "attempt {attempt}: stopped {}, end row {end:?}, longest answer {:.2} ms at row \
             {row}, link {link}",
            r.metrics["stopped"],
            longest_s * 1e3
        );
        assert!(!r.ok, "a watchdog trip fails the run");
        let stopped = r.metrics["stopped"].as_str().unwrap_or_default();
        let code = *r.trace.require("rig_fault_code").unwrap().last().unwrap();
        // Stopped before the delay, or by something else (a stale link): retried.
        if !stopped.contains("rig fault 1") || row < 590 {
            continue;
        }
        assert_eq!(code, 1.0, "the end row's code is the watchdog's");
        assert!(end.is_some(), "the trace ends with its end row");
        assert!(longest_s >= 0.060, "longest host_answer_s {longest_s}");
        assert!(n(&link["host_late_ticks"]) >= 1, "{link}");
        // The rig counted the whole watchdog of missed commands before it tripped.
        assert!(n(&link["rig_missed_cmds"]) >= 10, "{link}");
        // `--quiet` still says why, and that the host was late.
        assert!(
            r.stderr.contains("end code 1 (watchdog)"),
            "stderr:\n{}",
            r.stderr
        );
        let words = format!("host_late_ticks {}", n(&link["host_late_ticks"]));
        assert!(r.stderr.contains(&words), "{words} in:\n{}", r.stderr);
        return;
    }
    panic!("three attempts stopped by something else than the watchdog after the delay");
}
