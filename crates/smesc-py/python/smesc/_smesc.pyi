"""Type stubs of the native module ``smesc._smesc`` (import ``smesc`` instead)."""

import os
from typing import Any, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Bound = Union[float, Sequence[float], npt.ArrayLike, None]
_Scenario = Union[str, "os.PathLike[str]"]
_Overrides = Union[Mapping[str, Any], Sequence[Union[str, Tuple[str, Any]]], None]

class ConfigError(ValueError):
    """A scenario or controller key is unknown, of the wrong type, or out of its range."""

    key: Optional[str]
    """The dotted key, e.g. ``"controller.mu"``, when the error is about one."""

class SnapshotError(ValueError):
    """A snapshot was refused; the controller is unchanged."""

class Step:
    """What one controller step did (the core's ``Step``), in the user's sense of the
    objective."""

    @property
    def t(self) -> float:
        """Time of the measurement this step used, ``k * dt`` (s)."""
    @property
    def reference(self) -> float:
        """The reference the output is made to track."""
    @property
    def e(self) -> float:
        """Tracking error ``e = y - reference``."""
    @property
    def signal(self) -> float:
        """``phi`` (monitoring), ``sigma`` (switching laws) or the gradient estimate's norm."""
    @property
    def direction(self) -> int:
        """Active search direction, 0-based (the trace's column is 1-based)."""
    @property
    def u(self) -> float:
        """The rate applied along the active direction."""
    @property
    def sign(self) -> float:
        """The sign multiplying the modulation."""
    @property
    def rho(self) -> float:
        """The modulation gain used at this step."""
    @property
    def switched(self) -> bool:
        """Whether ``sign`` changed at this step."""
    @property
    def direction_changed(self) -> bool:
        """Whether this step began a new search direction."""
    @property
    def fault(self) -> Optional[str]:
        """The fault in words, or ``None``."""
    @property
    def fault_kind(self) -> Optional[str]:
        """``"non-finite-measurement"``, ``"band-skipped"``, ``"riccati-guard"``,
        ``"wrong-length"``, ``"limits-unsupported"``, or ``None``."""
    def as_dict(self) -> dict[str, Any]:
        """The report as a plain dict."""

class Controller:
    """An extremum seeking controller of any method of smesc's registry, built from the keys
    of a scenario's ``[controller]`` table (keys left out take the method's defaults)."""

    def __init__(
        self,
        method: str,
        x0: Sequence[float] | npt.ArrayLike,
        dt: float = 1e-4,
        *,
        lower: _Bound = None,
        upper: _Bound = None,
        max_rate: _Bound = None,
        **keys: Any,
    ) -> None:
        """``keys``: the ``[controller]`` keys; ``lambda_=`` stands for ``lambda``."""
    @classmethod
    def from_table(
        cls,
        table: Mapping[str, Any],
        x0: Sequence[float] | npt.ArrayLike,
        dt: float = 1e-4,
        *,
        method: Optional[str] = None,
        lower: _Bound = None,
        upper: _Bound = None,
        max_rate: _Bound = None,
    ) -> "Controller":
        """From a ``[controller]`` table as a mapping (``{"method": ..., keys...,
        "<method>": {...}}``); ``method`` runs another method than the table names. The
        table's ``lower``/``upper``/``max_rate`` bound the inputs; the arguments only narrow
        them."""
    @classmethod
    def from_scenario(
        cls,
        scenario: _Scenario,
        overrides: _Overrides = None,
        *,
        method: Optional[str] = None,
        lower: _Bound = None,
        upper: _Bound = None,
        max_rate: _Bound = None,
    ) -> "Controller":
        """The controller of a scenario (path or TOML text), its ``x0``, ``dt`` and bounds
        (``controller.lower``/``upper``/``max_rate``); the arguments only narrow the bounds."""
    def step(self, y: Optional[float], /) -> np.ndarray:
        """One measurement at the current input; returns the input to apply next."""
    def step_report(self, y: Optional[float], /) -> Step:
        """As ``step``, returning the step's report."""
    @property
    def method(self) -> str: ...
    @property
    def n(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def goal(self) -> str:
        """``"max"`` or ``"min"``."""
    @property
    def signal_name(self) -> str:
        """``"phi"``, ``"sigma"`` or ``"grad_norm"``."""
    @property
    def k(self) -> int:
        """Steps taken."""
    @property
    def t(self) -> float:
        """Time of the next measurement, ``k * dt``."""
    @property
    def x(self) -> np.ndarray:
        """The plant input now (a copy); settable."""
    @x.setter
    def x(self, value: Sequence[float] | npt.ArrayLike) -> None: ...
    @property
    def x0(self) -> np.ndarray: ...
    @property
    def u(self) -> np.ndarray:
        """The rates of the last step."""
    @property
    def last(self) -> Optional[Step]:
        """The last step's report."""
    @property
    def lower(self) -> Optional[np.ndarray]: ...
    @lower.setter
    def lower(self, value: _Bound) -> None: ...
    @property
    def upper(self) -> Optional[np.ndarray]: ...
    @upper.setter
    def upper(self, value: _Bound) -> None: ...
    @property
    def max_rate(self) -> Optional[np.ndarray]: ...
    @max_rate.setter
    def max_rate(self, value: _Bound) -> None: ...
    def set_limits(
        self, lower: _Bound = None, upper: _Bound = None, max_rate: _Bound = None
    ) -> None:
        """Replaces all three limits, within the table's bounds of a controller built from a
        table or scenario; all ``None`` removes them (back to the table's bounds)."""
    @property
    def state_len(self) -> int:
        """Words of the core's state snapshot."""
    def snapshot(self) -> bytes:
        """The whole state: the core's snapshot words, then ``k``, ``x``, ``u`` and a
        checksum, as little-endian 64-bit words."""
    def restore(self, data: bytes, /) -> None:
        """Restores a snapshot of a controller of the same method, ``n`` and configuration."""
    def reset(self) -> None:
        """Back to the state before the first step, at ``x0``."""
    @property
    def config(self) -> dict[str, Any]:
        """The ``[controller]`` keys it was built from, defaults filled in, and the bounds in
        force (a new dict)."""

def methods() -> List[Tuple[str, str, List[str]]]:
    """``[(name, signal, keys), ...]`` of every registered method."""

def defaults(method: str, n: int = 2, dt: float = 1e-4) -> List[Tuple[str, Any]]:
    """``[(key, default), ...]`` of every key of ``method`` (``None``: no default value)."""

def run(
    scenario: _Scenario,
    overrides: _Overrides = None,
    *,
    method: Optional[str] = None,
    record: bool = True,
    out: Optional[str] = None,
    trace_format: str = "csv",
) -> Tuple[str, List[Tuple[str, np.ndarray]], List[str]]:
    """The summary as JSON text, the trace's columns, the scenario's warnings; with ``out``,
    the run's folder written there."""
def _cli_main(argv: List[str]) -> int:
    """Runs the ``smesc`` command line on ``argv`` (the program's name first); its exit code.
    For the console script ``smesc`` only: the tool may end the process."""
