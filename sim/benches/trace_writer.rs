//! The trace writer's cost per row: rows of each layout a run writes (benches/common/
//! trace_rows.rs), written to a file in the temporary directory as the loop writes them (the
//! writer's own flush rule included). Criterion's throughput line (`elem/s`) reads as rows per
//! second; at 400 Hz a row must cost well under the tick's 2.5 ms.
//!
//! The `sim-self-tuning-poles` and `rig-recording` layouts include the per-tick z-plane analysis
//! of the law (`design_report`, the law's cost rather than the writer's).
//!
//! Run: `cargo bench --workspace --all-features --bench trace_writer`.

#[path = "common/trace_rows.rs"]
mod trace_rows;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::trace::TraceWriter;

/// Rows per iteration: one simulated second.
const ROWS: u64 = 400;

fn bench(c: &mut Criterion) {
    let law = trace_rows::law();
    let diag: Vec<_> = (0..64).map(trace_rows::diagnostics).collect();
    let dir = std::env::temp_dir().join(format!("rig-bench-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let mut g = c.benchmark_group("trace_writer");
    g.throughput(Throughput::Elements(ROWS));
    for (name, layout) in trace_rows::layouts() {
        let mut w =
            TraceWriter::create(&dir.join(format!("{name}.csv")), layout).expect("the trace");
        let mut k = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                for _ in 0..ROWS {
                    trace_rows::record(&mut w, &law, &diag, k);
                    k += 1;
                }
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
