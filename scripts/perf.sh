#!/usr/bin/env bash
# Side by side on this machine: the CasADi-generated C of the anchor
# (../shared/reference/anchor, gcc -O3 -march=native), the generated C (the
# same flags, timed by scripts/c-bench.c) and the generated Rust (bench
# binary, -C target-cpu=native, and the portable build without it), the
# same input pools, one after the other so they do not compete for the
# cores. Writes target/perf/{anchor,c,portable,jointgen}.json and prints
# the README tables on stderr.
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
robots=("$@")
[ ${#robots[@]} -gt 0 ] || robots=(spong1 planar2 planar3 panda kinova)
RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/native \
    cargo build --release -p jointgen-generated --bin bench
# the portable build: what `cargo build --release` gives a user
cargo build --release -p jointgen-generated --bin bench
cargo build --release -p jointgen
# the generated C, compiled with the anchor's flags (gnu mode: a * b + c may
# contract to an FMA as in the anchor), timed by scripts/c-bench.c
cflags=(-O3 -march=native)
mkdir -p "$out/c"
for r in "${robots[@]}"; do
    target/release/jointgen generate --lang c "robots/$r.toml" -o "$out/c" 2> /dev/null
    upper=$(echo "$r" | tr '[:lower:]' '[:upper:]')
    gcc "${cflags[@]}" -c "$out/c/$r.c" -o "$out/c/$r.o"
    gcc "${cflags[@]}" -I "$out/c" -DJG_HEADER="\"$r.h\"" -D"JG(x)=${r}_##x" \
        -D"JG_CODE(x)=${upper}_##x" scripts/c-bench.c "$out/c/$r.o" -lm -o "$out/c/bench_$r"
done
# the robots the anchor knows (run.sh's usage line); the others are timed
# without a CasADi column
anchor_robots=()
for r in "${robots[@]}"; do
    case "$r" in spong1 | planar2 | planar3 | panda) anchor_robots+=("$r") ;; esac
done
echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
with_anchor=()
if [ ! -f "$anchor" ]; then
    echo "no anchor at $anchor (set ANCHOR=): timing jointgen only" >&2
elif [ ${#anchor_robots[@]} -gt 0 ] && bash "$anchor" "${anchor_robots[@]}" > "$out/anchor.json"; then
    with_anchor=(--anchor "$out/anchor.json")
else
    echo "the anchor failed (python3-venv, gcc, PyPI?): timing jointgen only" >&2
fi
{
    echo "{"
    first=1
    for r in "${robots[@]}"; do
        [ $first = 1 ] || echo ","
        first=0
        echo "\"$r\": "
        "$out/c/bench_$r"
    done
    echo "}"
} > "$out/c.json"
target/release/bench --json "${robots[@]}" > "$out/portable.json"
target/native/release/bench --json ${with_anchor[@]+"${with_anchor[@]}"} --c "$out/c.json" \
    --portable "$out/portable.json" "${robots[@]}" > "$out/jointgen.json"
echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
