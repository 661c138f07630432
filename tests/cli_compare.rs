//! `rig compare` end to end: two runs of the paper's PID scenario with different gains, a run
//! against itself, a bare trace, and bad inputs.

mod common;
use common::{assets, rig};

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn tmp(name: &str) -> PathBuf {
    common::tmp("compare", name)
}

/// The paper's PID tracking scenario (02), shortened to 6 s, with M1's gains scaled by `k`.
fn pid_scenario(dir: &Path, file: &str, k: f64) -> PathBuf {
    let text = std::fs::read_to_string(assets().join("scenarios/paper/02-pid-tracking.toml"))
        .unwrap()
        .replace("duration_s = 40.0", "duration_s = 6.0")
        .replace(
            "kp_v_per_m = 1500.0, ki_v_per_m_s = 3000.0, kd_v_s_per_m = 15.0",
            &format!(
                "kp_v_per_m = {:?}, ki_v_per_m_s = {:?}, kd_v_s_per_m = {:?}",
                1500.0 * k,
                3000.0 * k,
                15.0 * k
            ),
        );
    assert!(text.contains("duration_s = 6.0"), "the scenario changed");
    let p = dir.join(file);
    std::fs::write(&p, text).unwrap();
    p
}

/// Two run folders, A with the shipped gains and B with M1's halved (run once for all tests).
fn two_runs() -> &'static (PathBuf, PathBuf) {
    static RUNS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUNS.get_or_init(|| {
        let t = tmp("runs");
        let mut dirs = Vec::new();
        for (name, k) in [("a", 1.0), ("b", 0.5)] {
            let sc = pid_scenario(&t, &format!("{name}.toml"), k);
            common::rig_run_ok(&t.join(name), &sc);
            dirs.push(t.join(name).join("paper-02-pid-tracking"));
        }
        (dirs[0].clone(), dirs[1].clone())
    })
}

fn metrics(dir: &Path) -> serde_json::Map<String, Value> {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    v["metrics"].as_object().unwrap().clone()
}

fn compare_json(args: &[&Path], out: &Path) -> Value {
    let o = rig()
        .args(["compare", "--json", "--out"])
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The direction each metric of metrics.json has, written out here from the rule
/// (lower is better for errors, RMS, rail fraction; higher for suppression and fit; else none).
fn expected_direction(metric: &str) -> &'static str {
    let base = metric.split_once('.').unwrap().1;
    match base {
        "rms_error_m"
        | "peak_error_m"
        | "peak_region_rms_error_m"
        | "crossing_region_rms_error_m"
        | "saturation_fraction"
        | "rail_flips_per_s" => "lower",
        "amplitude_deficit_m" => "toward_zero",
        "suppression_ratio" | "fit_percent" => "higher",
        _ => "neutral",
    }
}

