//! Arbitrary bytes as a scenario file through the loader of `rig check` (`fuzz/src/scenario.rs`).
#![no_main]
use std::sync::LazyLock;

static ASSETS: LazyLock<std::path::PathBuf> = LazyLock::new(rig_fuzz::assets_dir);
static PATH: LazyLock<std::path::PathBuf> =
    LazyLock::new(|| rig_fuzz::scenario::scenario_path(&ASSETS));

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    rig_fuzz::scenario::check(data, &PATH, Some(ASSETS.clone()));
});
