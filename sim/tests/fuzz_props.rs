//! Bounded versions of the `scenario_load` and `trace_read` fuzz targets (docs/fuzzing.md): the
//! same harnesses (`fuzz/src/scenario.rs`, `fuzz/src/trace.rs`, included below), fed by proptest
//! with the six paper scenarios and generated traces, mutated by bytes, lines and values, so they
//! run in `cargo test` in a few seconds. `scripts/fuzz` runs the unbounded versions.

#[path = "../../fuzz/src/scenario.rs"]
mod scenario_harness;
#[path = "../../fuzz/src/trace.rs"]
mod trace_harness;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::{Path, PathBuf};

/// Fixed seed, no failure files (a failure prints its minimal input; docs/fuzzing.md says how to
/// keep it as a regression test).
fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0xF022_0014),
        failure_persistence: None,
        ..Config::default()
    }
}

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

/// The six paper scenarios.
const PAPER: [&str; 6] = [
    include_str!("../../assets/scenarios/paper/01-identification.toml"),
    include_str!("../../assets/scenarios/paper/02-pid-tracking.toml"),
    include_str!("../../assets/scenarios/paper/03-self-tuning-ls.toml"),
    include_str!("../../assets/scenarios/paper/04-self-tuning-modified-ls.toml"),
    include_str!("../../assets/scenarios/paper/05-vibration-suppression.toml"),
    include_str!("../../assets/scenarios/paper/06-random-excitation.toml"),
];

/// Values put in place of a scenario value: wrong types, out of range, huge, long, non-finite,
/// nested, empty.
const VALUES: [&str; 20] = [
    "-1",
    "0",
    "1e309",
    "-1e-320",
    "nan",
    "inf",
    "99999999999999999999999",
    "\"\"",
    "\"sine\"",
    "\"../../../../../../etc/passwd\"",
    "true",
    "[]",
    "[1.0, 2.0, 3.0]",
    "[[1.0]]",
    "{ kind = \"sine\" }",
    "{ }",
    "2026-12-15T14:00:00Z",
    "'''\nmulti\nline'''",
    "",
    "0x7fffffffffffffff",
];

