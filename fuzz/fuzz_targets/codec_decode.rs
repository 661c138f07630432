//! Arbitrary bytes through the frame and stream decoders (`fuzz/src/codec.rs`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| rig_fuzz::codec::check(data));
