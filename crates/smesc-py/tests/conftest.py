"""Shared fixtures: the repository, the Rust programs the tests compare with (the `smesc` binary
and smesc-link's controller side, `examples/drive_plant.rs`), and exact readers of their
output.

The programs are taken from ``SMESC_BIN`` and ``SMESC_DRIVE_PLANT`` when set (CI points them
at what ``cargo test --workspace`` built); otherwise they are built with cargo in release.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, List

import pytest

REPO = Path(__file__).resolve().parents[3]
SCENARIOS = REPO / "scenarios"
CH28 = SCENARIOS / "thesis-fig-2.8.toml"


def _cargo_build(args: List[str], exe: Path) -> Path:
    subprocess.run(["cargo", "build", "--release", *args], cwd=REPO, check=True)
    assert exe.exists(), exe
    return exe


@pytest.fixture(scope="session")
def smesc_bin() -> Path:
    """The `smesc` command-line tool."""
    env = os.environ.get("SMESC_BIN")
    if env:
        return Path(env).resolve()
    return _cargo_build(["-p", "smesc-cli", "--bin", "smesc"], REPO / "target/release/smesc")


@pytest.fixture(scope="session")
def drive_plant_bin() -> Path:
    """smesc-link's controller side as a program (`crates/smesc-py/examples/drive_plant.rs`)."""
    env = os.environ.get("SMESC_DRIVE_PLANT")
    if env:
        return Path(env).resolve()
    return _cargo_build(
        ["-p", "smesc-py", "--example", "drive_plant"],
        REPO / "target/release/examples/drive_plant",
    )


def read_csv_exact(path: Path) -> Dict[str, list]:
    """A trace.csv as columns, every number parsed by Python's correctly rounded ``float`` (the
    file holds shortest round-trip decimals, so each value comes back to the bit)."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        cols: List[list] = [[] for _ in header]
        for row in rows:
            for c, v in zip(cols, row):
                c.append(float(v))
    out = dict(zip(header, cols))
    if "direction" in out:
        out["direction"] = [int(v) for v in out["direction"]]
    return out


def cli_run(smesc_bin: Path, scenario: Path, out: Path, *sets: str) -> Dict[str, object]:
    """``smesc run SCENARIO --out OUT --set ...``; returns the summary it wrote."""
    cmd = [str(smesc_bin), "run", str(scenario), "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(out / "summary.json") as f:
        return json.load(f)


def bits(v: float) -> int:
    """The IEEE bits of a double, so that equality is to the last bit (and NaN equals NaN)."""
    import struct

    return struct.unpack("<Q", struct.pack("<d", v))[0]


PYTHON = sys.executable
