#!/usr/bin/env python3
"""The table of the control campaign (`pneubench campaign control`): per case group and law,
for the steps the runs that end in the 0.1 mm band, the worst time to band, overshoot and
steady-state error, the worst ratio of time to band to the time-optimal bound and the mean air
used; for the ramps and the sine the worst tracking RMS and maximum while the reference moves,
the RMS over the metrics window and the final error. A value in parentheses is the worst over
the runs that settled only, where some did not. A run whose velocity estimator is not the
default difference counts as its own law, `scheme+estimator` (`psmc+levant`), and so does a
psmc or dsmc run whose reference preview is not the default 20 ms (`dsmc+preview 0 ms`), or
that has the move profile (`dsmc+move`), the mass estimate (`+mass`), the measured force
(`+pressure`), the landing (`+landing`), the friction and dead-time estimates (`+friction`,
`+dead time`), the cascaded pressure loop (`+pressure loop`) or a bias its case's name does
not say (`+bias`); a case `X_move`, `X_robust` or `X_cascade` is shown with case `X`.

    pneubench campaign control --out out/control --trace none
    python3 scripts/control_table.py out/control/results.json
"""
import json
import sys

LAWS = ["smc1", "smc2", "smc3", "psmc", "dsmc", "pid", "pva"]


def worst(values):
    return max(values) if values else float("nan")


def steps(case, by_law):
    print(f"\n{case}\n")
    print("| law | settled | worst time to band (s) | worst overshoot (mm) | worst sse (mm) | "
          "worst ratio to bound | mean air (l) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for law in ordered(by_law):
        ms = by_law[law]
        settled = [m for m in ms if m["time_to_band_s"] is not None and m["fault"] == "none"]
        times = [m["time_to_band_s"] for m in settled]
        ratios = [m["time_to_band_s"] / m["time_optimal_bound_s"] for m in settled]
        every = len(settled) == len(ms)
        fmt = (lambda v, d: f"{v:.{d}f}") if every else (lambda v, d: f"({v:.{d}f})")
        print(f"| {law} | {len(settled)}/{len(ms)} | "
              f"{fmt(worst(times), 3) if times else 'none'} | "
              f"{worst([m['overshoot_mm'] for m in ms]):.3f} | "
              f"{worst([m['sse_mm'] for m in ms]):.3f} | "
              f"{fmt(worst(ratios), 1) if ratios else 'none'} | "
              f"{sum(m['air_used_l'] for m in ms) / len(ms):.3f} |")


def tracking(case, by_law):
    print(f"\n{case}\n")
    print("| law | runs | faults | worst tracking RMS (mm) | worst tracking max (mm) | "
          "worst RMS over the window (mm) | worst final error (mm) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for law in ordered(by_law):
        ms = by_law[law]
        faults = sum(1 for m in ms if m["fault"] != "none")
        print(f"| {law} | {len(ms)} | {faults} | "
              f"{worst([m['tracking_rms_mm'] for m in ms]):.3f} | "
              f"{worst([m['tracking_max_mm'] for m in ms]):.3f} | "
              f"{worst([m['rms_error_mm'] for m in ms]):.3f} | "
              f"{worst([m['final_abs_error_mm'] for m in ms]):.3f} |")


def ordered(by_law):
    """The laws of a group: the thesis's and the baselines in LAWS order, each followed by
    its runs with other estimators."""
    key = lambda law: (LAWS.index(law.split("+")[0]) if law.split("+")[0] in LAWS
                       else len(LAWS), law)
    return sorted(by_law, key=key)


PREVIEW_S = 0.02  # the default [controller] reference_preview_s


def plain_case(case):
    return case.removesuffix("_move").removesuffix("_robust").removesuffix("_cascade")


def law_of(run):
    controller = run.get("config", {}).get("controller", {})
    estimator = controller.get("velocity_estimator", "difference")
    law = run["scheme"] if estimator == "difference" else f"{run['scheme']}+{estimator}"
    preview = controller.get("reference_preview_s", PREVIEW_S)
    if run["scheme"] in ("psmc", "dsmc") and preview != PREVIEW_S:
        law += f"+preview {preview * 1000:g} ms"
    if controller.get("move_acceleration_mps2", 0.0) > 0.0:
        law += "+move"
    if controller.get("move_landing_m", 0.0) > 0.0:
        law += "+landing"
    if controller.get("mass_estimate", False):
        law += "+mass"
    if controller.get("friction_estimate", False):
        law += "+friction"
    if controller.get("dead_time_estimate", False):
        law += "+dead time"
    if controller.get("measured_force", False):
        law += "+pressure"
    if (controller.get("pressure_loop_gain", 0.0) > 0.0
            or controller.get("pressure_loop_integral_per_s", 0.0) > 0.0):
        law += "+pressure loop"
    if "bias_pressure_pa" in controller and not plain_case(run["case"]).endswith("_bias"):
        law += "+bias"
    return law


def main(path):
    runs = json.load(open(path))["runs"]
    groups = {}
    for r in runs:
        # The `_move`, `_robust` and `_cascade` cases are their plain case's runs with the move
        # profile (law `+move`), the robust recipe and the cascaded pressure loop.
        case = plain_case(r["case"])
        groups.setdefault(case, {}).setdefault(law_of(r), []).append(r["metrics"])
    for case, by_law in groups.items():
        if case.startswith("ramp") or case.startswith("sine"):
            tracking(case, by_law)
        else:
            steps(case, by_law)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/control/results.json")
