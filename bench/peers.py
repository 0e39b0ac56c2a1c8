"""pneubench's continuous mode against the strongest ODE solvers users would reach for.

The nominal scenario of bench/compare.py (ideal valve, viscous plus Coulomb friction, scheme 2
with the Table 4.1 gains, a 1.5 in step from rest, 2 s, the law evaluated inside the
right-hand side), solved by:

- SciPy solve_ivp RK45 and LSODA (Python right-hand side);
- numbalsoda (LSODA with a numba-compiled right-hand side, called from numba);
- SUNDIALS CVODE (scikit-sundae, BDF, Python right-hand side);
- pneubench (`[run] control = "continuous"`, its Rosenbrock integrator), in this process
  through the Python package, timed two ways: `pneubench.simulate_many` (metrics only, one
  thread: the per-run figure includes parsing and validating the TOML config, building the
  experiment and converting the metrics), and the prepared experiment run alone
  (`pneubench._native._run_prepared`, the config parsed once beforehand, as numbalsoda's
  right-hand side is compiled once beforehand; timed from Python around the call). Either
  way a pneubench run computes more than the peers: the 24 trace columns at every 1 ms sample
  (sensors, the law's output, valve volts), the metrics and the time-optimal bound; the
  peers return the positions on the grid only. So a third way: the solve alone
  (`pneubench.solve`, prepared: `pneubench._native._solve_prepared`), the positions and
  velocities on the grid and nothing else, the same positions as the run's bit for bit: the
  peers' own work.

Accuracy first: a reference is numbalsoda at rtol 1e-12 (cross-checked against SciPy DOP853
at rtol 1e-12). For every solver the loosest tolerance on a ladder whose `time_to_band_s`
(the first time after which |error| stays within 0.1 mm, interpolated on the 1 kHz grid)
agrees with the reference's within 1 us is used, and the whole trajectory's largest position
error on the 1 kHz grid is reported beside it. pneubench is also timed at equal trajectory
error: the loosest tolerance whose largest position error on the grid is at or below
numbalsoda's at its chosen tolerance. Then the solvers are timed interleaved, round
by round, in this one process; one-off costs (imports, numba's JIT, the first call) are
reported apart.

    bench/peers.sh [ROUNDS]     (makes target/peers-venv: numpy, scipy, numba, numbalsoda
                                 (needs gfortran to build), scikit-sundae, the pneubench wheel)
"""

import json
import math
import sys
import time

import numpy as np

T_IMPORT = time.perf_counter()
from scipy.integrate import solve_ivp  # noqa: E402

import compare  # noqa: E402  (the model, the grid and time_to_band of bench/compare.py)

GRID = compare.GRID
TIMES = {"import scipy": time.perf_counter() - T_IMPORT}

PNEUBENCH_CONFIG = """[plant]
valve = "ideal"
encoder_counts_per_inch = 0
static_friction_n = 0.8
adc_bits = 0
[controller]
scheme = "smc2"
[trajectory]
target_mm = 38.1
[run]
control = "continuous"
duration_s = 2.0
continuous_tolerance = {tol}
"""

# Three rungs a decade (5, 2, 1), the same rungs for every solver (pneubench's from 1e-3 to
# 1e-10, within its `continuous_tolerance` range).
LADDER = [m * 10.0**e for e in range(-3, -13, -1) for m in (5, 2, 1)]


def scipy_run(method, rtol):
    def run():
        solution = solve_ivp(compare.rhs, (0.0, compare.DURATION), [0.0, 0.0], t_eval=GRID,
                             method=method, rtol=rtol, atol=rtol * 1e-3)
        return np.asarray(solution.y[0])
    return run


