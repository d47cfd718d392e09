"""Sweeps on a Ray cluster.

:func:`sweep` splits a ``smesc sweep`` into shards (``smesc sweep --shard I/N``), runs each shard
as one Ray task on whichever node Ray gives it, and gathers the shards' rows with
``smesc merge`` into the ``runs.csv`` and ``stats.json`` that the whole sweep writes on one
machine, byte for byte: the same seed gives the same initial conditions, the same rows and the
same statistics, however many shards and nodes.

Every node runs the ``smesc`` program (``smesc_bin``, else ``SMESC_BIN``, else ``smesc`` on the
node's ``PATH``); the scenario goes to the tasks as text, so the nodes need no shared file
system. Ray itself is not a dependency of the package: install it where the cluster runs
(``pip install "ray==2.60.0"``, the version the tests use).

Example::

    import ray, smesc.ray
    ray.init()                           # or ray.init(address="auto") on a cluster
    stats = smesc.ray.sweep("scenarios/thesis-fig-2.8.toml", out="out/sweep", shards=8,
                            samples=2000, box="-3:3", methods=["monitoring", "gradient"])
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

__all__ = ["sweep", "shard_args"]

PathLike = Union[str, "os.PathLike[str]"]


def _import_ray() -> Any:
    try:
        import ray  # noqa: PLC0415 (Ray is optional: only this module needs it)
    except ImportError as e:  # pragma: no cover - the tests install Ray
        raise ImportError(
            'smesc.ray needs Ray: pip install "ray==2.60.0"'
        ) from e
    return ray


def _find_smesc(smesc_bin: Optional[str]) -> str:
    """The ``smesc`` program on this node."""
    if smesc_bin:
        return smesc_bin
    env = os.environ.get("SMESC_BIN")
    if env:
        return env
    found = shutil.which("smesc")
    if found is None:
        raise FileNotFoundError(
            "smesc.ray: no smesc program on this node: pass smesc_bin=..., set SMESC_BIN or "
            "put smesc on PATH (cargo install --path crates/smesc-cli)"
        )
    return found


def shard_args(
    *,
    methods: Optional[Sequence[str]] = None,
    samples: int = 200,
    box: str = "-3:3",
    seed: int = 1,
    grid: Sequence[str] = (),
    t_end: Optional[float] = None,
    sets: Sequence[str] = (),
) -> List[str]:
    """The options of ``smesc sweep`` that define a sweep (every shard gets the same ones)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be a whole number >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    args = ["--samples", str(samples), f"--box={box}", "--seed", str(seed)]
    if methods:
        args += ["--methods", ",".join(methods)]
    for g in grid:
        args += ["--grid", g]
    if t_end is not None:
        args += ["--t-end", repr(float(t_end))]
    for s in sets:
        args += ["--set", s]
    return args


def _wait_killable(cmd: List[str]) -> "tuple[int, str]":
    """Runs ``cmd`` to its end and gives its exit code and standard error; the program is
    killed if this task is cancelled or interrupted meanwhile. The wait returns to Python
    every half second, where Ray's cancel raises its ``KeyboardInterrupt``: a wait blocked in
    the system until the shard ended would let it run on for as long as it takes."""
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True) as proc:
        try:
            while True:
                try:
                    _, stderr = proc.communicate(timeout=0.5)
                    return proc.returncode, stderr
                except subprocess.TimeoutExpired:
                    continue
        except BaseException:
            proc.kill()
            raise


def _run_shard(
    scenario_text: str,
    scenario_name: str,
    args: List[str],
    index: int,
    count: int,
    threads: int,
    smesc_bin: Optional[str],
) -> Dict[str, str]:
    """One shard on this node: its runs.csv and shard.json, as text."""
    exe = _find_smesc(smesc_bin)
    with tempfile.TemporaryDirectory(prefix="smesc-shard-") as tmp:
        scenario = Path(tmp) / scenario_name
        scenario.write_text(scenario_text)
        out = Path(tmp) / "out"
        cmd = [exe, "sweep", str(scenario), *args, "--shard", f"{index}/{count}",
               "--threads", str(threads), "--json", "--out", str(out)]
        returncode, stderr = _wait_killable(cmd)
        if returncode != 0:
            raise RuntimeError(
                f"shard {index}/{count}: {' '.join(cmd)} exited {returncode}: {stderr.strip()}"
            )
        return {
            "runs.csv": (out / "runs.csv").read_text(),
            "shard.json": (out / "shard.json").read_text(),
        }


