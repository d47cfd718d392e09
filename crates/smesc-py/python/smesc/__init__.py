"""Sliding-mode extremum seeking control from Python.

- :class:`Controller`: any method of smesc's registry (``smesc.methods()``), built from the keys
  of a scenario's ``[controller]`` table, with ``step(y) -> x``, the last :class:`Step`,
  ``snapshot()``/``restore()`` and input bounds (``lower``, ``upper``, ``max_rate``).
- :class:`AskTell`: the same controller behind ``ask() -> x`` / ``tell(y)``, as optimizer
  generators expose.
- :func:`run`: a scenario run as ``smesc run`` makes it, its summary as a dict and its trace as
  a pandas DataFrame; :func:`read_trace` reads a ``trace.csv`` or ``trace.parquet`` back to
  the bit.
- :func:`runs`: the runs of an archive folder (``smesc serve --archive``, ``smesc runs``) as a
  pandas DataFrame, one row a run, damaged folders as rows with ``status = "damaged"``.
- :mod:`smesc.plant`: the plant side of smesc's plant protocol, so a plant in Python is a few
  lines (``smesc.plant.serve(measure, inputs=[...])``).

The numbers are the Rust core's: a step in Python is the core's step, bit for bit.
"""

from __future__ import annotations

import math
import json
import os
from typing import (
    Any,
    Dict,
    Iterator,
    List,
    Mapping,
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
    Union,
)

import numpy as np

from ._smesc import (
    ConfigError,
    Controller,
    SnapshotError,
    Step,
    __version__,
)
from ._smesc import defaults as _defaults
from ._smesc import methods as _methods
from ._smesc import run as _run
from .history import runs

__all__ = [
    "AskTell",
    "ConfigError",
    "Controller",
    "MethodInfo",
    "RunResult",
    "SnapshotError",
    "Step",
    "__version__",
    "methods",
    "read_trace",
    "run",
    "runs",
]


class MethodInfo(NamedTuple):
    """A method of the registry: its ``name``, the name of its trace ``signal`` (``phi``,
    ``sigma`` or ``grad_norm``) and its ``keys``, those it reads from ``[controller]`` or its
    own ``[controller.<name>]`` table."""

    name: str
    signal: str
    keys: Tuple[str, ...]


def methods(
    defaults: bool = False, *, n: int = 2, dt: float = 1e-4
) -> Union[Dict[str, MethodInfo], Dict[str, Optional[Dict[str, Any]]]]:
    """The controller methods smesc knows, by name, in the order scenario tables list them.

    With ``defaults=True``, each method's keys instead, in the same order, with the value
    the scenario reader gives each key a table leaves out, for ``n`` inputs sampled every
    ``dt`` s (the dither arrays have one value per input, the bounded ES lays its dithers out
    from ``dt``): ``{"monitoring": {"goal": "max", "period": 1.0, ..., "mu": 0.1, ...}, ...}``.
    A key without a default value (an unset ``ramp_limit``, the bounds) is ``None``. The
    values come from the reader itself, not from a copy of its defaults. A method whose
    defaults the reader refuses at this ``n`` and ``dt`` (the dither baselines' frequencies
    above the Nyquist frequency ``pi / dt``, or more inputs than they are built for) is
    ``None``: such a controller needs its keys given.
    """
    if not defaults:
        return {name: MethodInfo(name, signal, tuple(keys)) for name, signal, keys in _methods()}
    if not (isinstance(n, int) and n >= 1):
        err = ConfigError(f"`n` is the number of inputs, at least 1, got {n!r}")
        err.key = "n"
        raise err
    out: Dict[str, Optional[Dict[str, Any]]] = {}
    for name, _, _ in _methods():
        try:
            out[name] = dict(_defaults(name, n, dt))
        except ConfigError as e:
            if e.key == "dt":
                raise
            out[name] = None
    return out


Scenario = Union[str, "os.PathLike[str]"]
Overrides = Union[Mapping[str, Any], Sequence[Union[str, Tuple[str, Any]]], None]


class RunResult:
    """A finished run: :attr:`summary` (the fields and values of ``summary.json``),
    :attr:`columns` (the trace's columns as numpy arrays, named and ordered as in
    ``trace.csv``, the end state as the last row), :attr:`trace` (the same as a pandas
    DataFrame; pandas is needed only for it) and the scenario's :attr:`warnings`.

    ``summary, trace = smesc.run(...)`` unpacks it."""

    __slots__ = ("summary", "columns", "warnings", "_trace")

    def __init__(
        self,
        summary: Dict[str, Any],
        columns: Dict[str, np.ndarray],
        warnings: List[str],
    ) -> None:
        self.summary = summary
        self.columns = columns
        self.warnings = warnings
        self._trace: Any = None

    @property
    def trace(self) -> Any:
        """The trace as a ``pandas.DataFrame`` with the columns of ``trace.csv``."""
        if self._trace is None:
            try:
                import pandas as pd
            except ImportError as e:  # pragma: no cover - depends on the environment
                raise ImportError(
                    "RunResult.trace needs pandas (pip install pandas); "
                    "RunResult.columns has the same data as numpy arrays"
                ) from e
            self._trace = pd.DataFrame(dict(self.columns), columns=list(self.columns))
        return self._trace

    def __iter__(self) -> Iterator[Any]:
        yield self.summary
        yield self.trace

    def __repr__(self) -> str:
        s = self.summary
        rows = len(next(iter(self.columns.values()))) if self.columns else 0
        return (
            f"RunResult(name={s.get('name')!r}, method={s.get('method')!r}, "
            f"steps={s.get('steps')}, trace_rows={rows})"
        )


