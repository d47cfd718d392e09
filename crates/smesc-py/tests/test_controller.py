"""smesc.Controller: the registry's keys and checks, steps, faults, bounds, snapshots, and the
ask/tell interface."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import smesc
from conftest import CH28, bits


def ch28(x) -> float:
    """The thesis' eq. 2.39, y = -(x1^2 + (x2 - x1^2)^2), with the operations smesc's
    expression compiler uses (products, not pow)."""
    d = x[1] - x[0] * x[0]
    return -(x[0] * x[0] + d * d)


def run_python(c: smesc.Controller, steps: int, every: int = 1):
    """Closes the loop on the ch. 2.8 map; returns the inputs (every `every`-th) and the y."""
    xs, ys = [], []
    for k in range(steps):
        x = c.x
        y = ch28(x)
        if k % every == 0:
            xs.append(x)
            ys.append(y)
        c.step(y)
    return np.array(xs), np.array(ys)


# -- the registry -------------------------------------------------------------------------------


def test_methods_are_the_registrys():
    m = smesc.methods()
    assert list(m) == [
        "monitoring",
        "periodic-switching",
        "salamah-ozguner",
        "gradient",
        "newton",
        "monitoring-observer",
        "gradient-unit-vector",
        "newton-unit-vector",
        "bounded-es",
        "hybrid",
    ]
    assert m["monitoring"].signal == "phi"
    assert m["periodic-switching"].signal == "sigma"
    assert m["newton"].signal == "grad_norm"
    assert "mu" in m["monitoring"].keys and "mu" not in m["gradient"].keys
    assert "riccati_rate" in m["newton"].keys


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_every_method_builds_with_its_defaults_and_steps(method):
    c = smesc.Controller(method, [0.5, -0.5])
    assert (c.method, c.n, c.dt, c.k) == (method, 2, 1e-4, 0)
    assert c.signal_name == smesc.methods()[method].signal
    x = c.step(ch28(c.x))
    assert isinstance(x, np.ndarray) and x.shape == (2,) and x.dtype == np.float64
    assert c.k == 1 and c.last is not None and c.last.fault is None


def test_keys_are_checked_as_in_a_scenario_file():
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [0.0, 0.0], mu=-1.0)
    assert e.value.key == "controller.mu" and "> 0" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [0.0, 0.0], muu=1.0)
    assert e.value.key == "controller.muu" and "unknown key" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("newtonian", [0.0])
    assert e.value.key == "controller.method" and '"newton"' in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("gradient", [0.0, 0.0], frequencies=[100.0])
    assert e.value.key == "controller.frequencies"
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [0.0], rho=5.0, modulation={"lh": 1.0, "gamma": 0.5})
    assert e.value.key == "controller.rho"
    # A per-method table's error names the table.
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller.from_table(
            {"method": "newton", "newton": {"riccati_rate": -1.0}}, [0.0, 0.0]
        )
    assert e.value.key == "controller.newton.riccati_rate" and "> 0" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [], 1e-4)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [0.0], dt=0.0)
    assert e.value.key == "dt"
    with pytest.raises(ValueError, match="not finite"):
        smesc.Controller("monitoring", [0.0, math.nan])


def test_a_table_selects_the_method_and_its_own_keys_win():
    table = {
        "method": "monitoring",
        "mu": 0.1,
        "rho": 5.0,
        "periodic-switching": {"rho": 9.3, "epsilon": 0.02},
    }
    mon = smesc.Controller.from_table(table, [-1.5, -1.5])
    ps = smesc.Controller.from_table(table, [-1.5, -1.5], method="periodic-switching")
    assert mon.method == "monitoring" and mon.config["rho"] == 5.0
    assert ps.method == "periodic-switching" and ps.config["rho"] == 9.3
    assert ps.config["epsilon"] == 0.02 and "mu" not in ps.config


def test_numpy_values_are_taken_as_numbers():
    c = smesc.Controller(
        "gradient", np.array([0.5, -0.5]), np.float64(1e-4), amplitudes=np.array([0.05, 0.05])
    )
    assert c.config["amplitudes"] == [0.05, 0.05]
    c.step(np.float64(-1.0))
    c.step(np.int64(-1))
    assert c.k == 2


# -- keys as keywords, the configuration, the defaults ------------------------------------------


def same_config(a: smesc.Controller, b: smesc.Controller) -> bool:
    """Two controllers of the same configuration: a snapshot carries the core's fingerprint of
    every configuration field, and one controller takes the other's snapshot only when they
    agree."""
    try:
        b.restore(a.snapshot())
    except smesc.SnapshotError:
        return False
    return a.snapshot() == b.snapshot()


@pytest.mark.parametrize("method", ["monitoring", "periodic-switching", "monitoring-observer"])
def test_lambda_is_a_keyword_as_lambda_(method):
    """`lambda` is a Python keyword: `lambda_=` names the scenario key `lambda`, and the
    dict form still works."""
    a = smesc.Controller(method, [0.5, -0.5], lambda_=2.5)
    b = smesc.Controller(method, [0.5, -0.5], **{"lambda": 2.5})
    c = smesc.Controller.from_table({"method": method, "lambda": 2.5}, [0.5, -0.5])
    default = smesc.Controller(method, [0.5, -0.5])
    assert a.config["lambda"] == b.config["lambda"] == 2.5 != default.config["lambda"]
    assert same_config(a, b) and same_config(a, c) and not same_config(a, default)
    ta, _ = run_python(a, 2_000)
    tc, _ = run_python(c, 2_000)
    assert ta.tobytes() == tc.tobytes()
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller(method, [0.0], lambda_=1.0, **{"lambda": 2.0})
    assert e.value.key == "controller.lambda" and "once" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller(method, [0.0], lambda_=-1.0)
    assert e.value.key == "controller.lambda" and "> 0" in str(e.value)


def test_config_is_the_scenario_keys_as_a_dict():
    """The ch. 2.8 scenario's [controller] table, every value as written in the file (floats
    as floats), and the defaults of the keys it leaves out."""
    import tomllib

    c = smesc.Controller.from_scenario(CH28)
    cfg = c.config
    assert isinstance(cfg, dict) and json.loads(json.dumps(cfg, allow_nan=False)) == cfg
    with open(CH28, "rb") as f:
        written = tomllib.load(f)["controller"]
    for key, value in written.items():
        assert cfg[key] == value and type(cfg[key]) is type(value), key
    assert cfg["method"] == "monitoring" and cfg["lambda"] == 1.0 and cfg["mu"] == 0.1
    assert cfg["initial_sign"] == -1.0 and type(cfg["rho"]) is float
    # Left out: the reader's defaults.
    assert cfg["restart"] is True and cfg["sign_memory"] == "shared"
    assert cfg["eta"] == 1.0 and cfg["period_rule"] == "divide"
    assert list(cfg) == ["method"] + [k for k in smesc.methods()["monitoring"].keys if k in cfg]
    # A fresh dict each time: changing it changes nothing.
    cfg["mu"] = 7.0
    assert c.config["mu"] == 0.1


def test_config_holds_nested_tables_lists_and_the_time_scaling_as_given():
    m = smesc.Controller(
        "monitoring", [0.5, -0.5], modulation={"lh": 1.0, "gamma": 0.5}, eta=0.5,
        period_rule="multiply", ramp_limit=4,
    )
    cfg = m.config
    assert cfg["modulation"] == {"lh": 1.0, "gamma": 0.5} and "rho" not in cfg
    # The keys as given, not the scaled configuration they make: period 1 s, eta 0.5.
    assert (cfg["period"], cfg["eta"], cfg["period_rule"]) == (1.0, 0.5, "multiply")
    assert cfg["ramp_limit"] == 4.0 and type(cfg["ramp_limit"]) is float
    g = smesc.Controller("newton", [0.5, -0.5, 1.0], frequencies=[900, 1250, 1700])
    assert g.config["frequencies"] == [900.0, 1250.0, 1700.0]
    assert g.config["amplitudes"] == [0.05, 0.05, 0.05]
    assert "lambda" not in smesc.Controller("salamah-ozguner", [0.0]).config


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_config_builds_the_same_controller_again(method):
    c = smesc.Controller(method, [0.5, -0.5], dt=2e-4)
    cfg = c.config
    assert cfg["method"] == method and set(cfg) - {"method"} <= set(smesc.methods()[method].keys)
    json.dumps(cfg, allow_nan=False)
    for key, value in cfg.items():
        # Numbers are floats, but for counts (the hybrid's settle_switches, settle_sweeps).
        assert isinstance(value, (float, str, bool, list, dict)) or (
            type(value) is int and key.startswith("settle_")
        ), (key, value)
        if isinstance(value, list):
            assert all(type(v) is float for v in value), key
    again = smesc.Controller.from_table(cfg, c.x0, c.dt)
    assert again.config == cfg and same_config(c, again)
    a, _ = run_python(c, 3_000)
    b, _ = run_python(again, 3_000)
    assert a.tobytes() == b.tobytes()


def test_methods_with_their_defaults():
    """`methods(defaults=True)`: every key of every method with the value the scenario reader
    gives it when left out, for n inputs at dt; `methods()` is unchanged."""
    info = smesc.methods()
    assert all(isinstance(i, smesc.MethodInfo) for i in info.values())
    d = smesc.methods(defaults=True)
    assert list(d) == list(info)
    for name, keys in d.items():
        assert tuple(keys) == info[name].keys, name
    mon = d["monitoring"]
    # Thesis ch. 2.8's values; the reference starts at y(0), unsaturated, the inputs unbounded.
    assert (mon["period"], mon["ramp"], mon["lambda"], mon["mu"], mon["rho"]) == (
        1.0, 3.0, 1.0, 0.1, 5.0)
    assert (mon["goal"], mon["initial_sign"], mon["eta"]) == ("max", 1.0, 1.0)
    assert mon["ramp_start"] is None and mon["ramp_limit"] is None and mon["lower"] is None
    assert mon["modulation"] is None
    # Thesis ch. 3.4's, but for the reference, which starts at y(0), unsaturated, unless told.
    ps = d["periodic-switching"]
    assert (ps["epsilon"], ps["rho"], ps["lambda"], ps["period"]) == (0.02, 9.3, 5.0, 0.5)
    assert ps["ramp_start"] is None and ps["ramp_limit"] is None
    assert d["salamah-ozguner"]["lambda"] is None
    assert d["gradient"]["frequencies"] == [100.0, 130.0]
    assert d["newton"]["frequencies"] == [1000.0, 1300.0] and d["newton"]["lowpass"] == 0.0
    assert len(smesc.methods(defaults=True, n=3)["gradient"]["amplitudes"]) == 3
    # The bounded ES lays its dithers out from dt: ten steps per period of the fastest.
    slow = smesc.methods(defaults=True, dt=0.01)
    b = slow["bounded-es"]
    assert b["frequency_high"] == pytest.approx(2 * math.pi / (10 * 0.01), rel=1e-15)
    # Newton's default dithers (1000 rad/s) lie above pi / dt = 314 rad/s: no defaults there.
    assert slow["newton"] is None and slow["gradient"]["frequencies"] == [100.0, 130.0]
    # The dither baselines take 1 to 128 inputs (above 8 an even grid of frequencies); the
    # sliding-mode methods any n.
    nine = smesc.methods(defaults=True, n=9)["gradient"]["frequencies"]
    assert len(nine) == 9 and nine[0] == 1000.0
    many = smesc.methods(defaults=True, n=129)
    assert many["gradient"] is None and many["monitoring"]["mu"] == 0.1
    with pytest.raises(smesc.ConfigError, match="number of inputs") as e:
        smesc.methods(defaults=True, n=0)
    assert e.value.key == "n"
    with pytest.raises(smesc.ConfigError) as e:
        smesc.methods(defaults=True, dt=-1.0)
    assert e.value.key == "dt"


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_the_defaults_are_the_readers(method):
    """Every default written out as a key builds the controller a table without keys
    builds, configuration field for field."""
    given = {k: v for k, v in smesc.methods(defaults=True, n=3, dt=1e-3)[method].items()
             if v is not None}
    written = smesc.Controller.from_table({"method": method, **given}, [0.1, 0.2, 0.3], 1e-3)
    bare = smesc.Controller(method, [0.1, 0.2, 0.3], 1e-3)
    assert same_config(bare, written) and bare.config == written.config


# -- steps --------------------------------------------------------------------------------------


def test_a_missing_measurement_holds_the_input_and_time_goes_on():
    c = smesc.Controller.from_scenario(CH28)
    run_python(c, 1234)
    x = c.x
    for y in (None, math.nan, math.inf, -math.inf):
        k = c.k
        assert c.step(y).tolist() == x.tolist()
        assert c.last.fault_kind == "non-finite-measurement"
        assert c.u.tolist() == [0.0, 0.0]
        assert c.k == k + 1 and c.last.t == k * 1e-4
    c.step(ch28(x))
    assert c.last.fault is None and c.x.tolist() != x.tolist()


def test_the_report_is_the_cores():
    c = smesc.Controller.from_scenario(CH28)
    s = c.step_report(ch28(c.x))
    d = s.as_dict()
    assert d["t"] == 0.0 and d["direction"] == 0 and d["direction_changed"] is True
    # Fig 2.9 starts with the wrong control direction, U = -1, and rho = 5.
    assert d["sign"] == -1.0 and d["rho"] == 5.0
    assert d["e"] == ch28([-1.5, -1.5]) - d["reference"]
    assert set(d) == {
        "t", "reference", "e", "signal", "direction", "u", "sign", "rho", "switched",
        "direction_changed", "fault", "fault_kind",
    }


def test_the_input_can_be_moved():
    c = smesc.Controller.from_scenario(CH28)
    c.x = [0.25, -0.75]
    assert c.x.tolist() == [0.25, -0.75] and c.x0.tolist() == [-1.5, -1.5]
    with pytest.raises(ValueError, match="n = 2"):
        c.x = [1.0]
    with pytest.raises(ValueError, match="not finite"):
        c.x = [1.0, math.inf]
    run_python(c, 10)
    c.reset()
    assert c.x.tolist() == [-1.5, -1.5] and c.k == 0 and c.last is None


def test_reset_starts_the_same_trajectory_again():
    c = smesc.Controller.from_scenario(CH28)
    a, _ = run_python(c, 5000)
    c.reset()
    b, _ = run_python(c, 5000)
    assert a.tobytes() == b.tobytes()


def test_the_ch2_8_loop_closed_in_python_reaches_the_optimum():
    """Thesis ch. 2.8: from (-1.5, -1.5) the monitoring ESC reaches the optimum (0, 0) of eq.
    2.39; `smesc run` ends at ||x - x*|| = 0.0329 (README). The loop here, with the map
    evaluated in Python, ends at the same input bit for bit."""
    c = smesc.Controller.from_scenario(CH28)
    run_python(c, 200_000, every=1000)
    assert np.linalg.norm(c.x) < 0.1
    r = smesc.run(CH28, record=False)
    assert [bits(v) for v in c.x.tolist()] == [bits(v) for v in r.summary["x_final"]]


# -- bounds -------------------------------------------------------------------------------------


def test_bounds_that_never_bind_change_nothing():
    """With an open box (or one the run never reaches) and no rate limit, the limited step is
    the plain step, bit for bit."""
    free = smesc.Controller.from_scenario(CH28)
    boxed = smesc.Controller.from_scenario(CH28, lower=-10.0, upper=[10.0, 10.0])
    opened = smesc.Controller.from_scenario(CH28, lower=-math.inf, max_rate=math.inf)
    a, _ = run_python(free, 30_000)
    b, _ = run_python(boxed, 30_000)
    c, _ = run_python(opened, 30_000)
    assert a.tobytes() == b.tobytes() == c.tobytes()
    assert boxed.lower.tolist() == [-10.0, -10.0] and boxed.max_rate is None
    assert opened.upper.tolist() == [math.inf, math.inf]


def test_an_optimum_outside_the_box_ends_at_the_nearest_bound():
    """x1 <= -0.5 excludes the optimum (0, 0) of eq. 2.39; on the bound x1 = -0.5 the best
    x2 is x1^2 = 0.25, where y = -0.25. Every input of the run stays in the box."""
    lower, upper = [-2.0, -2.0], [-0.5, 2.0]
    c = smesc.Controller.from_scenario(CH28, lower=lower, upper=upper)
    xs, ys = run_python(c, 200_000)
    assert (xs >= lower).all() and (xs <= upper).all()
    assert (c.x >= lower).all() and (c.x <= upper).all()
    assert np.linalg.norm(c.x - [-0.5, 0.25]) < 0.1
    assert abs(ch28(c.x) - (-0.25)) < 0.01
    # The bound was active: the input sits on it for much of the run's end.
    assert (xs[-50_000:, 0] == -0.5).mean() > 0.3


def test_an_optimum_inside_the_box_is_still_found():
    c = smesc.Controller.from_scenario(CH28, lower=[-2.0, -2.0], upper=[1.0, 1.0])
    xs, _ = run_python(c, 200_000)
    assert (xs >= -2.0).all() and (xs <= 1.0).all()
    assert np.linalg.norm(c.x) < 0.1


def test_a_rate_limit_bounds_every_move():
    """max_rate = 2 < rho = 5: each step moves each input by at most max_rate * dt."""
    dt, rate = 1e-4, [2.0, 3.0]
    c = smesc.Controller.from_scenario(CH28, max_rate=rate)
    xs, _ = run_python(c, 50_000)
    moves = np.abs(np.diff(xs, axis=0))
    assert (moves[:, 0] <= rate[0] * dt).all() and (moves[:, 1] <= rate[1] * dt).all()
    assert moves[:, 0].max() == pytest.approx(rate[0] * dt, rel=1e-9)
    assert (np.abs(c.u) <= rate).all()


def test_bounds_are_checked_and_can_change():
    c = smesc.Controller.from_scenario(CH28)
    with pytest.raises(smesc.ConfigError) as e:
        c.set_limits(lower=[0.0, 1.0], upper=[1.0, 0.5])
    assert e.value.key == "lower" and "lower[1]" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        c.max_rate = 0.0
    assert e.value.key == "max_rate"
    with pytest.raises(smesc.ConfigError, match="one per input"):
        c.upper = [1.0, 2.0, 3.0]
    assert c.lower is None and c.upper is None  # nothing changed
    c.upper = [-1.0, -1.0]
    assert c.lower.tolist() == [-math.inf, -math.inf]
    # An input outside a new box moves straight towards it (onto it without a rate limit).
    c.step(ch28(c.x))
    assert c.x.tolist() == [-1.5, -1.5]
    c.upper = [-1.6, -1.6]
    c.step(ch28(c.x))
    assert c.x.tolist() == [-1.6, -1.6]
    c.set_limits()
    assert c.lower is None and c.max_rate is None


# -- a scenario's own bounds ---------------------------------------------------------------------

# The ch. 2.8 controller with bounds close around x0 = (-1.5, -1.5) and rate limits below
# rho = 5: the map below pushes both inputs outward, onto the box within a few hundred steps.
SCENARIO_LIMITS = {"lower": [-1.52, -1.6], "upper": [-1.45, -1.4], "max_rate": [2.0, 3.0]}


def outward(x) -> float:
    """y = x1^2 + x2^2, maximised: every input is pushed away from the origin, without end."""
    return x[0] * x[0] + x[1] * x[1]


def bounded_ch28(tmp_path, **limits):
    """The ch. 2.8 scenario file with `limits` added to its [controller] table."""
    text = CH28.read_text()
    extra = "".join(f"{k} = {json.dumps(v)}\n" for k, v in limits.items())
    path = tmp_path / "bounded.toml"
    path.write_text(text.replace("[controller]\n", "[controller]\n" + extra))
    return path


def assert_held_to(c: smesc.Controller, lower, upper, rate, steps: int = 1_000):
    """`steps` steps of the outward map never leave [lower, upper] nor move an input by more
    than rate * dt; and the limits were reached, so they were tested."""
    xs = [c.x]
    for _ in range(steps):
        xs.append(c.step(outward(c.x)))
    xs = np.array(xs)
    lower, upper, rate = np.array(lower), np.array(upper), np.array(rate)
    assert (xs >= lower).all() and (xs <= upper).all()
    moves = np.abs(np.diff(xs, axis=0))
    assert (moves <= rate * c.dt * (1 + 1e-12)).all()
    assert moves[:, 0].max() == pytest.approx(rate[0] * c.dt, rel=1e-9)
    assert (xs[:, 0] == lower[0]).any()  # the outward push reached the box


def test_a_scenarios_bounds_are_the_controllers(tmp_path):
    """lower / upper / max_rate in the scenario's [controller] table bound the controller
    from_scenario builds, as they bound `smesc run`."""
    c = smesc.Controller.from_scenario(bounded_ch28(tmp_path, **SCENARIO_LIMITS))
    assert c.lower.tolist() == SCENARIO_LIMITS["lower"]
    assert c.upper.tolist() == SCENARIO_LIMITS["upper"]
    assert c.max_rate.tolist() == SCENARIO_LIMITS["max_rate"]
    assert_held_to(c, **{"rate" if k == "max_rate" else k: v for k, v in SCENARIO_LIMITS.items()})


def test_a_tables_bounds_are_the_controllers():
    """The same through from_table, one number for every input and a method's own table."""
    table = {"method": "monitoring", "mu": 0.1, "rho": 5.0, "initial_sign": -1.0,
             "lower": -1.52, "upper": [-1.45, -1.4], "monitoring": {"max_rate": [2.0, 3.0]}}
    c = smesc.Controller.from_table(table, [-1.5, -1.5], 1e-4)
    assert c.lower.tolist() == [-1.52, -1.52]
    assert c.upper.tolist() == [-1.45, -1.4] and c.max_rate.tolist() == [2.0, 3.0]
    assert_held_to(c, [-1.52, -1.52], [-1.45, -1.4], [2.0, 3.0])


