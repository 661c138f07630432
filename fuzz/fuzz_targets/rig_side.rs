//! The rig side fed frames, bytes, faults and ticks (`fuzz/src/rig_side.rs`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    rig_fuzz::rig_side::check(data);
});
