#!/usr/bin/env bash
# A real single-node Slurm cluster runs a sharded random campaign as a job array:
#
#   scripts/slurm-test.sh            (as root; needs slurmctld slurmd slurm-client munge and
#                                     target/release/pneubench; installs nothing)
#
# It starts munged, slurmctld and slurmd inside `unshare --net` (loopback only, a second
# loopback address so that name lookups work), with every key, socket, spool, log and pid
# under one temporary folder, and checks that
#   1. `campaign FILE --slurm --shards 4 --submit` runs the shards as a job array and a merge
#      job, except that shard 3 fails (a file stands where its output directory goes, a bad
#      path only that shard sees), so the merge never runs;
#   2. `--slurm --resume` reports shard 3 as failed and the others as complete;
#   3. with the path fixed, `--slurm --resume --submit` reruns shard 3 alone (the others'
#      outputs are untouched) and the merge, whose results.csv and results.json are the
#      single-process run's bytes.
# Everything it started is stopped, and the folder removed, on exit (trap).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
bin=${PNEUBENCH:-$root/target/release/pneubench}
[ -x "$bin" ] || { echo "slurm-test: no $bin (cargo build --release -p pneubench-cli)" >&2; exit 1; }
for tool in slurmctld slurmd munged sbatch squeue scontrol unshare ip; do
    command -v "$tool" >/dev/null || { echo "slurm-test: $tool is not installed" >&2; exit 1; }
done
if [ -z "${PNEUBENCH_SLURM_NETNS:-}" ]; then
    exec unshare --net --fork env PNEUBENCH_SLURM_NETNS=1 PNEUBENCH="$bin" "$0" "$@"
fi
started=$(date +%s)
ip link set lo up
ip addr add 127.0.0.2/8 dev lo

tmp=$(mktemp -d /tmp/pneubench-slurm.XXXXXX)
pids=()
cleanup() {
    status=$?
    if [ $status -ne 0 ] && [ -d "$tmp" ]; then
        for log in "$tmp"/ctld.log "$tmp"/d.log "$tmp"/out.slurm/logs/*.out; do
            [ -f "$log" ] && { echo "--- $log"; tail -n 15 "$log"; }
        done
    fi
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
    rm -rf "$tmp"
    exit $status
}
trap cleanup EXIT INT TERM

host=$(hostname -s)
cpus=$(nproc)
dd if=/dev/urandom of="$tmp/munge.key" bs=1024 count=1 status=none
chmod 400 "$tmp/munge.key"
munged --force --key-file="$tmp/munge.key" --socket="$tmp/munge.sock" \
    --pid-file="$tmp/munged.pid" --log-file="$tmp/munged.log" --seed-file="$tmp/munge.seed" \
    --foreground >"$tmp/munged.out" 2>&1 &
pids+=($!)
mkdir -p "$tmp/ctld" "$tmp/spool"
cat > "$tmp/slurm.conf" <<CONF
ClusterName=pneubench
SlurmctldHost=$host(127.0.0.1)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$tmp/munge.sock
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/ctld
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/ctld.pid
SlurmdPidFile=$tmp/d.pid
SlurmctldLogFile=$tmp/ctld.log
SlurmdLogFile=$tmp/d.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
for _ in $(seq 50); do [ -S "$tmp/munge.sock" ] && break; sleep 0.1; done
slurmctld -D -i -f "$SLURM_CONF" >"$tmp/ctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$host" -f "$SLURM_CONF" >"$tmp/d.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
    sinfo -h -o %T 2>/dev/null | grep -qE '^idle' && break
    sleep 0.2
done
sinfo -h -o %T | grep -qE '^idle' || { echo "slurm-test: the node never became idle" >&2; exit 1; }
echo "slurm-test: cluster up in $(( $(date +%s) - started )) s"

# Waits until no job runs or waits for anything but a dependency that can never be met.
settle() {
    for _ in $(seq 600); do
        if ! squeue -h -o '%T %r' | grep -vq 'PENDING DependencyNeverSatisfied'; then
            return 0
        fi
        sleep 0.2
    done
    echo "slurm-test: jobs did not finish:" >&2
    squeue >&2
    return 1
}

cat > "$tmp/mc.toml" <<'TOML'
name = "slurm_mc"
title = "A sharded random campaign"
seed = 17
[defaults]
run = { duration_s = 0.3 }
trajectory = { target_mm = 6.35 }
[[cases]]
name = "rigs"
[cases.random]
draws = 40
"plant.static_friction_n" = { dist = "uniform", low = 0.9, high = 1.26 }
"plant.added_mass_kg" = { dist = "truncated_normal", mean = 0.2, std = 0.2, low = 0.0, high = 0.5 }
TOML
"$bin" campaign "$tmp/mc.toml" --trace none --out "$tmp/single" >/dev/null

# Shard 3 fails: a file where its output directory goes.
mkdir -p "$tmp/out.slurm"
touch "$tmp/out.slurm/shard-3"
"$bin" campaign "$tmp/mc.toml" --slurm --shards 4 --submit --trace none --out "$tmp/out"
settle
[ ! -e "$tmp/out/manifest.json" ] || { echo "slurm-test: merged although shard 3 failed" >&2; exit 1; }
report=$("$bin" campaign "$tmp/mc.toml" --slurm --resume --trace none --out "$tmp/out")
echo "$report"
for k in 1 2 4; do
    grep -q "^shard $k/4: complete" <<<"$report" || { echo "slurm-test: shard $k not complete" >&2; exit 1; }
done
grep -q "^shard 3/4: failed" <<<"$report" || { echo "slurm-test: shard 3's failure not reported" >&2; exit 1; }
grep -q -- "--array=3$" "$tmp/out.slurm/array.sbatch" || { echo "slurm-test: the rerun is not shard 3 alone" >&2; exit 1; }

rm "$tmp/out.slurm/shard-3"
before=$(sha256sum "$tmp"/out.slurm/shard-{1,2,4}/manifest.json)
"$bin" campaign "$tmp/mc.toml" --slurm --resume --submit --trace none --out "$tmp/out"
settle
after=$(sha256sum "$tmp"/out.slurm/shard-{1,2,4}/manifest.json)
[ "$before" = "$after" ] || { echo "slurm-test: complete shards were rerun" >&2; exit 1; }
[ -f "$tmp/out/manifest.json" ] || { echo "slurm-test: no merged output" >&2; cat "$tmp/out.slurm/logs/merge.out" >&2; exit 1; }
cmp "$tmp/single/results.csv" "$tmp/out/results.csv"
cmp "$tmp/single/results.json" "$tmp/out/results.json"
"$bin" campaign "$tmp/mc.toml" --slurm --resume --trace none --out "$tmp/out" | tail -n 1
echo "slurm-test: passed in $(( $(date +%s) - started )) s (merged results equal the single-process run's bytes)"