def test_config_carries_the_bounds_and_builds_them_again(tmp_path):
    c = smesc.Controller.from_scenario(bounded_ch28(tmp_path, **SCENARIO_LIMITS))
    cfg = c.config
    assert {k: cfg[k] for k in SCENARIO_LIMITS} == SCENARIO_LIMITS
    assert list(cfg) == ["method"] + [k for k in smesc.methods()["monitoring"].keys if k in cfg]
    again = smesc.Controller.from_table(cfg, c.x0, c.dt)
    assert again.config == cfg and same_config(c, again)
    for k in SCENARIO_LIMITS:
        assert getattr(again, k).tolist() == SCENARIO_LIMITS[k]
    a = [c.step(outward(c.x)).tolist() for _ in range(1_000)]
    b = [again.step(outward(again.x)).tolist() for _ in range(1_000)]
    assert a == b
    # A side open on every input is left out, as the reader reads a key left out; set ones stay.
    half = smesc.Controller.from_table({"method": "monitoring", "upper": [math.inf, 2.0]},
                                       [0.0, 0.0])
    assert "lower" not in half.config and "max_rate" not in half.config
    assert half.config["upper"] == [math.inf, 2.0]
    assert smesc.Controller.from_table(half.config, [0.0, 0.0]).upper.tolist() == [math.inf, 2.0]
    assert not {"lower", "upper", "max_rate"} & set(smesc.Controller.from_scenario(CH28).config)


