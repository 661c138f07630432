//! The scenarios we ship load, and the improved set is the paper's six experiments with only the
//! robust options added (issue 15; docs/adaptation-over-hours.md).

use sim::scenario::LoadedScenario;
use std::path::{Path, PathBuf};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenarios")
}

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            toml_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_scenario_loads() {
    let mut files = Vec::new();
    toml_files(&scenarios_dir(), &mut files);
    assert!(files.len() >= 17, "found only {files:?}");
    for f in &files {
        if let Err(e) = LoadedScenario::load(f) {
            panic!("{}: {e}", f.display());
        }
    }
}

fn table(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `sub` equals `base` plus keys from `allowed` only; returns the added keys.
fn added_keys(base: &toml::Table, sub: &toml::Table, allowed: &[&str], what: &str) -> Vec<String> {
    for (k, v) in base {
        assert_eq!(
            sub.get(k),
            Some(v),
            "{what}: `{k}` differs from the paper's"
        );
    }
    let added: Vec<String> = sub
        .keys()
        .filter(|k| !base.contains_key(*k))
        .cloned()
        .collect();
    for k in &added {
        assert!(
            allowed.contains(&k.as_str()),
            "{what}: `{k}` is not one of the robust options {allowed:?}"
        );
    }
    added
}

#[test]
fn the_improved_set_is_the_paper_set_plus_the_robust_options() {
    let dir = scenarios_dir();
    for f in [
        "01-identification.toml",
        "02-pid-tracking.toml",
        "03-self-tuning-ls.toml",
        "04-self-tuning-modified-ls.toml",
        "05-vibration-suppression.toml",
        "06-random-excitation.toml",
    ] {
        let mut paper = table(&dir.join("paper").join(f));
        let mut improved = table(&dir.join("improved").join(f));
        let name = |t: &toml::Table| t["name"].as_str().map(str::to_string);
        assert_eq!(
            name(&improved),
            name(&paper).map(|n| n.replace("paper-", "improved-")),
            "{f}"
        );
        let paper_law = paper.remove("law").and_then(|v| v.as_table().cloned());
        let improved_law = improved.remove("law").and_then(|v| v.as_table().cloned());
        for t in [&mut paper, &mut improved] {
            t.remove("name");
            t.remove("description");
        }
        // Plant, rig, references, metrics, duration and seed: the paper's.
        assert_eq!(improved, paper, "{f}: differs outside [law]");
        let (Some(mut pl), Some(mut il)) = (paper_law, improved_law) else {
            panic!("{f}: no [law] table");
        };
        let pe = pl.remove("estimator").and_then(|v| v.as_table().cloned());
        let ie = il.remove("estimator").and_then(|v| v.as_table().cloned());
        let design = added_keys(&pl, &il, &["roll_off"], f);
        let estimator = match (pe, ie) {
            (Some(p), Some(i)) => added_keys(&p, &i, &["dead_zone", "projection", "leakage"], f),
            (None, None) => Vec::new(),
            _ => panic!("{f}: one set has an estimator, the other not"),
        };
        let kind = il.get("kind").and_then(|k| k.as_str());
        match kind {
            Some("self_tuning") => {
                assert_eq!(design, ["roll_off"], "{f}: every self-tuning law rolls off");
                if f.starts_with("03") {
                    // The paper's LS with forgetting: its bursting is claim 3.
                    assert!(estimator.is_empty(), "{f}: {estimator:?}");
                } else {
                    let mut e = estimator.clone();
                    e.sort();
                    assert_eq!(e, ["dead_zone", "leakage", "projection"], "{f}");
                }
            }
            _ => assert!(
                design.is_empty() && estimator.is_empty(),
                "{f}: no adaptation, no options"
            ),
        }
    }
}
