//! Helpers shared by the end-to-end tests of the `rig` binary.
#![allow(dead_code)] // each test crate uses a different subset

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `rig` binary the tests built.
pub fn rig() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rig"))
}

/// The repository's `assets/`.
pub fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// A fresh, empty temporary folder `rig-<suite>-<pid>-<name>`.
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rig-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `rig run --quiet --no-plots --out out_dir scenario`, failing the test with rig's stderr
/// if the run fails.
pub fn rig_run_ok(out_dir: &Path, scenario: &Path) {
    let out = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(out_dir)
        .arg(scenario)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Writes `text` to `dir/file_name` and runs it into `dir` ([`rig_run_ok`]). Returns the
/// scenario's path.
pub fn rig_run_text(dir: &Path, file_name: &str, text: &str) -> PathBuf {
    let sc = dir.join(file_name);
    std::fs::write(&sc, text).unwrap();
    rig_run_ok(dir, &sc);
    sc
}

/// A short fixed-RST run on the linear plant (a 2 mm, 1 Hz sine on M1, θ from
/// `assets/models/paper-rig.toml`), `duration_s` long: the scenario several tests run.
pub fn short_linear_scenario_text(duration_s: f64) -> String {
    let model = assets().join("models/paper-rig.toml");
    format!(
        r#"name = "short"
description = "a short linear-plant run"
duration_s = {duration_s:?}
seed = 3

[plant]
kind = "linear"

[law]
kind = "fixed_rst"
model = "{}"

[reference]
m1 = {{ kind = "sine", amplitude = 0.002, frequency_hz = 1.0 }}

[metrics]
window = {{ start_s = 0.5 }}
"#,
        model.display()
    )
}

/// A `rig emulate` process, killed when dropped.
pub struct Emulator(pub std::process::Child);

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `rig emulate --quiet --link LINK EXTRA...` and returns it with the pty path it printed.
pub fn emulate(extra: &[&str], link: &Path) -> (Emulator, String) {
    use std::io::{BufRead, BufReader};
    let mut child = rig()
        .args(["emulate", "--quiet", "--link"])
        .arg(link)
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap();
    let out = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line).unwrap();
    (Emulator(child), line.trim().to_string())
}