def test_arguments_only_tighten_a_scenarios_bounds(tmp_path):
    """An argument narrows the scenario's box and lowers its rates; a wider one changes
    nothing. Setting a limit later is held to the scenario's the same way, and None returns
    to the scenario's."""
    path = bounded_ch28(tmp_path, **SCENARIO_LIMITS)
    c = smesc.Controller.from_scenario(path, lower=[-1.51, -10.0], upper=0.0, max_rate=2.5)
    assert c.lower.tolist() == [-1.51, -1.6] and c.upper.tolist() == [-1.45, -1.4]
    assert c.max_rate.tolist() == [2.0, 2.5]
    assert_held_to(c, [-1.51, -1.6], [-1.45, -1.4], [2.0, 2.5])
    wide = smesc.Controller.from_scenario(path, lower=-math.inf, upper=math.inf,
                                          max_rate=math.inf)
    assert wide.lower.tolist() == [-1.52, -1.6] and wide.max_rate.tolist() == [2.0, 3.0]
    c.lower = -100.0
    assert c.lower.tolist() == [-1.52, -1.6]
    c.max_rate = [1.0, 100.0]
    assert c.max_rate.tolist() == [1.0, 3.0]
    c.set_limits()
    for k, v in SCENARIO_LIMITS.items():
        assert getattr(c, k).tolist() == v, k
    c.upper = None
    assert c.upper.tolist() == [-1.45, -1.4]
    # The same for from_table, and an override widens as `smesc run --set` does.
    t = smesc.Controller.from_table({"method": "monitoring", "max_rate": 2.0}, [0.0, 0.0],
                                    max_rate=[1.0, 5.0])
    assert t.max_rate.tolist() == [1.0, 2.0] and t.lower.tolist() == [-math.inf, -math.inf]
    o = smesc.Controller.from_scenario(path, {"controller.lower": -2.0})
    assert o.lower.tolist() == [-2.0, -2.0]


