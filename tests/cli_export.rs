//! `rig export` end to end: a run's trace as MCAP and MAT v5, read back by independent readers
//! (the `mcap` crate's reader, the `matfile` crate, and scipy where installed) and compared value
//! by value with the CSV's text.

mod common;
use common::rig;

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    common::tmp("export", name)
}

/// A trace's CSV, parsed here from its text: header names and rows of cells (`None`: empty).
struct Csv {
    names: Vec<String>,
    rows: Vec<Vec<Option<f64>>>,
    text_cells: Vec<Vec<String>>,
}

fn read_csv(p: &Path) -> Csv {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut rows = Vec::new();
    let mut text_cells = Vec::new();
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), names.len());
        rows.push(
            cells
                .iter()
                .map(|c| c.parse::<f64>().ok().filter(|_| !c.is_empty()))
                .collect(),
        );
        text_cells.push(cells.iter().map(|c| c.to_string()).collect());
    }
    Csv {
        names,
        rows,
        text_cells,
    }
}

/// A short simulated run (the linear plant, a fixed RST law: θ, design and z-plane columns).
fn run_trace(t: &Path) -> PathBuf {
    common::rig_run_text(t, "short.toml", &common::short_linear_scenario_text(1.0));
    t.join("short/trace.csv")
}

fn export(trace: &Path, flag: &str, out: &Path) {
    let o = rig()
        .arg("export")
        .arg(trace)
        .arg(flag)
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Reads every message of an MCAP file with the mcap crate and checks it against the CSV:
/// log time = t_s in ns, every column once per row in exactly one channel, values equal.
fn check_mcap(mcap_path: &Path, csv: &Csv, units: &BTreeMap<String, String>) {
    let bytes = std::fs::read(mcap_path).unwrap();
    let col = |n: &str| csv.names.iter().position(|h| h == n).unwrap();
    let (it, ik) = (col("t_s"), col("tick"));
    // (topic, row) → seen columns
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let ch = &m.channel;
        assert_eq!(ch.message_encoding, "json");
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let sch: Value = serde_json::from_slice(&schema.data).unwrap();
        let row = *per_topic.entry(ch.topic.clone()).or_default();
        per_topic.insert(ch.topic.clone(), row + 1);
        let msg: Value = serde_json::from_slice(&m.data).unwrap();
        let exact = exact_numbers(std::str::from_utf8(&m.data).unwrap());
        // Event channels hold only the rows with an event; others one message per row.
        let r = if ch.topic == "/rig/events" {
            csv.rows
                .iter()
                .position(|c| c[ik] == msg["tick"].as_f64())
                .unwrap()
        } else {
            row
        };
        let t_s = csv.rows[r][it].unwrap();
        let ns = (t_s * 1e9).round() as u64;
        assert_eq!(m.log_time, ns, "{} row {r}", ch.topic);
        assert_eq!(m.publish_time, ns);
        assert_eq!(
            msg["timestamp"]["sec"].as_u64().unwrap(),
            ns / 1_000_000_000
        );
        assert_eq!(
            msg["timestamp"]["nsec"].as_u64().unwrap(),
            ns % 1_000_000_000
        );
        assert_eq!(exact["t_s"], Some(t_s));
        assert_eq!(msg["tick"].as_f64(), csv.rows[r][ik]);
        for (k, v) in msg.as_object().unwrap() {
            if ["timestamp", "tick", "t_s"].contains(&k.as_str()) {
                continue;
            }
            let c = col(k);
            if k == "event" {
                assert_eq!(v.as_str().unwrap(), csv.text_cells[r][c]);
            } else {
                assert!(v.is_number() || v.is_null(), "{k}: {v}");
                assert_eq!(exact[k], csv.rows[r][c], "{k} at row {r}");
            }
            *seen.entry(k.clone()).or_default() += 1;
            // Units: in the schema and in the channel metadata, as the units dictionary says.
            let want = &units[k];
            assert_eq!(&sch["properties"][k]["unit"], want.as_str(), "{k}");
            assert_eq!(ch.metadata[&format!("{k}.unit")], *want, "{k}");
            assert!(
                sch["properties"][k]["description"]
                    .as_str()
                    .unwrap()
                    .contains("Timing:"),
                "{k}"
            );
        }
    }
    let events = csv.names.iter().position(|n| n == "event").map_or(0, |c| {
        csv.text_cells.iter().filter(|r| !r[c].is_empty()).count()
    });
    for n in &csv.names {
        if n == "tick" || n == "t_s" {
            continue;
        }
        let want = if n == "event" { events } else { csv.rows.len() };
        assert_eq!(seen.get(n).copied().unwrap_or(0), want, "column {n}");
    }
}

