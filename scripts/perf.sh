#!/usr/bin/env bash
# Side by side on this machine: the CasADi-generated C of the anchor
# (../shared/reference/anchor, gcc -O3 -march=native) and the generated Rust
# (bench binary, -C target-cpu=native), the same input pools, one after the
# other so they do not compete for the cores. Writes target/perf/{anchor,
# jointgen}.json and prints the README table on stderr.
#
#   bash scripts/perf.sh [ROBOT ...]
#   ANCHOR=/path/to/anchor/run.sh bash scripts/perf.sh
set -euo pipefail
# ANCHOR relative to the directory this was started from
start_dir="$PWD"
cd "$(dirname "$0")/.."
anchor="${ANCHOR:-../shared/reference/anchor/run.sh}"
case "$anchor" in
    /*) ;;
    *) [ -n "${ANCHOR:-}" ] && anchor="$start_dir/$anchor" ;;
esac
out=target/perf
mkdir -p "$out"
RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/native \
    cargo build --release -p jointgen-generated --bin bench
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
with_anchor=()
if [ ! -f "$anchor" ]; then
    echo "no anchor at $anchor (set ANCHOR=): timing jointgen only" >&2
elif bash "$anchor" "$@" > "$out/anchor.json"; then
    with_anchor=(--anchor "$out/anchor.json")
else
    echo "the anchor failed (python3-venv, gcc, PyPI?): timing jointgen only" >&2
fi
target/native/release/bench --json ${with_anchor[@]+"${with_anchor[@]}"} "$@" > "$out/jointgen.json"
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
