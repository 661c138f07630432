//! A trace as an MCAP file (the `mcap` crate), for Foxglove and PlotJuggler.
//!
//! One channel per signal group ([`group_of`]: positions, voltages, plant, estimator, design,
//! link, events), JSON messages with a JSON Schema (`jsonschema`, Foxglove's and PlotJuggler's
//! JSON support). Each row of the trace is one message per group, logged (and published) at
//! `t_s` in nanoseconds, holding `timestamp` (`{sec, nsec}`, Foxglove's time type), `tick`, `t_s`
//! and the group's columns by their trace names (empty cells: `null`). Each column's schema
//! property carries its unit (`unit`) and its meaning and timing (`description`), each channel's
//! metadata `COLUMN.unit`, and a metadata record `rig-trace-units` gives every column's
//! `unit; meaning; timing`. The `event` text column is its own channel, one message per row with
//! an event. Chunks are not compressed (no C codecs in the build).

use super::{Column, ExportError, io_err, trace_columns};
use crate::trace::TraceReader;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::path::Path;

/// The channels' topics, in the order they are created; [`group_of`] sends each column to one.
pub const TOPICS: [&str; 8] = [
    "/rig/positions",
    "/rig/voltages",
    "/rig/plant",
    "/rig/estimator",
    "/rig/design",
    "/rig/link",
    "/rig/events",
    "/rig/other",
];

/// The topic of a trace column ([`TOPICS`]); `None` for `tick` and `t_s`, which every message
/// carries.
///
/// - positions: `y{i}_m`, `r{i}_m`, `x{i}_true_m`, the twin's `y{i}_twin_m`, `y{i}_residual_m`;
/// - voltages: `u{i}_v`, `u{i}_applied_v`, `u{i}_unsat_v`, `sat{i}`;
/// - plant: `v{i}_true_m_per_s`, `wheel{i}_rad`, `fd{i}_n`, `end_stop{i}`;
/// - estimator: θ, `trP{i}`, `e{i}_m`, `dz{i}`;
/// - design: `cond`, `held`, `supervisor_fallback`, `supervisor_reason`, `state_limited`,
///   `conditioned`, the z-plane columns;
/// - link: `law_compute_s`, the rig's counters, the link columns;
/// - events: `event`; other: anything else.
pub fn group_of(name: &str) -> Option<&'static str> {
    let starts = |p: &str| name.starts_with(p);
    let digit_after = |p: &str| {
        name.strip_prefix(p)
            .and_then(|r| r.chars().next())
            .is_some_and(|c| c.is_ascii_digit())
    };
    let theta = {
        let b = name.as_bytes();
        (b.len() >= 3
            && (b[0] == b'a' || b[0] == b'b')
            && b[1].is_ascii_digit()
            && b[2].is_ascii_digit()
            && (b.len() == 3 || b[3] == b'_'))
            || starts("theta")
    };
    Some(match name {
        "tick" | "t_s" => return None,
        "event" => TOPICS[6],
        "cond"
        | "held"
        | "supervisor_fallback"
        | "supervisor_reason"
        | "state_limited"
        | "conditioned"
        | "cl_pole_max_abs"
        | "ctrl_pole_max_abs" => TOPICS[4],
        _ if starts("model_f") || starts("model_z") => TOPICS[4],
        _ if theta || digit_after("trP") || digit_after("dz") => TOPICS[3],
        // The rejection's internal model (tone{i}_hz, im{i}_gain, tone{i}_strength, w{i}_m).
        _ if digit_after("tone")
            || digit_after("im")
            || (digit_after("w") && name.ends_with("_m")) =>
        {
            TOPICS[4]
        }
        _ if digit_after("e") && name.ends_with("_m") => TOPICS[3],
        _ if digit_after("u") && name.ends_with("_v") || digit_after("sat") => TOPICS[1],
        _ if (digit_after("y") || digit_after("r") || digit_after("x")) && name.ends_with("_m") => {
            TOPICS[0]
        }
        _ if digit_after("v") || digit_after("wheel") || digit_after("fd") => TOPICS[2],
        _ if digit_after("end_stop") => TOPICS[2],
        _ if starts("rig_") || name == "law_compute_s" => TOPICS[5],
        _ if crate::trace::LINK_COLUMNS.contains(&name) => TOPICS[5],
        _ => TOPICS[7],
    })
}