def test_bounds_that_do_not_meet_the_scenarios_are_refused(tmp_path):
    path = bounded_ch28(tmp_path, **SCENARIO_LIMITS)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller.from_scenario(path, upper=[-1.55, 0.0])
    assert e.value.key == "upper" and "input 1" in str(e.value) and "-1.52" in str(e.value)
    c = smesc.Controller.from_scenario(path)
    with pytest.raises(smesc.ConfigError) as e:
        c.set_limits(lower=[0.0, 0.0])
    assert e.value.key == "lower" and "input 1" in str(e.value) and "-1.45" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        c.lower = [0.0, 0.0]  # above the upper bounds in force
    assert e.value.key == "lower"
    assert c.lower.tolist() == [-1.52, -1.6]  # nothing changed


def test_a_tables_bounds_are_checked_as_in_a_scenario_file():
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller.from_table({"method": "monitoring", "lower": [0.0, 1.0],
                                     "upper": [1.0, 0.5]}, [0.5, 0.5])
    assert e.value.key == "controller.lower" and "input 2" in str(e.value)
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller.from_table({"method": "gradient", "max_rate": 0.0}, [0.5, 0.5])
    assert e.value.key == "controller.max_rate"
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller.from_table({"method": "newton", "upper": [1.0, 2.0, 3.0]}, [0.5, 0.5])
    assert e.value.key == "controller.upper" and "one per input" in str(e.value)


