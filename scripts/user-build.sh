#!/usr/bin/env bash
# Times what a user's crate pays for generating its controller from build.rs
# (issue 14, README "From build.rs"): tests/fixtures/usercrate, a crate
# outside this workspace with the profile settings README recommends, copied
# to a scratch folder with robots/panda.toml and its URDF.
#
#   scripts/user-build.sh [RUNS]
#
# Prints, per run: the first `cargo build` (empty target dir; the crates.io
# registry is whatever this machine has downloaded, so download time is not
# counted), the build script's own run time, and a rebuild after a change to
# the description (a drive's motor damping), all wall clock. RUNS (default
# 1) repeats the whole measurement; take the median.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
runs=${1:-1}
for run in $(seq 1 "$runs"); do
    work=$(mktemp -d /tmp/jointgen-user-crate.XXXXXX)
    cp -r tests/fixtures/usercrate/. "$work/"
    mkdir -p "$work/robots"
    cp robots/panda.toml robots/panda.urdf "$work/robots/"
    # the copy's paths to this repository are absolute; its description is
    # its own copy
    sed -i "s|\.\./\.\./\.\./|$root/|g" "$work/Cargo.toml"
    sed -i "s|\.\./\.\./\.\./robots/|robots/|" "$work/build.rs"
    cp Cargo.lock "$work/Cargo.lock"
    cd "$work"
    t0=$(date +%s.%N)
    cargo build -q
    t1=$(date +%s.%N)
    # the build script's run: cargo's own record of its output's mtime is
    # coarse, so time a rerun of the script binary directly
    bin=$(ls target/debug/build/jointgen-user-crate-*/build-script-build | head -1)
    out=$(ls -d target/debug/build/jointgen-user-crate-*/out | head -1)
    s0=$(date +%s.%N)
    OUT_DIR="$out" CARGO_MANIFEST_DIR="$work" "$bin" >/dev/null
    s1=$(date +%s.%N)
    # a change to the description: the first drive's motor damping +1 %
    awk '!done && /^motor_damping = / { printf "motor_damping = %.17g\n", $3 * 1.01; done = 1; next } 1' \
        robots/panda.toml > robots/panda.toml.new
    mv robots/panda.toml.new robots/panda.toml
    r0=$(date +%s.%N)
    cargo build -q
    r1=$(date +%s.%N)
    cd "$root"
    printf 'run %d: first build %.1f s, build script %.2f s, rebuild after a description change %.1f s\n' \
        "$run" "$(echo "$t1 - $t0" | bc)" "$(echo "$s1 - $s0" | bc)" "$(echo "$r1 - $r0" | bc)"
    rm -rf "$work"
done
