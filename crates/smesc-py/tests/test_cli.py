"""The `smesc` command the wheel installs: the command-line tool linked into the extension
module, the package's version, from an environment of its own (only its `bin` on PATH), with
the binary's exit codes and signals.

With ``SMESC_WHEEL`` naming a built wheel (scripts/test.sh builds one), the wheel is installed
into a new virtual environment and every command runs from there; numpy, which the package
needs and which has no wheel offline, comes from the test environment through a ``.pth`` file.
Without it, the test environment's own installation is used.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy
import pytest

from conftest import CH28

HELPER_PLANT = Path(__file__).resolve().parent / "plants" / "helper_plant.py"
WALL_CLOCK = {"wall_time_s", "steps_per_second"}


class Env:
    """An environment the package is installed in: its `bin` and a process environment with
    only that `bin` on PATH."""

    def __init__(self, bin_dir: Path) -> None:
        self.bin = bin_dir
        self.python = bin_dir / "python"
        self.vars = {
            k: v
            for k, v in os.environ.items()
            if k not in {"PATH", "PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME"}
        }
        self.vars["PATH"] = str(bin_dir)

    def run(self, *args: str, timeout: float = 60, **kw) -> subprocess.CompletedProcess:
        return subprocess.run(
            list(args), env=self.vars, capture_output=True, text=True, timeout=timeout, **kw
        )

    def popen(self, *args: str, **kw) -> subprocess.Popen:
        return subprocess.Popen(list(args), env=self.vars, text=True, **kw)


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> Env:
    wheel = os.environ.get("SMESC_WHEEL")
    if not wheel:
        here = Path(sys.executable).parent
        if not (here / "smesc").exists():
            pytest.fail(
                f"no `smesc` command in {here}: install the package "
                "(pip install ./crates/smesc-py), or set SMESC_WHEEL to a built wheel"
            )
        return Env(here)
    venv = tmp_path_factory.mktemp("wheel") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install",
         "-q", "--no-deps", "--no-index", wheel],
        check=True,
    )
    site = next((venv / "lib").glob("python3*/site-packages"))
    (site / "numpy-from-the-tests.pth").write_text(str(Path(numpy.__file__).parent.parent) + "\n")
    return Env(venv / "bin")


def test_the_command_is_on_path_and_the_packages_version(env):
    where = env.run("python", "-c", "import smesc; print(smesc.__version__); print(smesc.__file__)")
    assert where.returncode == 0, where.stderr
    version, module = where.stdout.split("\n")[:2]
    assert Path(module).is_relative_to(env.bin.parent), module
    r = env.run("smesc", "--version")
    assert (r.returncode, r.stdout, r.stderr) == (0, f"smesc {version}\n", "")
    assert (env.bin / "smesc").exists()


def test_exit_codes_and_help_are_the_binarys(env, tmp_path):
    r = env.run("smesc", "--help")
    assert r.returncode == 0 and r.stdout.startswith("Sliding-mode extremum seeking control")
    assert "Usage: smesc <COMMAND>" in r.stdout
    r = env.run("smesc", "--bogus")
    assert r.returncode == 2 and "unexpected argument '--bogus'" in r.stderr
    r = env.run("smesc", "run", str(tmp_path / "missing.toml"))
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "missing.toml" in r.stderr
    r = env.run("smesc", "run", str(CH28), "--set", "controller.mu=-1", "--out", str(tmp_path))
    assert r.returncode == 2 and "controller.mu" in r.stderr


def test_a_run_is_smesc_runs(env, tmp_path):
    """The command's summary is the module's run, every field but the wall clock's."""
    import smesc

    r = env.run("smesc", "run", str(CH28), "--set", "t_end=2", "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    want = smesc.run(CH28, {"t_end": 2}).summary
    assert {k: v for k, v in got.items() if k not in WALL_CLOCK} == {
        k: v for k, v in want.items() if k not in WALL_CLOCK
    }
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 20_000


def loop_args(out: Path, *sets: str):
    args = ["smesc", "loop", str(CH28), "--plant-cmd", f"python {HELPER_PLANT}", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    return args


def test_a_loop_against_a_python_plant_from_the_environment_alone(env, tmp_path):
    """`smesc loop` of the ch. 2.8 scenario against a plant of smesc.plant.serve, both from the
    environment (the plant's `python` is the environment's)."""
    r = env.run(*loop_args(tmp_path, "loop.samples=200"), timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["stop_reason"] == "samples" and s["loop"]["samples"] == 201
    assert s["loop"]["stop_status"] == "acknowledged"
    rows = (tmp_path / "trace.csv").read_text().splitlines()
    assert len(rows) == 1 + 201 and rows[0].startswith("t,y,")
    # In lockstep the inputs are those of the simulated run.
    import smesc

    sim = smesc.run(CH28, {"t_end": 0.02, "record_every": 1}).columns
    x1 = [float(row.split(",")[rows[0].split(",").index("x1")]) for row in rows[1:]]
    assert x1[:200] == sim["x1"][:200].tolist()


def wait_for(cond, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            pytest.fail(f"{what} within {timeout} s")
        time.sleep(0.02)


def test_ctrl_c_stops_a_loop_safely(env, tmp_path):
    child = env.popen(
        *loop_args(tmp_path, "loop.pacing=realtime", "dt=0.01", "loop.samples=100000"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert "Ctrl-C stops safely" in child.stderr.readline()
        wait_for(lambda: (tmp_path / "trace.csv").exists(), 30, "the loop's trace")
        time.sleep(0.5)
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=20)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err
    assert "stopping after the sample in flight" in err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["stop_reason"] == "interrupted" and s["loop"]["stop_status"] == "acknowledged"
    assert 10 < s["loop"]["samples"] < 100_000


def sigint_default_after_import(pid: int) -> bool:
    """Whether the process has loaded the extension module (so Python's own start, which
    installs its SIGINT handler, is over) and has the default action for SIGINT."""
    if "_smesc" not in Path(f"/proc/{pid}/maps").read_text():
        return False
    status = Path(f"/proc/{pid}/status").read_text()
    masks = dict(line.split(":\t") for line in status.splitlines() if line.startswith("Sig"))
    bit = 1 << (signal.SIGINT - 1)
    return not (int(masks["SigCgt"], 16) | int(masks["SigIgn"], 16)) & bit


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_ctrl_c_ends_a_run_as_it_ends_the_binary(env, tmp_path):
    """A command without a handler of its own dies of Ctrl-C at once, as the binary does:
    Python's handler, which would hold the signal until the run ended, is not in the way."""
    child = env.popen(
        "smesc", "run", str(CH28), "--set", "t_end=30000", "--out", str(tmp_path),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        wait_for(
            lambda: sigint_default_after_import(child.pid), 30, "the default action for SIGINT"
        )
        time.sleep(0.5)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        child.wait(timeout=20)
        took = time.monotonic() - sent
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGINT
    assert took < 2.0, took
