"""smesc.run reproduces `smesc run`: the same summary numbers and the same trace, bit for bit."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pandas as pd
import pytest

import smesc
from conftest import CH28, SCENARIOS, bits, cli_run, read_csv_exact

# Measured, not computed: they differ from run to run.
WALL_CLOCK = {"wall_time_s", "steps_per_second"}


def same_value(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        return (math.isnan(a) and math.isnan(b)) or bits(float(a)) == bits(float(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    return a == b


def assert_same_summary(python: dict, cli: dict) -> None:
    assert python.keys() == cli.keys()
    for key in python.keys() - WALL_CLOCK:
        assert same_value(python[key], cli[key]), f"{key}: {python[key]!r} != {cli[key]!r}"


def assert_same_trace(result: smesc.RunResult, csv_path) -> None:
    want = read_csv_exact(csv_path)
    got = result.columns
    assert list(got) == list(want), "columns and their order"
    for name in want:
        g, w = got[name].tolist(), want[name]
        assert len(g) == len(w) == result.summary["trace_rows"], name
        bad = [i for i, (a, b) in enumerate(zip(g, w)) if not same_value(float(a), float(b))]
        assert not bad, f"{name}: row {bad[0]} is {g[bad[0]]!r}, trace.csv has {w[bad[0]]!r}"


def test_run_reproduces_smesc_run_on_ch2_8(smesc_bin, tmp_path):
    """Thesis ch. 2.8 (Figs 2.6-2.11): the summary and the trace of `smesc run
    scenarios/thesis-fig-2.8.toml`, from Python."""
    cli = cli_run(smesc_bin, CH28, tmp_path)
    r = smesc.run(CH28)
    assert_same_summary(r.summary, cli)
    assert_same_trace(r, tmp_path / "trace.csv")
    s = r.summary
    # The README's numbers for this run.
    assert (s["method"], s["n"], s["steps"], s["switches"]) == ("monitoring", 2, 200_000, 710)
    assert round(s["error_final"], 5) == 0.03288 and round(s["reach_time"], 2) == 19.52
    assert s["trace_rows"] == 200_000 // 10 + 1


def assert_same_bits(frame, exact) -> None:
    """Every value of a DataFrame is the Rust-written one, to the bit (NaN included)."""
    assert list(frame.columns) == list(exact)
    for name, want in exact.items():
        got = frame[name].tolist()
        assert len(got) == len(want), name
        bad = [i for i, (a, b) in enumerate(zip(got, want)) if bits(float(a)) != bits(float(b))]
        assert not bad, f"{name}: row {bad[0]} is {got[bad[0]]!r}, trace.csv has {want[bad[0]]!r}"


def test_the_trace_is_trace_csv_as_pandas_reads_it(smesc_bin, tmp_path):
    """The whole ch. 2.8 trace (20,001 rows of shortest round-trip decimals) read back by pandas
    as docs/python.md says, bit for bit and without a warning."""
    cli_run(smesc_bin, CH28, tmp_path)
    summary, trace = smesc.run(CH28)
    exact = read_csv_exact(tmp_path / "trace.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read = smesc.read_trace(tmp_path / "trace.csv")
        if int(pd.__version__.split(".")[0]) >= 3:
            plain = pd.read_csv(tmp_path / "trace.csv")
            assert_same_bits(plain, exact)
    assert_same_bits(read, exact)
    assert_same_bits(trace, exact)
    pd.testing.assert_frame_equal(trace, read, check_exact=True)
    assert list(trace.columns) == ["t", "y", "r", "e", "x1", "x2", "u1", "u2", "phi", "direction"]
    assert trace["direction"].dtype == np.int64
    assert np.isnan(trace["r"].iloc[-1]) and trace["direction"].iloc[-1] == 0
    assert summary["t_end"] == 20.0 and len(trace) == summary["trace_rows"] == 20_001


@pytest.mark.parametrize(
    "scenario, sets",
    [
        (CH28, {"controller.mu": 0.2, "t_end": 5.0, "plant.x0": [0.5, 1.0]}),
        (SCENARIOS / "compare-ch2.8.toml", {"controller.method": "newton", "t_end": 3.0}),
        (SCENARIOS / "min-shifted-bowl.toml", {}),
        (SCENARIOS / "thesis-fig-3.2.toml", {"t_end": 4.0, "noise.std": 0.01, "noise.seed": 3}),
        (SCENARIOS / "thesis-ch4-s1.toml", {"t_end": 5.0}),
        (SCENARIOS / "bench-pv.toml", {"t_end": 3.0}),
    ],
    ids=["ch2.8-overrides", "newton", "min-bowl", "fig3.2-noise", "ch4-lti", "pv"],
)
def test_run_with_overrides_is_run_with_set(smesc_bin, tmp_path, scenario, sets):
    """Overrides are `--set`: the same keys, checked the same way, the same run. Covers a
    noisy run (the y_true column), a plant with dynamics (its position columns) and each kind
    of value."""
    args = [f"{k}={json.dumps(v)}" for k, v in sets.items()]
    cli = cli_run(smesc_bin, scenario, tmp_path, *args)
    r = smesc.run(scenario, sets)
    assert_same_summary(r.summary, cli)
    assert_same_trace(r, tmp_path / "trace.csv")
    # The --set form of the same overrides.
    again = smesc.run(scenario, args, record=False)
    assert_same_summary(again.summary, {**cli, "trace_rows": 0})
    assert again.columns == {}


def test_out_writes_the_folder_smesc_run_writes(smesc_bin, tmp_path):
    """``out=`` writes summary.json and trace.csv as ``smesc run --out`` does: the trace the
    same bytes, the summary the same but for the wall clock."""
    sets = {"t_end": 2.0, "controller.mu": 0.2}
    cli = cli_run(smesc_bin, CH28, tmp_path / "cli", *[f"{k}={v}" for k, v in sets.items()])
    r = smesc.run(CH28, sets, out=tmp_path / "py" / "new")
    folder = tmp_path / "py" / "new"
    assert sorted(p.name for p in folder.iterdir()) == ["summary.json", "trace.csv"]
    written = json.loads((folder / "summary.json").read_text())
    assert_same_summary(written, cli)
    assert_same_summary(written, r.summary)
    assert written["trace_rows"] == 20_000 // 10 + 1
    assert (folder / "trace.csv").read_bytes() == (tmp_path / "cli" / "trace.csv").read_bytes()

    pq = smesc.run(CH28, {"t_end": 0.5}, out=tmp_path / "pq", trace_format="parquet")
    frame = pd.read_parquet(tmp_path / "pq" / "trace.parquet")
    assert len(frame) == pq.summary["trace_rows"] == 5_000 // 10 + 1
    assert_same_bits(frame, {k: v.tolist() for k, v in pq.columns.items()})


def test_out_is_refused_without_a_trace_and_a_trace_that_cannot_be_written_keeps_the_summary(
    tmp_path,
):
    with pytest.raises(ValueError, match="record=True"):
        smesc.run(CH28, {"t_end": 0.1}, record=False, out=tmp_path / "a")
    with pytest.raises(ValueError, match='trace_format: unknown trace format "tsv"'):
        smesc.run(CH28, {"t_end": 0.1}, out=tmp_path / "a", trace_format="tsv")
    assert not (tmp_path / "a").exists()
    (tmp_path / "b" / "trace.csv").mkdir(parents=True)
    with pytest.raises(OSError, match="the summary was written; the trace was not"):
        smesc.run(CH28, {"t_end": 0.1}, out=tmp_path / "b")
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["steps"] == 1_000


def test_method_runs_another_method_of_the_file():
    a = smesc.run(SCENARIOS / "compare-ch2.8.toml", {"t_end": 1.0}, method="salamah-ozguner")
    b = smesc.run(
        SCENARIOS / "compare-ch2.8.toml", {"t_end": 1.0, "controller.method": "salamah-ozguner"}
    )
    assert a.summary["method"] == "salamah-ozguner" and "sigma" in a.columns
    assert_same_summary(a.summary, b.summary)


def test_a_scenario_can_be_toml_text():
    text = CH28.read_text()
    a = smesc.run(text, {"t_end": 1.0}, record=False)
    b = smesc.run(str(CH28), {"t_end": 1.0}, record=False)
    assert_same_summary(a.summary, b.summary)


def test_bad_scenarios_name_the_key():
    with pytest.raises(smesc.ConfigError) as e:
        smesc.run(CH28, {"controller.mu": -1.0})
    assert e.value.key == "controller.mu" and "thesis-fig-2.8.toml" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.run(CH28, ["controller.muu=1"])
    assert e.value.key == "controller.muu"
    with pytest.raises(smesc.ConfigError, match="KEY=VALUE"):
        smesc.run(CH28, ["controller.mu"])
    with pytest.raises(smesc.ConfigError) as e:
        smesc.run("name = 1\nt_end = 1.0\n")
    with pytest.raises(FileNotFoundError):
        smesc.run(SCENARIOS / "no-such-scenario.toml")
    with pytest.raises(TypeError, match="None"):
        smesc.run(CH28, {"controller.mu": None})


def test_an_objective_of_the_time_is_evaluated_at_each_step():
    moving = "objective = \"-((x1 - sin(3*t))^2 + (x2 - 0.5*t)^2)\""
    text = CH28.read_text().replace("objective = \"-(x1^2 + (x2 - x1^2)^2)\"", moving)
    assert moving in text
    r = smesc.run(text, {"t_end": 1.0, "record_every": 10})
    t, x1, x2, y = (r.columns[k][:-1] for k in ("t", "x1", "x2", "y"))
    want = -((x1 - np.sin(3 * t)) ** 2 + (x2 - 0.5 * t) ** 2)
    assert np.allclose(y, want, rtol=0, atol=1e-12)
    # the map at t = 0 would differ by far more along the way
    assert np.max(np.abs(want + (x1**2 + x2**2))) > 0.3
    with pytest.raises(smesc.ConfigError) as e:
        smesc.run(text.replace("sin(3*t)", "sin(3*T)"))
    assert e.value.key == "plant.objective" and "x1, x2 and t" in str(e.value)