# -- snapshots ----------------------------------------------------------------------------------


def test_a_restored_snapshot_continues_bit_for_bit():
    a = smesc.Controller.from_scenario(CH28)
    run_python(a, 54_321)
    snap = a.snapshot()
    assert len(snap) == 8 * (a.state_len + 2 * a.n + 2)
    tail_a, _ = run_python(a, 60_000)
    b = smesc.Controller.from_scenario(CH28)
    b.restore(snap)
    assert b.k == 54_321
    tail_b, _ = run_python(b, 60_000)
    assert tail_a.tobytes() == tail_b.tobytes()
    assert a.snapshot() == b.snapshot()


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_every_method_snapshots(method):
    a = smesc.Controller(method, [0.5, -0.5])
    run_python(a, 3_000)
    snap = a.snapshot()
    b = smesc.Controller(method, [0.5, -0.5])
    b.restore(snap)
    ta, _ = run_python(a, 3_000)
    tb, _ = run_python(b, 3_000)
    assert ta.tobytes() == tb.tobytes()


def test_a_refused_snapshot_changes_nothing():
    a = smesc.Controller.from_scenario(CH28)
    run_python(a, 10_000)
    snap = a.snapshot()
    target = smesc.Controller.from_scenario(CH28)
    run_python(target, 777)
    before = target.snapshot()

    other_mu = smesc.Controller.from_scenario(CH28, {"controller.mu": 0.2})
    with pytest.raises(smesc.SnapshotError, match="other parameters"):
        other_mu.restore(snap)
    other_method = smesc.Controller.from_scenario(CH28, method="periodic-switching")
    with pytest.raises(smesc.SnapshotError):
        other_method.restore(snap)
    with pytest.raises(smesc.SnapshotError, match="bytes"):
        target.restore(snap[:-8])
    core_words = 8 * target.state_len
    for where in (16, core_words - 1, core_words + 3, len(snap) - 1):
        bad = bytearray(snap)
        bad[where] ^= 0x01
        with pytest.raises(smesc.SnapshotError):
            target.restore(bytes(bad))
    assert target.snapshot() == before and target.k == 777


