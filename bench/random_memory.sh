#!/usr/bin/env bash
# Peak memory and wall time of a random campaign against its number of draws, with
# --trace none: bench/random_rig.toml (the chapter 5 rig, Table 4.1 gains, scheme 2, the
# 38.1 mm step) with its draw count replaced.
#
#   bench/random_memory.sh [DRAWS ...]        (default: 5000 20000; needs /usr/bin/time)
#   RUN_S=0.02 bench/random_memory.sh 100000  (shorter runs: memory at more draws, sooner)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$root/target/release/pneubench
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ $# -gt 0 ] || set -- 5000 20000
printf '%10s %8s %12s %10s %14s\n' draws run_s wall_s runs_per_s peak_rss_kib
for draws in "$@"; do
    sed -e "s/draws = 1000000/draws = $draws/" \
        -e "s/duration_s = 1.5/duration_s = ${RUN_S:-1.5}/" "$root/bench/random_rig.toml" >"$work/c.toml"
    start=$(date +%s.%N)
    /usr/bin/time -v "$bin" campaign "$work/c.toml" --trace none --out "$work/out" \
        >"$work/stdout" 2>"$work/time"
    end=$(date +%s.%N)
    rss=$(awk -F': ' '/Maximum resident/ {print $2}' "$work/time")
    awk -v d="$draws" -v r="${RUN_S:-1.5}" -v s="$start" -v e="$end" -v m="$rss" \
        'BEGIN { printf "%10d %8s %12.1f %10.1f %14d\n", d, r, e - s, d / (e - s), m }'
    rm -rf "$work/out"
done