def numbalsoda_setup():
    start = time.perf_counter()
    import numba
    from numbalsoda import lsoda, lsoda_sig

    m, c, fc = compare.MASS, compare.VISCOUS, compare.COULOMB
    a1, a2, pmax = compare.A1, compare.A2, compare.P_MAX
    lam, k, d, a, target = compare.LAMBDA, compare.K, compare.BOUNDARY, compare.EXPONENT, compare.TARGET

    @numba.njit(cache=False)
    def sign(v):
        return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)

    @numba.cfunc(lsoda_sig)
    def rhs(t, u, du, p):
        x, v = u[0], u[1]
        s = lam * (target - x) - v
        sat = max(-1.0, min(1.0, s / d))
        f = m * (-lam * v + k * abs(s) ** a * sat) + c * v + fc * sign(v)
        if f >= 0:
            f = min(f / a1, pmax) * a1
        else:
            f = -min(-f / a2, pmax) * a2
        du[0] = v
        du[1] = (f - c * v - fc * sign(v)) / m

    address = rhs.address
    u0 = np.array([0.0, 0.0])

    def make(rtol):
        def run():
            usol, success = lsoda(address, u0, GRID, rtol=rtol, atol=rtol * 1e-3)
            if not success:
                raise RuntimeError(f"numbalsoda failed at rtol {rtol}")
            return usol[:, 0].copy()
        return run

    make(1e-6)()  # compiles and loads
    TIMES["numba compile + numbalsoda first call"] = time.perf_counter() - start
    return make


def cvode_setup():
    start = time.perf_counter()
    from sksundae.cvode import CVODE

    def rhs(t, y, yp):
        x, v = y
        yp[:] = compare.rhs(t, [x, v])

    def make(rtol):
        solver = CVODE(rhs, method="BDF", rtol=rtol, atol=rtol * 1e-3)

        def run():
            solution = solver.solve(GRID, np.array([0.0, 0.0]))
            return np.asarray(solution.y[:, 0])
        return run

    make(1e-6)()
    TIMES["import sksundae + first call"] = time.perf_counter() - start
    return make


def pneubench_setup():
    start = time.perf_counter()
    import pneubench

    def make(tol):
        config = PNEUBENCH_CONFIG.format(tol=tol)

        def trajectory():
            return np.asarray(pneubench.simulate(config).trace["x_m"])

        def timed(runs):
            t0 = time.perf_counter()
            pneubench.simulate_many([config] * runs, threads=1)
            return (time.perf_counter() - t0) / runs

        prepared = pneubench._native._prepare(config)

        def run_prepared():
            pneubench._native._run_prepared(prepared)

        def solve_prepared():
            pneubench._native._solve_prepared(prepared)
        return trajectory, timed, run_prepared, solve_prepared

    make(1e-6)[0]()
    TIMES["import pneubench + first call"] = time.perf_counter() - start
    return make


def ttb(x):
    return compare.time_to_band(GRID, x)


def loosest(make, reference_ttb, ladder):
    """The loosest tolerance whose time_to_band is within 1 us of the reference's."""
    for tol in ladder:
        try:
            x = make(tol)()
        except Exception:  # a solver that fails at a loose tolerance: try tighter
            continue
        t = ttb(x)
        if t is not None and abs(t - reference_ttb) <= 1e-6:
            return tol, x, t
    return None, None, None


