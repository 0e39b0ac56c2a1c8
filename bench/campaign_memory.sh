#!/usr/bin/env bash
# Wall time and peak memory (GNU time's maximum resident set size) of large realistic campaigns:
# N runs of the realistic sampled rig (scheme 1..3, Table 4.1, fopdt valves tau 20 ms, static
# friction 0.9 N, 2000 counts per inch, 2 s runs, a sweep of targets and added masses), with
# per-run traces (`--trace csv`, `--trace npy`) and without (`--trace none`).
# Usage: bench/campaign_memory.sh [RUNS_WITH_TRACES (10000)] [RUNS_WITHOUT (100000)] [THREADS]
# The campaign holds its run specs in memory (about a few KiB per run, from the matrix
# expansion); results stream to disk and traces are kept only for the runs the report draws,
# so the rest of the memory does not grow with the number of runs.
set -euo pipefail
cd "$(dirname "$0")/.."
with=${1:-10000}
without=${2:-100000}
threads=${3:-$(nproc)}
cargo build --release -q -p pneubench-cli
bin=$PWD/target/release/pneubench
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -x /usr/bin/time ] || { echo "needs GNU time (/usr/bin/time; apt-get install time)"; exit 1; }

# A campaign of about RUNS runs: 3 schemes x 10 masses x ceil(RUNS/30) targets.
campaign() {
    local runs=$1 file=$2
    local targets=$(( (runs + 29) / 30 ))
    python3 - "$targets" "$file" <<'PY'
import sys
targets, path = int(sys.argv[1]), sys.argv[2]
values = ", ".join(f"{5.0 + 100.0 * i / targets:.6f}" for i in range(targets))
masses = ", ".join(f"{0.1 * i:.1f}" for i in range(10))
open(path, "w").write(f'''name = "large"
[defaults]
plant = {{ valve = "fopdt", valve_time_constant_s = 0.02, static_friction_n = 0.9, encoder_counts_per_inch = 2000.0 }}
run = {{ control = "sampled", duration_s = 2.0 }}
[[cases]]
name = "sweep"
[cases.matrix]
"plant.added_mass_kg" = [{masses}]
"trajectory.target_mm" = [{values}]
"controller.scheme" = ["smc1", "smc2", "smc3"]
''')
PY
}

measure() {
    local runs=$1 trace=$2
    local file=$work/c$runs.toml
    campaign "$runs" "$file"
    /usr/bin/time -v "$bin" campaign "$file" --threads "$threads" --trace "$trace" --out "$work/out$runs" \
        >"$work/stdout" 2>"$work/time" || { cat "$work/time"; exit 1; }
    local n wall rss disk cpu load
    n=$(($(wc -l <"$work/out$runs/results.csv") - 1))
    wall=$(grep 'Elapsed (wall clock)' "$work/time" | awk '{print $NF}')
    rss=$(grep 'Maximum resident set size' "$work/time" | awk '{print $NF}')
    # CPU seconds (user + system): what the run costs whatever else shares the machine.
    cpu=$(awk '/User time|System time/ {s += $NF} END {printf "%.1f", s}' "$work/time")
    load=$(cut -d' ' -f1 /proc/loadavg)
    disk=$(du -sm "$work/out$runs" | cut -f1)
    printf '%7d runs, --trace %-4s: wall %s, CPU %s s (%.0f runs per CPU-second), peak RSS %6.1f MiB, output %d MiB, on %d threads, load %s\n' \
        "$n" "$trace" "$wall" "$cpu" "$(echo "$n / $cpu" | bc -l)" "$(echo "$rss / 1024" | bc -l)" "$disk" "$threads" "$load"
    rm -rf "$work/out$runs"
}

measure 990 csv
measure "$with" csv
measure "$with" npy
measure 990 none
measure "$with" none
measure "$without" none
