"""`smesc run --trace-format parquet`: the CSV's columns, names and types, read by pandas and
polars, every value to the bit."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl

from conftest import CH28, SCENARIOS


def run(smesc_bin: Path, scenario: Path, out: Path, fmt: str, *sets: str) -> None:
    cmd = [str(smesc_bin), "run", str(scenario), "--trace-format", fmt, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


def test_pandas_and_polars_read_the_csv_columns(smesc_bin: Path, tmp_path: Path) -> None:
    # A static map with noise (y_true), and a dynamic plant (the position columns p1..).
    for scenario, sets in [(CH28, ("noise.std=0.01",)), (SCENARIOS / "bench-pv.toml", ())]:
        csv_dir, pq_dir = tmp_path / f"{scenario.stem}-csv", tmp_path / f"{scenario.stem}-pq"
        run(smesc_bin, scenario, csv_dir, "csv", *sets)
        run(smesc_bin, scenario, pq_dir, "parquet", *sets)
        assert not (pq_dir / "trace.csv").exists()
        csv = pd.read_csv(csv_dir / "trace.csv")
        pq = pd.read_parquet(pq_dir / "trace.parquet")
        assert list(pq.columns) == list(csv.columns)
        assert dict(pq.dtypes) == dict(csv.dtypes)
        assert pq["direction"].dtype == np.int64
        assert len(pq) == len(csv) > 1000
        for c in csv.columns:
            a, b = csv[c].to_numpy(), pq[c].to_numpy()
            if a.dtype == np.float64:
                # NaN in the end row's r, e, u and signal: compared by bits, so NaN == NaN.
                assert same_bits(a, b), c
            else:
                assert np.array_equal(a, b), c
        # The end state is the last row, as in the CSV: direction 0, NaN reference.
        assert pq["direction"].iloc[-1] == 0 and np.isnan(pq["r"].iloc[-1])

        df = pl.read_parquet(pq_dir / "trace.parquet")
        assert df.columns == list(csv.columns)
        assert df.schema["direction"] == pl.Int64
        assert all(df.schema[c] == pl.Float64 for c in df.columns if c != "direction")
        assert same_bits(df["y"].to_numpy(), csv["y"].to_numpy())
