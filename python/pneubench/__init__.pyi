"""Type stubs of the pneubench package (see its docstrings)."""

import os
from typing import Any, Dict, Iterable, Iterator, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
ConfigLike = Union[Dict[str, Any], str, "os.PathLike[str]", List[PathLike]]

class ConfigError(ValueError):
    """A bad config or campaign; the message is the CLI's (file or origin, key, what is accepted)."""

class RunError(RuntimeError):
    """A failure other than the config: I/O, unreadable logs."""

class InternalError(RuntimeError):
    """A failure inside pneubench (a caught panic): a bug to report."""

class Run:
    trace: Dict[str, npt.NDArray[Any]]
    """Column name to array (the columns of trace.csv): float64; int64 encoder_counts; bool flags; uint8 fault_code."""
    metrics: Dict[str, Any]
    """The keys of metrics.json (None for null)."""
    run_time_s: float
    """The simulation's own wall time, s."""
    @property
    def config(self) -> str:
        """The effective config as TOML."""
    def to_pandas(self) -> Any: ...

class Runs:
    metrics: Dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.bool_], List[Any]]]
    traces: Optional[List[Dict[str, npt.NDArray[Any]]]]
    def __len__(self) -> int: ...
    def to_pandas(self) -> Any: ...

def simulate(config: ConfigLike, seed: Optional[int] = None) -> Run: ...
def solve(
    config: ConfigLike, seed: Optional[int] = None
) -> Dict[str, npt.NDArray[np.float64]]: ...
def simulate_many(
    configs: Iterable[ConfigLike], threads: Optional[int] = None, traces: bool = False
) -> Runs: ...
def campaign(
    name_or_path: PathLike, out: Optional[PathLike] = None, threads: Optional[int] = None
) -> Dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.bool_], List[str]]]: ...
def identify_fit(dir: PathLike) -> Dict[str, Any]: ...

class Tuned:
    result: Dict[str, Any]
    """The search as `pneubench tune --format json` prints it."""
    controller_toml: str
    """The `[controller]` section the CLI writes to GAINS.toml."""
    table: str
    """The CLI's table against Table 4.1."""
    @property
    def gains(self) -> Dict[str, float]: ...
    @property
    def scheme(self) -> str: ...

def tune(
    config: Union[Dict[str, Any], str, "os.PathLike[str]"],
    scheme: str,
    cases: Optional[PathLike] = None,
    particles: int = 24,
    iterations: int = 25,
    seed: int = 1,
    out: Optional[PathLike] = None,
    held_out: Optional[PathLike] = None,
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
) -> Tuned: ...

class HostRun:
    trace: Dict[str, npt.NDArray[Any]]
    metrics: Dict[str, Any]
    lost: int
    duplicated: int
    reordered: int
    dropped: int
    fault: Optional[str]
    fault_time_s: Optional[float]
    period_s: float
    model: Dict[str, float]
    def to_pandas(self) -> Any: ...

class Board:
    last_run: Optional[HostRun]
    @property
    def url(self) -> str: ...
    def ping(self) -> List[str]: ...
    def status(self) -> Dict[str, Any]: ...
    def clear(self) -> Optional[str]: ...
    def stop(self) -> None: ...
    def abort(self) -> None: ...
    def reset(self) -> None: ...
    def stream(
        self, config: ConfigLike, chunk_rows: int = 1000, decimation: int = 1, sync: bool = False
    ) -> Stream: ...
    def run(self, config: ConfigLike, decimation: int = 1, sync: bool = False) -> HostRun: ...

class Stream(Iterator[Dict[str, npt.NDArray[Any]]]):
    stopped: Optional[str]
    def __iter__(self) -> Stream: ...
    def __next__(self) -> Dict[str, npt.NDArray[Any]]: ...
    def close(self) -> None: ...
    def __enter__(self) -> Stream: ...
    def __exit__(self, *exc: Any) -> None: ...

def connect(url: str, timeout_ms: int = 500, legacy_framing: bool = False) -> Board: ...
