"""The runs of an archive folder (what ``smesc serve --archive DIR`` keeps, or any folder of
``smesc run --out`` and ``smesc loop --out`` folders) as a pandas DataFrame, one row a run.

``smesc.runs(root)`` reads the folders the way ``smesc runs DIR`` does: newest first (the
names sort by time, ``YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>``), at most 1000 of them, at
most 1 MiB of each ``summary.json``. A folder that cannot be read as a run is a row with
``status = "damaged"`` and the ``reason``; it never fails the whole listing.
"""

from __future__ import annotations

import itertools
import json
import os
import re
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from ._smesc import methods as _registry

__all__ = ["runs", "MAX_ENTRIES", "MAX_SUMMARY_BYTES"]

MAX_ENTRIES = 1000
"""At most this many run folders are read, the newest."""
MAX_SUMMARY_BYTES = 1 << 20
"""At most this many bytes of a ``summary.json`` are read; a larger one is damaged."""

MAX_SCANNED = 100_000
"""At most this many names of the root are looked at."""

SUMMARY = "summary.json"
TRACE = "trace.csv"
TRACE_PARQUET = "trace.parquet"
SCENARIO = "scenario.toml"
FAULTS = "faults.csv"
CHECKPOINT = "checkpoint.json"
RUNNING = ".running"

# The methods of the registry, longest first, to split a folder's name.
_METHODS = sorted((name for name, _, _ in _registry()), key=len, reverse=True)
_STAMP = re.compile(r"^(\d{4})(\d{2})(\d{2})T(\d{2})(\d{2})(\d{2})Z")

COLUMNS = [
    "id",
    "when",
    "kind",
    "scenario",
    "plant",
    "method",
    "stop_reason",
    "best_y",
    "y_final",
    "steps",
    "samples",
    "t_end",
    "status",
    "reason",
    "trace",
    "has_scenario",
    "checkpoint",
    "path",
]
"""The listing's columns, first in the frame (those of ``smesc runs --json``); every other
field of the summary follows, a nested one flattened (``residual.y_ptp``, ``loop.faults_total``)."""


def _from_name(name: str) -> Dict[str, Any]:
    m = _STAMP.match(name)
    if not m:
        return {}
    y, mo, d, h, mi, s = m.groups()
    rest = name[16:].lstrip("-")
    body = rest.rsplit("-", 1)[0] if "-" in rest else rest
    method = next((k for k in _METHODS if body.endswith("-" + k)), None)
    scenario = body[: len(body) - len(method) - 1] if method else body
    return {
        "when": f"{y}-{mo}-{d}T{h}:{mi}:{s}Z",
        "scenario": scenario,
        "method": method,
    }


