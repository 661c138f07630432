//! The serial bridge end to end: `rig emulate` (the rapier rig behind the rig side of the
//! protocol on a pty, at 400 Hz of wall clock) driven by `rig run` with `[serial]`.
//!
//! Wall-clock tests on a shared machine: a scheduling stall of 20 ms is a stale link by design,
//! so the closed loop is retried up to three times, and every attempt's figures are printed.

mod common;
use common::{assets, rig};

use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::tmp("emu", name)
}

/// The wall-clock tests run one at a time: two rigs at 400 Hz on two cores starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

use common::emulate;

fn serial_scenario(dir: &Path, port: &str, duration_s: f64) -> PathBuf {
    let text =
        std::fs::read_to_string(assets().join("scenarios/paper/05-vibration-suppression.toml"))
            .unwrap()
            .replace(
                "name = \"paper-05-vibration-suppression\"",
                "name = \"serial\"",
            )
            .replace("duration_s = 10.0", &format!("duration_s = {duration_s}"))
            .replace("suppression = true", "suppression = false")
            .replace(
                "../../models/paper-rig.toml",
                &assets().join("models/paper-rig.toml").display().to_string(),
            );
    let p = dir.join("serial.toml");
    std::fs::write(&p, format!("{text}\n[serial]\nport = \"{port}\"\n")).unwrap();
    p
}

/// The `link` object of a serial run's `metrics.json`: every key present, a number, and the
/// figures consistent with each other. Returns the object.
fn check_link_metrics(m: &serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    let link = m["link"]
        .as_object()
        .unwrap_or_else(|| panic!("metrics.json of a serial run has a `link` object: {m}"))
        .clone();
    let n = |k: &str| -> f64 {
        link.get(k)
            .and_then(|v| v.as_f64())
            .unwrap_or_else(|| panic!("link.{k} is a number: {link:?}"))
    };
    for k in [
        "samples",
        "commands_sent",
        "host_late_ticks",
        "host_late_answers",
        "host_skipped_samples",
        "rig_missed_cmds",
        "rig_late_ticks",
        "link_lost_samples",
        "frame_errors",
        "stale_events",
        "disconnects",
        "reconnects",
        "rtt_count",
        "rtt_median_us",
        "rtt_p99_us",
        "rtt_max_us",
        "host_answer_median_us",
        "host_answer_p99_us",
        "host_answer_max_us",
        "watchdog_ticks",
        "watchdog_ms",
        "stale_ms",
    ] {
        assert!(n(k) >= 0.0, "link.{k} = {}", n(k));
    }
    assert!(n("samples") > 0.0 && n("rtt_count") > 0.0, "{link:?}");
    assert!(n("rtt_median_us") <= n("rtt_p99_us") && n("rtt_p99_us") <= n("rtt_max_us"));
    assert!(n("rtt_max_us") > 0.0);
    assert!(
        n("host_answer_median_us") <= n("host_answer_p99_us")
            && n("host_answer_p99_us") <= n("host_answer_max_us")
            && n("host_answer_max_us") > 0.0,
        "{link:?}"
    );
    assert_eq!(
        n("host_late_ticks"),
        n("host_late_answers") + n("host_skipped_samples")
    );
    // The emulator's default watchdog and the scenario's default stale time.
    assert_eq!(
        (n("watchdog_ticks"), n("watchdog_ms"), n("stale_ms")),
        (4.0, 10.0, 20.0)
    );
    link
}

fn column(trace: &str, name: &str) -> Vec<String> {
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap_or("").to_string())
        .collect()
}