/// One mutation of a text: of its bytes, its lines or its values.
#[derive(Clone, Debug)]
enum Mutation {
    Xor(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    DeleteLine(usize),
    DuplicateLine(usize, usize),
    SwapLines(usize, usize),
    /// The value after the `=` of a line replaced by `VALUES[k]`, or by a long string.
    Value(usize, usize),
    LongValue(usize, usize),
    /// Text cut after a byte (a truncated file).
    Truncate(usize),
}

fn arb_mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        2 => (any::<usize>(), 1u8..=255).prop_map(|(p, x)| Mutation::Xor(p, x)),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Insert(p, b)),
        1 => any::<usize>().prop_map(Mutation::Delete),
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::DuplicateLine(a, b)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        6 => (any::<usize>(), 0..VALUES.len()).prop_map(|(l, k)| Mutation::Value(l, k)),
        1 => (any::<usize>(), 41usize..3000).prop_map(|(l, n)| Mutation::LongValue(l, n)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn lines_of(bytes: &[u8]) -> Vec<Vec<u8>> {
    bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect()
}

fn replace_value(line: &[u8], value: &[u8]) -> Vec<u8> {
    match line.iter().position(|&b| b == b'=') {
        Some(eq) => [&line[..=eq], b" ", value].concat(),
        None => line.to_vec(),
    }
}

fn mutate(bytes: &mut Vec<u8>, muts: &[Mutation]) {
    for m in muts {
        let n = bytes.len().max(1);
        let mut lines = lines_of(bytes);
        let l = lines.len();
        match *m {
            Mutation::Xor(p, x) if !bytes.is_empty() => bytes[p % n] ^= x,
            Mutation::Insert(p, b) => bytes.insert(p % (bytes.len() + 1), b),
            Mutation::Delete(p) if !bytes.is_empty() => {
                bytes.remove(p % n);
            }
            Mutation::Truncate(p) => bytes.truncate(p % n),
            Mutation::DeleteLine(i) => {
                lines.remove(i % l);
                *bytes = lines.join(&b'\n');
            }
            Mutation::DuplicateLine(i, j) => {
                let dup = lines[i % l].clone();
                lines.insert(j % (l + 1), dup);
                *bytes = lines.join(&b'\n');
            }
            Mutation::SwapLines(i, j) => {
                lines.swap(i % l, j % l);
                *bytes = lines.join(&b'\n');
            }
            Mutation::Value(i, k) => {
                lines[i % l] = replace_value(&lines[i % l], VALUES[k].as_bytes());
                *bytes = lines.join(&b'\n');
            }
            Mutation::LongValue(i, len) => {
                let long = format!("\"{}\"", "x".repeat(len));
                lines[i % l] = replace_value(&lines[i % l], long.as_bytes());
                *bytes = lines.join(&b'\n');
            }
            _ => {}
        }
    }
}

fn mutated_scenario() -> impl Strategy<Value = Vec<u8>> {
    (
        0..PAPER.len(),
        proptest::collection::vec(arb_mutation(), 1..4),
    )
        .prop_map(|(k, muts)| {
            let mut bytes = PAPER[k].as_bytes().to_vec();
            mutate(&mut bytes, &muts);
            bytes
        })
}

/// Generated traces: a header of current, legacy and text columns (`t_s` always), rows of
/// numbers in several notations, empty cells, and event texts.
#[derive(Clone, Debug)]
struct Trace {
    names: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

const TRACE_COLUMNS: [&str; 8] = [
    "tick", "y1_m", "u1_v", "e1_mm", "b11", "rtt_us", "event", "cond",
];
const EVENTS: [&str; 4] = ["", "law=pid", "zeta_m1=0.9;estop=on", "reset=rig"];

impl Trace {
    fn text(&self) -> String {
        let mut s = self.names.join(",");
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.join(","));
            s.push('\n');
        }
        s
    }
}

fn arb_cell() -> impl Strategy<Value = (f64, u8)> {
    (-1e6f64..1e6, 0u8..4)
}

fn arb_trace() -> impl Strategy<Value = Trace> {
    (
        proptest::sample::subsequence(TRACE_COLUMNS.to_vec(), 0..=TRACE_COLUMNS.len()),
        0usize..40,
    )
        .prop_flat_map(|(mut names, rows)| {
            names.insert(0, "t_s");
            let n = names.len();
            let row = proptest::collection::vec((arb_cell(), 0..EVENTS.len()), n);
            (Just(names), proptest::collection::vec(row, rows))
        })
        .prop_map(|(names, rows)| {
            let rows = rows
                .into_iter()
                .map(|r| {
                    r.into_iter()
                        .zip(&names)
                        .map(|(((v, fmt), e), name)| match (*name, fmt) {
                            ("event", _) => EVENTS[e].to_string(),
                            // A row always has its time (a one-column row of an empty cell
                            // would be an empty line, which the reader skips).
                            ("t_s", 3) => format!("{v}"),
                            (_, 0) => format!("{v}"),
                            (_, 1) => format!("{v:e}"),
                            (_, 2) => format!("{}", v.round() as i64),
                            _ => String::new(),
                        })
                        .collect()
                })
                .collect();
            Trace { names, rows }
        })
}

proptest! {
    #![proptest_config(config(6000))]

    /// The paper scenarios with bytes, lines and values mutated.
    #[test]
    fn scenario_mutated_paper_scenarios(bytes in mutated_scenario()) {
        let assets = assets();
        scenario_harness::check(&bytes, &scenario_harness::scenario_path(&assets), Some(assets));
    }

    /// Random bytes as a scenario.
    #[test]
    fn scenario_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let assets = assets();
        scenario_harness::check(&bytes, &scenario_harness::scenario_path(&assets), Some(assets));
    }
}

