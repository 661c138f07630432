//! The harnesses of the fuzz targets (docs/fuzzing.md). Each module's `check` runs one input
//! through one decoder or loader and panics when an invariant fails. The bounded property tests
//! (`protocol/tests/fuzz_props.rs`, `sim/tests/fuzz_props.rs`) include the same files, so the
//! fuzzer and `cargo test` check the same invariants.

pub mod codec;
pub mod rig_side;
pub mod scenario;
pub mod trace;

/// The repository's `assets/` directory (the paper scenarios' models and rig preset).
pub fn assets_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
}
