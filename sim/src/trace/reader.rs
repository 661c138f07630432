//! The trace reader: a CSV trace back as columns by name, older names renamed.

use super::{TraceError, full_dictionary, is_text_column};
use std::path::Path;

/// A trace read back: columns by name.
#[derive(Clone, Debug)]
pub struct TraceReader {
    path: String,
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// The text columns ([`is_text_column`]) present: index in `names` and cells.
    texts: Vec<(usize, Vec<String>)>,
    truncated: bool,
    legacy: usize,
}

/// Every older column name the reader renames: (old name, current name, how many old units make
/// one new one), from the dictionary's [`super::ColumnInfo::formerly`] of every column
/// ([`full_dictionary`]; the paper's `b11` … became `b11_mm_per_v` …, unchanged). An old
/// `missed_deadlines` also counted the ticks the rig reported without a fresh command, so read as
/// `host_late_ticks` it is an upper bound of it.
pub fn legacy_columns() -> Vec<(&'static str, &'static str, f64)> {
    full_dictionary()
        .iter()
        .flat_map(|c| {
            c.formerly
                .iter()
                .map(|(old, k)| (old.as_str(), c.name.as_str(), *k))
        })
        .collect()
}

/// The current name of an older trace's column and the divisor to its unit
/// ([`legacy_columns`]); `None` for a current name.
pub fn legacy_rename(name: &str) -> Option<(String, f64)> {
    full_dictionary().iter().find_map(|c| {
        c.formerly
            .iter()
            .find(|(old, _)| old == name)
            .map(|(_, k)| (c.name.clone(), *k))
    })
}

/// A trace's header line read: the column names (older ones renamed, [`legacy_rename`]), the
/// divisor that converts each column's values to its current unit, and how many were renamed. The
/// one header rule of [`TraceReader`] and [`crate::trace_stream::TraceStream`].
pub(crate) struct TraceHeader {
    pub names: Vec<String>,
    pub divisors: Vec<f64>,
    pub legacy: usize,
}

impl TraceHeader {
    /// Parses the header line (line 1 of `path`); a header without `t_s` is not a rig trace.
    pub(crate) fn parse(header: &str, path: &str) -> Result<Self, TraceError> {
        let header = header.trim_end();
        if header.is_empty() {
            return Err(TraceError::Format {
                path: path.into(),
                line: 1,
                message: "empty file: expected a header line".into(),
            });
        }
        let mut names: Vec<String> = header.split(',').map(str::to_string).collect();
        // Older names: renamed, and their values converted, unless the new name is there too.
        let mut divisors = vec![1.0; names.len()];
        let mut legacy = 0;
        for k in 0..names.len() {
            if let Some((new, f)) = legacy_rename(&names[k])
                && !names.contains(&new)
            {
                names[k] = new;
                divisors[k] = f;
                legacy += 1;
            }
        }
        if !names.iter().any(|n| n == "t_s") {
            return Err(TraceError::Format {
                path: path.into(),
                line: 1,
                message: "the header has no `t_s` column: not a rig trace".into(),
            });
        }
        Ok(TraceHeader {
            names,
            divisors,
            legacy,
        })
    }
}

impl TraceReader {
    /// Reads a trace CSV. Empty cells read as NaN. A truncated last line (a killed run) is
    /// dropped and reported by [`TraceReader::truncated`]; any other malformed line is an error
    /// naming the line.
    pub fn open(path: &Path) -> Result<Self, TraceError> {
        let p = path.display().to_string();
        let text = controller::file_error::read_to_string(path)?;
        Self::parse(&text, &p)
    }

