"""`smesc.ray.sweep` on a local Ray cluster of 2 CPUs (loopback only, no dashboard, no usage
reporting): the shards run as Ray tasks and their merge is the single-machine sweep, byte for
byte."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import List

import pytest

# Before Ray is imported: no usage statistics leave the machine.
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"

import ray  # noqa: E402  (pinned in requirements-test.txt)
import smesc.ray  # noqa: E402

from conftest import CH28  # noqa: E402

SWEEP = dict(
    samples=5,
    box="-2:2",
    seed=5,
    methods=["monitoring", "gradient"],
    grid=["mu=0.05,0.2"],
    t_end=2.0,
)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        log_to_driver=False,
        configure_logging=False,
    )
    try:
        yield ray
    finally:
        ray.shutdown()


def test_a_ray_sweep_is_the_single_machine_sweep(local_ray, smesc_bin: Path, tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    cmd = [str(smesc_bin), "sweep", str(CH28), *smesc.ray.shard_args(**SWEEP), "--json",
           "--out", str(whole)]
    single = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)

    out = tmp_path / "ray"
    stats = smesc.ray.sweep(CH28, out=out, shards=3, smesc_bin=str(smesc_bin), timeout=120,
                            **SWEEP)
    assert stats == single
    # 5 samples x (monitoring at 2 grid points + gradient, which has no mu, once) = 15 runs,
    # dealt to 3 shards: 5 each.
    shard_rows = [len((out / "shards" / str(i) / "runs.csv").read_text().splitlines()) - 1
                  for i in range(3)]
    assert shard_rows == [5, 5, 5]
    assert (out / "runs.csv").read_text() == (whole / "runs.csv").read_text()
    assert (out / "stats.json").read_text() == (whole / "stats.json").read_text()
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 15


def test_a_failing_shard_names_itself(local_ray, smesc_bin: Path, tmp_path: Path) -> None:
    with pytest.raises(Exception, match="shard [01]/2"):
        smesc.ray.sweep(CH28, out=tmp_path, shards=2, smesc_bin=str(smesc_bin), timeout=120,
                        sets=["controller.mu=-1"], samples=2)


def test_shards_failing_together_raise_every_time(local_ray, smesc_bin: Path, tmp_path: Path) -> None:
    """Both shards fail at once, 100 times over: each sweep raises naming a shard, and this
    process lives on. (Stopping the other shard with ``ray.cancel``, forced or not, could abort
    Ray's driver, and with it this process: in six processes of such sweeps, four aborted,
    at the 7th, 18th, 31st and 39th sweep, and two ran 300. The stop flags that replaced it ran
    ten processes of 300 without.)"""
    for k in range(100):
        with pytest.raises(Exception, match="shard [01]/2"):
            smesc.ray.sweep(CH28, out=tmp_path / str(k), shards=2, smesc_bin=str(smesc_bin),
                            timeout=120, sets=["controller.mu=-1"], samples=2)


def shard_processes() -> List[int]:
    """The pids of the shards' ``smesc sweep`` processes still alive."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"sweep" in cmd and any(b"smesc-shard-" in a for a in cmd):
            pids.append(int(proc.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="reads /proc")
def test_shards_still_running_are_stopped_when_the_wait_times_out(
    local_ray, smesc_bin: Path, tmp_path: Path
) -> None:
    with pytest.raises(ray.exceptions.GetTimeoutError):
        # 1e5 s of simulated time a run: hours of work, cut off after 3 s.
        smesc.ray.sweep(CH28, out=tmp_path, shards=2, smesc_bin=str(smesc_bin), timeout=3,
                        samples=2, t_end=1e5)
    deadline = time.monotonic() + 30
    while shard_processes():
        assert time.monotonic() < deadline, f"shards still running: {shard_processes()}"
        time.sleep(0.1)


def test_bad_options_are_refused_before_anything_runs(local_ray, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="shards"):
        smesc.ray.sweep(CH28, out=tmp_path, shards=0, smesc_bin="smesc")
    with pytest.raises(ValueError, match="samples"):
        smesc.ray.sweep(CH28, out=tmp_path, samples=0, smesc_bin="smesc")
