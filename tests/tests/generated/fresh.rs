//! generated/ holds exactly what the generator emits today: every robots/*.toml
//! is regenerated in memory and compared with generated/src/robots/ (and
//! its f32 forms with generated/src/single/) byte by byte (the emitted constants come from deterministic scalar kernels and
//! libm, see docs/design.md "Determinism", so exact comparison is right).
//! This test never writes.

use std::collections::BTreeSet;

use jointgen::cli::GENERATE_ALL;
use jointgen_tests::workspace_dir;

const COMMAND: &str = "cargo run -p jointgen -- generate-all robots/ generated/src/";

#[test]
fn generated_tree_is_fresh() {
    let root = workspace_dir();
    let folder = jointgen::frontend::generate_folder(&root.join("robots"), GENERATE_ALL)
        .unwrap_or_else(|e| {
            panic!(
                "regenerating robots/ failed:\n{}",
                jointgen::frontend::render_error(&e)
            )
        });
    let mut problems = Vec::new();
    for (tree, files) in [("robots", &folder.files), ("single", &folder.single_files)] {
        let dir = root.join("generated/src").join(tree);
        for (name, contents) in files {
            let path = dir.join(name);
            match std::fs::read_to_string(&path) {
                Ok(old) if old == *contents => {}
                Ok(old) => {
                    let line = old
                        .lines()
                        .zip(contents.lines())
                        .position(|(a, b)| a != b)
                        .map_or(old.lines().count().min(contents.lines().count()) + 1, |l| {
                            l + 1
                        });
                    problems.push(format!("generated/src/{tree}/{name} differs from the generator's output (first at line {line})"));
                }
                Err(_) => problems.push(format!("generated/src/{tree}/{name} is missing")),
            }
        }
        let expected: BTreeSet<&String> = files.keys().collect();
        if let Ok(rd) = std::fs::read_dir(&dir) {
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.ends_with(".rs") && !expected.contains(&name) {
                    problems.push(format!(
                        "generated/src/{tree}/{name} has no description in robots/ (stale)"
                    ));
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{}\n\nregenerate with:\n    {COMMAND}",
        problems.join("\n")
    );
}
