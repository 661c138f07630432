//! Issue 21's "the paper's six claims still hold with the rejection on": a copy of the assets in
//! which every pole-placement law of the paper's and the improved set (scenarios 03–06,
//! `self_tuning`) gets `[law.rejection]` with its defaults (tones estimated, 2–20 Hz), then
//! `rig paper --set improved`, which runs both sets and judges each claim on each. Every claim must
//! still be reproduced on both sets, and the rejection must really be on (scenario 05's metrics
//! carry `m{i}.im_gain`, the internal model's state, which only a law with `[law.rejection]`
//! reports; every law reports `m{i}.attenuation_db`).

mod common;
use common::{assets, rig, tmp};
use std::path::Path;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn the_six_claims_hold_with_the_rejection_on() {
    let t = tmp("paper-rejection", "claims");
    let a = t.join("assets");
    copy_dir(&assets(), &a);
    let mut with = 0;
    for set in ["paper", "improved"] {
        for e in std::fs::read_dir(a.join("scenarios").join(set)).unwrap() {
            let p = e.unwrap().path();
            let s = std::fs::read_to_string(&p).unwrap();
            if s.contains("kind = \"self_tuning\"") || s.contains("kind = \"fixed_rst\"") {
                assert!(!s.contains("[law.rejection]"), "{}", p.display());
                std::fs::write(&p, format!("{s}\n[law.rejection]\n")).unwrap();
                with += 1;
            }
        }
    }
    assert_eq!(with, 8, "scenarios 03-06 of both sets");
    let out_dir = t.join("out");
    let out = rig()
        .args(["paper", "--set", "improved", "--assets"])
        .arg(&a)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("| ") && l[2..].starts_with(|c: char| c.is_ascii_digit()))
        .collect();
    assert_eq!(rows.len(), 6, "{text}");
    for row in &rows {
        // The paper set's verdict and the improved set's, each its own cell.
        assert_eq!(
            row.matches("| yes |").count(),
            2,
            "a claim no longer holds: {row}"
        );
    }
    for set in ["paper", "improved"] {
        let m = std::fs::read_to_string(
            out_dir
                .join(format!("{set}-05-vibration-suppression"))
                .join("metrics.json"),
        )
        .unwrap();
        assert!(
            m.contains("\"m1.im_gain\""),
            "{set}: the rejection is not on"
        );
    }
}
