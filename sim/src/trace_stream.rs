//! A trace read row by row, for traces too big to hold in memory (a 2 h run at 400 Hz is about
//! 2.9 million rows and 2.4 GB of CSV).
//!
//! It reads the same files as [`TraceReader`](crate::trace::TraceReader) and by the same rules:
//! the header's older names are renamed and their values converted ([`legacy_rename`](crate::trace::legacy_rename), the same header rule: `TraceHeader`), empty
//! cells read as NaN, a truncated last line (a killed run) is dropped and reported by
//! [`TraceStream::truncated`], any other malformed line is an error naming the file and the line.
//! Only the columns the caller asks for are parsed; a stopped run's end row (module docs of
//! [`crate::trace`]) is returned like any other row, with NaN in its sample columns.

use crate::trace::{TraceError, TraceHeader, is_text_column};
use controller::{FileError, FileOp};
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

/// Reads a trace CSV one row at a time.
pub struct TraceStream {
    path: String,
    names: Vec<String>,
    divisors: Vec<f64>,
    input: Box<dyn BufRead>,
    line: Vec<u8>,
    /// 1-based line number of the last line read (the header is line 1).
    line_no: usize,
    truncated: bool,
    /// The last `cols` asked for, and for each cell the slots it fills (text columns none).
    cached_cols: Vec<usize>,
    slots_by_cell: Vec<Vec<usize>>,
}

impl TraceStream {
    /// Opens a trace file and reads its header.
    pub fn open(path: &Path) -> Result<Self, TraceError> {
        let p = path.display().to_string();
        let file = File::open(path).map_err(FileError::at(path, FileOp::Open))?;
        Self::from_reader(Box::new(BufReader::with_capacity(1 << 20, file)), &p)
    }

    /// Reads a trace from any buffered reader; `path` names it in errors.
    pub fn from_reader(mut input: Box<dyn BufRead>, path: &str) -> Result<Self, TraceError> {
        let mut line = Vec::new();
        input
            .read_until(b'\n', &mut line)
            .map_err(|e| FileError::new(path, FileOp::Read, e))?;
        let TraceHeader {
            names, divisors, ..
        } = TraceHeader::parse(&String::from_utf8_lossy(&line), path)?;
        Ok(TraceStream {
            path: path.into(),
            names,
            divisors,
            input,
            line,
            line_no: 1,
            truncated: false,
            cached_cols: Vec::new(),
            slots_by_cell: Vec::new(),
        })
    }

