"""What one `simulate` call costs beyond the run, in instructions (callgrind): independent of
the machine's load, so it proves a change where timings on a shared machine cannot.

For each kind of config (a dict, a TOML string, a path), the process is run under callgrind
twice, with N1 and N2 calls; the difference over N2 - N1 calls leaves out the start (imports,
numpy's first array). Per call it reports:

- call: every instruction of the process per call (the Python wrapper, the conversions, the
  run), minus the run (`Experiment::simulate`, inclusive): what the Python layer costs;
- native: the same inside the native function only (`__pyfunction_simulate` minus the run);
- and the parts: config (`convert::load`, the dict, TOML or file to a typed config),
  validation (`Experiment::from_config`), trace (`convert::trace_dict`) and metrics
  (`pyser::to_py`).

    python bench/python_callgrind.py [--calls 5 25]

Needs valgrind (callgrind_annotate) and pneubench installed in the running Python.
"""

import argparse
import os
import pathlib
import re
import subprocess
import sys
import tempfile

parser = argparse.ArgumentParser()
parser.add_argument("--calls", type=int, nargs=2, default=[5, 25])
args = parser.parse_args()

SCRIPT = r'''
import pathlib, sys, pneubench
kind, n, path = sys.argv[1], int(sys.argv[2]), pathlib.Path(sys.argv[3])
TOML = '[plant]\nrig = "thesis_chapter_5"\n[controller]\nscheme = "smc3"\n[run]\nduration_s = 2.0\n'
DICT = {"plant": {"rig": "thesis_chapter_5"}, "controller": {"scheme": "smc3"}, "run": {"duration_s": 2.0}}
path.write_text(TOML)
config = {"dict": DICT, "toml": TOML, "path": path}[kind]
for _ in range(n):
    run = pneubench.simulate(config)
'''

PARTS = {
    "run": r"pneubench_sim::<impl pneubench_sim::experiment::Experiment>::simulate",
    "native": r"pneubench_py::__pyfunction_simulate",
    "config": r"pneubench_py::convert::load",
    "validation": r"pneubench_sim::experiment::Experiment::from_config",
    "trace": r"pneubench_py::convert::trace_dict",
    "metrics": r"pneubench_py::pyser::to_py",
}


def costs(out_file):
    """Total instructions and the inclusive cost of each part (its largest entry: a function
    is listed once per source file it has inlined code from)."""
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out_file)],
        capture_output=True, text=True, check=True,
    ).stdout
    total = int(re.search(r"([0-9,]+) \([^)]*\)\s+PROGRAM TOTALS", text).group(1).replace(",", ""))
    found = {}
    for line in text.splitlines():
        m = re.match(r"^\s*([0-9,]+) \([^)]*\)\s+(\S.*)$", line)
        if not m or "=>" in line:
            continue
        cost, name = int(m.group(1).replace(",", "")), m.group(2)
        for part, pattern in PARTS.items():
            if re.search(re.escape(pattern) + r"(\s|$|\[)", name) and "'2" not in name:
                found[part] = max(found.get(part, 0), cost)
    return total, found


with tempfile.TemporaryDirectory() as tmp:
    tmp = pathlib.Path(tmp)
    script = tmp / "calls.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, PYTHONHASHSEED="0", OPENBLAS_NUM_THREADS="1")
    n1, n2 = args.calls
    print(f"instructions per simulate call beyond the run (callgrind, calls {n2} - {n1}):")
    for kind in ("dict", "toml", "path"):
        measured = []
        for n in (n1, n2):
            out = tmp / f"cg.{kind}.{n}"
            subprocess.run(
                ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
                 str(script), kind, str(n), str(tmp / "step.toml")],
                capture_output=True, text=True, check=True, env=env,
            )
            measured.append(costs(out))
        (t1, c1), (t2, c2) = measured
        per = {k: (c2.get(k, 0) - c1.get(k, 0)) / (n2 - n1) for k in PARTS}
        call = (t2 - t1) / (n2 - n1) - per["run"]
        native = per["native"] - per["run"]
        print(f"  {kind:5}: call {call:9.0f}, native {native:9.0f} (config {per['config']:7.0f}, "
              f"validation {per['validation']:6.0f}, trace {per['trace']:7.0f}, metrics "
              f"{per['metrics']:6.0f}); the run itself {per['run']:9.0f}")