    /// Parses trace text; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, TraceError> {
        let mut lines = text.split_inclusive('\n').enumerate();
        let (_, header) = lines.next().ok_or_else(|| TraceError::Format {
            path: path.into(),
            line: 1,
            message: "empty file: expected a header line".into(),
        })?;
        let TraceHeader {
            names,
            divisors,
            legacy,
        } = TraceHeader::parse(header, path)?;
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let mut texts: Vec<(usize, Vec<String>)> = names
            .iter()
            .enumerate()
            .filter(|(_, n)| is_text_column(n))
            .map(|(k, _)| (k, Vec::new()))
            .collect();
        let mut truncated = false;
        let all: Vec<(usize, &str)> = lines.collect();
        let last = all.len();
        for (pos, (idx, raw)) in all.iter().enumerate() {
            let complete = raw.ends_with('\n');
            let line = raw.trim_end();
            if line.is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            let bad = cells.len() != names.len();
            if (bad || !complete) && pos + 1 == last {
                truncated = true;
                break;
            }
            if bad {
                return Err(TraceError::Format {
                    path: path.into(),
                    line: idx + 1,
                    message: format!("expected {} cells, got {}", names.len(), cells.len()),
                });
            }
            for (k, c) in cells.iter().enumerate() {
                if let Some((_, t)) = texts.iter_mut().find(|(i, _)| *i == k) {
                    t.push((*c).to_string());
                    columns[k].push(f64::NAN);
                    continue;
                }
                let v = if c.is_empty() {
                    f64::NAN
                } else {
                    c.parse::<f64>().map_err(|_| TraceError::Format {
                        path: path.into(),
                        line: idx + 1,
                        message: format!("column `{}`: `{c}` is not a number", names[k]),
                    })?
                };
                columns[k].push(if divisors[k] == 1.0 {
                    v
                } else {
                    v / divisors[k]
                });
            }
        }
        Ok(TraceReader {
            path: path.into(),
            names,
            columns,
            texts,
            truncated,
            legacy,
        })
    }

    /// A text column ([`is_text_column`], e.g. `event`) by name, one cell per row (empty where
    /// nothing was written); `None` when the trace has no such column.
    pub fn text_column(&self, name: &str) -> Option<&[String]> {
        let k = self.names.iter().position(|n| n == name)?;
        self.texts
            .iter()
            .find(|(i, _)| *i == k)
            .map(|(_, t)| t.as_slice())
    }

    /// The column names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// A column by name, or an error naming the file and the column.
    pub fn require(&self, name: &str) -> Result<&[f64], TraceError> {
        self.column(name).ok_or_else(|| TraceError::Format {
            path: self.path.clone(),
            line: 1,
            message: format!("the trace has no `{name}` column"),
        })
    }

    /// Number of complete rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |c| c.len())
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The index of a stopped run's end row (module docs, "How a stopped run ends"): the last
    /// row, when it has no sample (`y1_m` empty). `None` for a run that ended normally or was
    /// killed, and for traces without `y1_m`.
    pub fn end_row(&self) -> Option<usize> {
        let y = self.column("y1_m")?;
        let last = y.len().checked_sub(1)?;
        y[last].is_nan().then_some(last)
    }

    /// The trace without its end row ([`TraceReader::end_row`]), for consumers that need a
    /// sample in every row (an identification, a replay).
    #[must_use]
    pub fn without_end_row(mut self) -> Self {
        if let Some(n) = self.end_row() {
            for c in &mut self.columns {
                c.truncate(n);
            }
            for (_, t) in &mut self.texts {
                t.truncate(n);
            }
        }
        self
    }

    /// Where a viewer recording started in its session [s]: a recording's `t_s` is the
    /// session's time (the viewer's loop ran before `Record` was pressed), and its first row's
    /// `event` says `rec=start`; this is that row's `t_s`. `None` for other traces (a `rig run`
    /// trace, which starts at its run's 0).
    pub fn recording_start_s(&self) -> Option<f64> {
        let first = self.text_column("event")?.first()?;
        let starts = first.split(';').any(|item| item.trim() == "rec=start");
        let t0 = self.column("t_s")?.first().copied()?;
        (starts && t0.is_finite()).then_some(t0)
    }

    /// The trace with `origin_s` subtracted from `t_s` (so that a recording starts at 0 like a
    /// run); the other columns are kept.
    #[must_use]
    pub fn with_time_origin(mut self, origin_s: f64) -> Self {
        if let Some(k) = self.names.iter().position(|n| n == "t_s") {
            for t in &mut self.columns[k] {
                *t -= origin_s;
            }
        }
        self
    }

    /// Whether the last line was incomplete (the writer was killed) and dropped.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// How many columns had an older name ([`legacy_rename`]) and were read under the new one.
    pub fn legacy_columns(&self) -> usize {
        self.legacy
    }
}
