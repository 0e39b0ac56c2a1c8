#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 60), one after another, and prints the
# executions per target. Usage: fuzz/run-all.sh [SECONDS] [TARGET...]
# Each target starts from its committed seeds (fuzz/seeds/TARGET) and grows its own corpus in
# fuzz/corpus/TARGET (not committed); a crash is saved in fuzz/artifacts/TARGET and makes the
# script exit 1 after all targets ran. Logs: fuzz/logs/TARGET.log.
# Needs cargo-fuzz (`cargo install cargo-fuzz`). FUZZ_SANITIZER (default `none`,
# fastest: panics, hangs and memory blow-ups are still caught) may be `address`.
set -uo pipefail
cd "$(dirname "$0")"
seconds=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(parser igtl pil config campaign identify_log)
fi
sanitizer=${FUZZ_SANITIZER:-none}
# cargo-fuzz needs nightly flags; RUSTC_BOOTSTRAP=1 allows them on the default toolchain
# (stable or nightly alike), so that the build reuses fuzz/target whichever is installed.
export RUSTC_BOOTSTRAP=1
cargo_fuzz=(cargo fuzz)
"${cargo_fuzz[@]}" build -s "$sanitizer" || exit 2
mkdir -p logs
status=0
printf '%-14s %12s %10s %s\n' target executions per_s result
for target in "${targets[@]}"; do
    mkdir -p "corpus/$target" "artifacts/$target"
    # -timeout: one input taking over 10 s is a hang; -rss_limit_mb: 2 GiB is a memory blow-up.
    "${cargo_fuzz[@]}" run -s "$sanitizer" "$target" "corpus/$target" "seeds/$target" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        >"logs/$target.log" 2>&1
    rc=$?
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$target.log" | grep -o '[0-9]*$' | tail -1)
    if [ -z "$runs" ]; then
        runs=$(grep -o '^#[0-9]*' "logs/$target.log" | tail -1 | tr -d '#')
    fi
    rate=$(grep -o 'exec/s: *[0-9]*' "logs/$target.log" | grep -o '[0-9]*$' | tail -1)
    result=ok
    if [ $rc -ne 0 ]; then
        result="FAILED (rc $rc, see fuzz/logs/$target.log and fuzz/artifacts/$target)"
        status=1
    fi
    printf '%-14s %12s %10s %s\n' "$target" "${runs:-?}" "${rate:-?}" "$result"
done
exit $status