/// The numbers of a flat JSON message, parsed exactly from their text (`null`: `None`).
/// serde_json's default float parser may be one ulp off (its `float_roundtrip` feature is not
/// on), and the check is for equality. The nested `timestamp` object is skipped; string values
/// (the events channel) are left out.
fn exact_numbers(text: &str) -> BTreeMap<String, Option<f64>> {
    let body = text
        .trim()
        .strip_prefix('{')
        .and_then(|b| b.strip_suffix('}'))
        .unwrap();
    let body = match body.find("\"timestamp\":{") {
        Some(a) => {
            let b = a + body[a..].find('}').unwrap();
            format!("{}{}", &body[..a], &body[b + 1..])
        }
        None => body.to_string(),
    };
    body.split(',')
        .filter(|kv| !kv.is_empty())
        .filter_map(|kv| {
            let (k, v) = kv.split_once(':')?;
            let k = k.trim().trim_matches('"').to_string();
            let v = v.trim();
            if v.starts_with('"') {
                return None;
            }
            Some((k, (v != "null").then(|| v.parse::<f64>().unwrap())))
        })
        .collect()
}

fn units_of(trace: &Path) -> BTreeMap<String, String> {
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(trace.with_extension("units.json")).unwrap())
            .unwrap();
    doc["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["unit"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn mcap_reads_back_every_value_and_timestamp() {
    let t = tmp("mcap");
    let trace = run_trace(&t);
    let csv = read_csv(&trace);
    assert!(
        csv.rows.len() > 100 && csv.names.len() > 30,
        "{}",
        csv.names.len()
    );
    let out = t.join("trace.mcap");
    export(&trace, "--mcap", &out);
    check_mcap(&out, &csv, &units_of(&trace));
}

/// Checks every numeric column of the CSV in a MAT file read by the `matfile` crate.
fn check_mat_doubles(mat: &Path, csv: &Csv) {
    let f = matfile::MatFile::parse(std::fs::File::open(mat).unwrap()).unwrap();
    let n = csv.rows.len();
    for (c, name) in csv.names.iter().enumerate() {
        if name == "event" {
            continue;
        }
        let a = f
            .find_by_name(name)
            .unwrap_or_else(|| panic!("{name} missing"));
        assert_eq!(a.size(), &vec![n, 1], "{name}");
        let matfile::NumericData::Double { real, imag } = a.data() else {
            panic!("{name} is not double")
        };
        assert!(imag.is_none());
        for (r, row) in csv.rows.iter().enumerate() {
            match row[c] {
                Some(v) => assert_eq!(real[r], v, "{name} row {r}"),
                None => assert!(real[r].is_nan(), "{name} row {r}"),
            }
        }
    }
}

