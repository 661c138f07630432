//! A trace as an MCAP file (the `mcap` crate), for Foxglove and PlotJuggler.
//!
//! One channel per signal group (each column's [`Group`] in the trace dictionary,
//! [`crate::trace::group_of`]: positions, voltages, plant, estimator, design, link, events, and
//! other for a column the dictionary does not know), JSON messages with a JSON Schema (`jsonschema`, Foxglove's and PlotJuggler's
//! JSON support). Each row of the trace is one message per group, logged (and published) at
//! `t_s` in nanoseconds, holding `timestamp` (`{sec, nsec}`, Foxglove's time type), `tick`, `t_s`
//! and the group's columns by their trace names (empty cells: `null`). Each column's schema
//! property carries its unit (`unit`) and its meaning and timing (`description`), each channel's
//! metadata `COLUMN.unit`, and a metadata record `rig-trace-units` gives every column's
//! `unit; meaning; timing`. The `event` text column is its own channel, one message per row with
//! an event. Chunks are not compressed (no C codecs in the build).

use super::{Column, ExportError, io_err, trace_columns};
use crate::trace::{Group, TraceReader};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::path::Path;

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
        group: Group,
        topic: &'static str,
        cols: Vec<(&'a Column, &'a [f64])>,
        count: u64,
    }
    let mut chans: Vec<Chan> = Vec::new();
    for group in Group::CHANNELS {
        let Some(topic) = group.topic() else {
            continue;
        };
        let members: Vec<(&Column, &[f64])> = cols
            .iter()
            .filter(|c| c.group == group)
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
            group,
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
            if ch.group == Group::Events {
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
    fn every_column_of_the_dictionary_has_a_channel() {
        use crate::trace::{full_dictionary, group_of};
        let topic = |n: &str| group_of(n).topic();
        for c in full_dictionary() {
            match c.name.as_str() {
                "tick" | "t_s" => assert_eq!(topic(&c.name), None),
                _ => assert!(
                    topic(&c.name).is_some_and(|g| g != "/rig/other"),
                    "{} has no group",
                    c.name
                ),
            }
        }
        assert_eq!(topic("y1_m"), Some("/rig/positions"));
        assert_eq!(topic("y2_residual_m"), Some("/rig/positions"));
        assert_eq!(topic("u1_applied_v"), Some("/rig/voltages"));
        assert_eq!(topic("u2_q_v"), Some("/rig/voltages"));
        assert_eq!(topic("v1_true_m_per_s"), Some("/rig/plant"));
        assert_eq!(topic("b42_mm_per_v"), Some("/rig/estimator"));
        assert_eq!(topic("e2_m"), Some("/rig/estimator"));
        assert_eq!(topic("end_stop1"), Some("/rig/plant"));
        assert_eq!(topic("w1_m"), Some("/rig/design"));
        assert_eq!(topic("rtt_s"), Some("/rig/link"));
        assert_eq!(topic("law_compute_s"), Some("/rig/link"));
        assert_eq!(topic("event"), Some("/rig/events"));
        // θ of other shapes and units (not in the paper-shaped dictionary), and unknown names.
        assert_eq!(topic("theta2_7_mm_per_v"), Some("/rig/estimator"));
        assert_eq!(topic("b11_m_per_v"), Some("/rig/estimator"));
        assert_eq!(topic("theta1_3"), Some("/rig/estimator"));
        assert_eq!(topic("my_probe"), Some("/rig/other"));
        assert_eq!(topic("thetax_1"), Some("/rig/other"));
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