# -- ask/tell -----------------------------------------------------------------------------------


def test_ask_tell_finds_the_ch2_8_optimum():
    opt = smesc.AskTell(smesc.Controller.from_scenario(CH28), names=["x1", "x2"])
    assert opt.ask().tolist() == opt.ask().tolist() == [-1.5, -1.5]  # asking does not step
    for _ in range(200_000):
        opt.tell(ch28(opt.ask()))
    assert opt.told == 200_000
    assert np.linalg.norm(opt.ask()) < 0.1
    assert opt.best_y == max(opt.best_y, ch28(opt.ask())) and opt.best_y > -1e-3
    assert ch28(opt.best_x) == opt.best_y


def test_ask_tell_with_names_and_failed_evaluations():
    opt = smesc.AskTell(smesc.Controller("monitoring", [0.2, 0.1], goal="min"), names=["a", "b"])
    point = opt.ask_dict()
    assert point == {"a": 0.2, "b": 0.1}
    opt.tell_dict({**point, "y": 3.0})
    s = opt.tell(None)
    assert s.fault_kind == "non-finite-measurement"
    opt.tell(2.0)
    opt.tell(5.0)
    assert opt.best_y == 2.0  # minimizing
    with pytest.raises(ValueError):
        smesc.AskTell(smesc.Controller("monitoring", [0.0]), names=["a", "b"])
