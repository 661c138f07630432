//! `rig check`, `rig run` and `rig identify` on values the rig cannot take and on malformed
//! files (issue 14 §1–§2): every message names the file, the line and column of the key or value,
//! its dotted path, what was expected, with the value cut short, and is said once.

mod common;
use common::{assets, rig};

use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::tmp("check", name)
}

/// A valid scenario with `law` and `reference` bodies (line 4 is `[law]`).
fn scenario(law: &str, reference: &str) -> String {
    format!(
        "name = \"t\"\nduration_s = 1.0\n[plant]\nkind = \"linear\"\n[law]\n{law}\n[reference]\n{reference}\n"
    )
}

const FIXED: &str = "kind = \"fixed_rst\"\nmodel = \"builtin:table1\"";

/// `rig check` on `text` written to `dir/name`: (success, stdout).
fn check(dir: &Path, name: &str, text: impl AsRef<[u8]>) -> (bool, String) {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    let out = rig().arg("check").arg(&p).output().unwrap();
    let s =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), s)
}

#[test]
fn references_beyond_the_end_stops_are_refused() {
    let t = tmp("amplitude");
    for bad in ["1e308", "5.0", "-1.0"] {
        let reference =
            format!("m1 = {{ kind = \"sine\", amplitude = {bad}, frequency_hz = 0.5 }}");
        let (ok, s) = check(&t, "a.toml", scenario(FIXED, &reference));
        assert!(!ok, "{bad}: {s}");
        assert!(
            s.contains(&format!(
                "a.toml:9:35: reference.m1.amplitude = {bad}: expected a value in [0, 0.07"
            )) && s.contains("end stop"),
            "{bad}: {s}"
        );
    }
    // Legal but beyond the soft limits: a warning, in `rig check` and at `rig run`'s start.
    let law = format!(
        "kind = \"fixed_rst\"\nmodel = \"{}\"",
        assets().join("models/paper-rig.toml").display()
    );
    let reference = "m1 = { kind = \"sine\", amplitude = 0.072, frequency_hz = 0.5 }";
    let (ok, s) = check(&t, "w.toml", scenario(&law, reference));
    assert!(ok, "{s}");
    assert!(
        s.contains("1 warning")
            && s.contains("\nwarning ")
            && s.contains("w.toml:9:35: reference.m1.amplitude = 0.072: unusual"),
        "{s}"
    );
    let out = rig()
        .args(["run", "--quiet", "--no-plots", "--out"])
        .arg(t.join("out"))
        .arg(t.join("w.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("warning: ") && err.contains("w.toml:9:35: reference.m1.amplitude"),
        "{err}"
    );
}

#[test]
fn a_model_at_another_rate_and_estimators_that_overflow_are_refused() {
    let t = tmp("model");
    let text = std::fs::read_to_string(assets().join("models/table1.toml"))
        .unwrap()
        .replace("sample_rate_hz = 400.0", "sample_rate_hz = 1000.0");
    std::fs::write(t.join("fast.toml"), text).unwrap();
    let law = "kind = \"fixed_rst\"\nmodel = \"fast.toml\"";
    let (ok, s) = check(&t, "m.toml", scenario(law, ""));
    assert!(!ok, "{s}");
    assert!(
        s.contains("m.toml:7:9: law.model = \"fast.toml\": the model ")
            && s.contains("fast.toml:")
            && s.contains("sample_rate_hz = 1000.0: expected exactly 400 Hz"),
        "{s}"
    );
    for est in [
        "{ kind = \"constant_trace_dead_zone\", c1 = 1e308, delta = 0.0001 }",
        "{ kind = \"constant_trace_dead_zone\", c1 = 0.001, delta = 0.0001, p0 = 1e308 }",
    ] {
        let law = format!("kind = \"self_tuning\"\nmodel = \"builtin:table1\"\nestimator = {est}");
        let (ok, s) = check(&t, "e.toml", scenario(&law, ""));
        assert!(!ok, "{s}");
        assert!(
            s.contains("e.toml:8:") && s.contains("1e308: expected a value in (0, 1000000]"),
            "{s}"
        );
    }
}

#[test]
fn the_paper_scenarios_pass_without_warnings() {
    let dir = assets().join("scenarios/paper");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let out = rig().arg("check").args(&files).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{s}");
    assert!(!s.contains("warning"), "{s}");
}

#[test]
fn messages_name_the_key_and_point_at_it() {
    let t = tmp("messages");
    // A duplicate key is named.
    let (ok, s) = check(
        &t,
        "d.toml",
        "name = \"t\"\nduration_s = 1.0\nduration_s = 2.0\n[law]\nkind = \"none\"\n",
    );
    assert!(!ok);
    assert!(
        s.contains("d.toml:3:1: duration_s: duplicate key `duration_s`"),
        "{s}"
    );
    // An error inside [law] points at the key, not the header, and has no serde jargon.
    let (ok, s) = check(&t, "l.toml", scenario(&format!("{FIXED}\nd = \"two\""), ""));
    assert!(!ok);
    assert!(
        s.contains("l.toml:8:5: law.d: expected a whole number"),
        "{s}"
    );
    let (ok, s) = check(&t, "k.toml", scenario(FIXED, "m1 = { kind = { a = 1 } }"));
    assert!(!ok);
    assert!(
        s.contains("k.toml:9:") && s.contains("reference.m1") && !s.contains("variant identifier"),
        "{s}"
    );
    // A non-UTF-8 file is located at its first bad byte.
    let mut bytes = b"name = \"t\"\nduration_s = 1.0\ndescription = \"caf".to_vec();
    bytes.push(0xE9);
    bytes.extend_from_slice(b"\"\n[law]\nkind = \"none\"\n");
    let (ok, s) = check(&t, "u.toml", bytes);
    assert!(!ok);
    assert!(s.contains("u.toml:3:19:") && s.contains("0xE9"), "{s}");
    // A wrong-typed 10 MB value: the file is refused for its size, in a line.
    let text = |n: usize| {
        format!(
            "name = \"t\"\nduration_s = \"{}\"\n[law]\nkind = \"none\"\n",
            "9".repeat(n)
        )
    };
    let (ok, s) = check(&t, "huge.toml", text(10 << 20));
    assert!(!ok);
    assert!(s.len() < 1000 && s.contains("10485807 bytes"), "{s}");
    // Below the size limit, the value is cut to an excerpt.
    let (ok, s) = check(&t, "b.toml", text(900_000));
    assert!(!ok);
    assert!(s.len() < 1000, "{} bytes of output", s.len());
    assert!(
        s.contains("b.toml:2:14: duration_s: expected a number, found the string"),
        "{s}"
    );
    // Each error is said once.
    assert_eq!(s.matches("duration_s:").count(), 1, "{s}");
}

#[test]
fn files_of_unreasonable_size_are_refused_early() {
    let t = tmp("size");
    let p = t.join("huge.toml");
    let f = std::fs::File::create(&p).unwrap();
    f.set_len(1 << 30).unwrap();
    let start = std::time::Instant::now();
    let out = rig().arg("check").arg(&p).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success());
    assert!(start.elapsed().as_secs_f64() < 5.0);
    assert!(
        s.contains("1073741824 bytes") && s.contains("at most 1048576"),
        "{s}"
    );
}

