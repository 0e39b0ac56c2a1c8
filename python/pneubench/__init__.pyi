"""Type stubs of the pneubench package (see its docstrings)."""

import os
from typing import Any, Dict, Iterable, List, Optional, Union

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
def simulate_many(
    configs: Iterable[ConfigLike], threads: Optional[int] = None, traces: bool = False
) -> Runs: ...
def campaign(
    name_or_path: PathLike, out: Optional[PathLike] = None, threads: Optional[int] = None
) -> Dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.bool_], List[str]]]: ...
def identify_fit(dir: PathLike) -> Dict[str, Any]: ...
