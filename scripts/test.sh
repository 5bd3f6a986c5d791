#!/usr/bin/env bash
# The whole test suite, as CI runs it (README: "Run the tests").
# Needs the Rust toolchain of rust-toolchain.toml and gcc (the C backend's
# tests compile the generated C; .ci/run installs it where it is missing).
set -euo pipefail
cd "$(dirname "$0")/.."

export CARGO_TERM_COLOR=never
export INSTA_UPDATE=no       # snapshots are compared, never written, under CI
export CI="${CI:-1}"

command -v gcc > /dev/null 2>&1 || { echo "gcc is needed (the C backend's tests)" >&2; exit 1; }

echo "== format and lints"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings

echo "== tests (dev profile: every crate optimised, debug assertions on)"
cargo test --workspace

echo "== no_std fixture: every generated module links without std"
# the workspace's versions of every dependency (the fixture is its own workspace)
cp Cargo.lock tests/fixtures/nostd/Cargo.lock
cargo build --manifest-path tests/fixtures/nostd/Cargo.toml --target-dir target/nostd

echo "== a user's crate (own workspace, README's build.rs settings) generates panda in build.rs"
cp Cargo.lock tests/fixtures/usercrate/Cargo.lock
cargo test --manifest-path tests/fixtures/usercrate/Cargo.toml --target-dir target/usercrate

echo "== fuzz targets (own workspace) type-check on stable"
# `cargo fuzz run` needs nightly (docs/reliability.md); checking the targets
# here keeps them compiling. libfuzzer-sys's build script compiles libFuzzer
# and needs a C++ compiler.
if command -v c++ > /dev/null 2>&1; then
    cargo check --locked --manifest-path fuzz/Cargo.toml --target-dir target/fuzz-check --all-targets
else
    echo "skipped: no C++ compiler (c++) for libfuzzer-sys"
fi

echo "== the simulate and bench binaries build in release mode"
cargo build --release -p jointgen-generated --bins

echo "all tests passed"
