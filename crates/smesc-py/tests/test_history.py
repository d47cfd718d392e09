"""``smesc.runs``: an archive of folders written by the real ``smesc`` binary (``run --out``,
``loop --out``) read as a DataFrame, damaged folders as rows with their reason, and the same
listing as ``smesc runs --json``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

import smesc
from conftest import CH28, REPO, cli_run

pd = pytest.importorskip("pandas")

SIM = "20261224T003417Z-thesis-fig-2.8-monitoring-0a1b2c"
GRAD = "20261224T003418Z-thesis-fig-2.8-gradient-0a1b2d"
LOOP = "20261224T003419Z-thesis-fig-2.8-monitoring-0a1b2e"
CUT = "20261224T003420Z-thesis-fig-2.8-monitoring-0a1b2f"
EMPTY = "20261224T003421Z-thesis-fig-2.8-newton-0a1b30"


@pytest.fixture(scope="module")
def archive(tmp_path_factory, smesc_bin):
    root = tmp_path_factory.mktemp("archive")
    cli_run(smesc_bin, CH28, root / SIM, "t_end=0.5")
    cli_run(smesc_bin, CH28, root / GRAD, "t_end=0.5", "controller.method=\"gradient\"")
    plant = f"{sys.executable} {REPO / 'examples/plants/ch28_plant.py'}"
    subprocess.run(
        [str(smesc_bin), "loop", str(CH28), "--plant-cmd", plant, "--out", str(root / LOOP),
         "--set", "loop.t_end=0.2"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    # A summary cut short, and a folder with nothing in it.
    shutil.copytree(root / SIM, root / CUT)
    text = (root / CUT / "summary.json").read_text()
    (root / CUT / "summary.json").write_text(text[: len(text) // 2])
    (root / EMPTY).mkdir()
    (root / "notes.txt").write_text("not a run")
    return root


def test_runs_reads_the_cli_folders_newest_first(archive):
    df = smesc.runs(archive)
    assert list(df["id"]) == [EMPTY, CUT, LOOP, GRAD, SIM]
    assert list(df.columns[:6]) == ["id", "when", "kind", "scenario", "plant", "method"]
    rows = df.set_index("id")

    sim = rows.loc[SIM]
    with open(archive / SIM / "summary.json") as f:
        summary = json.load(f)
    assert sim["status"] == "complete"
    assert sim["kind"] == "sim"
    assert sim["when"] == "2026-12-24T00:34:17Z"
    assert sim["scenario"] == "thesis-fig-2.8"
    assert sim["plant"] == "static"
    assert sim["method"] == "monitoring"
    assert sim["stop_reason"] == "end"
    assert sim["steps"] == 5000 == summary["steps"]
    assert sim["y_final"] == summary["y_final"]
    assert sim["best_y"] == summary["y_final"]
    assert sim["trace"] == "trace.csv"
    # The summary's other fields follow, nested ones flattened.
    assert sim["switches"] == summary["switches"]
    assert sim["residual.from_t"] == summary["residual"]["from_t"]
    assert rows.loc[GRAD, "method"] == "gradient"

    lp = rows.loc[LOOP]
    assert lp["status"] == "complete", lp["reason"]
    assert lp["kind"] == "loop"
    assert lp["plant"] == "ch2.8 map"
    assert lp["samples"] == lp["loop.samples"] > 0
    assert lp["checkpoint"] == str(archive / LOOP / "checkpoint.json")
    assert lp["has_scenario"]

    assert rows.loc[CUT, "status"] == "damaged"
    assert rows.loc[CUT, "reason"].startswith("summary.json: not valid JSON (cut short?)")
    assert rows.loc[EMPTY, "status"] == "damaged"
    assert rows.loc[EMPTY, "reason"] == "no summary.json"
    assert rows.loc[EMPTY, "method"] == "newton"

    assert list(smesc.runs(archive, limit=2)["id"]) == [EMPTY, CUT]


def none(v):
    """A missing value as None (pandas may hold it as NaN)."""
    return None if (not isinstance(v, str) and pd.isna(v)) else v


def test_runs_says_what_smesc_runs_says(archive, smesc_bin):
    out = subprocess.run(
        [str(smesc_bin), "runs", str(archive), "--json"], check=True, capture_output=True, text=True
    ).stdout
    listing = json.loads(out)
    assert listing["left_off"] == 0
    df = smesc.runs(archive)
    assert [e["id"] for e in listing["entries"]] == list(df["id"])
    for e, (_, row) in zip(listing["entries"], df.iterrows()):
        for key in ("when", "kind", "scenario", "plant", "method", "stop_reason", "steps",
                    "samples", "status", "trace", "has_scenario", "checkpoint"):
            got = none(row[key])
            want = e[key]
            assert got == want, (e["id"], key, got, want)
        # The reason's text after JSON's own message may differ between parsers.
        assert (none(row["reason"]) or "")[:40] == (e["reason"] or "")[:40], e["id"]
    table = subprocess.run(
        [str(smesc_bin), "runs", str(archive)], check=True, capture_output=True, text=True
    ).stdout
    assert table.splitlines()[-1] == f"5 runs in {archive}"
    bad = subprocess.run(
        [str(smesc_bin), "runs", str(archive / "notes.txt")], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "not a folder of runs" in bad.stderr


def test_a_root_that_is_not_a_folder_is_refused(tmp_path):
    with pytest.raises(NotADirectoryError, match="not a folder of runs"):
        smesc.runs(tmp_path / "missing")
    with pytest.raises(ValueError, match="limit"):
        smesc.runs(tmp_path, limit=0)
    assert list(smesc.runs(tmp_path).columns[:3]) == ["id", "when", "kind"]
