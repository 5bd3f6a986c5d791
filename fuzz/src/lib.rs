//! Shared code of the fuzz targets: the oracle (what counts as a failure)
//! lives in `oracle.rs`, which the stable replay harness of the normal test
//! suite (`tests/tests/reliability_fuzz.rs`) includes verbatim, so a corpus
//! entry is judged by the same rules under libFuzzer and under `cargo test`.

#[path = "oracle.rs"]
pub mod oracle;
