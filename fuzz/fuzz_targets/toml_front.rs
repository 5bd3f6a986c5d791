//! Fuzz target: arbitrary bytes as a TOML description (a URDF it imports is
//! the fixed two-joint URDF of the oracle). Fails on a panic or an error
//! that is not a located, well-formed diagnostic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = jointgen_fuzz::oracle::toml_front(data);
});