#[test]
fn two_tunings_table_agrees_with_their_metrics_json() {
    let (a, b) = two_runs();
    let (ma, mb) = (metrics(a), metrics(b));
    let t = tmp("two");
    let doc = compare_json(&[a, b], &t.join("plots"));
    assert_eq!(doc["schema"], "rig-compare/1");
    let rows = doc["metrics"].as_array().unwrap();
    assert_eq!(rows.len(), ma.len(), "one row per metric of metrics.json");
    let mut verdicts = 0;
    for row in rows {
        let name = row["metric"].as_str().unwrap();
        let va = ma[name].as_f64().unwrap();
        let vb = mb[name].as_f64().unwrap();
        assert_eq!(row["values"][0].as_f64().unwrap(), va, "{name}: A");
        assert_eq!(row["values"][1].as_f64().unwrap(), vb, "{name}: B");
        let ch = &row["changes"][0];
        assert_eq!(ch["run"], "B");
        let d = vb - va;
        assert!(
            (ch["abs"].as_f64().unwrap() - d).abs() <= 1e-12 * d.abs().max(1e-12),
            "{name}: change {} vs {d}",
            ch["abs"]
        );
        if va != 0.0 {
            let p = 100.0 * d / va.abs();
            assert!(
                (ch["percent"].as_f64().unwrap() - p).abs() <= 1e-9 * p.abs().max(1e-9),
                "{name}: % {} vs {p}",
                ch["percent"]
            );
        }
        let dir = expected_direction(name);
        assert_eq!(row["direction"], dir, "{name}");
        let want = match dir {
            _ if (vb - va).abs() <= 1e-9 * va.abs().max(vb.abs()) => "—",
            "lower" if vb < va => "better",
            "lower" => "worse",
            "higher" if vb > va => "better",
            "higher" => "worse",
            "toward_zero" if vb.abs() < va.abs() => "better",
            "toward_zero" => "worse",
            _ => "—",
        };
        assert_eq!(ch["verdict"], want, "{name}: A {va}, B {vb}");
        if want != "—" {
            verdicts += 1;
        }
    }
    // Halving M1's gains changes its tracking: the RMS error moves, and is judged.
    let rms = rows
        .iter()
        .find(|r| r["metric"] == "m1.rms_error_m")
        .unwrap();
    assert!(rms["changes"][0]["verdict"] != "—", "{rms}");
    assert!(verdicts >= 3, "{verdicts} verdicts");

    // The overlaid plots: three PNGs of the report's size.
    let plots: Vec<&str> = doc["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(plots.len(), 3, "{plots:?}");
    for name in ["positions.png", "errors.png", "voltages.png"] {
        let p = t.join("plots").join(name);
        let img = image::open(&p).unwrap();
        assert_eq!((img.width(), img.height()), (1400, 900), "{}", p.display());
    }
}

#[test]
fn the_table_names_the_runs_and_judges_the_rms_error() {
    let (a, b) = two_runs();
    let (ma, mb) = (metrics(a), metrics(b));
    let t = tmp("table");
    let o = rig()
        .args(["compare", "--no-plots", "--out"])
        .arg(&t)
        .arg(a)
        .arg(b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    // Both folders are named after the scenario: the runs are told apart by their parents.
    assert!(s.contains("A: a/paper-02-pid-tracking"), "{s}");
    assert!(s.contains("B: b/paper-02-pid-tracking"), "{s}");
    let line = s
        .lines()
        .find(|l| l.trim_start().starts_with("m1.rms_error_m"))
        .unwrap();
    let (va, vb) = (
        ma["m1.rms_error_m"].as_f64().unwrap(),
        mb["m1.rms_error_m"].as_f64().unwrap(),
    );
    let want = if vb < va { "better" } else { "worse" };
    assert!(line.trim_end().ends_with(want), "{line}");
    assert!(line.contains("%"), "{line}");
}

#[test]
fn a_run_against_itself_changes_nothing() {
    let (a, _) = two_runs();
    let t = tmp("self");
    let doc = compare_json(&[a, a], &t);
    let rows = doc["metrics"].as_array().unwrap();
    assert!(!rows.is_empty());
    for row in rows {
        let ch = &row["changes"][0];
        assert_eq!(ch["abs"].as_f64().unwrap(), 0.0, "{row}");
        assert_eq!(ch["verdict"], "—", "{row}");
        if let Some(p) = ch["percent"].as_f64() {
            assert_eq!(p, 0.0, "{row}");
        }
    }
    assert!(doc["warnings"].as_array().unwrap().is_empty(), "{doc}");
}

#[test]
fn a_bare_trace_gets_the_metrics_of_the_whole_trace() {
    let (a, b) = two_runs();
    let t = tmp("trace");
    let trace = a.join("trace.csv");
    let doc = compare_json(&[&trace, b], &t);
    assert!(
        doc["runs"][0]["source"]
            .as_str()
            .unwrap()
            .contains("computed"),
        "{doc}"
    );
    // RMS of y1 − r1 over every row of the CSV, computed here from its text.
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (iy, ir) = (
        head.iter().position(|h| *h == "y1_m").unwrap(),
        head.iter().position(|h| *h == "r1_m").unwrap(),
    );
    let (mut s, mut n) = (0.0, 0usize);
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        let e: f64 = c[iy].parse::<f64>().unwrap() - c[ir].parse::<f64>().unwrap();
        s += e * e;
        n += 1;
    }
    let want = (s / n as f64).sqrt();
    let row = doc["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "m1.rms_error_m")
        .unwrap();
    let got = row["values"][0].as_f64().unwrap();
    assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
    // The folder's metrics.json is over its window (from 2 s): the whole trace's differs.
    let windowed = metrics(a)["m1.rms_error_m"].as_f64().unwrap();
    assert!((got - windowed).abs() > 1e-9, "{got} {windowed}");
}

#[test]
fn bad_inputs_are_errors_naming_the_path_and_column() {
    let t = tmp("bad");
    let empty = t.join("not-a-run");
    std::fs::create_dir_all(&empty).unwrap();
    let (a, _) = two_runs();
    let o = rig().arg("compare").arg(a).arg(&empty).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&empty.display().to_string()) && e.contains("metrics.json"),
        "{e}"
    );

    let missing = t.join("nowhere");
    let o = rig().arg("compare").arg(a).arg(&missing).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains(&missing.display().to_string()), "{e}");

    // A trace without the voltages: the error names the file and the column.
    let thin = t.join("thin.csv");
    std::fs::write(
        &thin,
        "tick,t_s,y1_m,y2_m,r1_m,r2_m\n0,0,0,0,0,0\n1,0.0025,0,0,0,0\n",
    )
    .unwrap();
    let o = rig().arg("compare").arg(a).arg(&thin).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&thin.display().to_string()) && e.contains("u1_applied_v"),
        "{e}"
    );

    // One run only: clap asks for two.
    let o = rig().arg("compare").arg(a).output().unwrap();
    assert!(!o.status.success());
}

#[test]
fn different_durations_are_a_warning_naming_the_file() {
    let (a, _) = two_runs();
    let t = tmp("dur");
    // The first 100 rows of A's trace: a 0.2475 s run.
    let text = std::fs::read_to_string(a.join("trace.csv")).unwrap();
    let short: String = text.lines().take(101).map(|l| format!("{l}\n")).collect();
    let p = t.join("short.csv");
    std::fs::write(&p, short).unwrap();
    let doc = compare_json(&[a, &p], &t.join("plots"));
    let w = doc["warnings"].as_array().unwrap();
    assert!(
        w.iter().any(|w| {
            let w = w.as_str().unwrap();
            w.contains(&p.display().to_string()) && w.contains("t_s") && w.contains("durations")
        }),
        "{w:?}"
    );
}