/// scipy's loadmat, where installed (`RIG_SCIPY_PYTHON`, default `python3`): the structs
/// `units`, `meanings`, `timings` and the `event` cells. `false` when scipy is not there.
fn check_mat_with_scipy(
    mat: &Path,
    csv_path: &Path,
    csv: &Csv,
    units: &BTreeMap<String, String>,
) -> bool {
    let py = std::env::var("RIG_SCIPY_PYTHON").unwrap_or_else(|_| "python3".into());
    // Python reads the CSV itself (float() of each cell is exact) and compares it with
    // loadmat's arrays bit for bit; it prints the units and the mismatches.
    let script = r#"
import csv, json, math, sys
import scipy.io
s = scipy.io.loadmat(sys.argv[1], squeeze_me=False, chars_as_strings=True)
rows = list(csv.reader(open(sys.argv[2])))
head, rows = rows[0], rows[1:]
bad = []
for c, name in enumerate(head):
    if name == "event":
        got = [str(x[0]) if x.size else "" for x in s["event"][:, 0]]
        if got != [r[c] for r in rows]:
            bad.append("event")
        continue
    v = s[name]
    if v.shape != (len(rows), 1):
        bad.append(f"{name}: shape {v.shape}")
        continue
    for k, r in enumerate(rows):
        want = float(r[c]) if r[c] != "" else float("nan")
        x = float(v[k, 0])
        if not (x == want or (math.isnan(x) and math.isnan(want))):
            bad.append(f"{name} row {k}: {x!r} vs {want!r}")
u = s["units"][0, 0]
units = {f: (str(u[f][0]) if u[f].size else "") for f in u.dtype.names}
print(json.dumps({"units": units, "bad": bad[:20],
                  "timings": len(s["timings"][0, 0].dtype.names),
                  "meanings": len(s["meanings"][0, 0].dtype.names),
                  "u1_applied_timing": str(s["timings"][0, 0]["u1_applied_v"][0])
                      if "u1_applied_v" in u.dtype.names else ""}))
"#;
    let o = match std::process::Command::new(&py)
        .arg("-c")
        .arg(script)
        .arg(mat)
        .arg(csv_path)
        .output()
    {
        Ok(o) => o,
        Err(_) => return false,
    };
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && err.contains("No module named 'scipy'") {
        return false;
    }
    assert!(o.status.success(), "{err}");
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["bad"].as_array().unwrap().len(), 0, "{}", doc["bad"]);
    for (name, unit) in units {
        assert_eq!(doc["units"][name], unit.as_str(), "{name}");
    }
    assert_eq!(doc["units"].as_object().unwrap().len(), csv.names.len());
    assert_eq!(doc["timings"].as_u64().unwrap() as usize, csv.names.len());
    assert_eq!(doc["meanings"].as_u64().unwrap() as usize, csv.names.len());
    if csv.names.iter().any(|n| n == "u1_applied_v") {
        assert!(
            doc["u1_applied_timing"]
                .as_str()
                .unwrap()
                .contains("tick k-1 to tick k"),
            "{doc}"
        );
    }
    true
}

#[test]
fn mat_reads_back_every_column() {
    let t = tmp("mat");
    let trace = run_trace(&t);
    let csv = read_csv(&trace);
    let out = t.join("trace.mat");
    export(&trace, "--mat", &out);
    check_mat_doubles(&out, &csv);
    if !check_mat_with_scipy(&out, &trace, &csv, &units_of(&trace)) {
        eprintln!(
            "note: scipy not installed; the MAT structs were checked by matfile's parse only"
        );
    }
}

/// A hand-written trace with an `event` column, empty cells and no units dictionary beside it:
/// the units come from the dictionary of every column, the events are their own channel and a
/// cell array.
#[test]
fn a_recording_with_events_and_no_units_file() {
    let t = tmp("events");
    let trace = t.join("rec.csv");
    std::fs::write(
        &trace,
        "tick,t_s,y1_m,y2_m,u1_applied_v,trP1,event\n\
         0,0,0.001,-0.002,0,,rec=start;law=pid\n\
         1,0.0025,0.0011,-0.0021,0.5,12.5,\n\
         2,0.005,0.0012,-0.0022,-9,,estop=on\n",
    )
    .unwrap();
    let csv = read_csv(&trace);
    let units: BTreeMap<String, String> = [
        ("y1_m", "m"),
        ("y2_m", "m"),
        ("u1_applied_v", "V"),
        ("trP1", "1"),
        ("event", "text"),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    let mcap = t.join("rec.mcap");
    export(&trace, "--mcap", &mcap);
    check_mcap(&mcap, &csv, &units);
    let mat = t.join("rec.mat");
    export(&trace, "--mat", &mat);
    check_mat_doubles(&mat, &csv);
    check_mat_with_scipy(&mat, &trace, &csv, &units);
}

#[test]
fn bad_exports_are_errors_naming_the_file() {
    let t = tmp("bad");
    let o = rig()
        .arg("export")
        .arg(t.join("none.csv"))
        .arg("--mat")
        .arg(t.join("x.mat"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("none.csv"));
    let bad = t.join("bad.csv");
    std::fs::write(&bad, "t_s,y-1\n0,1\n").unwrap();
    let o = rig()
        .arg("export")
        .arg(&bad)
        .arg("--mat")
        .arg(t.join("x.mat"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.csv") && e.contains("y-1"), "{e}");
    let o = rig().arg("export").arg(&bad).output().unwrap();
    assert!(!o.status.success());
}
