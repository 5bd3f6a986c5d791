//! Fuzz target: the whole pipeline, description bytes -> generated module.
//! A description that loads must either generate a module that
//! `syn::parse_file` accepts or fail with an input or design error (never a
//! panic, never `Error::Internal`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = jointgen_fuzz::oracle::pipeline(data);
});
