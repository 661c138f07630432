//! `rig adaptation` end to end: a short self-tuning run with `rig run`, then the analysis of its
//! trace. The decimated CSV's θ and tr P are compared with the trace's own rows (read here from
//! the CSV text), the printed regressor check must show agreement to rounding, and a trace
//! without estimator columns is refused with the missing column named.

mod common;
use common::rig;

use std::path::{Path, PathBuf};

fn self_tuning_scenario(model: &Path) -> String {
    format!(
        r#"name = "adaptation-cli"
duration_s = 2.0
seed = 5
[plant]
kind = "linear"
[plant.sensors]
encoder = true
dac = true
noise_std_m = 0.00002
[law]
kind = "self_tuning"
model = "{}"
estimator = {{ kind = "constant_trace_dead_zone", c1 = 0.001, c2 = 0.0, a_bar = 1.0, delta = 0.0001, p0 = 0.1 }}
zeta = 0.7
wn_rad_per_s = 200.0
d = 2
[reference]
m1 = {{ kind = "sine", amplitude = 0.002, frequency_hz = 2.0 }}
"#,
        model.display()
    )
}

fn run(t: &Path, text: &str) -> PathBuf {
    common::rig_run_text(t, "s.toml", text);
    let dir = std::fs::read_dir(t)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.join("trace.csv").exists())
        .expect("a run folder with trace.csv");
    dir.join("trace.csv")
}

/// Header and rows of a CSV, from its text.
fn table(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

#[test]
fn the_analysis_of_a_short_self_tuning_run_matches_its_trace() {
    let t = common::tmp("adaptation", "short");
    let trace = run(
        &t,
        &self_tuning_scenario(&common::assets().join("models/paper-rig.toml")),
    );
    let out_dir = t.join("analysis");
    let out = rig()
        .arg("adaptation")
        .arg(&trace)
        .arg("--out")
        .arg(&out_dir)
        .args(["--window-s", "0.25", "--every-s", "0.25"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out_dir.join("adaptation.png").metadata().unwrap().len() > 10_000);
    // The printed check: "max |e_rebuilt − e_trace| = 1.23e-16 mm".
    let check = stdout
        .lines()
        .find(|l| l.starts_with("regressor check"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let v: f64 = check
        .split("= ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{check}"));
    assert!(v <= 1e-12, "{check}");
    assert!(stdout.contains("least excited direction"), "{stdout}");
    // Each decimated row holds the trace's θ and tr P at the same t_s.
    let (th, trows) = table(&trace);
    let (ah, arows) = table(&out_dir.join("adaptation.csv"));
    // 2 s at 400 Hz; updates from row 2, one point every 100 updates.
    assert_eq!(arows.len(), (trows.len() - 2) / 100, "{}", trows.len());
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    let (tt, at) = (col(&th, "t_s"), col(&ah, "t_s"));
    for name in ["a11", "b11_mm_per_v", "b42_mm_per_v", "trP1", "trP2"] {
        let (ti, ai) = (col(&th, name), col(&ah, name));
        for r in &arows {
            let t_s: f64 = r[at].parse().unwrap();
            let row = trows
                .iter()
                .find(|x| (x[tt].parse::<f64>().unwrap() - t_s).abs() < 1e-9)
                .unwrap();
            let want: f64 = row[ti].parse().unwrap();
            let got: f64 = r[ai].parse().unwrap();
            assert_eq!(want, got, "{name} at {t_s} s");
        }
    }
    // θ moved in this run (the reference excites it).
    let b11 = col(&ah, "b11_mm_per_v");
    let first: f64 = trows[0][col(&th, "b11_mm_per_v")].parse().unwrap();
    let last: f64 = arows.last().unwrap()[b11].parse().unwrap();
    assert_ne!(first, last);
    let _ = std::fs::remove_dir_all(&t);
}

#[test]
fn a_trace_without_estimator_columns_is_refused_by_name() {
    let t = common::tmp("adaptation", "fixed");
    let trace = run(&t, &common::short_linear_scenario_text(1.0));
    let out = rig()
        .arg("adaptation")
        .arg(&trace)
        .arg("--out")
        .arg(t.join("a"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("trace.csv") && err.contains("`trP1`"), "{err}");
    let _ = std::fs::remove_dir_all(&t);
}