#[test]
fn self_tuning_closes_the_loop_on_the_emulated_rig_for_10_s() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let t = tmp("loop");
    let link = t.join("rig");
    // One freeze of the rig itself 2 s after it starts: a late tick the rig reports over the link.
    let (_emu, path) = emulate(
        &[
            "--duration-s",
            "60",
            "--freeze-at-s",
            "2",
            "--freeze-ms",
            "8",
        ],
        &link,
    );
    assert_eq!(path, link.display().to_string());
    let sc = serial_scenario(&t, &path, 10.0);
    let mut passed = false;
    for attempt in 1..=3 {
        // A retry after a watchdog trip clears the latched fault, as a user would.
        let out = rig()
            .args(["run", "--no-plots", "--clear-fault", "--out"])
            .arg(t.join(format!("o{attempt}")))
            .arg(&sc)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        eprintln!("attempt {attempt}:\n{stdout}\n{stderr}");
        let trace =
            std::fs::read_to_string(t.join(format!("o{attempt}/serial/trace.csv"))).unwrap();
        // Whatever happened, the trace holds the link and twin columns of every tick run.
        let states = column(&trace, "link_state");
        assert!(!states.is_empty());
        assert!(
            states.iter().all(|s| s == "2" || s == "3"),
            "link state codes"
        );
        assert!(!column(&trace, "y1_residual_m")[10].is_empty());
        // A rig trace measures what a simulated one cannot: the law's compute time on the wall
        // clock [s], every tick; and has no simulated true state.
        // (A stopped run's end row has no sample, and no compute time.)
        let compute: Vec<f64> = column(&trace, "law_compute_s")
            .iter()
            .filter(|c| !c.is_empty())
            .map(|c| c.parse().expect("a number of seconds"))
            .collect();
        assert!(compute.iter().all(|c| c.is_finite() && *c >= 0.0));
        let mut sorted = compute.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!(
            median > 0.0 && median < 0.0025,
            "measured, not a 0 placeholder, and well within a tick: median {median} s"
        );
        // The host's whole answer to each sample includes the law's compute on it.
        let answer = column(&trace, "host_answer_s");
        let answered: Vec<(f64, f64)> = answer
            .iter()
            .zip(&compute)
            .filter_map(|(a, c)| a.parse::<f64>().ok().map(|a| (a, *c)))
            .collect();
        assert!(
            answered.len() * 10 >= compute.len() * 9,
            "{} of {} rows answered",
            answered.len(),
            compute.len()
        );
        // (The answer is timed in whole µs from the sample's decoding, the compute in f64
        // from the law's call: allow the one µs of rounding.)
        assert!(
            answered.iter().all(|(a, c)| *a + 1e-6 >= *c),
            "an answer shorter than the law's compute"
        );
        let header = trace.lines().next().unwrap();
        assert!(
            !header
                .split(',')
                .any(|h| h == "x1_true_m" || h == "compute_us")
        );
        assert!(
            t.join(format!("o{attempt}/serial/trace.units.json"))
                .exists()
        );
        // Whatever happened, metrics.json has the link's figures as numbers.
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(t.join(format!("o{attempt}/serial/metrics.json"))).unwrap(),
        )
        .unwrap();
        let link_m = check_link_metrics(&m);
        eprintln!("metrics.json link: {link_m:?}");
        if out.status.success() {
            // 10 s of the rig's time at 400 Hz: the run ends with the sample of tick 4000, and
            // holds one row per tick less the samples lost on the link or skipped by the host.
            let ticks = column(&trace, "tick");
            assert_eq!(ticks.last().map(String::as_str), Some("4000"));
            let rows = trace.lines().count() - 1;
            let gaps = m["link"]["host_skipped_samples"].as_u64().unwrap()
                + m["link"]["link_lost_samples"].as_u64().unwrap();
            assert!(
                rows <= 4001 && rows as u64 + gaps >= 4001,
                "{rows} rows, {gaps} gaps"
            );
            let last = |c: &str| -> u64 {
                column(&trace, c)
                    .last()
                    .unwrap()
                    .parse()
                    .unwrap_or_else(|_| panic!("{c}: a count"))
            };
            let host_late = last("host_late_ticks");
            eprintln!("host_late_ticks in 10 s: {host_late}");
            // metrics.json's counters are those of the last sample the loop took: the trace's
            // last row.
            for c in [
                "rig_missed_cmds",
                "rig_late_ticks",
                "host_late_ticks",
                "link_lost_samples",
            ] {
                assert_eq!(
                    link_m[c].as_u64(),
                    Some(last(c)),
                    "{c}: metrics.json and the trace's last row"
                );
            }
            // The injected freeze 2 s in was a late tick, reported by the rig (since it booted).
            assert!(last("rig_late_ticks") >= 1, "{link_m:?}");
            // The vibration under the 6 Hz wheels stays suppressed (sim: about 0.1-0.4 mm).
            let a2 = m["metrics"]["m2.amplitude_m"].as_f64().unwrap();
            assert!(a2 < 0.001, "M2 amplitude {a2} m under control");
            passed = true;
            break;
        }
        assert!(
            ["link stale", "watchdog"]
                .iter()
                .any(|w| stdout.contains(w) || stderr.contains(w)),
            "only a stall may stop it: {stdout}{stderr}"
        );
    }
    assert!(
        passed,
        "three attempts stopped by scheduling stalls on this machine"
    );
}

