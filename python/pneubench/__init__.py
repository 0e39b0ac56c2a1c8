"""pneubench from Python: the simulated pneumatic rig, many runs in parallel, campaigns and
identification, with results as numpy arrays.

    >>> import pneubench
    >>> run = pneubench.simulate({"plant": {"rig": "thesis_chapter_5"}, "controller": {"scheme": "smc3"}})
    >>> run.metrics["time_to_band_s"]          # the keys of metrics.json
    >>> run.trace["x_m"]                        # the columns of trace.csv, as numpy arrays

Configs are given as a dict (sections as dicts), a TOML string, a path (a ``str`` ending in
``.toml`` or naming a file, or a ``pathlib.Path``) or a list of paths merged key by key, later
over earlier, as ``pneubench simulate a.toml b.toml`` merges them. The keys are those of the
CLI's config files (README, "Config").

Errors: a bad config raises :class:`ConfigError` (a ``ValueError``) whose message is the one
the CLI prints after ``error:``; other failures raise :class:`RunError` (a ``RuntimeError``);
a failure inside pneubench itself raises :class:`InternalError` (a ``RuntimeError``) instead of
crashing the interpreter. Long calls release the GIL and stop on Ctrl-C with
``KeyboardInterrupt``.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Dict, Iterable, List, Optional, Tuple, Union

from . import _native
from ._native import ConfigError, InternalError, RunError

__all__ = [
    "Board",
    "ConfigError",
    "HostRun",
    "InternalError",
    "Run",
    "Runs",
    "RunError",
    "Stream",
    "Tuned",
    "campaign",
    "connect",
    "identify_fit",
    "simulate",
    "simulate_many",
    "solve",
    "tune",
]

ConfigLike = Union[Dict[str, Any], str, "os.PathLike[str]", List[Union[str, "os.PathLike[str]"]]]


class Run:
    """One run: ``trace`` (column name to numpy array, the columns of trace.csv), ``metrics``
    (a dict, the keys of metrics.json), ``config`` (the effective config as TOML, every
    resolved value: running it again gives the same run) and ``run_time_s`` (the simulation's
    own wall time)."""

    __slots__ = ("trace", "metrics", "run_time_s", "_effective", "_config")

    def __init__(self, trace, metrics, effective, run_time_s):
        self.trace: Dict[str, Any] = trace
        self.metrics: Dict[str, Any] = metrics
        self.run_time_s: float = run_time_s
        self._effective = effective
        self._config: Optional[str] = None

    @property
    def config(self) -> str:
        """The effective config as TOML (what ``pneubench simulate`` writes as config.toml)."""
        if self._config is None:
            self._config = self._effective.toml()
        return self._config

    def to_pandas(self):
        """The trace as a ``pandas.DataFrame`` (needs pandas)."""
        try:
            import pandas
        except ImportError as error:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from error
        return pandas.DataFrame(self.trace)

    def __repr__(self) -> str:
        rows = len(self.trace.get("t_s", ()))
        return f"<pneubench.Run {rows} rows, time_to_band_s={self.metrics.get('time_to_band_s')}>"


class Runs:
    """Many runs: ``metrics`` (key to a numpy array over the runs, in the order given: float64
    with NaN for a missing value, 2-D for a window such as ``rms_window_s``, a list for text
    such as ``trajectory``) and ``traces`` (a list of trace dicts, or ``None`` unless asked
    for)."""

    __slots__ = ("metrics", "traces")

    def __init__(self, metrics, traces):
        self.metrics: Dict[str, Any] = metrics
        self.traces: Optional[List[Dict[str, Any]]] = traces

    def __len__(self) -> int:
        for column in self.metrics.values():
            return len(column)
        return 0

    def to_pandas(self):
        """The metrics as a ``pandas.DataFrame``, one row per run (needs pandas; 2-D columns
        become ``KEY_0``, ``KEY_1``)."""
        import pandas

        columns = {}
        for key, column in self.metrics.items():
            if getattr(column, "ndim", 1) == 2:
                for i in range(column.shape[1]):
                    columns[f"{key}_{i}"] = column[:, i]
            else:
                columns[key] = column
        return pandas.DataFrame(columns)

    def __repr__(self) -> str:
        return f"<pneubench.Runs {len(self)} runs>"


def simulate(config: ConfigLike, seed: Optional[int] = None) -> Run:
    """Runs one experiment on the simulated rig, as ``pneubench simulate`` does.

    ``config``: a dict (sections as dicts, e.g. ``{"run": {"duration_s": 1.0}}``), a TOML
    string, a path, or a list of paths merged key by key. ``seed`` replaces ``[run] seed``.
    Same config and seed give the same run, bit for bit, as the CLI's trace.csv and
    metrics.json. Raises :class:`ConfigError` for a bad config. Where continuous mode falls
    back to its fixed step although the Rosenbrock integrator is asked for, warns
    (``RuntimeWarning``) naming why, as ``pneubench simulate`` does on stderr.
    """
    trace, metrics, effective, seconds, fixed_step = _native.simulate(config, seed)
    if fixed_step is not None:
        warnings.warn(fixed_step, RuntimeWarning, stacklevel=2)
    return Run(trace, metrics, effective, seconds)


def solve(config: ConfigLike, seed: Optional[int] = None) -> Dict[str, Any]:
    """The closed loop's true position and velocity at every control period, and nothing
    else: a dict ``{"t_s", "x_m", "v_mps"}`` of numpy arrays, the same values as the
    ``t_s``, ``x_m`` and ``v_mps`` columns of :func:`simulate`'s trace, with no trace row,
    sensor model, law output per sample or metrics computed (the work a general ODE solver's
    call does on the same grid). Continuous mode on its Rosenbrock path only (``[run] control
    = "continuous"``; README "How the plant is integrated" says which configs take it);
    raises :class:`RunError` for any other config, :class:`ConfigError` for a bad one.
    ``seed`` is taken as :func:`simulate` takes it, but reaches only the sensor noise, which
    ``solve`` does not compute: the states are the same whatever the seed.
    """
    return _native.solve(config, seed)[0]


def simulate_many(
    configs: Iterable[ConfigLike], threads: Optional[int] = None, traces: bool = False
) -> Runs:
    """Runs many experiments in parallel in Rust (``threads`` workers, all cores by default),
    the GIL released, and returns their metrics as arrays by key, in the order of ``configs``
    (each run equals ``simulate`` of its config); the traces too when ``traces`` is true. A bad
    config raises :class:`ConfigError` naming it (``configs[3]`` for a dict or a string)
    before anything runs."""
    metrics, trace_list = _native.simulate_many(list(configs), threads, traces)
    return Runs(metrics, trace_list)


def campaign(
    name_or_path: Union[str, "os.PathLike[str]"],
    out: Union[str, "os.PathLike[str]", None] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """Runs a campaign (built-in ``thesis``, ``faults``, ``control``, ``tune_chapter_5``,
    ``tune_robust``, ``tune_held_out``, or a campaign file) as ``pneubench campaign`` does and
    returns its results, the columns of results.csv, as arrays by column (float64, NaN for an
    empty cell; a list of str for text). With ``out`` it also writes results.csv, results.json,
    report.html and runs/*.csv there."""
    return _native.campaign(os.fspath(name_or_path), None if out is None else os.fspath(out), threads)


def identify_fit(dir: Union[str, "os.PathLike[str]"]) -> Dict[str, Any]:
    """Fits the logs of a directory written by ``pneubench identify run`` and returns the
    estimates as ``pneubench identify fit DIR --format json`` prints them."""
    return _native.identify_fit(os.fspath(dir))


class Tuned:
    """The result of :func:`tune`: ``gains`` (the tuned gains as ``[controller]`` keys),
    ``result`` (the whole search as ``pneubench tune --format json`` prints it: scheme, tuned
    and baseline gains, their cases with metrics and costs, evaluations, faulted_candidates),
    ``controller_toml`` (what the CLI writes to GAINS.toml) and ``table`` (the CLI's table
    against Table 4.1)."""

    __slots__ = ("result", "controller_toml", "table")

    def __init__(self, result, controller_toml, table):
        self.result: Dict[str, Any] = result
        self.controller_toml: str = controller_toml
        self.table: str = table

    @property
    def gains(self) -> Dict[str, float]:
        """The tuned gains, as ``[controller]`` keys."""
        return dict(self.result["tuned"])

    @property
    def scheme(self) -> str:
        return self.result["scheme"]

    def __repr__(self) -> str:
        gains = ", ".join(f"{k}={v:.4g}" for k, v in self.gains.items())
        return f"<pneubench.Tuned {self.scheme}: {gains}>"


def tune(
    config: Union[Dict[str, Any], str, "os.PathLike[str]"],
    scheme: str,
    cases: Union[str, "os.PathLike[str]", None] = None,
    particles: int = 24,
    iterations: int = 25,
    seed: int = 1,
    out: Union[str, "os.PathLike[str]", None] = None,
    held_out: Union[str, "os.PathLike[str]", None] = None,
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
) -> Tuned:
    """Tunes ``scheme``'s gains (``"smc1"``, ``"smc2"``, ``"smc3"``, ``"psmc"``, ``"dsmc"``) on
    the rig of ``config`` (a dict, a TOML string or a path) over ``cases`` (a campaign file or a built-in's name; default
    ``tune_robust``; ``tune_chapter_5`` the chapter 5 set), as ``pneubench tune CONFIG --scheme
    S`` does: the same seeded particle swarm and the same result. With ``out``, also writes the
    ``[controller]`` section there (through a temporary file and a rename). ``held_out`` is the
    CLI's ``--held-out`` (``None``: the built-in ``tune_held_out`` set; ``"none"``: no held-out
    check; or a campaign file), ``bounds`` its ``--bound`` options as ``{"k": (5.0, 200.0)}``.
    Ctrl-C stops it (``KeyboardInterrupt``)."""
    result, controller_toml, table = _native.tune(
        config,
        scheme,
        None if cases is None else os.fspath(cases),
        particles,
        iterations,
        seed,
        None if held_out is None else os.fspath(held_out),
        None if bounds is None else [(g, float(lo), float(hi)) for g, (lo, hi) in bounds.items()],
    )
    tuned = Tuned(result, controller_toml, table)
    if out is not None:
        path = os.fspath(out)
        temporary = f"{path}.partial"
        with open(temporary, "w", encoding="utf-8") as f:
            f.write(controller_toml)
        os.replace(temporary, path)
    return tuned


class HostRun:
    """A run on a board, as ``pneubench host run`` writes it: ``trace`` (the columns of
    trace.csv as numpy arrays, sorted by tick), ``metrics`` (metrics.json as a dict), and the
    counts ``lost``, ``duplicated``, ``reordered``, ``dropped``, the ``fault`` that ended it (its
    name, or ``None``) with ``fault_time_s``, the board's ``period_s`` and the law's ``model``."""

    def __init__(self, trace, metrics, counts):
        self.trace: Dict[str, Any] = trace
        self.metrics: Dict[str, Any] = metrics
        self.lost: int = counts["lost"]
        self.duplicated: int = counts["duplicated"]
        self.reordered: int = counts["reordered"]
        self.dropped: int = counts["dropped"]
        self.fault: Optional[str] = counts["fault"]
        self.fault_time_s: Optional[float] = counts["fault_time_s"]
        self.period_s: float = counts["period_s"]
        self.model: Dict[str, float] = counts["model"]

    def to_pandas(self):
        """The trace as a ``pandas.DataFrame`` (needs pandas)."""
        import pandas

        return pandas.DataFrame(self.trace)

    def __repr__(self) -> str:
        rows = len(self.trace.get("t_s", ()))
        return f"<pneubench.HostRun {rows} rows, {self.lost} lost, fault={self.fault}>"


class Board:
    """A board (emulated by ``pneubench board``, or real) driven through the CLI's host
    client; made by :func:`connect`. ``run(config)`` runs an experiment as ``pneubench host
    run`` does; ``stream(config)`` yields its trace in chunks (dicts of numpy arrays, the
    columns of trace.csv) while the board streams, and leaves the finished run in
    ``last_run``. ``status()``, ``clear()``, ``stop()``, ``abort()``, ``reset()`` and ``ping()``
    are those of ``pneubench host``."""

    def __init__(self, native):
        self._native = native
        self.last_run: Optional[HostRun] = None

    @property
    def url(self) -> str:
        return self._native.url

    def ping(self) -> List[str]:
        """Pings the board; returns its namespaces."""
        return self._native.ping()

    def status(self) -> Dict[str, Any]:
        """The board's state, latched fault (``fault`` by name, ``fault_text`` in words) and
        loop timing (lateness p50/p99/max in us, overruns)."""
        return self._native.status()

    def clear(self) -> Optional[str]:
        """Clears a latched fault; returns its name (``None`` if none was latched)."""
        return self._native.clear()

    def stop(self) -> None:
        """Stops a run; the valves vent."""
        self._native.stop()

    def abort(self) -> None:
        """Aborts: valves vented, rod lock engaged, fault ``aborted`` latched."""
        self._native.abort()

    def reset(self) -> None:
        """Resets the axis: the rig back to its initial state (refused while a fault is latched)."""
        self._native.reset()

    def stream(
        self, config: ConfigLike, chunk_rows: int = 1000, decimation: int = 1, sync: bool = False
    ) -> "Stream":
        """Starts ``config`` on the board (as :func:`simulate` takes it; its ``[plant]`` is not
        the board's rig) and returns a :class:`Stream`, which yields the trace as it streams,
        in chunks of at most ``chunk_rows`` rows (dicts of numpy arrays). When it ends,
        ``last_run`` holds the finished :class:`HostRun`. A stream left before its end (Ctrl-C,
        an exception in the loop, ``close()``, the ``with`` block exited, the stream
        garbage-collected) stops the board: the valves vent, the stream is turned off, and no
        ``last_run`` is kept (``stopped`` says what happened)."""
        return Stream(self, config, chunk_rows, decimation, sync)

    def run(self, config: ConfigLike, decimation: int = 1, sync: bool = False) -> HostRun:
        """Runs ``config`` on the board as ``pneubench host run`` does and returns the run
        (the same trace and metrics as the CLI writes)."""
        for _ in self.stream(config, chunk_rows=1 << 20, decimation=decimation, sync=sync):
            pass
        assert self.last_run is not None
        return self.last_run

    def __repr__(self) -> str:
        return f"<pneubench.Board {self.url}>"


class Stream:
    """A run on a board while it streams (made by :meth:`Board.stream`): an iterator of trace
    chunks (dicts of numpy arrays) and a context manager. Left before its end (Ctrl-C while
    waiting for rows or in the loop's body, an exception, :meth:`close`, the ``with`` block
    exited, or garbage collection), it sends stop to the board and waits for the board to
    stop, so the board is never left running; ``stopped`` then holds what happened (``None``
    if the run had already ended)."""

    def __init__(self, board: "Board", config, chunk_rows: int, decimation: int, sync: bool):
        self._board = board
        self._chunk_rows = chunk_rows
        self._open = False
        self.stopped: Optional[str] = None
        board.last_run = None
        board._native.start(config, decimation, sync)
        self._open = True

    def __iter__(self) -> "Stream":
        return self

    def __next__(self) -> Dict[str, Any]:
        if not self._open:
            raise StopIteration
        try:
            while True:
                chunk, running = self._board._native.next_rows(self._chunk_rows, 0.1)
                if chunk is not None:
                    return chunk
                if not running:
                    break
            self._open = False
            self._board.last_run = HostRun(*self._board._native.finish())
        except BaseException:
            self.close()
            raise
        raise StopIteration

    def close(self) -> None:
        """Stops the run if it is still in progress (the board is sent stop; waits for it)."""
        if self._open:
            self._open = False
            self.stopped = self._board._native.cancel()

    def __enter__(self) -> "Stream":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover - at interpreter exit
            pass


def connect(url: str, timeout_ms: int = 500, legacy_framing: bool = False) -> Board:
    """Connects to a board (``tcp://HOST:PORT`` or ``serial:///dev/ttyX?baud=N``) and pings it.
    Raises :class:`RunError` if it does not answer."""
    return Board(_native.connect(url, timeout_ms, legacy_framing))
