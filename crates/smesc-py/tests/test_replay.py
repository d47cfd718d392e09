"""The controllers in Python take the Rust core's steps, to the last bit.

A run is recorded by the `smesc` binary at ``record_every = 1`` (every step: the measurement,
the input before the step, the rates, reference, error, signal and direction the step
reported); the same controller, built in Python from the same scenario, is fed the recorded
measurements one by one, and every value it reports must have the recorded bits.
"""

from __future__ import annotations

import math

import pytest

import smesc
from conftest import CH28, SCENARIOS, bits, cli_run, read_csv_exact


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or bits(a) == bits(b)


def replay(controller: smesc.Controller, trace: dict) -> int:
    """Feeds the recorded `y` to `controller`; asserts each reported value equals the
    recorded one bit for bit. Returns the number of steps replayed."""
    n = controller.n
    signal = controller.signal_name
    steps = len(trace["t"]) - 1  # the last row is the end state
    x_cols = [trace[f"x{i + 1}"] for i in range(n)]
    u_cols = [trace[f"u{i + 1}"] for i in range(n)]
    assert [bits(v) for v in controller.x.tolist()] == [bits(c[0]) for c in x_cols]
    for k in range(steps):
        s = controller.step_report(trace["y"][k])
        x = controller.x.tolist()
        u = controller.u.tolist()
        got = {
            "t": s.t,
            "r": s.reference,
            "e": s.e,
            signal: s.signal,
            **{f"u{i + 1}": u[i] for i in range(n)},
            **{f"x{i + 1}": x[i] for i in range(n)},
        }
        want = {
            "t": trace["t"][k],
            "r": trace["r"][k],
            "e": trace["e"][k],
            signal: trace[signal][k],
            **{f"u{i + 1}": u_cols[i][k] for i in range(n)},
            # the input after step k is the one measured at step k + 1
            **{f"x{i + 1}": x_cols[i][k + 1] for i in range(n)},
        }
        for key, w in want.items():
            if not same(got[key], w):
                pytest.fail(f"step {k}: {key} = {got[key]!r}, the Rust run recorded {w!r}")
        assert s.direction + 1 == trace["direction"][k], f"step {k}: direction"
    assert controller.k == steps
    return steps


def test_monitoring_ch2_8_replays_bit_for_bit(smesc_bin, tmp_path):
    """Thesis ch. 2.8 (Figs 2.6-2.11), the whole 20 s run: 200000 steps."""
    cli_run(smesc_bin, CH28, tmp_path, "record_every=1")
    trace = read_csv_exact(tmp_path / "trace.csv")
    c = smesc.Controller.from_scenario(CH28)
    assert replay(c, trace) == 200_000 == round(20.0 / 1e-4)


def test_a_scenarios_bounds_replay_bit_for_bit(smesc_bin, tmp_path):
    """The scenario's own lower / upper / max_rate, given to `smesc run` and to
    from_scenario alike (no bound passed in Python): the bounded run's first 2 s, with the
    box (x1 <= -1.4) and both rate limits (below rho = 5) active."""
    sets = {"controller.lower": [-2.0, -2.0], "controller.upper": [-1.4, 2.0],
            "controller.max_rate": [2.0, 3.0], "t_end": 2.0}
    cli_run(smesc_bin, CH28, tmp_path, "record_every=1",
            *(f"{k}={v}" for k, v in sets.items()))
    trace = read_csv_exact(tmp_path / "trace.csv")
    assert max(trace["x1"]) == -1.4  # the bound was reached
    moves = [abs(b - a) for a, b in zip(trace["x1"], trace["x1"][1:])]
    assert max(moves) == pytest.approx(2.0 * 1e-4, rel=1e-9)  # and the rate limit
    c = smesc.Controller.from_scenario(CH28, sets)
    assert c.upper.tolist() == [-1.4, 2.0] and c.max_rate.tolist() == [2.0, 3.0]
    assert replay(c, trace) == round(2.0 / 1e-4)


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_every_method_replays_bit_for_bit(smesc_bin, tmp_path, method):
    """Every registered method on the five-method comparison of the ch. 2.8 map (Fig 2.12's),
    its first 2 s (40000 steps at dt = 5e-5)."""
    scenario = SCENARIOS / "compare-ch2.8.toml"
    sets = {"controller.method": method, "record_every": 1, "t_end": 2.0}
    cli_run(smesc_bin, scenario, tmp_path, *(f"{k}={v}" for k, v in sets.items()))
    trace = read_csv_exact(tmp_path / "trace.csv")
    c = smesc.Controller.from_scenario(scenario, {"t_end": 2.0}, method=method)
    assert c.method == method
    assert replay(c, trace) == round(2.0 / 5e-5)


def test_the_keyword_form_is_the_scenario_form(smesc_bin, tmp_path):
    """`Controller("monitoring", x0, dt, **keys)` with the ch. 2.8 keys is the scenario's
    controller: the same resolved configuration, and the same steps."""
    c = smesc.Controller(
        "monitoring",
        [-1.5, -1.5],
        1e-4,
        goal="max",
        period=1.0,
        ramp=3.0,
        ramp_limit=5.0,
        mu=0.1,
        rho=5.0,
        initial_sign=-1.0,
        **{"lambda": 1.0},
    )
    assert c.config == smesc.Controller.from_scenario(CH28).config
    cli_run(smesc_bin, CH28, tmp_path, "record_every=1", "t_end=1.0")
    assert replay(c, read_csv_exact(tmp_path / "trace.csv")) == 10_000
