//! Shared helpers of the end-to-end tests: reference data, tolerances, and
//! small conversions.

use std::path::{Path, PathBuf};

use jointgen_runtime::State;
use jointgen_runtime::nalgebra::{SMatrix, SVector};
use serde_json::Value;

/// The folder of the tests package (cargo runs tests with it as cwd).
pub fn tests_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The workspace root.
pub fn workspace_dir() -> PathBuf {
    tests_dir().join("..")
}

/// A file of the copied reference data, `data/reference/...`.
pub fn reference_path(rel: &str) -> PathBuf {
    tests_dir().join("data/reference").join(rel)
}

/// Parse a JSON file.
pub fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// All numbers of a (nested) JSON array, row-major.
pub fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap_or(f64::NAN)],
        _ => vec![f64::NAN],
    }
}

/// The reference tolerance rule (reference README):
/// `max|x - ref| <= rtol * max(max|ref|, 1)`. Returns the error ratio
/// (<= 1 passes).
pub fn normwise_ratio(got: &[f64], want: &[f64], rtol: f64) -> f64 {
    assert_eq!(got.len(), want.len(), "length mismatch");
    let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    if err.is_nan() {
        f64::INFINITY
    } else {
        err / (rtol * scale)
    }
}

/// Relative tolerances of the reference README per key.
pub fn reference_rtol(key: &str) -> f64 {
    match key {
        "M" | "h" | "qdd" => 1e-10,
        _ => 1e-8,
    }
}

/// A vector of N from a JSON array.
pub fn svec<const N: usize>(v: &Value) -> SVector<f64, N> {
    let a = flat(v);
    assert_eq!(a.len(), N);
    SVector::from_iterator(a)
}

/// The state of a reference sample.
pub fn state<const N: usize>(s: &Value) -> State<N> {
    State {
        q: svec(&s["q"]),
        qd: svec(&s["qd"]),
        p: svec(&s["p"]),
        pd: svec(&s["pd"]),
        m: svec(&s["m"]),
    }
}

/// Row-major entries of a matrix.
pub fn rows<const N: usize>(m: &SMatrix<f64, N, N>) -> Vec<f64> {
    (0..N)
        .flat_map(|i| (0..N).map(move |j| m[(i, j)]))
        .collect()
}