proptest! {
    #![proptest_config(config(6000))]

    /// A generated trace reads back exactly: every cell, legacy columns renamed and converted.
    #[test]
    fn trace_generated_traces_read_back(t in arb_trace()) {
        let text = t.text();
        let r = trace_harness::check(text.as_bytes()).expect("a valid trace parses");
        prop_assert_eq!(r.len(), t.rows.len());
        for (k, name) in t.names.iter().enumerate() {
            let (current, divisor) = match *name {
                "e1_mm" => ("e1_m", 1e3),
                "rtt_us" => ("rtt_s", 1e6),
                "b11" => ("b11_mm_per_v", 1.0),
                other => (other, 1.0),
            };
            if current == "event" {
                let cells: Vec<&str> = t.rows.iter().map(|row| row[k].as_str()).collect();
                prop_assert_eq!(r.text_column("event").expect("event"), &cells[..]);
                continue;
            }
            let col = r.column(current).expect("every column");
            for (row, got) in t.rows.iter().zip(col) {
                let cell = &row[k];
                if cell.is_empty() {
                    prop_assert!(got.is_nan());
                } else {
                    let want: f64 = cell.parse::<f64>().expect("a number") / divisor;
                    prop_assert_eq!(*got, want, "column {} cell {}", name, cell);
                }
            }
        }
    }

    /// Generated traces with bytes and lines mutated.
    #[test]
    fn trace_mutated_traces(
        t in arb_trace(),
        muts in proptest::collection::vec(arb_mutation(), 1..4),
    ) {
        let mut bytes = t.text().into_bytes();
        mutate(&mut bytes, &muts);
        trace_harness::check(&bytes);
    }

    /// Random bytes as a trace, with a header that has `t_s` half of the time.
    #[test]
    fn trace_random_bytes(
        header in any::<bool>(),
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        let mut input = if header { b"t_s,y1_m,event\n".to_vec() } else { Vec::new() };
        input.extend(bytes);
        trace_harness::check(&input);
    }
}

/// The mutated scenarios are not all rejected: a fair share loads (so the checks behind parsing
/// run on them), and a fair share fails (so the error positions and messages are checked).
#[test]
fn mutated_scenarios_both_load_and_fail() {
    use proptest::strategy::ValueTree;
    let assets = assets();
    let path = scenario_harness::scenario_path(&assets);
    let mut runner = TestRunner::new(config(1));
    let (mut loaded, mut failed) = (0, 0);
    for _ in 0..200 {
        let bytes = mutated_scenario()
            .new_tree(&mut runner)
            .expect("no filters")
            .current();
        if scenario_harness::check(&bytes, &path, Some(assets.clone())) {
            loaded += 1;
        } else {
            failed += 1;
        }
    }
    // The fixed seed: 20 of 200 load.
    assert!(
        loaded >= 10 && failed >= 60,
        "{loaded} loaded, {failed} failed"
    );
    // Each paper scenario itself loads.
    for text in PAPER {
        assert!(scenario_harness::check(
            text.as_bytes(),
            &path,
            Some(assets.clone())
        ));
    }
}

/// Regression inputs the fuzzer found (docs/fuzzing.md): each is kept in fuzz/seeds/ and checked
/// here with the fuzz target's harness.
#[test]
fn fuzz_regressions() {
    let assets = assets();
    let path = scenario_harness::scenario_path(&assets);
    // scenario_load, 2026-12-15: a garbled `[plant.disturbance]` whose key path, read from text
    // that does not parse, spans several lines; the message echoed it whole (662 bytes).
    let long_key_path = include_bytes!("../../fuzz/seeds/scenario_load/regress-long-key-path.toml");
    assert!(!scenario_harness::check(
        long_key_path,
        &path,
        Some(assets.clone())
    ));
}
