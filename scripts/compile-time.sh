#!/usr/bin/env bash
# Release compile time of each generated module on its own: a scratch crate
# (its own workspace, default release profile, target target/compile-time)
# that depends on jointgen-runtime and contains nothing but the module.
# Dependencies are built first; each timed build then compiles only the
# module's crate. Prints one line per robot: ROBOT SECONDS LINES. The
# seconds are cargo's whole run, its start-up and fingerprinting included
# (~0.1 s: most of spong1's figure).
#
#   bash scripts/compile-time.sh [ROBOT ...]     (default: every generated robot)
#   bash scripts/compile-time.sh path/to/module.rs   (any generated module, e.g. romeo_small's)
#   RUSTFLAGS="-C target-cpu=native" bash scripts/compile-time.sh panda
set -euo pipefail
export LC_ALL=C   # printf %.1f with a decimal point
cd "$(dirname "$0")/.."
root="$PWD"
crate="$root/target/compile-time/crate"
export CARGO_TARGET_DIR="$root/target/compile-time/target"
mkdir -p "$crate/src"
cat > "$crate/Cargo.toml" <<TOML
[package]
name = "jointgen-compile-time"
version = "0.0.0"
edition = "2024"
publish = false

[dependencies]
jointgen-runtime = { path = "$root/runtime" }

[workspace]
TOML
cp Cargo.lock "$crate/Cargo.lock"   # the workspace's versions of nalgebra and libm
echo '#![no_std]' > "$crate/src/lib.rs"
cargo build --quiet --release --manifest-path "$crate/Cargo.toml"

robots=("$@")
if [ ${#robots[@]} -eq 0 ]; then
    for f in generated/src/robots/*.rs; do
        name="$(basename "$f" .rs)"
        [ "$name" = mod ] || robots+=("$name")
    done
fi
for name in "${robots[@]}"; do
    module="$root/generated/src/robots/$name.rs"
    if [[ "$name" == *.rs ]]; then
        module="$(realpath "$name")"
        name="$(basename "$name" .rs)"
    fi
    [ -f "$module" ] || { echo "no generated module $module" >&2; exit 2; }
    printf '#![no_std]\n#[path = "%s"]\npub mod %s;\n' "$module" "$name" > "$crate/src/lib.rs"
    start=$(date +%s.%N)
    cargo build --quiet --release --manifest-path "$crate/Cargo.toml"
    end=$(date +%s.%N)
    printf '%s %.1f s %s lines\n' "$name" "$(awk "BEGIN { print $end - $start }")" "$(wc -l < "$module")"
done