def run(
    scenario: Scenario,
    overrides: Overrides = None,
    *,
    method: Optional[str] = None,
    record: bool = True,
    out: Union[str, "os.PathLike[str]", None] = None,
    trace_format: str = "csv",
) -> RunResult:
    """Runs a scenario as ``smesc run`` does.

    ``scenario`` is a path to a TOML file, or TOML text (a ``str`` holding a newline).
    ``overrides`` changes keys as ``--set`` does, checked as if written in the file: a dict
    ``{"controller.mu": 0.2, "plant.x0": [0.5, 1.0]}``, or a list of ``"KEY=VALUE"`` strings.
    ``method`` runs another method than the file selects; ``record=False`` skips the trace.

    ``out`` also writes the run's folder as ``smesc run --out`` does, made if missing:
    ``summary.json`` first, then ``trace.csv``, or ``trace.parquet`` with
    ``trace_format="parquet"``, the same bytes the command writes. A trace that cannot be
    written raises ``OSError`` saying so, after the summary is written.

    The GIL is released while the simulation runs. Bad keys raise :class:`ConfigError`
    naming the key and its allowed range; a missing file raises ``FileNotFoundError``;
    ``out`` with ``record=False``, or an unknown ``trace_format``, raises ``ValueError``.
    """
    summary_json, cols, warnings = _run(
        scenario,
        overrides,
        method=method,
        record=record,
        out=None if out is None else os.fspath(out),
        trace_format=trace_format,
    )
    return RunResult(json.loads(summary_json), dict(cols), list(warnings))


def read_trace(path: Union[str, "os.PathLike[str]"]) -> Any:
    """A trace written by ``smesc run`` (``trace.csv``, or ``trace.parquet`` by its suffix) as a
    ``pandas.DataFrame``, every value the one written, to the bit, with the columns and types
    of :attr:`RunResult.trace`.

    pandas 3 parses floats exactly by default (and deprecates ``float_precision``); earlier
    versions need ``float_precision="round_trip"``, which this passes only to them.
    """
    import pandas as pd

    if os.fspath(path).endswith(".parquet"):
        return pd.read_parquet(path)
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


class AskTell:
    """A controller behind an ask/tell interface, as optimizer generators expose.

    ``ask()`` returns the input to evaluate next; ``tell(y)`` gives the objective measured
    there, which moves the controller one step. Extremum seeking is a feedback loop: each
    ``tell`` is one sample, and the next ``ask`` depends on it, so ask once per tell. A
    ``None`` or non-finite ``y`` (a failed evaluation) holds the input.

    The best finite value told so far (in the controller's goal: largest for ``"max"``) and
    its input are kept in :attr:`best_y` and :attr:`best_x`.

    ``names`` (one per input) lets :meth:`ask_dict` and :meth:`tell_dict` speak in named
    variables, as Xopt's generators do.
    """

    def __init__(self, controller: Controller, names: Optional[Sequence[str]] = None) -> None:
        self.controller = controller
        if names is not None:
            names = list(names)
            if len(names) != controller.n:
                raise ValueError(
                    f"names has {len(names)} entries, the controller has n = {controller.n} inputs"
                )
            if len(set(names)) != len(names):
                raise ValueError(f"names must be unique, got {names}")
        self.names: Optional[List[str]] = names
        self._sense = 1.0 if controller.goal == "max" else -1.0
        self.best_x: Optional[np.ndarray] = None
        self.best_y: Optional[float] = None
        self.told = 0

    def ask(self) -> np.ndarray:
        """The input to evaluate next (a new array)."""
        return self.controller.x

    def tell(self, y: Optional[float]) -> Step:
        """The objective measured at the last asked input; steps the controller and returns the
        step's report."""
        x = self.controller.x
        if y is not None:
            y = float(y)
            if math.isfinite(y) and (
                self.best_y is None or self._sense * y > self._sense * self.best_y
            ):
                self.best_y, self.best_x = y, x
        self.told += 1
        return self.controller.step_report(y)

    def ask_dict(self) -> Dict[str, float]:
        """``ask()`` as ``{name: value}``."""
        if self.names is None:
            raise ValueError("ask_dict needs the input names: AskTell(controller, names=[...])")
        return dict(zip(self.names, self.ask().tolist()))

    def tell_dict(self, data: Mapping[str, Any], objective: str = "y") -> Step:
        """``tell(data[objective])``: the evaluated point as a dict, as Xopt's ``add_data``
        takes it."""
        return self.tell(data[objective])

    def __repr__(self) -> str:
        return f"AskTell({self.controller!r}, told={self.told}, best_y={self.best_y!r})"