def _read_summary(path: Path) -> Union[Dict[str, Any], str]:
    """The summary as a dict, or why it cannot be read."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SUMMARY_BYTES + 1)
    except FileNotFoundError:
        return f"no {SUMMARY}"
    except OSError as e:
        return f"{SUMMARY}: cannot be read: {e}"
    if len(data) > MAX_SUMMARY_BYTES:
        return f"{SUMMARY}: larger than {MAX_SUMMARY_BYTES} bytes, not read"
    try:
        value = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as e:
        return f"{SUMMARY}: not valid JSON (cut short?): {e}"
    if not isinstance(value, dict):
        return f"{SUMMARY}: not a JSON object"
    for key in ("name", "method", "steps", "stop_reason"):
        if key not in value:
            return f"{SUMMARY}: no `{key}`: not a run's summary"
    return value


def _check_trace(path: Path) -> Optional[str]:
    """Why the trace is not whole, from its end only; ``None`` when it looks whole."""
    name = path.name
    try:
        size = path.stat().st_size
        parquet = name.endswith(".parquet")
        tail = 4 if parquet else 1
        if size < tail:
            return f"{name}: empty"
        with open(path, "rb") as f:
            f.seek(size - tail)
            end = f.read(tail)
    except OSError as e:
        return f"{name}: cannot be read: {e}"
    if parquet and end != b"PAR1":
        return f"{name}: cut short (no Parquet footer)"
    if not parquet and end != b"\n":
        return f"{name}: cut short (its last line is not whole)"
    return None


def _writer_alive(marker: Path) -> Optional[Union[bool, str]]:
    """``None`` without a marker; ``True`` when its writer may be at work; the reason when its
    process is known to be gone."""
    try:
        text = marker.read_text().strip()
    except OSError:
        return None
    try:
        pid = int(text)
    except ValueError:
        return True
    if pid == os.getpid():
        return True
    proc = Path("/proc")
    if (proc / "self").exists() and not (proc / str(pid)).exists():
        return f"not finished: its writer (process {pid}) is gone"
    return True


def _flatten(prefix: str, value: Any, out: Dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def _entry(folder: Path) -> Dict[str, Any]:
    name = folder.name
    has = lambda f: (folder / f).is_file()  # noqa: E731
    trace = next((f for f in (TRACE, TRACE_PARQUET) if has(f)), None)
    checkpoint = str(folder / CHECKPOINT) if has(CHECKPOINT) else None
    row: Dict[str, Any] = {c: None for c in COLUMNS}
    row.update(
        id=name,
        path=str(folder),
        kind="loop" if checkpoint or has(FAULTS) else "sim",
        trace=trace,
        has_scenario=has(SCENARIO),
        checkpoint=checkpoint,
        status="complete",
    )
    row.update(_from_name(name))
    if row["when"] is None:
        try:
            import datetime

            t = datetime.datetime.fromtimestamp(folder.stat().st_mtime, datetime.timezone.utc)
            row["when"] = t.strftime("%Y-%m-%dT%H:%M:%SZ")
        except OSError:
            pass
    summary = _read_summary(folder / SUMMARY)
    if isinstance(summary, dict):
        lp = summary.get("loop") if isinstance(summary.get("loop"), dict) else None
        extra: Dict[str, Any] = {}
        _flatten("", summary, extra)
        for k, v in extra.items():
            if k not in row:
                row[k] = v
        row.update(
            scenario=summary.get("name", row["scenario"]),
            method=summary.get("method", row["method"]),
            stop_reason=summary.get("stop_reason"),
            y_final=summary.get("y_final"),
            steps=summary.get("steps"),
            t_end=summary.get("t_end"),
        )
        if lp is not None:
            row.update(
                kind="loop",
                plant=lp.get("plant_name") or lp.get("endpoint"),
                best_y=lp.get("best_y"),
                samples=lp.get("samples"),
            )
        else:
            row.update(plant=summary.get("plant"), best_y=summary.get("y_final"))
    running = _writer_alive(folder / RUNNING)
    if running is True:
        row["status"] = "running"
        return row
    reason = None
    if isinstance(running, str) and not isinstance(summary, dict):
        reason = running
    elif not isinstance(summary, dict):
        reason = summary
    elif trace is None:
        reason = f"no {TRACE} or {TRACE_PARQUET}"
    else:
        reason = _check_trace(folder / trace)
    if reason is not None:
        row["status"] = "damaged"
        row["reason"] = reason
    return row


def runs(root: Union[str, "os.PathLike[str]"] = "out/serve-archive", *, limit: int = MAX_ENTRIES) -> Any:
    """The runs of the archive ``root`` as a ``pandas.DataFrame``, newest first: the listing's
    :data:`COLUMNS` (``when``, ``kind`` ``"sim"`` or ``"loop"``, ``scenario``, ``plant``,
    ``method``, ``stop_reason``, ``best_y``, ``y_final``, ``steps``, ``samples``, ``status``
    ``"complete"``, ``"running"`` or ``"damaged"`` with its ``reason``, the ``trace`` file's
    name, the ``checkpoint`` to resume a loop from, the folder's ``path``), then the other fields
    of each summary. At most ``limit`` runs (1 to 1000), the newest.

    ``root`` that is not a folder raises ``NotADirectoryError``; a folder in it that cannot be
    read is a row with ``status = "damaged"``.
    """
    import pandas as pd

    if not (isinstance(limit, int) and 1 <= limit <= MAX_ENTRIES):
        raise ValueError(f"limit: the number of runs, 1 to {MAX_ENTRIES}, got {limit!r}")
    base = Path(root)
    if not base.is_dir():
        raise NotADirectoryError(f"{base}: not a folder of runs")
    with os.scandir(base) as it:
        names = sorted(
            (
                e.name
                for e in itertools.islice(it, MAX_SCANNED)
                if not e.name.startswith(".") and e.is_dir()
            ),
            reverse=True,
        )[:limit]
    rows: List[Dict[str, Any]] = [_entry(base / n) for n in names]
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    rest = [c for c in frame.columns if c not in COLUMNS]
    return frame[COLUMNS + rest]
