//! The `trace_read` harness: arbitrary bytes through [`TraceReader::parse`] (`sim/src/trace.rs`),
//! the reader of `rig identify --data`, `rig view --replay` and the golden checks.
//!
//! Shared by the fuzz target (`fuzz/fuzz_targets/trace_read.rs`) and the bounded property test
//! (`sim/tests/fuzz_props.rs`, which includes this file). [`check`] panics when an invariant
//! fails; returning is a pass.
//!
//! Invariants: the reader never panics; an error names a line of the input; a trace it accepts
//! has one name per header cell, and every column (numeric and text) has one value per complete
//! row, no more rows than the input has lines after the header.

use sim::trace::{TraceError, TraceReader};

/// Parses `data` (invalid UTF-8 replaced, as a reader of a damaged file would see it); panics on a
/// violated invariant. Returns the reader when the input parsed.
pub fn check(data: &[u8]) -> Option<TraceReader> {
    let text = String::from_utf8_lossy(data);
    let lines = text.split_inclusive('\n').count();
    match TraceReader::parse(&text, "fuzz.csv") {
        Err(TraceError::Format { line, .. }) => {
            assert!(line >= 1 && line <= lines.max(1), "line {line} of {lines}");
            None
        }
        Err(e @ TraceError::Io(_)) => panic!("parsing text reported I/O: {e}"),
        Ok(r) => {
            let header = text.split_inclusive('\n').next().unwrap_or("");
            assert_eq!(r.names().len(), header.trim_end().split(',').count());
            let rows = r.len();
            assert!(rows < lines.max(1), "{rows} rows from {lines} lines");
            for n in r.names() {
                let c = r.column(n).expect("a named column");
                assert_eq!(c.len(), rows, "column `{n}`");
                if let Some(t) = r.text_column(n) {
                    assert_eq!(t.len(), rows, "text column `{n}`");
                }
            }
            assert!(r.column("t_s").is_some(), "accepted without t_s");
            Some(r)
        }
    }
}
