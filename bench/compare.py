"""The nominal scenario of bench/compare.sh in SciPy and python-control.

Ideal valve, viscous plus Coulomb friction, scheme 2 with Table 4.1 gains, a 1.5 in step from
rest at 0, 2 s, the law evaluated continuously (inside the ODE right-hand side), the same
signal chain as pneubench (positive force to chamber 1, negative to chamber 2, each clamped to
0..689476 Pa). Prints, per implementation, the median wall time of one run and its
time_to_band_s (the first time after which |error| stays within 0.1 mm, interpolated on a
1 kHz grid as pneubench does).
"""

import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

MASS = 0.268
VISCOUS = 22.8
COULOMB = 0.8
BORE = 0.0093
ROD = 0.003175
A1 = math.pi / 4 * BORE**2
A2 = math.pi / 4 * (BORE**2 - ROD**2)
P_MAX = 689476.0
LAMBDA, K, BOUNDARY, EXPONENT = 16.0, 108.0, 0.01, 0.1
TARGET = 0.0381
DURATION = 2.0
BAND = 1e-4


def sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def force(x, v):
    """Scheme 2 (eq. 4.14) for a step, through the chamber pressures."""
    e, e_dot = TARGET - x, -v
    s = LAMBDA * e + e_dot
    sat = max(-1.0, min(1.0, s / BOUNDARY))
    u = MASS * (-LAMBDA * v + K * abs(s) ** EXPONENT * sat) + VISCOUS * v + COULOMB * sign(v)
    if u >= 0:
        return min(u / A1, P_MAX) * A1
    return -min(-u / A2, P_MAX) * A2


def rhs(t, state):
    x, v = float(state[0]), float(state[1])
    return [v, (force(x, v) - VISCOUS * v - COULOMB * sign(v)) / MASS]


def time_to_band(t, x):
    error = np.abs(TARGET - np.asarray(x))
    outside = np.nonzero(error > BAND)[0]
    if len(outside) == 0:
        return float(t[0])
    i = outside[-1]
    if i + 1 == len(t):
        return None
    ea, eb = error[i], error[i + 1]
    fraction = min(1.0, max(0.0, (ea - BAND) / (ea - eb))) if ea > eb else 1.0
    return float(t[i] + fraction * (t[i + 1] - t[i]))


GRID = np.linspace(0.0, DURATION, int(DURATION * 1000) + 1)
SOLVER = dict(method="RK45", rtol=1e-8, atol=1e-11, max_step=1e-3)


def run_scipy():
    solution = solve_ivp(rhs, (0.0, DURATION), [0.0, 0.0], t_eval=GRID, **SOLVER)
    return time_to_band(solution.t, solution.y[0])


def run_control():
    import control as ct

    system = ct.nlsys(
        lambda t, x, u, params: rhs(t, x),
        lambda t, x, u, params: x,
        states=2,
        inputs=1,
        outputs=2,
        name="pneumatic_smc2",
    )
    response = ct.input_output_response(
        system, GRID, np.zeros_like(GRID), X0=[0.0, 0.0],
        solve_ivp_method=SOLVER["method"],
        solve_ivp_kwargs={k: v for k, v in SOLVER.items() if k != "method"},
    )
    return time_to_band(response.time, response.outputs[0])


def timed(function, repeats):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2], result


if __name__ == "__main__":
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    out = {}
    for name, function in [("scipy", run_scipy), ("python_control", run_control)]:
        seconds, ttb = timed(function, repeats)
        out[name] = {"seconds_per_run": seconds, "time_to_band_s": ttb}
    print(json.dumps(out))
