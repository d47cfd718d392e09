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
import uuid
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


class _StopFlags:
    """The flags by which sweeps stop their shards: one small actor (no CPU) per Ray job (the
    driver), started by its first sweep and shared by the later ones, which the shards ask
    every half second whether their sweep (a name) has been stopped. A shard stops itself
    (and kills its ``smesc``) when its sweep's flag is up or the actor is gone.

    This replaces ``ray.cancel``: under Ray 2.60 the driver aborts the whole Python process
    ("Check failed: ... Tried to complete task that was not pending") when a cancelled task's
    reply arrives as it is cancelled, forced or not, which two shards failing together make
    likely. (An actor per sweep costs a worker process per sweep.)"""

    def __init__(self) -> None:
        self.stopped: set = set()

    def stop(self, sweep: str) -> None:
        self.stopped.add(sweep)

    def is_stopped(self, sweep: str) -> bool:
        return sweep in self.stopped


#: The flags actor of each Ray cluster and job this process has run sweeps in, by the node
#: and job ids. Held here: an actor no handle refers to is ended by Ray, and a sweep that asked
#: for it by name as it ended would find it gone.
_flags: Dict["tuple[str, str]", Any] = {}


def _new_sweep(ray: Any) -> "tuple[Any, str]":
    """The flags actor of this Ray job (made by its first sweep, named after the job so that no
    other driver shares it) and a name for a new sweep."""
    context = ray.get_runtime_context()
    key = (context.get_node_id(), context.get_job_id())
    actor = _flags.get(key)
    if actor is None:
        actor = ray.remote(num_cpus=0)(_StopFlags).options(
            name=f"smesc-stop-flags-{key[1]}", get_if_exists=True
        ).remote()
        _flags[key] = actor
    return actor, uuid.uuid4().hex


def _should_stop(ray: Any, flags: Any, sweep: str) -> bool:
    """Whether the sweep named ``sweep`` has asked its shards to stop; an actor that is gone
    counts as yes, a slow answer (over 5 s) as no."""
    try:
        return bool(ray.get(flags.is_stopped.remote(sweep), timeout=5))
    except ray.exceptions.GetTimeoutError:
        return False
    except ray.exceptions.RayError:
        return True


def _wait_killable(cmd: List[str], stop: Any) -> "Optional[tuple[int, str]]":
    """Runs ``cmd`` to its end and gives its exit code and standard error, or ``None`` when
    ``stop()`` said yes first: it is asked every half second, and the program is then killed
    (as it is if this task is interrupted)."""
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True) as proc:
        try:
            while True:
                try:
                    _, stderr = proc.communicate(timeout=0.5)
                    return proc.returncode, stderr
                except subprocess.TimeoutExpired:
                    if stop():
                        proc.kill()
                        proc.communicate()
                        return None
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
    flags: Any,
    sweep: str,
) -> Optional[Dict[str, str]]:
    """One shard on this node: its runs.csv and shard.json, as text; ``None`` when its sweep
    (``sweep``, in ``flags``) stopped it before it ended."""
    ray = _import_ray()
    exe = _find_smesc(smesc_bin)
    with tempfile.TemporaryDirectory(prefix="smesc-shard-") as tmp:
        scenario = Path(tmp) / scenario_name
        scenario.write_text(scenario_text)
        out = Path(tmp) / "out"
        cmd = [exe, "sweep", str(scenario), *args, "--shard", f"{index}/{count}",
               "--threads", str(threads), "--json", "--out", str(out)]
        done = _wait_killable(cmd, lambda: _should_stop(ray, flags, sweep))
        if done is None:
            return None
        returncode, stderr = done
        if returncode != 0:
            raise RuntimeError(
                f"shard {index}/{count}: {' '.join(cmd)} exited {returncode}: {stderr.strip()}"
            )
        return {
            "runs.csv": (out / "runs.csv").read_text(),
            "shard.json": (out / "shard.json").read_text(),
        }


#: How long (s) a sweep that stops waits for its shards to stop before it raises.
STOP_GRACE = 30.0


def _stop(ray: Any, flags: Any, sweep: str, pending: List[Any]) -> None:
    """Stops the shards that have not ended, after one failed, the wait timed out or the caller
    was interrupted: raises the sweep's flag, then waits (at most ``STOP_GRACE`` s) until every
    shard has ended, and reads each one's result so that Ray reports no error as unhandled. No
    task is cancelled (see :class:`_StopFlags`)."""
    flags.stop.remote(sweep)
    done, _ = ray.wait(pending, num_returns=len(pending), timeout=STOP_GRACE)
    for ref in done:
        try:
            ray.get(ref)
        except Exception:  # noqa: BLE001 - the first failure is the one raised
            pass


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
    flags, sweep_name = _new_sweep(ray)
    pending = [
        task.remote(text, path.name, args, i, shards, cpus_per_shard, smesc_bin, flags,
                    sweep_name)
        for i in range(shards)
    ]
    try:
        results = ray.get(pending, timeout=timeout)
    except BaseException:
        _stop(ray, flags, sweep_name, pending)
        raise
    out = Path(out)
    dirs = []
    for i, files in enumerate(results):
        if files is None:
            raise RuntimeError(
                f"shard {i}/{shards} stopped though the sweep did not ask it to: the sweep's "
                "stop-flags actor is gone"
            )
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