    /// The column names (current names, legacy ones renamed).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The file, as named in errors.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The index of a column, or an error naming the file and the column.
    pub fn require(&self, name: &str) -> Result<usize, TraceError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| TraceError::Format {
                path: self.path.clone(),
                line: 1,
                message: format!("the trace has no `{name}` column"),
            })
    }

    /// Whether the last line was incomplete (the writer was killed) and dropped; meaningful once
    /// [`TraceStream::next_row`] has returned `false`.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// 1-based line number of the row [`TraceStream::next_row`] returned last.
    pub fn line(&self) -> usize {
        self.line_no
    }

    /// Reads the next row's values of the columns `cols` (indices from [`TraceStream::require`])
    /// into `out` (same length). Returns `false` at the end of the file (or at a truncated last
    /// line). Text columns read as NaN.
    pub fn next_row(&mut self, cols: &[usize], out: &mut [f64]) -> Result<bool, TraceError> {
        let io = |e: std::io::Error, path: &str| FileError::new(path, FileOp::Read, e);
        if self.cached_cols != cols || self.slots_by_cell.len() != self.names.len() {
            self.cached_cols = cols.to_vec();
            self.slots_by_cell = vec![Vec::new(); self.names.len()];
            for (slot, &c) in cols.iter().enumerate() {
                if let Some(v) = self.slots_by_cell.get_mut(c)
                    && !is_text_column(&self.names[c])
                {
                    v.push(slot);
                }
            }
        }
        loop {
            self.line.clear();
            let n = self
                .input
                .read_until(b'\n', &mut self.line)
                .map_err(|e| io(e, &self.path))?;
            if n == 0 {
                return Ok(false);
            }
            self.line_no += 1;
            let complete = self.line.last() == Some(&b'\n');
            let text = std::str::from_utf8(&self.line).map_err(|_| TraceError::Format {
                path: self.path.clone(),
                line: self.line_no,
                message: "not UTF-8 text".into(),
            })?;
            let text = text.trim_end();
            if text.is_empty() {
                continue;
            }
            let ncells = text.split(',').count();
            let bad = ncells != self.names.len();
            let last = !complete
                || self
                    .input
                    .fill_buf()
                    .map_err(|e| io(e, &self.path))?
                    .is_empty();
            if (bad || !complete) && last {
                self.truncated = true;
                return Ok(false);
            }
            if bad {
                return Err(TraceError::Format {
                    path: self.path.clone(),
                    line: self.line_no,
                    message: format!("expected {} cells, got {ncells}", self.names.len()),
                });
            }
            out.fill(f64::NAN);
            for (k, cell) in text.split(',').enumerate() {
                if cell.is_empty() {
                    continue;
                }
                for &slot in &self.slots_by_cell[k] {
                    let v = cell.parse::<f64>().map_err(|_| TraceError::Format {
                        path: self.path.clone(),
                        line: self.line_no,
                        message: format!("column `{}`: `{cell}` is not a number", self.names[k]),
                    })?;
                    out[slot] = v / self.divisors[k];
                }
            }
            return Ok(true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceReader;

    fn stream(text: &str) -> TraceStream {
        TraceStream::from_reader(Box::new(std::io::Cursor::new(text.to_string())), "t.csv").unwrap()
    }

    #[test]
    fn rows_read_as_the_whole_file_reader_reads_them() {
        // A legacy `b11` (renamed, unit unchanged), `e1_mm` (converted to metres), an empty cell
        // and a truncated last line.
        let text = "tick,t_s,y1_m,b11,e1_mm,event\n0,0,0.001,0.0134,2,rec=start\n\
                    1,0.0025,,0.0135,-1,\n2,0.005,0.0";
        let whole = TraceReader::parse(text, "t.csv").unwrap();
        let mut s = stream(text);
        let names = ["t_s", "y1_m", "b11_mm_per_v", "e1_m", "event"];
        let cols: Vec<usize> = names.iter().map(|n| s.require(n).unwrap()).collect();
        let mut row = vec![0.0; cols.len()];
        let mut k = 0;
        while s.next_row(&cols, &mut row).unwrap() {
            for (j, n) in names.iter().enumerate() {
                let want = whole.column(n).unwrap()[k];
                assert!(
                    want == row[j] || (want.is_nan() && row[j].is_nan()),
                    "row {k} {n}: {want} vs {}",
                    row[j]
                );
            }
            k += 1;
        }
        assert_eq!(k, whole.len());
        assert_eq!(k, 2);
        assert!(s.truncated() && whole.truncated());
        assert!(
            s.require("nope")
                .unwrap_err()
                .to_string()
                .contains("`nope`")
        );
    }

    #[test]
    fn a_malformed_line_that_is_not_the_last_names_its_line() {
        let mut s = stream("t_s,y1_m\n0,1\n0.1\n0.2,3\n");
        let cols = [0, 1];
        let mut row = [0.0; 2];
        assert!(s.next_row(&cols, &mut row).unwrap());
        let e = s.next_row(&cols, &mut row).unwrap_err().to_string();
        assert!(
            e.starts_with("t.csv:3:") && e.contains("expected 2 cells"),
            "{e}"
        );
        let mut s = stream("t_s,y1_m\n0,x\n");
        let e = s.next_row(&cols, &mut row).unwrap_err().to_string();
        assert!(e.contains("t.csv:2:") && e.contains("`y1_m`"), "{e}");
        assert!(TraceStream::from_reader(Box::new(std::io::Cursor::new("a,b\n")), "h").is_err());
    }
}
