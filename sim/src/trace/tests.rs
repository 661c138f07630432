use super::*;
use controller::arx::ArxModel;
use controller::arx::OutputUnit;
use controller::control_loop::{Recorder, RunEnd, TickRecord};
use controller::design::DesignSpec;
use controller::io::{AXES, RigStatus};
use controller::io::{Command, LinkInfo, LinkState, RigIoError, Sample};
use controller::law::{ControlLaw, FixedRst};
use std::path::PathBuf;

const TABLE1: &str = include_str!("../../../assets/models/table1.toml");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rig-trace-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join("trace.csv")
}

#[test]
fn rows_round_trip_and_header_names_units() {
    let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
    let law = FixedRst::new(model, DesignSpec::default()).unwrap();
    let path = tmp("rt");
    let layout = TraceLayout::for_arx(2, 2, 2, 0.0025);
    let mut w = TraceWriter::create(&path, layout.clone()).unwrap();
    for k in 0..250u64 {
        let s = Sample {
            tick: k,
            t_s: k as f64 * 0.0025,
            y_m: [k as f64 * 1e-4, -0.5e-3],
            applied_v: [1.25, -9.0],
            status: Default::default(),
        };
        let rec = TickRecord {
            sample: &s,
            reference_m: [0.015, 0.0],
            command: Command { volts: [3.0, 0.1] },
            diagnostics: law.diagnostics(),
            truth: None,
            compute_s: 0.0,
            law: &law,
            link: None,
            shadow_m: None,
        };
        w.record(&rec).unwrap();
    }
    drop(w);
    let r = TraceReader::open(&path).unwrap();
    assert_eq!(r.names(), layout.columns().as_slice());
    assert_eq!(r.len(), 250);
    assert!(!r.truncated());
    assert_eq!(r.column("y1_m").unwrap()[123], 123.0 * 1e-4);
    assert_eq!(r.column("u2_applied_v").unwrap()[7], -9.0);
    assert_eq!(r.column("a11").unwrap()[0], -1.9641);
    assert_eq!(r.column("b42_mm_per_v").unwrap()[0], -0.0127);
    assert!(r.column("x1_true_m").unwrap()[0].is_nan());
    // The z-plane analysis of a fixed design on its own model: the desired |z| = e^-0.35.
    let cl = r.column("cl_pole_max_abs").unwrap()[0];
    assert!((cl - (-0.35f64).exp()).abs() < 1e-9, "{cl}");
    let f1 = r.column("model_f1_hz").unwrap()[0];
    assert!((f1 - 4.41).abs() < 0.01, "{f1}");
    for c in [
        "t_s",
        "y1_m",
        "u1_v",
        "u1_applied_v",
        "fd1_n",
        "v1_true_m_per_s",
        "e1_m",
    ] {
        assert!(r.column(c).is_some(), "{c}");
    }
    // A simulated trace: no wall-clock column, no rig columns.
    for c in [
        "law_compute_s",
        "compute_us",
        "link_state",
        "rig_fault_code",
    ] {
        assert!(r.column(c).is_none(), "{c}");
    }
    // The units dictionary beside it names exactly the header's columns.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(units_beside(&path)).unwrap()).unwrap();
    let names: Vec<&str> = json["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, r.names());
    assert_eq!(json["schema"], "rig-trace-units/1");
}

/// Every layout a run can have.
fn all_layouts() -> Vec<TraceLayout> {
    let dt = 0.0025;
    let mut v = Vec::new();
    for base in [
        TraceLayout::without_model(dt),
        TraceLayout::for_arx(2, 2, 2, dt),
        TraceLayout::for_arx(2, 2, 2, dt).without_estimator(),
        TraceLayout::for_arx(2, 3, 1, dt).with_output_unit(OutputUnit::M),
        TraceLayout::for_arx(2, 2, 2, dt).with_pole_analysis(false),
        TraceLayout::for_arx(2, 2, 2, dt).with_rejection(true),
    ] {
        v.push(base.clone());
        v.push(base.clone().with_compute_time());
        v.push(base.clone().with_compute_time().with_events());
        v.push(base.with_rig_columns().with_compute_time());
    }
    v
}

#[test]
fn every_column_written_is_in_the_dictionary_with_a_unit_named_by_rule() {
    let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
    let law = FixedRst::new(model, DesignSpec::default()).unwrap();
    let suffixes: Vec<&str> = UNIT_SUFFIXES
        .iter()
        .map(|(_, s)| *s)
        .filter(|s| !s.is_empty())
        .collect();
    for (n, layout) in all_layouts().into_iter().enumerate() {
        let path = tmp(&format!("dict{n}"));
        let mut w = TraceWriter::create(&path, layout.clone()).unwrap();
        let s = Sample::default();
        w.record(&TickRecord {
            sample: &s,
            reference_m: [0.0; AXES],
            command: Command::ZERO,
            diagnostics: law.diagnostics(),
            truth: None,
            compute_s: 12e-6,
            law: &law,
            link: Some(Default::default()),
            shadow_m: Some([0.0; AXES]),
        })
        .unwrap();
        drop(w);
        let text = std::fs::read_to_string(&path).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
        assert_eq!(row.len(), header.len(), "layout {n}: row and header agree");
        let dict = layout.dictionary();
        for h in &header {
            let c = dict
                .iter()
                .find(|c| c.name == *h)
                .unwrap_or_else(|| panic!("layout {n}: `{h}` is not in the dictionary"));
            assert!(!c.meaning.is_empty() && !c.timing.is_empty(), "{h}");
            let suffix = unit_suffix(c.unit)
                .unwrap_or_else(|| panic!("`{h}`: unit `{}` is not a known unit", c.unit));
            if suffix.is_empty() {
                assert!(
                    !suffixes.iter().any(|s| h.ends_with(s)),
                    "`{h}` is a pure number but ends like a unit"
                );
            } else {
                assert!(
                    h.ends_with(suffix),
                    "`{h}` [{}] must end in {suffix}",
                    c.unit
                );
            }
        }
        assert_eq!(
            dict.len(),
            header.len(),
            "layout {n}: nothing listed but not written"
        );
        let mut seen = std::collections::HashSet::new();
        assert!(
            header.iter().all(|h| seen.insert(*h)),
            "layout {n}: unique names"
        );
        // Rig layouts have what they measure, simulated ones none of it.
        let has = |c: &str| header.contains(&c);
        assert_eq!(has("law_compute_s"), layout.compute_time);
        assert_eq!(
            has("rtt_s")
                && has("rig_missed_cmds")
                && has("rig_late_ticks")
                && has("host_late_ticks")
                && has("link_lost_samples"),
            layout.link
        );
        for old in ["rig_missed_commands", "samples_lost", "missed_deadlines"] {
            assert!(!has(old), "`{old}` is an old name");
        }
        assert_eq!(has("x1_true_m"), layout.truth);
        if layout.compute_time {
            let k = header.iter().position(|h| *h == "law_compute_s").unwrap();
            assert_eq!(row[k].parse::<f64>().unwrap(), 12e-6);
        }
    }
}

/// The reader's older names live in the one dictionary, each on the column it became: the
/// table of renames it gives is the one traces were written with (the table the reader had
/// before the names moved into the dictionary), every alias points at a column and no current
/// name is renamed; the text and link columns are dictionary columns of their kind and group.
#[test]
fn every_alias_and_every_named_column_is_a_dictionary_column() {
    let full = full_dictionary();
    let unit_of = |name: &str| full.iter().find(|c| c.name == name).map(|c| c.unit);
    let mut expected: Vec<(String, String, f64)> = [
        ("e1_mm", "e1_m", 1e3),
        ("e2_mm", "e2_m", 1e3),
        ("compute_us", "law_compute_s", 1e6),
        ("rtt_us", "rtt_s", 1e6),
        ("jitter_us", "jitter_s", 1e6),
        ("missed", "rig_missed_cmds", 1.0),
        ("rig_missed_commands", "rig_missed_cmds", 1.0),
        ("samples_lost", "link_lost_samples", 1.0),
        ("missed_deadlines", "host_late_ticks", 1.0),
        ("fault", "rig_fault_code", 1.0),
    ]
    .iter()
    .map(|(o, n, k)| (o.to_string(), n.to_string(), *k))
    .collect();
    // The paper's θ names, renamed by rule, are the b columns of a 2x2 ARX(2,2) in mm.
    for i in 1..=4 {
        for j in 1..=2 {
            expected.push((format!("b{i}{j}"), format!("b{i}{j}_mm_per_v"), 1.0));
        }
    }
    let mut got: Vec<(String, String, f64)> = legacy_columns()
        .into_iter()
        .map(|(o, n, k)| (o.to_string(), n.to_string(), k))
        .collect();
    expected.sort_by(|a, b| a.0.cmp(&b.0));
    got.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(got, expected);
    for (old, new, k) in legacy_columns() {
        assert!(
            unit_of(new).is_some(),
            "alias `{old}` → `{new}`: no such column"
        );
        assert!(
            unit_of(old).is_none(),
            "`{old}` is both an alias and a column"
        );
        assert_eq!(legacy_rename(old), Some((new.to_string(), k)), "{old}");
        assert!(k > 0.0 && k.is_finite(), "{old}: divisor {k}");
    }
    assert_eq!(unit_of("b11_mm_per_v"), Some("mm/V"));
    let text: Vec<&str> = full
        .iter()
        .filter(|c| is_text_column(&c.name))
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(text, ["event"]);
    for l in [
        "link_state",
        "rtt_s",
        "jitter_s",
        "host_answer_s",
        "frame_errors",
        "link_lost_samples",
        "reconnects",
        "host_late_ticks",
    ] {
        assert_eq!(
            column(l).map(|c| c.group),
            Some(Group::Link),
            "link column `{l}`"
        );
    }
    // Every column a current name: none of them is renamed on reading.
    for c in full {
        assert_eq!(legacy_rename(&c.name), None, "{} would be renamed", c.name);
    }
}

#[test]
fn older_traces_read_under_the_new_names_in_the_new_units() {
    let text = "tick,t_s,y1_m,e1_mm,e2_mm,a11,b11,b42,compute_us,missed,fault,rtt_us,jitter_us\n\
                0,0,0.001,2.5,-1,-1.9,0.05,-0.0127,40,3,0,250,12\n";
    let r = TraceReader::parse(text, "old.csv").unwrap();
    assert_eq!(r.legacy_columns(), 9);
    let v = |c: &str| r.require(c).unwrap()[0];
    assert_eq!(v("e1_m"), 2.5e-3);
    assert_eq!(v("e2_m"), -1e-3);
    assert_eq!(v("a11"), -1.9);
    assert_eq!(v("b11_mm_per_v"), 0.05);
    assert_eq!(v("b42_mm_per_v"), -0.0127);
    assert_eq!(v("law_compute_s"), 40e-6);
    assert_eq!(v("rig_missed_cmds"), 3.0);
    assert_eq!(v("rig_fault_code"), 0.0);
    assert_eq!(v("rtt_s"), 250e-6);
    assert_eq!(v("jitter_s"), 12e-6);
    assert!(r.column("e1_mm").is_none());
    // The link counters' names before the timing vocabulary (issue 11).
    let text = "tick,t_s,rig_missed_commands,samples_lost,missed_deadlines\n0,0,4,2,7\n";
    let r = TraceReader::parse(text, "v1-link.csv").unwrap();
    assert_eq!(r.legacy_columns(), 3);
    let v = |c: &str| r.require(c).unwrap()[0];
    assert_eq!(
        (
            v("rig_missed_cmds"),
            v("link_lost_samples"),
            v("host_late_ticks")
        ),
        (4.0, 2.0, 7.0)
    );
    // A current trace is read as it is.
    let now = "tick,t_s,e1_m,b11_mm_per_v\n0,0,0.0025,0.05\n";
    let r = TraceReader::parse(now, "new.csv").unwrap();
    assert_eq!(r.legacy_columns(), 0);
    assert_eq!(r.require("e1_m").unwrap()[0], 0.0025);
}

#[test]
fn events_are_written_at_their_tick_and_read_back_as_text() {
    let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
    let law = FixedRst::new(model, DesignSpec::default()).unwrap();
    let path = tmp("events");
    let layout = TraceLayout::for_arx(2, 2, 2, 0.0025)
        .with_compute_time()
        .with_events();
    assert_eq!(layout.columns().last().map(String::as_str), Some("event"));
    let mut w = TraceWriter::create(&path, layout).unwrap();
    for k in 0..5u64 {
        match k {
            0 => w.note_event("rec=start"),
            2 => {
                w.note_event("law=pid");
                w.note_event("zeta_m1=0.9, \"odd\"");
            }
            4 => w.note_event("estop=on"),
            _ => {}
        }
        let s = Sample {
            tick: k,
            t_s: k as f64 * 0.0025,
            ..Default::default()
        };
        w.record(&TickRecord {
            sample: &s,
            reference_m: [0.0; AXES],
            command: Command::ZERO,
            diagnostics: law.diagnostics(),
            truth: None,
            compute_s: 1e-6,
            law: &law,
            link: None,
            shadow_m: None,
        })
        .unwrap();
    }
    drop(w);
    let r = TraceReader::open(&path).unwrap();
    assert_eq!(r.len(), 5);
    let ev = r.text_column("event").expect("the event column");
    assert_eq!(
        ev,
        [
            "rec=start",
            "",
            "law=pid;zeta_m1=0.9_ _odd_",
            "",
            "estop=on"
        ]
    );
    // The numbers around it read as before.
    assert_eq!(r.require("t_s").unwrap()[4], 0.01);
    // Its unit is text, in the dictionary beside the trace.
    let json = std::fs::read_to_string(units_beside(&path)).unwrap();
    assert!(json.contains("\"unit\": \"text\""), "{json}");
    // A trace without the column (every `rig run` trace) has no events.
    let old = TraceReader::parse("tick,t_s\n0,0\n", "old.csv").unwrap();
    assert!(old.text_column("event").is_none());
    // Writers without the column ignore notes.
    let path = tmp("no-events");
    let mut w = TraceWriter::create(&path, TraceLayout::without_model(0.0025)).unwrap();
    w.note_event("law=pid");
    assert!(w.event.is_empty());
}

#[test]
fn theta_names_carry_the_b_unit() {
    let n = theta_column_names(2, 2, 2, OutputUnit::Mm);
    assert_eq!(n[0], "a11");
    assert_eq!(n[4], "b11_mm_per_v");
    assert_eq!(n[8], "a31");
    assert_eq!(n[15], "b42_mm_per_v");
    let g = theta_column_names(2, 1, 1, OutputUnit::M);
    assert_eq!(
        g,
        [
            "theta1_1",
            "theta1_2",
            "theta1_3_m_per_v",
            "theta1_4_m_per_v",
            "theta2_1",
            "theta2_2",
            "theta2_3_m_per_v",
            "theta2_4_m_per_v"
        ]
    );
}

#[test]
fn truncated_last_line_is_dropped_and_reported() {
    let text = "tick,t_s,y1_m\n0,0,0.1\n1,0.0025,0.2\n2,0.005,0.";
    let r = TraceReader::parse(text, "killed.csv").unwrap();
    assert_eq!(r.len(), 2);
    assert!(r.truncated());
    let short = "tick,t_s,y1_m\n0,0,0.1\n1,0.0025\n2,0.005,0.3\n";
    let e = TraceReader::parse(short, "bad.csv")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("bad.csv:3:"), "{e}");
    let e = TraceReader::parse("a,b\n1,2\n", "x.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("t_s"), "{e}");
    let e = TraceReader::parse("tick,t_s\n0,zero\n", "n.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("n.csv:2") && e.contains("`t_s`"), "{e}");
}

/// Records `n` ticks of a fixed RST law with a link `state` and the rig's counters.
fn record_rig_rows(w: &mut TraceWriter, law: &FixedRst, n: u64, link: Option<LinkInfo>) {
    for k in 0..n {
        let s = Sample {
            tick: 10 + 2 * k,
            t_s: (10 + 2 * k) as f64 * 0.0025,
            y_m: [1e-4, -1e-4],
            applied_v: [0.5, -0.5],
            status: RigStatus {
                missed_cmds: 3,
                late_ticks: 4,
                armed: true,
                ..Default::default()
            },
        };
        w.record(&TickRecord {
            sample: &s,
            reference_m: [0.0, 0.0],
            command: Command { volts: [1.0, 0.0] },
            diagnostics: law.diagnostics(),
            truth: None,
            compute_s: 1e-5,
            law,
            link,
            shadow_m: Some([0.0, 0.0]),
        })
        .unwrap();
    }
}

#[test]
fn a_stopped_run_ends_with_a_row_of_its_end_code_and_link_state() {
    let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
    let law = FixedRst::new(model, DesignSpec::default()).unwrap();
    let up = LinkInfo {
        health: LinkState::Up,
        link_lost_samples: 5,
        ..Default::default()
    };
    let stale = LinkInfo {
        health: LinkState::Stale,
        link_lost_samples: 9,
        host_late_ticks: 2,
        ..Default::default()
    };
    let error = RigIoError::LinkStale {
        elapsed_ms: 20.1,
        limit_ms: 20.0,
    };
    let end = RunEnd {
        tick: 3,
        error: &error,
        code: error.end_code(),
        link: Some(stale),
    };
    // A rig trace, and a viewer recording (events) of the same rig.
    for events in [false, true] {
        let path = tmp(&format!("end{events}"));
        let mut layout = TraceLayout::for_arx(2, 2, 2, 0.0025)
            .without_estimator()
            .with_rig_columns()
            .with_compute_time();
        if events {
            layout = layout.with_events();
        }
        let mut w = TraceWriter::create(&path, layout).unwrap();
        record_rig_rows(&mut w, &law, 3, Some(up));
        w.end(&end).unwrap();
        // Flushed at once: read while the writer is still open.
        let r = TraceReader::open(&path).unwrap();
        assert_eq!(r.len(), 4);
        assert_eq!(r.end_row(), Some(3));
        let at = |name: &str| r.column(name).unwrap()[3];
        // One tick after the last sample (tick 14, t = 35 ms), no sample cells.
        assert_eq!(at("tick"), 15.0);
        assert!((at("t_s") - 15.0 * 0.0025).abs() < 1e-12, "{}", at("t_s"));
        for c in [
            "y1_m",
            "r2_m",
            "u1_v",
            "u1_applied_v",
            "a11",
            "y1_twin_m",
            "rtt_s",
        ] {
            assert!(at(c).is_nan(), "{c}");
        }
        assert_eq!(at("rig_fault_code"), 256.0);
        assert_eq!(at("link_state"), 3.0);
        assert_eq!(at("link_lost_samples"), 9.0);
        assert_eq!(at("host_late_ticks"), 2.0);
        assert_eq!((at("rig_missed_cmds"), at("rig_late_ticks")), (3.0, 4.0));
        // The rows before it are untouched.
        assert_eq!(r.column("rig_fault_code").unwrap()[2], 0.0);
        assert_eq!(r.column("link_state").unwrap()[2], 2.0);
        match r.text_column("event") {
            Some(ev) => {
                assert!(events);
                assert_eq!(ev[3], "end=link_stale");
            }
            None => assert!(!events),
        }
        let kept = r.without_end_row();
        assert_eq!(kept.len(), 3);
        assert_eq!(kept.end_row(), None);
        assert!(kept.column("y1_m").unwrap().iter().all(|v| v.is_finite()));
    }
    // A simulated trace (no link, no event column) is left as it was.
    let path = tmp("end-sim");
    let mut w = TraceWriter::create(&path, TraceLayout::for_arx(2, 2, 2, 0.0025)).unwrap();
    record_rig_rows(&mut w, &law, 3, None);
    w.end(&end).unwrap();
    let r = TraceReader::open(&path).unwrap();
    assert_eq!((r.len(), r.end_row()), (3, None));
}

#[test]
fn rows_reach_the_file_once_50_ms_of_wall_clock_passed() {
    let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
    let law = FixedRst::new(model, DesignSpec::default()).unwrap();
    let path = tmp("flush");
    let layout = TraceLayout::for_arx(2, 2, 2, 0.0025).with_rig_columns();
    let mut w = TraceWriter::create(&path, layout).unwrap();
    let on_disk = || TraceReader::open(&path).unwrap().len();
    record_rig_rows(&mut w, &law, 1, None);
    // (Within 50 ms of the header's flush the row may still be buffered; a stall of this
    // machine may have flushed it. Only the rule's consequence is asserted.)
    std::thread::sleep(std::time::Duration::from_secs_f64(FLUSH_INTERVAL_S + 0.005));
    record_rig_rows(&mut w, &law, 1, None);
    // Far fewer rows than FLUSH_EVERY_TICKS, but the wall clock said flush.
    assert_eq!(on_disk(), 2);
    // The row bound holds as well, whatever the clock: 100 rows without a pause are flushed
    // by the 100th.
    let before = on_disk();
    record_rig_rows(&mut w, &law, FLUSH_EVERY_TICKS, None);
    assert!(on_disk() >= before + FLUSH_EVERY_TICKS as usize - 1);
    drop(w);
    assert_eq!(on_disk(), 2 + FLUSH_EVERY_TICKS as usize);
}
