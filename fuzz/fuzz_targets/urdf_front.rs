//! Fuzz target: arbitrary bytes as the URDF a fixed description imports
//! (drives for joints `j1`, `j2`). Fails on a panic or an error that is not
//! a located, well-formed diagnostic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = jointgen_fuzz::oracle::urdf_front(data);
});