#[test]
fn a_stall_past_20_ms_stops_the_law_and_keeps_the_trace() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A fresh emulator per attempt, its link stalled for 80 ms 2.5 s after it starts. An
    // attempt that a scheduling stall of this machine stops before the injected one (a stale
    // link or the rig's watchdog in the first 2 s) says so and is retried, up to three times.
    for attempt in 1..=3 {
        let t = tmp(&format!("stall{attempt}"));
        let link = t.join("rig");
        let (_emu, path) = emulate(
            &[
                "--duration-s",
                "30",
                "--stall-at-s",
                "2.5",
                "--stall-ms",
                "80",
            ],
            &link,
        );
        let sc = serial_scenario(&t, &path, 20.0);
        let out = rig()
            .args(["run", "--quiet", "--no-plots", "--out"])
            .arg(t.join("o"))
            .arg(&sc)
            .output()
            .unwrap();
        assert!(!out.status.success(), "the run must stop on the stall");
        let e = String::from_utf8_lossy(&out.stderr);
        let o = String::from_utf8_lossy(&out.stdout);
        assert!(e.contains("failed") || o.contains("STOPPED"), "{o}{e}");
        let trace = std::fs::read_to_string(t.join("o/serial/trace.csv")).unwrap();
        let rows = trace.lines().count() - 1;
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(t.join("o/serial/metrics.json")).unwrap(),
        )
        .unwrap();
        let why = m["stopped"].as_str().unwrap_or_default().to_string();
        eprintln!("attempt {attempt}: stopped after {rows} rows: {why}");
        assert!(
            why.contains("link stale") || why.contains("watchdog"),
            "only a stall may stop it: {why}"
        );
        // The run starts within 0.25 s of the emulator (measured: 2.50 s of rows at the stop)
        // and the stall comes at 2.5 s, so the injected stall stops it between rows 900 and 1100
        // (2.25-2.75 s of the run); an earlier stop is one of this machine's own stalls.
        if rows < 900 {
            continue;
        }
        // It ran until the stall, not the full 20 s, and the stall stopped it as stale.
        assert!(rows <= 1100, "{rows} rows: the stall did not stop it");
        assert!(why.contains("link stale"), "{why}");
        return;
    }
    panic!("three attempts stopped by scheduling stalls before the injected one");
}

#[test]
fn a_prbs_run_over_the_bridge_feeds_identify_and_replay() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let t = tmp("ident");
    let link = t.join("rig");
    let id_scenario = assets().join("scenarios/paper/01-identification.toml");
    let (_emu, path) = emulate(
        &[
            "--duration-s",
            "60",
            "--scenario",
            id_scenario.to_str().unwrap(),
        ],
        &link,
    );
    // The paper's identification experiment, 8 s of it, on the emulated rig.
    let text = std::fs::read_to_string(&id_scenario)
        .unwrap()
        .replace("duration_s = 20.0", "duration_s = 8.0");
    let sc = t.join("ident.toml");
    std::fs::write(&sc, format!("{text}\n[serial]\nport = \"{path}\"\n")).unwrap();
    let mut trace = None;
    for attempt in 1..=3 {
        let out_dir = t.join(format!("o{attempt}"));
        let out = rig()
            .args(["run", "--no-plots", "--clear-fault", "--out"])
            .arg(&out_dir)
            .arg(&sc)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        eprintln!("attempt {attempt}: {e}");
        if out.status.success() {
            trace = Some(out_dir.join("paper-01-identification/trace.csv"));
            break;
        }
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out_dir.join("paper-01-identification/metrics.json")).unwrap(),
        )
        .unwrap();
        let why = m["stopped"].as_str().unwrap_or_default().to_string();
        eprintln!("attempt {attempt} stopped: {why}");
        // A scheduling stall of the host (stale link) or of the answer (the rig's 10 ms
        // watchdog) is the only acceptable stop; the next run re-arms at connect.
        assert!(
            why.contains("link stale") || why.contains("watchdog"),
            "only a scheduling stall may stop it: {why} {e}"
        );
    }
    let trace = trace.expect("three attempts stopped by scheduling stalls on this machine");

    // `rig identify` on the rig's trace: the paper's claim holds as it does in simulation.
    let model = t.join("identified.toml");
    let out = rig()
        .args(["identify", "--data"])
        .arg(&trace)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    let o = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{o}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{o}");
    let id =
        sim::identify::identify_trace(&sim::trace::TraceReader::open(&trace).unwrap(), 2, 2, 0.0)
            .unwrap();
    for (i, ((f_t1, _), p)) in sim::identify::TABLE1_DIAGONAL_POLES
        .iter()
        .copied()
        .zip(id.diagonal_poles)
        .enumerate()
    {
        assert!(
            (p.freq_hz - f_t1).abs() / f_t1 < 0.05,
            "y{}: {:.3} Hz against Table 1's {f_t1} Hz",
            i + 1,
            p.freq_hz
        );
        assert!(
            id.fit_percent[i].is_some_and(|f| f > 85.0),
            "fit {:?}",
            id.fit_percent
        );
    }
    assert!(id.max_pole_abs < 1.0);
    assert!(model.exists());

    // `rig view --replay` opens it: every row, with the twin and the residual.
    let replay = render::live::Replay::open(&trace).unwrap();
    let rows = std::fs::read_to_string(&trace).unwrap().lines().count() - 1;
    assert_eq!(replay.stores.signals.read().len(), rows);
    let dia = replay.stores.diag.read();
    let twin = dia.latest(replay.stores.dia.twin[0]).unwrap().value;
    let resid = dia.latest(replay.stores.dia.residual[0]).unwrap().value;
    assert!(twin.is_finite() && resid.is_finite(), "{twin} {resid}");
    // The rig view of the replay draws the twin beside the measured masses.
    let mid = 0.5 * (replay.span_s.0 + replay.span_s.1);
    assert!(replay.pose_at(mid).twin_x_m.is_some());
}

