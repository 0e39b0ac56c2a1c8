"""The thesis's step from Python, notebook style (each `# %%` is a cell).

Runs scheme 3 on the chapter 5 rig (a 38.1 mm step, Table 4.1 gains), plots position against
reference, the error with the 0.1 mm band of the thesis's "rise time", and the two chamber
pressures; then a Monte Carlo over Coulomb friction with `simulate_many`, to see how the time
to band degrades as friction grows.

    pip install .            # at the repository root
    pip install matplotlib
    python examples/python/thesis_step.py [--out DIR]   # writes step.png and friction.png

Without matplotlib it prints the numbers and skips the plots.
"""

# %%
import argparse
import pathlib

import numpy as np

import pneubench

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/python"))
parser.add_argument("--runs", type=int, default=200, help="Monte Carlo runs")
args = parser.parse_args()

STEP = {
    "plant": {"rig": "thesis_chapter_5"},
    "controller": {"scheme": "smc3"},
    "trajectory": {"kind": "step", "target_mm": 38.1},
    "run": {"duration_s": 2.0},
}

# %% One run: the trace as numpy arrays, the metrics as a dict.
run = pneubench.simulate(STEP)
trace, metrics = run.trace, run.metrics
print(f"time to band {metrics['time_to_band_s']:.3f} s, overshoot {metrics['overshoot_mm']:.4f} mm, "
      f"sse {metrics['sse_mm']:.4f} mm, max pressure {metrics['max_pressure_pa'] / 1e3:.0f} kPa")

# %% Monte Carlo over Coulomb friction (forward and backward alike), static friction above it.
rng = np.random.default_rng(1)
friction = rng.uniform(0.2, 2.0, args.runs)
configs = [
    {**STEP, "plant": {"rig": "thesis_chapter_5", "coulomb_friction_n": f, "static_friction_n": 1.2 * f},
     "run": {"duration_s": 2.0, "seed": i}}
    for i, f in enumerate(friction)
]
many = pneubench.simulate_many(configs)
band = many.metrics["time_to_band_s"]  # NaN where the run never settles in the band
print(f"{len(many)} runs: time to band {np.nanmedian(band):.3f} s median, "
      f"{np.isnan(band).sum()} never in band, sse up to {np.nanmax(many.metrics['sse_mm']):.4f} mm")

# %% Plots (matplotlib, if installed; a file backend, no window).
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no plots")
else:
    args.out.mkdir(parents=True, exist_ok=True)
    t = trace["t_s"]
    fig, (ax_x, ax_e, ax_p) = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    ax_x.plot(t, trace["x_ref_m"] * 1e3, "k--", label="reference")
    ax_x.plot(t, trace["x_m"] * 1e3, label="position")
    ax_x.set_ylabel("mm")
    ax_x.legend()
    ax_e.plot(t, trace["error_m"] * 1e3)
    b = metrics["band_mm"]
    ax_e.axhspan(-b, b, color="tab:green", alpha=0.2, label=f"±{b} mm band")
    if metrics["time_to_band_s"] is not None:
        ax_e.axvline(metrics["time_to_band_s"], color="tab:green", lw=0.8)
    ax_e.set_ylim(-10 * b, 10 * b)
    ax_e.set_ylabel("error, mm")
    ax_e.legend()
    ax_p.plot(t, trace["p1_pa"] / 1e3, label="chamber 1")
    ax_p.plot(t, trace["p2_pa"] / 1e3, label="chamber 2")
    ax_p.set_ylabel("chamber pressure, kPa")
    ax_p.set_xlabel("t, s")
    ax_p.legend()
    fig.suptitle("Scheme 3, 38.1 mm step, chapter 5 rig")
    fig.savefig(args.out / "step.png", dpi=100)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(friction, band, ".")
    ax.set_xlabel("Coulomb friction, N")
    ax.set_ylabel("time to band, s")
    ax.set_title(f"Monte Carlo over friction ({len(many)} runs)")
    fig.savefig(args.out / "friction.png", dpi=100)
    print(f"wrote {args.out}/step.png and friction.png")
