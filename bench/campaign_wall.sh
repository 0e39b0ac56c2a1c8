#!/usr/bin/env bash
# Wall time of `pneubench campaign thesis --out DIR`, report included, over N runs (default 5)
# after one warm-up; prints the times, sorted, and the median. Usage: bench/campaign_wall.sh [N] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
threads=${2:-}
cargo build --release -q -p pneubench-cli
bin=target/release/pneubench
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
args=(campaign thesis --out "$out/thesis")
[ -n "$threads" ] && args+=(--threads "$threads")
"$bin" "${args[@]}" >/dev/null
times=()
for _ in $(seq "$runs"); do
    start=$(date +%s.%N)
    "$bin" "${args[@]}" >/dev/null
    end=$(date +%s.%N)
    times+=("$(echo "$end - $start" | bc -l)")
done
printf '%s\n' "${times[@]}" | sort -g | awk -v n="$runs" -v cores="$(nproc)" '
    { t[NR] = $1; printf "%.3f s\n", $1 }
    END { printf "median wall time of the thesis campaign (report included) on %d cores: %.3f s\n", cores, t[int((n + 1) / 2)] }'