#[test]
fn a_killed_host_latches_the_watchdog_and_clear_fault_brings_the_rig_back() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let t = tmp("killed");
    let link = t.join("rig");
    let (_emu, path) = emulate(&["--duration-s", "60"], &link);
    // A host that dies mid-run (kill -9): the rig stops getting commands.
    let long = serial_scenario(&t, &path, 30.0);
    let mut host = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(t.join("killed"))
        .arg(&long)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2500));
    host.kill().unwrap();
    let _ = host.wait();
    // The trace written so far survives, every complete line readable.
    let trace = sim::trace::TraceReader::open(&t.join("killed/serial/trace.csv")).unwrap();
    assert!(trace.len() > 100, "{} rows", trace.len());
    std::thread::sleep(std::time::Duration::from_millis(100));

    // The rig's watchdog latched a fault: a new run is refused, and told how to clear it.
    let short = t.join("short.toml");
    std::fs::copy(serial_scenario(&t, &path, 3.0), &short).unwrap();
    let out = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(t.join("refused"))
        .arg(&short)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        e.contains("latched fault") && e.contains("--clear-fault") && e.contains("watchdog"),
        "{e}"
    );

    // --clear-fault: FAULT_CLEAR, ARM, and the run completes (retried on scheduling stalls).
    let mut ok = false;
    for attempt in 1..=3 {
        let out = rig()
            .args(["run", "--quiet", "--no-plots", "--clear-fault", "--out"])
            .arg(t.join(format!("cleared{attempt}")))
            .arg(&short)
            .output()
            .unwrap();
        eprintln!(
            "attempt {attempt}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        if out.status.success() {
            ok = true;
            break;
        }
    }
    assert!(ok, "--clear-fault never brought the rig back");
}

#[test]
fn emulate_refuses_a_watchdog_over_50_ms_or_not_a_whole_number_of_ticks() {
    for (ms, why) in [
        ("60", "over 50 ms"),
        ("11", "whole number of 2.5 ms ticks"),
        ("0", "whole number"),
    ] {
        let out = rig()
            .args([
                "emulate",
                "--quiet",
                "--duration-s",
                "0.1",
                "--watchdog-ms",
                ms,
            ])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "--watchdog-ms {ms} accepted");
        assert!(
            e.contains(&format!("--watchdog-ms {ms}")) && e.contains(why),
            "--watchdog-ms {ms}: {e}"
        );
        assert!(
            out.stdout.is_empty(),
            "no pty was opened for --watchdog-ms {ms}"
        );
    }
}