/// What [`write`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct McapSummary {
    /// Topics of the channels written, with their message counts.
    pub channels: Vec<(String, u64)>,
    /// Messages in all.
    pub messages: u64,
}

/// Log time [ns] of a sample at `t_s` [s] (rounded to the nanosecond).
pub fn log_time_ns(t_s: f64) -> Option<u64> {
    (0.0..1.8e10)
        .contains(&t_s)
        .then(|| (t_s * 1e9).round() as u64)
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> ExportError + '_ {
    move |source| ExportError::Mcap {
        path: path.display().to_string(),
        source,
    }
}

fn number(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// Writes the trace at `trace_path` as an MCAP file at `out` ([module docs](self)).
pub fn write(trace_path: &Path, out: &Path) -> Result<McapSummary, ExportError> {
    let trace = TraceReader::open(trace_path)?;
    let cols = trace_columns(trace_path, trace.names())?;
    let t = trace.require("t_s")?;
    let tick = trace.column("tick");
    let mut times = Vec::with_capacity(t.len());
    for (row, v) in t.iter().enumerate() {
        times.push(log_time_ns(*v).ok_or_else(|| ExportError::Content {
            path: trace_path.display().to_string(),
            message: format!(
                "row {} (line {}): t_s = {v} is not a time ≥ 0",
                row,
                row + 2
            ),
        })?);
    }

    let file = std::fs::File::create(out).map_err(io_err(out, controller::FileOp::Create))?;
    let opts = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(concat!("rig ", env!("CARGO_PKG_VERSION"), " (mcap crate)"));
    let mut w = opts
        .create(std::io::BufWriter::new(file))
        .map_err(mcap_err(out))?;
    let me = mcap_err(out);

    // The dictionary as a metadata record.
    let dict: BTreeMap<String, String> = cols
        .iter()
        .map(|c| {
            (
                c.name.clone(),
                format!("{}; {}; {}", c.unit, c.meaning, c.timing),
            )
        })
        .collect();
    w.write_metadata(&mcap::records::Metadata {
        name: "rig-trace-units".into(),
        metadata: dict,
    })
    .map_err(&me)?;

    // One channel per group that has columns.
    struct Chan<'a> {
        id: u16,
        topic: &'static str,
        cols: Vec<(&'a Column, &'a [f64])>,
        count: u64,
    }
    let mut chans: Vec<Chan> = Vec::new();
    for topic in TOPICS {
        let members: Vec<(&Column, &[f64])> = cols
            .iter()
            .filter(|c| group_of(&c.name) == Some(topic))
            .filter_map(|c| trace.column(&c.name).map(|v| (c, v)))
            .collect();
        if members.is_empty() {
            continue;
        }
        let mut props = Map::new();
        props.insert(
            "timestamp".into(),
            json!({
                "type": "object",
                "title": "time",
                "description": "t_s as a time: the rig time of the sample",
                "properties": {"sec": {"type": "integer", "minimum": 0},
                               "nsec": {"type": "integer", "minimum": 0}}
            }),
        );
        props.insert(
            "tick".into(),
            json!({"type": ["integer", "null"], "unit": "1",
                   "description": "the rig's tick index of the sample"}),
        );
        props.insert(
            "t_s".into(),
            json!({"type": "number", "unit": "s", "description": "rig time of the sample [s]"}),
        );
        let mut meta = BTreeMap::new();
        meta.insert("units".into(), "rig-trace-units/1 (SI)".to_string());
        meta.insert("tick.unit".into(), "1".to_string());
        meta.insert("t_s.unit".into(), "s".to_string());
        for (c, _) in &members {
            let ty = if c.unit == "text" {
                json!("string")
            } else {
                json!(["number", "null"])
            };
            props.insert(
                c.name.clone(),
                json!({"type": ty, "unit": c.unit,
                       "description": format!("{} [{}]. Timing: {}", c.meaning, c.unit, c.timing)}),
            );
            meta.insert(format!("{}.unit", c.name), c.unit.clone());
        }
        let schema_name = format!("rig.{}", topic.trim_start_matches("/rig/"));
        let schema = json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": schema_name,
            "description": format!("rig trace columns of {topic}, one message per tick"),
            "type": "object",
            "properties": Value::Object(props),
        });
        let data = serde_json::to_vec(&schema).unwrap_or_default();
        let sid = w
            .add_schema(&schema_name, "jsonschema", &data)
            .map_err(&me)?;
        let id = w.add_channel(sid, topic, "json", &meta).map_err(&me)?;
        chans.push(Chan {
            id,
            topic,
            cols: members,
            count: 0,
        });
    }

    let events = trace.text_column("event");
    let mut messages = 0u64;
    for (row, &ns) in times.iter().enumerate() {
        for ch in chans.iter_mut() {
            let mut m = Map::new();
            m.insert(
                "timestamp".into(),
                json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000}),
            );
            let k = tick.map_or(row as f64, |c| c[row]);
            m.insert(
                "tick".into(),
                if k.is_finite() && k >= 0.0 {
                    json!(k as u64)
                } else {
                    Value::Null
                },
            );
            m.insert("t_s".into(), json!(t[row]));
            if ch.topic == TOPICS[6] {
                let text = events.and_then(|e| e.get(row)).map_or("", |s| s.as_str());
                if text.is_empty() {
                    continue;
                }
                m.insert("event".into(), json!(text));
            } else {
                for (c, v) in &ch.cols {
                    m.insert(c.name.clone(), number(v[row]));
                }
            }
            let data = serde_json::to_vec(&Value::Object(m)).unwrap_or_default();
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch.id,
                    sequence: ch.count as u32,
                    log_time: ns,
                    publish_time: ns,
                },
                &data,
            )
            .map_err(&me)?;
            ch.count += 1;
            messages += 1;
        }
    }
    w.finish().map_err(&me)?;
    Ok(McapSummary {
        channels: chans
            .iter()
            .map(|c| (c.topic.to_string(), c.count))
            .collect(),
        messages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_of_the_full_layout_has_a_group() {
        for c in super::super::columns::full_layout().dictionary() {
            let g = group_of(&c.name);
            match c.name.as_str() {
                "tick" | "t_s" => assert_eq!(g, None),
                _ => assert!(
                    g.is_some_and(|g| g != "/rig/other"),
                    "{} has no group",
                    c.name
                ),
            }
        }
        assert_eq!(group_of("y1_m"), Some("/rig/positions"));
        assert_eq!(group_of("y2_residual_m"), Some("/rig/positions"));
        assert_eq!(group_of("u1_applied_v"), Some("/rig/voltages"));
        assert_eq!(group_of("v1_true_m_per_s"), Some("/rig/plant"));
        assert_eq!(group_of("b42_mm_per_v"), Some("/rig/estimator"));
        assert_eq!(group_of("e2_m"), Some("/rig/estimator"));
        assert_eq!(group_of("end_stop1"), Some("/rig/plant"));
        assert_eq!(group_of("rtt_s"), Some("/rig/link"));
        assert_eq!(group_of("event"), Some("/rig/events"));
    }

    #[test]
    fn log_times_are_nanoseconds() {
        assert_eq!(log_time_ns(0.0), Some(0));
        assert_eq!(log_time_ns(0.0025), Some(2_500_000));
        assert_eq!(log_time_ns(40.0), Some(40_000_000_000));
        assert_eq!(log_time_ns(-1.0), None);
        assert_eq!(log_time_ns(f64::NAN), None);
    }
}