#[test]
fn a_sweep_point_error_is_said_once() {
    let t = tmp("sweep");
    let sc = t.join("s.toml");
    std::fs::write(
        &sc,
        scenario(
            FIXED,
            "m1 = { kind = \"sine\", amplitude = 0.002, frequency_hz = 0.5 }",
        ),
    )
    .unwrap();
    let mut c = rig();
    for v in [
        "RIG_SHARD",
        "RIG_SHARD_COUNT",
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(v);
    }
    let out = c
        .args([
            "sweep",
            "--quiet",
            "--grid",
            "reference.m1.amplitude=0.1:0.2:2",
            "--out",
        ])
        .arg(t.join("out"))
        .arg(&sc)
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{s}");
    assert_eq!(s.matches("expected a value in").count(), 1, "{s}");
}

#[test]
fn identify_refuses_time_that_goes_back_and_names_the_rows() {
    let t = tmp("identify");
    let mut csv = String::from("tick,t_s,y1_m,y2_m,u1_applied_v,u2_applied_v\n");
    for k in 0..400u64 {
        // Rows 201 and 202 swapped in time (a damaged file).
        let tk = match k {
            200 => 201,
            201 => 200,
            _ => k,
        };
        let u = if (k / 7) % 2 == 0 { 5.0 } else { -5.0 };
        let v = if (k / 11) % 2 == 0 { 5.0 } else { -5.0 };
        csv.push_str(&format!(
            "{k},{},{},{},{u},{v}\n",
            tk as f64 * 0.0025,
            1e-4 * (k as f64 * 0.1).sin(),
            1e-4 * (k as f64 * 0.07).cos()
        ));
    }
    let data = t.join("trace.csv");
    std::fs::write(&data, csv).unwrap();
    let out = rig()
        .args(["identify", "--no-plot", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(t.join("m.toml"))
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{s}");
    assert!(s.contains("t_s does not increase at row(s) 202"), "{s}");
}
