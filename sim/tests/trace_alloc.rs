//! The trace writer allocates nothing per row once it has written a few: a counting global
//! allocator counts this thread's allocations while it writes 2000 rows of every layout a run
//! writes without the z-plane analysis (benches/common/trace_rows.rs: every column group filled,
//! empty cells, events). The z-plane analysis is left out: the law's `design_report` (an
//! eigenvalue solve per tick) allocates by design, outside the writer.

#[path = "../../controller/tests/common/counting_alloc.rs"]
mod counting_alloc;
#[path = "../benches/common/trace_rows.rs"]
mod trace_rows;

use counting_alloc::allocations;
use sim::trace::{TraceReader, TraceWriter};

#[test]
fn a_trace_row_allocates_nothing_after_the_first_rows() {
    // The premise: the counter sees this thread's allocations.
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(allocations() > before, "the counting allocator counts");
    drop(v);

    let law = trace_rows::law();
    let diag: Vec<_> = (0..64).map(trace_rows::diagnostics).collect();
    let dir = std::env::temp_dir().join(format!("rig-trace-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut checked = 0;
    for (name, layout) in trace_rows::layouts() {
        if layout.pole_analysis {
            continue;
        }
        let path = dir.join(format!("{name}.csv"));
        let mut w = TraceWriter::create(&path, layout.clone()).unwrap();
        // The first rows size the cell buffer and the event text.
        for k in 0..50 {
            trace_rows::record(&mut w, &law, &diag, k);
        }
        let before = allocations();
        for k in 50..2050 {
            trace_rows::record(&mut w, &law, &diag, k);
        }
        let per_2000_rows = allocations() - before;
        trace_rows::end(&mut w, 2050);
        drop(w);
        assert_eq!(per_2000_rows, 0, "{name}: allocations in 2000 rows");
        // The rows are there, every column of the layout in each (the end row too where the
        // layout has one).
        let r = TraceReader::open(&path).unwrap();
        let end_row = usize::from(layout.link || layout.events);
        assert_eq!(r.len(), 2050 + end_row, "{name}");
        assert_eq!(r.names(), layout.columns().as_slice(), "{name}");
        assert_eq!(r.column("t_s").unwrap()[2049], 2049.0 * 0.0025, "{name}");
        checked += 1;
    }
    assert_eq!(checked, 4, "layouts without the z-plane analysis");
    let _ = std::fs::remove_dir_all(&dir);
}
