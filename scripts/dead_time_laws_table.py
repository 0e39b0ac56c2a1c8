#!/usr/bin/env python3
"""The table of examples/dead_time_laws.toml: per law and case (known / unknown load), the
runs that end in the 0.1 mm band, the worst time to band, overshoot and steady-state error,
the worst ratio of time to band to the time-optimal bound, and the mean air used.

    pneubench campaign examples/dead_time_laws.toml --out out/dead_time_laws
    python3 scripts/dead_time_laws_table.py out/dead_time_laws/results.json
"""
import json
import sys


def worst(values):
    return max(values) if values else float("nan")


def main(path):
    runs = json.load(open(path))["runs"]
    groups = {}
    for r in runs:
        groups.setdefault((r["scheme"], r["case"]), []).append(r["metrics"])
    print("| law | load | settled | worst time to band (s) | worst overshoot (mm) | "
          "worst sse (mm) | worst ratio to bound | mean air (l) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for (scheme, case), ms in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        settled = [m for m in ms if m["time_to_band_s"] is not None]
        times = [m["time_to_band_s"] for m in settled]
        ratios = [m["time_to_band_s"] / m["time_optimal_bound_s"] for m in settled]
        all_settled = len(settled) == len(ms)
        fmt = (lambda v, d: f"{v:.{d}f}") if all_settled else (lambda v, d: f"({v:.{d}f})")
        print(f"| {scheme} | {case} | {len(settled)}/{len(ms)} | "
              f"{fmt(worst(times), 3) if times else 'none'} | "
              f"{worst([m['overshoot_mm'] for m in ms]):.3f} | "
              f"{worst([m['sse_mm'] for m in ms]):.3f} | "
              f"{fmt(worst(ratios), 1) if ratios else 'none'} | "
              f"{sum(m['air_used_l'] for m in ms) / len(ms):.3f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/dead_time_laws/results.json")
