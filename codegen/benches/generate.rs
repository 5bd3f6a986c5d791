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

#[divan::bench(args = ["spong1", "planar2", "planar3", "panda"], sample_count = 5, sample_size = 1)]
fn generate_robot(bencher: divan::Bencher, name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../robots/{name}.toml"));
    let robot = load(&path, &FsFiles).expect("the shipped robots load");
    bencher
        .bench(|| generate(&robot, &GenerateOptions::new()).expect("the shipped robots generate"));
}
