//! Arbitrary bytes through the trace reader (`fuzz/src/trace.rs`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    rig_fuzz::trace::check(data);
});
