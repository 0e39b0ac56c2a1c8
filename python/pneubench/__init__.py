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
from typing import Any, Dict, Iterable, List, Optional, Union

from . import _native
from ._native import ConfigError, InternalError, RunError

__all__ = [
    "ConfigError",
    "InternalError",
    "Run",
    "Runs",
    "RunError",
    "campaign",
    "identify_fit",
    "simulate",
    "simulate_many",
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
    metrics.json. Raises :class:`ConfigError` for a bad config.
    """
    return Run(*_native.simulate(config, seed))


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
    """Runs a campaign (built-in ``thesis``, ``faults``, ``tune_chapter_5``, or a campaign
    file) as ``pneubench campaign`` does and returns its results, the columns of results.csv,
    as arrays by column (float64, NaN for an empty cell; a list of str for text). With ``out``
    it also writes results.csv, results.json, report.html and runs/*.csv there."""
    return _native.campaign(os.fspath(name_or_path), None if out is None else os.fspath(out), threads)


def identify_fit(dir: Union[str, "os.PathLike[str]"]) -> Dict[str, Any]:
    """Fits the logs of a directory written by ``pneubench identify run`` and returns the
    estimates as ``pneubench identify fit DIR --format json`` prints them."""
    return _native.identify_fit(os.fspath(dir))
