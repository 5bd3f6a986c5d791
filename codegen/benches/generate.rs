//! Generation time per robot in robots/ (description already loaded):
//! `cargo bench -p jointgen --bench generate`. Whole pipeline: dynamics
//! graphs, workspace facts, the design with the coupled check, emission
//! through syn and prettyplease.

use std::path::Path;

use jointgen::pipeline::{GenerateOptions, generate};
use jointgen::robot::{FsFiles, load};

fn main() {
    divan::main();
}

#[divan::bench(args = ["spong1", "planar2", "planar3", "panda", "kinova"], sample_count = 5, sample_size = 1)]
fn generate_robot(bencher: divan::Bencher, name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../robots/{name}.toml"));
    let robot = load(&path, &FsFiles).expect("the shipped robots load");
    bencher
        .bench(|| generate(&robot, &GenerateOptions::new()).expect("the shipped robots generate"));
}

/// The symbolic stage alone: dynamics on the graph, the Taylor-mode jets
/// and the exact-linearization chain (a4, a5, a6, Bd, control (6)), the
/// part sympy's generation time in ../shared/reference/README.md compares
/// with.
#[divan::bench(args = ["spong1", "planar2", "planar3", "panda", "kinova"], sample_count = 5, sample_size = 1)]
fn derive_exact_linearization(bencher: divan::Bencher, name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../robots/{name}.toml"));
    let robot = load(&path, &FsFiles).expect("the shipped robots load");
    bencher.bench(|| {
        jointgen::dynamics::ExactLinearization::new(&robot).expect("the shipped robots derive")
    });
}

/// Workspace facts and the whole design with its checks (the coupled check
/// of every controller variant included): the numeric part of `generate`.
#[divan::bench(args = ["spong1", "planar2", "planar3", "panda", "kinova"], sample_count = 5, sample_size = 1)]
fn analyse_robot(bencher: divan::Bencher, name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../robots/{name}.toml"));
    let robot = load(&path, &FsFiles).expect("the shipped robots load");
    bencher.bench(|| jointgen::pipeline::analyse(&robot).expect("the shipped robots analyse"));
}
