#!/usr/bin/env bash
# Runs per second of the campaign engine for 1, 10, 100 and 1000 realistic 2 s runs (sampled at
# 1 kHz, fopdt valve, encoder quantization) on 1 and 2 threads, and peak resident memory; each
# point in a fresh process. Prints a Markdown table (the one in docs/PERFORMANCE.md).
#
#   bench/scaling.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p pneubench-bench
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo
echo "| runs | threads | wall (s) | runs/s | peak RSS (MiB) |"
echo "| --- | --- | --- | --- | --- |"
for runs in 1 10 100 1000; do
    for threads in 1 2; do
        line=$(target/release/pneubench-bench scale "$runs" "$threads")
        wall=$(sed -n 's/.*wall_s=\([^ ]*\).*/\1/p' <<<"$line")
        rate=$(sed -n 's/.*runs_per_s=\([^ ]*\).*/\1/p' <<<"$line")
        rss=$(sed -n 's/.*peak_rss_mib=\([^ ]*\).*/\1/p' <<<"$line")
        echo "| $runs | $threads | $wall | $rate | $rss |"
    done
done