def _stop(ray: Any, pending: List[Any]) -> None:
    """Cancels the shards that have not ended, after one failed or the wait timed out.

    Only those: a shard that has ended is left alone. And not with ``force=True``, which kills
    the worker at once: the driver of Ray 2.60 aborts the whole Python process ("Check failed:
    ... Tried to complete task that was not pending") when the reply of a force-cancelled task
    arrives as it is cancelled, which two shards failing together make likely. A plain cancel
    interrupts the task, which then kills its ``smesc`` (:func:`_wait_killable`).
    """
    _, running = ray.wait(pending, num_returns=len(pending), timeout=0)
    for ref in running:
        ray.cancel(ref)


def sweep(
    scenario: PathLike,
    *,
    out: PathLike,
    shards: Optional[int] = None,
    methods: Optional[Sequence[str]] = None,
    samples: int = 200,
    box: str = "-3:3",
    seed: int = 1,
    grid: Sequence[str] = (),
    t_end: Optional[float] = None,
    sets: Sequence[str] = (),
    cpus_per_shard: int = 1,
    smesc_bin: Optional[str] = None,
    timeout: Optional[float] = None,
) -> List[Dict[str, Any]]:
    """Runs a sweep on the Ray cluster this process is connected to (``ray.init`` first) and
    writes ``out/runs.csv`` and ``out/stats.json``, the same as ``smesc sweep`` with the same
    options on one machine; returns the statistics (the content of ``stats.json``).

    The options are ``smesc sweep``'s: ``methods``, ``samples``, ``box``, ``seed``, ``grid``
    (``"KEY=V1,V2"`` strings), ``t_end`` and ``sets`` (``"KEY=VALUE"`` overrides). ``shards``
    tasks run (default: the cluster's CPUs divided by ``cpus_per_shard``), each with
    ``cpus_per_shard`` CPUs and as many threads. The shards' own outputs are kept in
    ``out/shards/<I>``. ``timeout`` (s) bounds the wait for all shards.
    """
    ray = _import_ray()
    if not ray.is_initialized():
        raise RuntimeError("smesc.ray.sweep: call ray.init(...) first")
    if isinstance(cpus_per_shard, bool) or not isinstance(cpus_per_shard, int) or cpus_per_shard < 1:
        raise ValueError(f"cpus_per_shard must be a whole number >= 1, got {cpus_per_shard!r}")
    if shards is None:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        shards = max(1, cpus // cpus_per_shard)
    if isinstance(shards, bool) or not isinstance(shards, int) or shards < 1:
        raise ValueError(f"shards must be a whole number >= 1, got {shards!r}")
    args = shard_args(methods=methods, samples=samples, box=box, seed=seed, grid=grid,
                      t_end=t_end, sets=sets)
    path = Path(scenario)
    text = path.read_text()
    exe = _find_smesc(smesc_bin)
    task = ray.remote(num_cpus=cpus_per_shard, max_retries=1)(_run_shard)
    pending = [
        task.remote(text, path.name, args, i, shards, cpus_per_shard, smesc_bin)
        for i in range(shards)
    ]
    try:
        results = ray.get(pending, timeout=timeout)
    except BaseException:
        _stop(ray, pending)
        raise
    out = Path(out)
    dirs = []
    for i, files in enumerate(results):
        d = out / "shards" / str(i)
        d.mkdir(parents=True, exist_ok=True)
        for name, content in files.items():
            (d / name).write_text(content)
        dirs.append(str(d))
    done = subprocess.run([exe, "merge", *dirs, "--out", str(out), "--json"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"smesc merge exited {done.returncode}: {done.stderr.strip()}")
    return json.loads(done.stdout)
