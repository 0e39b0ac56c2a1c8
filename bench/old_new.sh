#!/usr/bin/env bash
# Two builds of pneubench-bench side by side on the realistic sampled and the nominal
# continuous 2 s runs: the binaries alternated in one shell, five rounds (each figure a median
# of its call's runs: 300 realistic, 200 nominal), then instructions per run by callgrind
# (25 runs minus 5 runs, over 20: setup cancels, and the machine's load does not move them),
# then the new build's `parts` split. Copy the old build's target/release/pneubench-bench
# aside before rebuilding.
#
#   bench/old_new.sh OLD_BINARY [NEW_BINARY]     (needs valgrind)
set -euo pipefail
cd "$(dirname "$0")/.."
old=${1:?usage: bench/old_new.sh OLD_BINARY [NEW_BINARY]}
new=${2:-target/release/pneubench-bench}
load() { echo "load $(cut -d' ' -f1-3 /proc/loadavg)"; }
load
for r in 1 2 3 4 5; do
    echo "round $r realistic old $("$old" time-run realistic 300 | head -1) new $("$new" time-run realistic 300 | head -1)"
    echo "round $r nominal   old $("$old" time-run nominal 200 | head -1) new $("$new" time-run nominal 200 | head -1)"
done
load
instructions() {
    valgrind --tool=callgrind --callgrind-out-file=/dev/null "$1" time-run "$2" "$3" 2>&1 \
        | grep -o 'Collected : [0-9]*' | grep -o '[0-9]*'
}
for case in realistic nominal; do
    for which in old new; do
        bin=${!which}
        a=$(instructions "$bin" "$case" 5)
        b=$(instructions "$bin" "$case" 25)
        echo "$case $which instr_per_run=$(((b - a) / 20))"
    done
done
echo "parts nominal:"; "$new" parts nominal 200
echo "parts realistic:"; "$new" parts realistic 200
load
