//! The units dictionary of a trace's columns, as the exports carry it, and as docs/trace-columns.md
//! documents it ([`markdown`]; a test keeps the two equal).

use super::{ExportError, io_err};
use crate::trace::{Group, UNIT_SUFFIXES, full_dictionary, group_of, units_beside};
use serde::Deserialize;
use std::path::Path;

/// One column of an exported trace: name, unit, meaning and timing (owned; read from a
/// `NAME.units.json` or from the trace dictionary, [`full_dictionary`]), and its export group
/// (always from the dictionary: [`group_of`]).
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
    /// The signal group (MCAP channel) it goes to.
    #[serde(skip)]
    pub group: Group,
}

#[derive(Deserialize)]
struct UnitsDoc {
    columns: Vec<Column>,
}

/// The dictionary entries of `names`, the columns of the trace at `trace`, in order: from the
/// `NAME.units.json` beside it when there is one, else from the dictionary ([`full_dictionary`]); a name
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
    Ok(names
        .iter()
        .map(|n| {
            let group = group_of(n);
            if let Some(c) = beside.iter().find(|c| &c.name == n) {
                return Column { group, ..c.clone() };
            }
            if let Some(c) = full_dictionary().iter().find(|c| &c.name == n) {
                return Column {
                    name: c.name.clone(),
                    unit: c.unit.to_string(),
                    meaning: c.meaning.clone(),
                    timing: c.timing.to_string(),
                    group,
                };
            }
            Column {
                name: n.clone(),
                unit: unit_of_name(n).to_string(),
                meaning: "unknown (not in the units dictionary)".into(),
                timing: "unknown".into(),
                group,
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

/// docs/trace-columns.md's table: every column of the dictionary ([`full_dictionary`]) with
/// unit, meaning and timing; a per-axis pair once, as its generic entry (`y{i}_m`,
/// [`crate::trace::ColumnInfo::generic`]), the θ columns of the paper's 2×2 ARX(2,2) one by one.
pub fn markdown() -> String {
    let mut s = String::from("| column | unit | meaning | timing (row k) |\n|---|---|---|---|\n");
    let esc = |t: &str| t.replace('|', "\\|");
    let mut seen: Vec<&str> = Vec::new();
    for c in full_dictionary() {
        let (name, meaning) = c
            .generic
            .as_ref()
            .map_or((c.name.as_str(), c.meaning.as_str()), |(n, m)| {
                (n.as_str(), m.as_str())
            });
        if seen.contains(&name) {
            continue;
        }
        seen.push(name);
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            name,
            esc(c.unit),
            esc(meaning),
            esc(c.timing)
        ));
    }
    s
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
        let dict = full_dictionary();
        assert!(dict.len() > 60, "{} columns", dict.len());
        for c in dict {
            assert!(!c.meaning.trim().is_empty(), "{}: no meaning", c.name);
            assert!(!c.timing.trim().is_empty(), "{}: no timing", c.name);
            // A string continued without its `\` keeps the next line's indentation.
            assert!(
                !c.meaning.contains("  "),
                "{}: a run of spaces in its meaning",
                c.name
            );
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
