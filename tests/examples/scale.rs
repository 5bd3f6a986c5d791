//! Generation time against the number of actuated joints: 120-link
//! chain-shaped trees (`jointgen_tests::scale_tree`, two side frames per
//! trunk link, `coupled_check = "warn"` so the time is measured even where
//! the default tuning is unstable) with 4..32 actuated joints, each stage
//! timed once. A measurement of minutes, so not a test:
//!
//! ```text
//! cargo run --release -p jointgen-tests --example scale [N ...]
//! cargo run --release -p jointgen-tests --example scale -- --write DIR N ...
//! ```
//!
//! With `--write DIR` it times nothing and writes `DIR/chainN.toml` and
//! `DIR/chainN.urdf` per N (3 N + 1 links), for `jointgen check --timings`.
//! With `--eig DIM ...` it times the coupled check's eigenvalue step alone:
//! `jointgen::design::spectral_radius` of a dense DIM x DIM matrix
//! (entries uniform in [-1, 1], fixed seed), median of 5.
//! The figures are in docs/reliability.md ("Large robots") and
//! docs/scale.md.

use std::path::Path;
use std::time::Instant;

use jointgen::pipeline::{self, GenerateOptions};
use jointgen::robot::{self, MemFiles};
use jointgen_tests::scale_tree;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut ns: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if args.iter().any(|a| a == "--eig") {
        eigenvalue_cost(&ns);
        return;
    }
    if let Some(at) = args.iter().position(|a| a == "--write") {
        let Some(dir) = args.get(at + 1) else {
            eprintln!("--write needs a folder");
            std::process::exit(2);
        };
        write_chains(Path::new(dir), &ns);
        return;
    }
    if ns.is_empty() {
        ns = vec![4, 8, 12, 16, 24, 32];
    }
    println!("links  n  parse(s)  facts(s)  design(s)  generate(s)  module(MB)");
    for n in ns {
        let t0 = Instant::now();
        let (toml, urdf) = scale_tree("scale", n, 120, true);
        let links = urdf.matches("<link ").count();
        let files = MemFiles::new().with("scale.urdf", urdf);
        let r = match robot::parse(Path::new("scale.toml"), toml.as_bytes(), &files) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("n = {n}: {e}");
                std::process::exit(1);
            }
        };
        let t_parse = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let facts = jointgen::dynamics::workspace_facts(&r);
        let t_facts = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let design = facts
            .as_ref()
            .map_err(|e| e.to_string())
            .and_then(|f| jointgen::design::design(&r, f).map_err(|e| e.to_string()));
        let t_design = t2.elapsed().as_secs_f64();
        let t3 = Instant::now();
        let generated = pipeline::generate(&r, &GenerateOptions::new());
        let t_gen = t3.elapsed().as_secs_f64();
        match (design, generated) {
            (Ok(_), Ok(g)) => println!(
                "{links:5} {n:2} {t_parse:9.3} {t_facts:9.3} {t_design:10.3} {t_gen:12.3} {:11.1}",
                g.module.source.len() as f64 / 1e6
            ),
            (Err(e), _) => eprintln!("n = {n}: design: {e}"),
            (_, Err(e)) => eprintln!("n = {n}: generate: {e}"),
        }
    }
}

/// The descriptions of the chains, for the CLI.
fn write_chains(dir: &Path, ns: &[usize]) {
    let write = |file: &str, text: &str| {
        if let Err(e) =
            std::fs::create_dir_all(dir).and_then(|()| std::fs::write(dir.join(file), text))
        {
            eprintln!("{}: {e}", dir.join(file).display());
            std::process::exit(1);
        }
    };
    for &n in ns {
        let name = format!("chain{n}");
        let (toml, urdf) = scale_tree(&name, n, 3 * n + 1, true);
        write(&format!("{name}.toml"), &toml);
        write(&format!("{name}.urdf"), &urdf);
        println!("{}", dir.join(format!("{name}.toml")).display());
    }
}

/// The time of one spectral radius of a dense matrix per size.
fn eigenvalue_cost(dims: &[usize]) {
    let mut rng = jointgen_tests::SplitMix64(7);
    for &dim in dims {
        let m = jointgen::design::Mat::from_fn(dim, dim, |_, _| 2.0 * rng.unit() - 1.0);
        let mut times: Vec<f64> = (0..5)
            .map(|_| {
                let t = Instant::now();
                let r = jointgen::design::spectral_radius(&m);
                let dt = t.elapsed().as_secs_f64();
                assert!(r.is_some(), "no eigenvalues at {dim}");
                dt
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "eigenvalues of {dim} x {dim}: median {:.3} s (5 runs, one thread)",
            times[2]
        );
    }
}
