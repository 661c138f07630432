//! Issue 21 on the serial path: a tone change costs no missed deadline. `rig emulate` runs the
//! rapier rig with both wheels stepping 6 → 9 Hz 5 s after it starts (scenario rejection/02's
//! wheels, moved earlier); `rig run` drives it over the pty with scenario rejection/02's law (the
//! tones estimated, not told) and `[serial]`. The trace must show the law's tone following the
//! step, and around it — from 0.25 s before the estimate leaves 6 Hz to 2 s after, where the
//! trackers re-converge and the Q sections are redesigned every tick — every host answer within
//! the rig's 2.5 ms deadline and no late tick counted.
//!
//! The machine is shared: its scheduler stalls a thread for about 100 ms under load, which is a
//! stale link by design. Such an attempt is told from the code by the trace: the law's own
//! compute time (`law_compute_s`) around the change stays small while the answer
//! (`host_answer_s`) or the link is late. Up to three attempts; each one's figures are printed.

mod common;
use common::{assets, emulate, rig};
use std::path::Path;

/// The rig's tick: the deadline of every host answer [s].
const DEADLINE_S: f64 = 0.0025;

fn column(trace: &str, name: &str) -> Vec<Option<f64>> {
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    lines
        .map(|l| l.split(',').nth(i).and_then(|c| c.parse::<f64>().ok()))
        .collect()
}

/// Scenario rejection/02 with its wheels stepping at `at_s`, lasting `duration_s`, models by
/// absolute path; with `[serial]` on `port` when given (the host), without (the emulated rig).
fn scenario(dir: &Path, name: &str, at_s: f64, duration_s: f64, port: Option<&str>) -> String {
    let text = std::fs::read_to_string(assets().join("scenarios/rejection/02-speed-step.toml"))
        .unwrap()
        .replace("at_s = 10.0", &format!("at_s = {at_s}"))
        .replace("duration_s = 20.0", &format!("duration_s = {duration_s}"))
        .replace("suppression = true", "suppression = false")
        .replace(
            "../../models/paper-rig.toml",
            &assets().join("models/paper-rig.toml").display().to_string(),
        );
    let text = match port {
        Some(p) => format!("{text}\n[serial]\nport = \"{p}\"\n"),
        None => text,
    };
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn a_tone_change_over_the_serial_link_misses_no_deadline() {
    let t = common::tmp("emu_rejection", "tone_change");
    let rig_side = scenario(&t, "rig", 5.0, 60.0, None);
    let mut verdicts = Vec::new();
    for attempt in 1..=3 {
        // A fresh rig each attempt, so that its wheels step 5 s after it starts.
        let link = t.join(format!("rig{attempt}"));
        let (_emu, path) = emulate(&["--duration-s", "60", "--scenario", &rig_side], &link);
        let host = scenario(&t, &format!("host{attempt}"), 5.0, 10.0, Some(&path));
        let out_dir = t.join(format!("o{attempt}"));
        let out = rig()
            .args(["run", "--no-plots", "--clear-fault", "--out"])
            .arg(&out_dir)
            .arg(&host)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let trace = std::fs::read_to_string(out_dir.join("rejection-02-speed-step/trace.csv"))
            .unwrap_or_default();
        if trace.is_empty() {
            verdicts.push(format!("attempt {attempt}: no trace: {stdout}{stderr}"));
            continue;
        }
        let time = column(&trace, "t_s");
        let tone = [column(&trace, "tone1_hz"), column(&trace, "tone2_hz")];
        let answer = column(&trace, "host_answer_s");
        let compute = column(&trace, "law_compute_s");
        let late = column(&trace, "host_late_ticks");
        // The tone change as the law sees it: the first estimate past 7.5 Hz after it had held
        // 6 Hz (within 0.2 Hz) on both outputs.
        let mut held = false;
        let mut change = None;
        for k in 0..time.len() {
            let f: Vec<f64> = tone.iter().filter_map(|c| c[k]).collect();
            if f.len() == 2 && f.iter().all(|f| (f - 6.0).abs() < 0.2) {
                held = true;
            }
            if held && f.iter().any(|f| *f > 7.5) {
                change = Some(k);
                break;
            }
        }
        let success = out.status.success();
        let Some(k) = change else {
            assert!(
                !success || !held,
                "attempt {attempt}: the law held 6 Hz but never followed the wheels to 9 Hz\n{stdout}"
            );
            verdicts.push(format!(
                "attempt {attempt}: stopped before the tone change (held 6 Hz: {held}): {stderr}"
            ));
            continue;
        };
        let t0 = time[k].unwrap_or(0.0);
        let window: Vec<usize> = (0..time.len())
            .filter(|&j| time[j].is_some_and(|t| t >= t0 - 0.25 && t <= t0 + 2.0))
            .collect();
        let max = |c: &[Option<f64>]| window.iter().filter_map(|&j| c[j]).fold(0.0f64, f64::max);
        let answered = window.iter().filter(|&&j| answer[j].is_some()).count();
        let (max_answer, max_compute) = (max(&answer), max(&compute));
        let first = window.first().and_then(|&j| late[j]).unwrap_or(0.0);
        let last = window.last().and_then(|&j| late[j]).unwrap_or(0.0);
        let verdict = format!(
            "attempt {attempt}: tone change seen at t = {t0:.3} s; over [{:.2}, {:.2}] s: {} rows, \
             {answered} answered, max host answer {:.0} us, max law compute {:.0} us, host late \
             ticks {first} -> {last}; run {}",
            t0 - 0.25,
            t0 + 2.0,
            window.len(),
            max_answer * 1e6,
            max_compute * 1e6,
            if success { "completed" } else { "stopped" }
        );
        eprintln!("{verdict}");
        verdicts.push(verdict.clone());
        // The window must be there in full (2.25 s at 400 Hz), mostly answered.
        let full = window.len() >= 850 && answered * 10 >= window.len() * 9;
        if success && full && max_answer <= DEADLINE_S && last == first {
            return;
        }
        // A late answer whose own law compute stayed far inside the tick is the machine (a
        // scheduling stall), not the redesign: retry. A law compute past the deadline is not.
        assert!(
            max_compute < DEADLINE_S,
            "{verdict}: the law itself took longer than the tick at the tone change"
        );
    }
    panic!(
        "three attempts disturbed by the machine's stalls (the law's compute stayed inside the \
         tick each time):\n{}",
        verdicts.join("\n")
    );
}
