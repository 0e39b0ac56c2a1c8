#!/usr/bin/env bash
# Speed of pneubench against what users would otherwise write: the same nominal model and
# scenario (ideal valve, viscous plus Coulomb friction, scheme 2 with Table 4.1 gains, a 1.5 in
# step, 2 s, the law evaluated continuously) in SciPy (solve_ivp) and python-control (nlsys +
# input_output_response), on this machine, in one run. Checks that every time_to_band_s agrees
# with ours within 0.01 s, then prints the ratios. The last line is ratio_vs_scipy=N.
#
#   bench/compare.sh [PYTHON_REPEATS]       (needs python3 with venv and PyPI; cargo)
set -euo pipefail
cd "$(dirname "$0")"
repeats=${1:-3}
venv=.venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check numpy scipy control
fi
(cd .. && cargo build --release -q -p pneubench-bench)
tool=../target/release/pneubench-bench
"$venv/bin/python" -c 'import numpy, scipy, control; print(f"numpy {numpy.__version__}, scipy {scipy.__version__}, control {control.__version__}")'
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"

ours=$("$tool" time-run nominal 21)
ours_s=$(sed -n 's/^seconds_per_run=//p' <<<"$ours")
ours_ttb=$(sed -n 's/^time_to_band_s=//p' <<<"$ours")
realistic=$("$tool" time-run realistic 21)
realistic_s=$(sed -n 's/^seconds_per_run=//p' <<<"$realistic")
python_json=$("$venv/bin/python" compare.py "$repeats")

"$venv/bin/python" - "$ours_s" "$ours_ttb" "$realistic_s" "$python_json" <<'PY'
import json, sys
ours_s, ours_ttb, realistic_s = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
python = json.loads(sys.argv[4])
print(f"{'implementation':<44} {'s per 2 s run':>14} {'time_to_band_s':>15}")
print(f"{'pneubench, continuous (nominal)':<44} {ours_s:>14.6f} {ours_ttb:>15.6f}")
print(f"{'pneubench, sampled 1 kHz + fopdt + quantized':<44} {realistic_s:>14.6f} {'':>15}")
failed = False
for name, label in [("scipy", "SciPy solve_ivp (RK45)"), ("python_control", "python-control nlsys")]:
    r = python[name]
    print(f"{label:<44} {r['seconds_per_run']:>14.6f} {r['time_to_band_s']:>15.6f}")
    if r["time_to_band_s"] is None or abs(r["time_to_band_s"] - ours_ttb) > 0.01:
        print(f"DISAGREEMENT: {label} time_to_band_s {r['time_to_band_s']} vs ours {ours_ttb}")
        failed = True
if failed:
    sys.exit(1)
print(f"ratio_vs_python_control={python['python_control']['seconds_per_run'] / ours_s:.1f}")
print(f"realistic_ratio_vs_scipy={python['scipy']['seconds_per_run'] / realistic_s:.1f}")
print(f"ratio_vs_scipy={python['scipy']['seconds_per_run'] / ours_s:.1f}")
PY