def median_time(run, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2]


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    make_nb = numbalsoda_setup()
    make_cv = cvode_setup()
    make_pb = pneubench_setup()

    reference = make_nb(1e-12)()
    check = scipy_run("DOP853", 1e-12)()
    ref_ttb = ttb(reference)
    report = {
        "reference": {"solver": "numbalsoda LSODA rtol 1e-12", "time_to_band_s": ref_ttb,
                      "max_dx_vs_dop853_m": float(np.max(np.abs(reference - check))),
                      "dop853_time_to_band_s": ttb(check)},
        "one_off_s": TIMES,
        "solvers": {},
    }
    chosen = {}
    pb_ladder = [t for t in LADDER if 1e-10 <= t <= 1e-3]
    for name, make, ladder in [
        ("pneubench (Rosenbrock, via Python)", lambda tol: make_pb(tol)[0], pb_ladder),
        ("numbalsoda LSODA", make_nb, LADDER),
        ("SUNDIALS CVODE BDF (scikit-sundae)", make_cv, LADDER),
        ("SciPy LSODA", lambda tol: scipy_run("LSODA", tol), LADDER),
        ("SciPy RK45", lambda tol: scipy_run("RK45", tol), LADDER),
    ]:
        tol, x, t = loosest(make, ref_ttb, ladder)
        entry = {"tolerance": tol}
        if tol is not None:
            entry.update(time_to_band_s=t, max_dx_m=float(np.max(np.abs(x - reference))))
            chosen[name] = tol
        report["solvers"][name] = entry

    # pneubench prepared (the Rust run alone), at the 1 us tolerance and at numbalsoda's
    # trajectory error.
    pb = report["solvers"]["pneubench (Rosenbrock, via Python)"]
    if pb.get("tolerance") is not None:
        name = "pneubench (Rosenbrock, prepared run)"
        report["solvers"][name] = dict(pb)
        chosen[name] = pb["tolerance"]
    nb = report["solvers"]["numbalsoda LSODA"]
    if nb.get("tolerance") is not None:
        for tol in pb_ladder:
            x = make_pb(tol)[0]()
            dx = float(np.max(np.abs(x - reference)))
            if dx <= nb["max_dx_m"]:
                name = "pneubench (prepared, numbalsoda's max |dx|)"
                report["solvers"][name] = {"tolerance": tol, "time_to_band_s": ttb(x),
                                           "max_dx_m": dx}
                chosen[name] = tol
                break

    # The solve alone (`pneubench.solve`: the positions and velocities on the grid, no trace
    # row, law output per sample or metrics; the same positions as the run's, bit for bit),
    # at the same two tolerances.
    for name in [n for n in chosen if "prepared" in n]:
        solve = name.replace("prepared run", "solve alone").replace("prepared,", "solve alone,")
        report["solvers"][solve] = dict(report["solvers"][name])
        chosen[solve] = chosen[name]

    # Timing, interleaved round by round.
    samples = {name: [] for name in chosen}
    prepared = {name: make_pb(tol)[2] for name, tol in chosen.items() if "prepared" in name}
    prepared.update({name: make_pb(tol)[3] for name, tol in chosen.items() if "solve" in name})
    for _ in range(rounds):
        for name, tol in chosen.items():
            if name in prepared:
                samples[name].append(median_time(prepared[name], 200))
            elif name.startswith("pneubench"):
                samples[name].append(make_pb(tol)[1](200))
            elif name == "numbalsoda LSODA":
                samples[name].append(median_time(make_nb(tol), 50))
            elif name.startswith("SUNDIALS"):
                samples[name].append(median_time(make_cv(tol), 3))
            elif name == "SciPy LSODA":
                samples[name].append(median_time(scipy_run("LSODA", tol), 3))
            else:
                samples[name].append(median_time(scipy_run("RK45", tol), 1))
    for name, values in samples.items():
        values.sort()
        report["solvers"][name]["seconds_per_run"] = values[len(values) // 2]
    print(json.dumps(report, indent=1))
    ours = report["solvers"]["pneubench (Rosenbrock, via Python)"].get("seconds_per_run")
    print(f"load average {open('/proc/loadavg').read().split()[0]} at the end")
    print(f"{'solver':<46} {'tol':>7} {'s per run':>11} {'ratio':>7} {'time_to_band_s':>16} {'max |dx| m':>11}")
    for name, e in report["solvers"].items():
        if e.get("tolerance") is None:
            print(f"{name:<46} never within 1 us of the reference")
            continue
        ratio = e["seconds_per_run"] / ours if ours else math.nan
        print(f"{name:<46} {e['tolerance']:>7.0e} {e['seconds_per_run']:>11.6f} {ratio:>7.2f} "
              f"{e['time_to_band_s']:>16.9f} {e['max_dx_m']:>11.2e}")
    print(f"reference time_to_band_s {ref_ttb:.9f} (DOP853 {ttb(check):.9f}, max |dx| between "
          f"them {report['reference']['max_dx_vs_dop853_m']:.1e} m)")


if __name__ == "__main__":
    main()
