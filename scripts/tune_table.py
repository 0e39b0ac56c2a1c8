#!/usr/bin/env python3
"""Per case group, the worst ratio of time to band to the time-optimal bound of the tuned and
the baseline gains, on the tuning set and on the held-out set, from `pneubench tune --format
json` (a case's group is its run id before `__`). A value in parentheses is over the cases
that settled only, where some did not; `!` marks a group where a case violates a hard
constraint (overshoot beyond one count, sse over 0.1 mm, never settled, a fault).

    pneubench tune RIG.toml --scheme dsmc --out out/dsmc.toml --format json > out/dsmc.json
    python3 scripts/tune_table.py out/dsmc.json
"""
import json
import sys


def groups(cases):
    out = {}
    for c in cases:
        out.setdefault(c["case"].split("__")[0], []).append(c)
    return out


def worst(cases):
    m = [c["metrics"] for c in cases]
    ratios = [x["time_to_band_s"] / x["time_optimal_bound_s"] for x in m
              if x["time_to_band_s"] is not None and x["time_optimal_bound_s"]]
    text = f"{max(ratios):.2f}" if ratios else "none"
    if len(ratios) < len(m):
        text = f"({text})"
    if any(c["violation"] > 0 for c in cases):
        text += " !"
    return text


def table(title, tuned, baseline):
    print(f"\n{title}\n")
    print("| group | cases | tuned: worst ratio | baseline: worst ratio |")
    print("| --- | --- | --- | --- |")
    t, b = groups(tuned), groups(baseline)
    for name in t:
        print(f"| {name} | {len(t[name])} | {worst(t[name])} | {worst(b[name])} |")
    print(f"| all | {len(tuned)} | {worst(tuned)} | {worst(baseline)} |")


def main():
    r = json.load(open(sys.argv[1]))
    print(f"scheme {r['scheme']}: tuned {r['tuned']}")
    print(f"feasible: tuned {r['tuned_feasible']}, baseline {r['baseline_feasible']}; "
          f"cost tuned {r['tuned_cost']:.4f}, baseline {r['baseline_cost']:.4f}; "
          f"{r['evaluations']} evaluations")
    table("tuning cases", r["tuned_cases"], r["baseline_cases"])
    if r["held_out_cases"]:
        table("held-out cases", r["held_out_cases"], r["held_out_baseline_cases"])


if __name__ == "__main__":
    main()