/// Every run that ends early says why on stderr, also with `--quiet`, and exits non-zero: the
/// tick, the end code and its word, what the rig reported, what to try next; `metrics.json` keeps
/// the same as `end`. One emulator per cause, each injected 1.5 s into a 4 s run: the rig's
/// watchdog (the rig deaf to the host's commands), a stale link (nothing sent for 300 ms), the
/// rig's e-stop button, an unplugged port. An attempt that a scheduling stall of this shared
/// machine stopped otherwise is retried (up to three attempts per cause).
#[test]
fn every_early_end_prints_its_reason_with_quiet() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let t = tmp("ends");
    let cases: [(&str, &[&str], u16, &str, &str); 4] = [
        (
            "watchdog",
            &["--deaf-at-s", "1.5", "--deaf-ms", "200"],
            1,
            "watchdog",
            "rig doctor",
        ),
        (
            "stale",
            &["--stall-at-s", "1.5", "--stall-ms", "300"],
            256,
            "link_stale",
            "rig doctor",
        ),
        (
            "estop",
            &["--estop-at-s", "1.5"],
            7,
            "estop_button",
            "release the button",
        ),
        (
            "unplug",
            &["--disconnect-at-s", "1.5", "--disconnect-ms", "10000"],
            257,
            "disconnected",
            "/dev/serial/by-id",
        ),
    ];
    for (name, inject, code, word, advice) in cases {
        let mut seen = false;
        for attempt in 1..=3 {
            let link = t.join(format!("{name}{attempt}.rig"));
            let mut args = vec!["--duration-s", "30"];
            args.extend_from_slice(inject);
            let (_emu, path) = emulate(&args, &link);
            let sc = serial_scenario(&t, &path, 4.0);
            let out_dir = t.join(format!("{name}{attempt}"));
            let out = rig()
                .args(["run", "--quiet", "--no-plots", "--out"])
                .arg(&out_dir)
                .arg(&sc)
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&out.stdout);
            let e = String::from_utf8_lossy(&out.stderr);
            eprintln!("{name}, attempt {attempt}: {e}");
            assert!(
                !out.status.success(),
                "{name}: a stopped run exits non-zero"
            );
            assert!(stdout.is_empty(), "--quiet prints no summary: {stdout}");
            let m: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out_dir.join("serial/metrics.json")).unwrap(),
            )
            .unwrap();
            let end = &m["end"];
            let tick = end["tick"].as_u64().expect("metrics.json end.tick");
            // The injection comes 1.5 s after the emulator started, the run's tick 0 a
            // handshake later (about tick 500). Another end is a stall of this shared machine
            // (a watchdog or a stale link of its own): try again.
            if end["end_code"].as_u64() != Some(u64::from(code)) {
                eprintln!("{name}: stopped at tick {tick} by something else; retrying");
                continue;
            }
            assert!(
                tick > 100,
                "{name}: the run ran before the injection: tick {tick}"
            );
            assert_eq!(
                end["end_code"].as_u64(),
                Some(u64::from(code)),
                "{name}: {m}"
            );
            assert_eq!(end["end_name"].as_str(), Some(word), "{name}: {m}");
            assert!(
                e.contains(&format!("stopped at tick {tick} "))
                    && e.contains(&format!("end code {code} ({word})"))
                    && e.contains("try: ")
                    && e.contains(advice),
                "{name}: {e}"
            );
            // What the rig reported, from its last sample.
            assert!(
                e.contains("the rig reported: rig_missed_cmds"),
                "{name}: {e}"
            );
            // The watchdog's advice follows what the host saw: the emulator went deaf, so a
            // host that answered every sample in time is told the commands were lost on the
            // way, not that it was late.
            if name == "watchdog" {
                let late = m["link"]["host_late_ticks"]
                    .as_u64()
                    .expect("link.host_late_ticks");
                let expect = if late == 0 {
                    "host_late_ticks 0"
                } else {
                    "late over the session"
                };
                assert!(e.contains(expect), "{name}: host_late_ticks {late}: {e}");
            }
            // The reason comes once, before the count of failed scenarios.
            assert_eq!(e.matches("try: ").count(), 1, "{name}: {e}");
            assert!(e.contains("1 of 1 scenario(s) failed"), "{name}: {e}");
            seen = true;
            break;
        }
        assert!(seen, "{name}: three attempts stopped before the injection");
    }
    // A port that is not there: refused before the loop, naming the port.
    let sc = serial_scenario(&t, "/dev/rig-not-plugged-in", 4.0);
    let out = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(t.join("absent"))
        .arg(&sc)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(e.contains("/dev/rig-not-plugged-in"), "{e}");
}

