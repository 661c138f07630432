//! Step-response metrics end to end (docs/design.md §10): `rig run` of a step reference writes
//! them per mass into `metrics.json` and the summary table, a sine writes none, and `rig sweep`
//! over ζ of the shipped `analysis/zeta-itae.toml` draws ITAE against ζ as a line plot. The
//! definitions themselves are tested against closed forms in `controller::step_metrics`.

mod common;
use common::{assets, rig, short_linear_scenario_text};

use serde_json::Value;
use std::path::Path;

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("step-metrics", name)
}

fn ok(out: &std::process::Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn zeta_itae() -> std::path::PathBuf {
    assets().join("scenarios/analysis/zeta-itae.toml")
}

#[test]
fn a_step_run_reports_its_step_response_and_a_sine_run_none() {
    let t = tmp("run");
    let stdout = ok(&rig()
        .args(["run", "--no-plots", "--out"])
        .arg(&t)
        .arg(zeta_itae())
        .output()
        .unwrap());
    for n in [
        "overshoot_percent",
        "rise_time_s",
        "itae_m_s2",
        "steady_state_error_m",
    ] {
        assert!(stdout.contains(n), "the summary table shows {n}: {stdout}");
    }
    let doc: Value = serde_json::from_str(
        &std::fs::read_to_string(t.join("analysis-zeta-itae/metrics.json")).unwrap(),
    )
    .unwrap();
    for i in ["m1", "m2"] {
        // The scenario's step: 0 → 5 mm at 0.1 s, one per mass, lasting to the end (1 s).
        let steps = doc["steps"][i].as_array().unwrap();
        assert_eq!(steps.len(), 1, "{i}: {steps:?}");
        let s = &steps[0];
        assert_eq!(s["at_s"].as_f64(), Some(0.1));
        assert_eq!(s["from_m"].as_f64(), Some(0.0));
        assert_eq!(s["to_m"].as_f64(), Some(0.005));
        assert!((s["duration_s"].as_f64().unwrap() - 0.9).abs() < 1e-9);
        // The aggregate of one step is that step.
        let m = &doc["metrics"];
        assert_eq!(m[format!("{i}.step_count")].as_f64(), Some(1.0));
        for k in [
            "overshoot_percent",
            "itae_m_s2",
            "iae_m_s",
            "ise_m2_s",
            "rise_time_s",
        ] {
            assert_eq!(m[format!("{i}.{k}")], s[k], "{i}.{k}");
        }
        // ITAE ≤ (duration)·IAE: t − t₀ never exceeds the segment's length.
        let (itae, iae) = (
            s["itae_m_s2"].as_f64().unwrap(),
            s["iae_m_s"].as_f64().unwrap(),
        );
        assert!(
            itae > 0.0 && itae <= 0.9 * iae,
            "{i}: ITAE {itae}, IAE {iae}"
        );
    }
    // A sine has no steps: no step metrics, no `steps`.
    let sc = t.join("sine.toml");
    std::fs::write(&sc, short_linear_scenario_text(1.0)).unwrap();
    ok(&rig()
        .args(["run", "--no-plots", "--quiet", "--out"])
        .arg(&t)
        .arg(&sc)
        .output()
        .unwrap());
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(t.join("short/metrics.json")).unwrap())
            .unwrap();
    assert!(doc.get("steps").is_none(), "{doc}");
    assert!(doc["metrics"].get("m1.itae_m_s2").is_none(), "{doc}");
    assert!(doc["metrics"].get("m1.rms_error_m").is_some(), "{doc}");
}

/// The CSV's rows as (header, rows).
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_zeta_sweep_draws_itae_against_zeta_as_a_line() {
    let t = tmp("sweep");
    let stdout = ok(&rig()
        .args(["sweep", "--quiet", "--grid", "zeta=0.4:1.0:7"])
        .args(["--metric", "m1.itae_m_s2,m2.itae_m_s2", "--out"])
        .arg(&t)
        .arg(zeta_itae())
        .output()
        .unwrap());
    let png = t.join("sweep-m1.itae_m_s2+m2.itae_m_s2.png");
    assert!(
        stdout.contains(&format!("line plot -> {}", png.display())),
        "{stdout}"
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let (header, rows) = read_csv(&t.join("sweep.csv"));
    let col = |name: &str| -> Vec<f64> {
        let j = header.iter().position(|h| h == name).unwrap_or_else(|| {
            panic!("no column {name} in {header:?}");
        });
        rows.iter().map(|r| r[j].parse().unwrap()).collect()
    };
    assert_eq!(rows.len(), 7);
    let zeta = col("zeta");
    let itae1 = col("m1.itae_m_s2");
    let itae2 = col("m2.itae_m_s2");
    assert!(
        itae1
            .iter()
            .chain(&itae2)
            .all(|v| v.is_finite() && *v > 0.0)
    );
    // Less damping, more overshoot: M1's overshoot falls as ζ rises (desired poles alone would
    // give exp(−πζ/√(1−ζ²)); the loop's zeros change the values, not the order).
    let os1 = col("m1.overshoot_percent");
    assert!(
        os1.windows(2).all(|w| w[1] < w[0] || w[1] == 0.0),
        "{os1:?}"
    );
    assert!(os1[0] > 10.0, "{os1:?}");
    // The paper's law has no integral action: on a rig with springs a step leaves an offset,
    // here growing with ζ, and over the 0.9 s after the step that offset dominates M1's ITAE,
    // which is then least at the smallest ζ swept (what the shipped note reports).
    let ess1 = col("m1.steady_state_error_m");
    assert!(ess1.windows(2).all(|w| w[1] > w[0]), "{ess1:?}");
    assert!(itae1.windows(2).all(|w| w[1] > w[0]), "{itae1:?}");
    assert!(
        stdout.contains(&format!(
            "lowest (best) m1.itae_m_s2 = {:.4e} at zeta={}",
            itae1[0], zeta[0]
        )),
        "{stdout}"
    );
}

#[test]
fn a_sweep_with_one_varied_parameter_draws_a_line_and_two_a_heatmap() {
    let t = tmp("kinds");
    // wn has one value: still a sweep over ζ, so a line, not a one-row heatmap.
    let stdout = ok(&rig()
        .args(["sweep", "--quiet", "--grid", "zeta=0.5|0.7|0.9,wn=200"])
        .args(["--metric", "m2.overshoot_percent", "--out"])
        .arg(&t)
        .arg(zeta_itae())
        .output()
        .unwrap());
    assert!(stdout.contains("line plot -> "), "{stdout}");
    let stdout = ok(&rig()
        .args(["sweep", "--quiet", "--grid", "zeta=0.5|0.9,wn=150|250"])
        .args(["--metric", "m2.overshoot_percent", "--out"])
        .arg(&t)
        .arg(zeta_itae())
        .output()
        .unwrap());
    assert!(stdout.contains("heatmap -> "), "{stdout}");
    assert!(t.join("sweep-m2.overshoot_percent.png").is_file());
}
