#!/usr/bin/env bash
# pneubench's continuous mode against SciPy (RK45, LSODA), numbalsoda and SUNDIALS CVODE
# (scikit-sundae) on the nominal scenario of bench/compare.py, each at the loosest tolerance
# whose time_to_band_s is within 1 us of a tight reference, timed interleaved in one process
# (bench/peers.py says how). Sets up target/peers-venv from PyPI (numbalsoda builds from
# source: it needs gfortran, `apt-get install gfortran`) with the pneubench wheel built here.
#
#   bench/peers.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
venv=target/peers-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check numpy scipy numba numbalsoda \
        scikit-sundae maturin==1.16.0
fi
# The wheel of this checkout, release profile (a debug build would be 50x slower).
"$venv/bin/pip" install -q --disable-pip-version-check maturin==1.16.0
"$venv/bin/maturin" build --release -q --out target/peers-wheel >/dev/null
"$venv/bin/pip" install -q --disable-pip-version-check --force-reinstall --no-deps \
    target/peers-wheel/pneubench-*.whl
"$venv/bin/python" -c 'import numpy, scipy, numba, sksundae; print(f"numpy {numpy.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, scikit-sundae {sksundae.__version__}")'
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1 /proc/loadavg)"
cd bench && "../$venv/bin/python" peers.py "$rounds"