/// `[serial] miss_policy` reaches the rig in ARM and the rig applies it, over a pty: the
/// emulator goes deaf for 6 ms (2–3 missed commands, under the 4-tick watchdog) 1.5 s in. With
/// `hold`, every missed tick applies the last command received (h); with `decay`, the k-th
/// consecutive miss applies h·(W−k)/W (W = the watchdog's ticks), to one DAC step (71 mV). Read
/// from the rig's own report of the applied voltage in the trace: the row that first counts a
/// miss still shows h, the next rows the missed ticks. An attempt that this shared machine's
/// stalls disturbed (a stop, a late host in the burst) is retried, up to five.
#[test]
fn the_miss_policy_reaches_the_rig_and_shapes_the_missed_ticks() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let t = tmp("miss-policy");
    const LSB_V: f64 = 9.0 / 127.0;
    for policy in ["hold", "decay"] {
        let mut checked = false;
        for attempt in 1..=5 {
            let link = t.join(format!("{policy}{attempt}.rig"));
            let (_emu, path) = emulate(
                &["--duration-s", "30", "--deaf-at-s", "1.5", "--deaf-ms", "6"],
                &link,
            );
            let sc = serial_scenario(&t, &path, 3.0);
            let text = std::fs::read_to_string(&sc).unwrap();
            std::fs::write(&sc, format!("{text}miss_policy = \"{policy}\"\n")).unwrap();
            let out_dir = t.join(format!("{policy}{attempt}"));
            let out = rig()
                .args(["run", "--quiet", "--no-plots", "--out"])
                .arg(&out_dir)
                .arg(&sc)
                .output()
                .unwrap();
            if !out.status.success() {
                eprintln!(
                    "{policy}, attempt {attempt}: stopped ({}); retrying",
                    String::from_utf8_lossy(&out.stderr)
                );
                continue;
            }
            let m: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out_dir.join("serial/metrics.json")).unwrap(),
            )
            .unwrap();
            let w = m["link"]["watchdog_ticks"]
                .as_f64()
                .expect("watchdog_ticks");
            let tr = sim::trace::TraceReader::open(&out_dir.join("serial/trace.csv")).unwrap();
            let col = |n: &str| tr.column(n).unwrap_or_else(|| panic!("trace column {n}"));
            let (mi, lt) = (col("rig_missed_cmds"), col("host_late_ticks"));
            let applied = [col("u1_applied_v"), col("u2_applied_v")];
            // The first burst of misses after the start (the injected deafness), and how many
            // ticks it missed.
            let Some(i0) = (101..mi.len()).find(|&i| mi[i] > mi[i - 1]) else {
                eprintln!("{policy}, attempt {attempt}: no missed command; retrying");
                continue;
            };
            let mut end = i0;
            while end + 1 < mi.len() && mi[end + 1] > mi[end] {
                end += 1;
            }
            let missed = (mi[end] - mi[i0 - 1]) as usize;
            // A host that was late in the burst would blur the pattern: try again.
            if lt[end] > lt[i0 - 1] || !(1..4).contains(&missed) || end + 1 >= mi.len() {
                eprintln!("{policy}, attempt {attempt}: {missed} misses, host late; retrying");
                continue;
            }
            // The axis whose held command is large enough to tell the policies apart.
            let u = if applied[0][i0].abs() >= applied[1][i0].abs() {
                applied[0]
            } else {
                applied[1]
            };
            let h = u[i0];
            if h.abs() < 0.5 {
                eprintln!("{policy}, attempt {attempt}: held command {h} V too small; retrying");
                continue;
            }
            for k in 1..=missed {
                let want = if policy == "decay" {
                    h * (w - k as f64) / w
                } else {
                    h
                };
                let got = u[i0 + k];
                assert!(
                    (got - want).abs() <= LSB_V + 1e-9,
                    "{policy}: miss {k} of {missed} applied {got} V, expected {want} V \
                     (held {h} V, watchdog {w} ticks)"
                );
            }
            checked = true;
            break;
        }
        assert!(
            checked,
            "{policy}: five attempts without a clean burst of misses"
        );
    }
}
