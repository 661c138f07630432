//! The units dictionary of a trace's columns, as the exports carry it, and as docs/trace-columns.md
//! documents it ([`markdown`]; a test keeps the two equal).

use super::{ExportError, io_err};
use crate::trace::{ArxShape, TraceLayout, UNIT_SUFFIXES, units_beside};
use controller::arx::OutputUnit;
use serde::Deserialize;
use std::path::Path;

/// One column of an exported trace: name, unit, meaning and timing (owned; read from a
/// `NAME.units.json` or from [`full_layout`]'s dictionary).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Column {
    /// The header name.
    pub name: String,
    /// The unit (one of [`UNIT_SUFFIXES`]' names; `"1"`: a pure number).
    pub unit: String,
    /// What it is.
    pub meaning: String,
    /// When in the tick it holds.
    pub timing: String,
}

/// The layout with every group of columns a trace can have: a 2×2 ARX(2,2) self-tuning law in
/// millimetres with the z-plane analysis, the simulated plant's true state, compute time, link
/// and shadow-twin columns and the `event` column. No run writes all of them (a rig trace has
/// no true state); its dictionary is the superset that documents them all.
pub fn full_layout() -> TraceLayout {
    TraceLayout {
        arx: Some(ArxShape {
            m: 2,
            na: 2,
            nb: 2,
            unit: OutputUnit::Mm,
        }),
        dt_s: crate::TICK_S,
        truth: true,
        estimator: true,
        design: true,
        pole_analysis: true,
        compute_time: true,
        link: true,
        twin: true,
        events: true,
        rejection: true,
    }
}

#[derive(Deserialize)]
struct UnitsDoc {
    columns: Vec<Column>,
}

/// The dictionary entries of `names`, the columns of the trace at `trace`, in order: from the
/// `NAME.units.json` beside it when there is one, else from [`full_layout`]'s dictionary; a name
/// in neither gets the unit of its suffix and the meaning "unknown".
pub fn trace_columns(trace: &Path, names: &[String]) -> Result<Vec<Column>, ExportError> {
    let units = units_beside(trace);
    let beside: Vec<Column> = if units.exists() {
        let text =
            std::fs::read_to_string(&units).map_err(io_err(&units, controller::FileOp::Read))?;
        let doc: UnitsDoc = serde_json::from_str(&text).map_err(|e| ExportError::Dictionary {
            path: units.display().to_string(),
            message: e.to_string(),
        })?;
        doc.columns
    } else {
        Vec::new()
    };
    let full = full_layout().dictionary();
    Ok(names
        .iter()
        .map(|n| {
            if let Some(c) = beside.iter().find(|c| &c.name == n) {
                return c.clone();
            }
            if let Some(c) = full.iter().find(|c| &c.name == n) {
                return Column {
                    name: c.name.clone(),
                    unit: c.unit.to_string(),
                    meaning: c.meaning.clone(),
                    timing: c.timing.to_string(),
                };
            }
            Column {
                name: n.clone(),
                unit: unit_of_name(n).to_string(),
                meaning: "unknown (not in the units dictionary)".into(),
                timing: "unknown".into(),
            }
        })
        .collect())
}

/// The unit a column name's suffix says (the longest matching suffix of [`UNIT_SUFFIXES`];
/// `"1"` for none).
pub fn unit_of_name(name: &str) -> &'static str {
    UNIT_SUFFIXES
        .iter()
        .filter(|(_, s)| !s.is_empty() && name.ends_with(s))
        .max_by_key(|(_, s)| s.len())
        .map_or("1", |(u, _)| u)
}

/// docs/trace-columns.md's table: every column of [`full_layout`] with unit, meaning and timing
/// (`{i}` for the mass or axis 1, 2; the θ columns of the paper's 2×2 ARX(2,2) named once as a
/// group).
pub fn markdown() -> String {
    let mut s = String::from("| column | unit | meaning | timing (row k) |\n|---|---|---|---|\n");
    let esc = |t: &str| t.replace('|', "\\|");
    let dict = full_layout().dictionary();
    let mut seen: Vec<String> = Vec::new();
    for c in &dict {
        // One row per per-axis pair: `y1_m`, `y2_m` → `y{i}_m` (meaning of axis 1 with i).
        let (name, meaning) = if let Some(g) = axis_generic(&c.name) {
            (g, generic_meaning(&c.meaning))
        } else {
            (c.name.clone(), c.meaning.clone())
        };
        if seen.contains(&name) {
            continue;
        }
        seen.push(name.clone());
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            name,
            esc(c.unit),
            esc(&meaning),
            esc(c.timing)
        ));
    }
    s
}

/// The per-axis name with `{i}` for its axis digit (`y1_m` → `y{i}_m`), for columns that come in
/// an axis pair; `None` for others (θ entries, `model_f1_hz`, single columns).
fn axis_generic(name: &str) -> Option<String> {
    const PAIRED: [&str; 12] = [
        "y", "r", "u", "sat", "x", "v", "wheel", "fd", "end_stop", "trP", "e", "dz",
    ];
    let pos = name.find(|c: char| c.is_ascii_digit())?;
    let (head, rest) = name.split_at(pos);
    let digit = rest.chars().next()?;
    let tail = &rest[1..];
    ((digit == '1' || digit == '2')
        && PAIRED.contains(&head)
        && (tail.is_empty() || tail.starts_with('_')))
    .then(|| format!("{head}{{i}}{tail}"))
}

/// Axis 1's meaning with `{i}` in place of its axis number.
fn generic_meaning(m: &str) -> String {
    m.replace("mass 1", "mass {i}")
        .replace("motor 1", "motor {i}")
        .replace("command 1", "command {i}")
        .replace("estimator 1", "estimator {i}")
        .replace("y1(k)", "y{i}(k)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_follow_the_suffixes() {
        assert_eq!(unit_of_name("y1_m"), "m");
        assert_eq!(unit_of_name("v1_true_m_per_s"), "m/s");
        assert_eq!(unit_of_name("b11_mm_per_v"), "mm/V");
        assert_eq!(unit_of_name("u1_applied_v"), "V");
        assert_eq!(unit_of_name("trP1"), "1");
    }

    #[test]
    fn every_column_has_a_unit_meaning_and_timing() {
        let dict = full_layout().dictionary();
        assert!(dict.len() > 60, "{} columns", dict.len());
        for c in &dict {
            assert!(!c.meaning.trim().is_empty(), "{}: no meaning", c.name);
            assert!(!c.timing.trim().is_empty(), "{}: no timing", c.name);
            // The unit is the one the name's suffix says (text and θ's b excepted by rule).
            if c.unit != "text" {
                assert_eq!(unit_of_name(&c.name), c.unit, "{}", c.name);
            }
        }
        // The computation delay the issue asks to be said: u_applied at row k is row k-2's u.
        let ua = dict.iter().find(|c| c.name == "u1_applied_v").unwrap();
        assert!(ua.meaning.contains("row k-2's command"), "{}", ua.meaning);
        let u = dict.iter().find(|c| c.name == "u1_v").unwrap();
        assert!(u.timing.contains("row k+2"), "{}", u.timing);
    }

    #[test]
    fn the_dictionary_is_the_documentation() {
        crate::doc_sync::check_generated_section(
            "trace-columns.md",
            "columns",
            &markdown(),
            "the_dictionary_is_the_documentation",
        );
    }
}
