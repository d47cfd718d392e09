"""Pickling: controllers (through their snapshots), their step reports, AskTell and the
package's exceptions come back from pickle, copy and another process in the state they left,
and a copy goes on exactly as the original."""

from __future__ import annotations

import copy
import math
import multiprocessing
import pickle

import numpy as np
import pytest

import smesc
import smesc.plant as sp
from conftest import CH28, bits


def ch28(x) -> float:
    d = x[1] - x[0] * x[0]
    return -(x[0] * x[0] + d * d)


def inputs(k: int) -> float:
    """The measurements both copies are fed after the pickle: the map at a fixed walk, a few
    missing ones among them (the same for both, whatever their inputs)."""
    if k % 97 == 13:
        return math.nan
    return ch28([-1.0 + 1e-4 * k, 0.5 - 2e-4 * k])


def state(c: smesc.Controller):
    """Everything a controller shows, floats by their bits."""
    return (
        c.method,
        c.n,
        bits(c.dt),
        c.k,
        [bits(v) for v in c.x],
        [bits(v) for v in c.x0],
        [bits(v) for v in c.u],
        c.last,
        None if c.lower is None else [bits(v) for v in c.lower],
        None if c.upper is None else [bits(v) for v in c.upper],
        None if c.max_rate is None else [bits(v) for v in c.max_rate],
        c.config,
        c.snapshot(),
    )


def step_both(a: smesc.Controller, b: smesc.Controller, steps: int = 2_000) -> None:
    """Steps both on the same measurements; every input and report the same to the bit."""
    for k in range(steps):
        y = inputs(k)
        ra, rb = a.step_report(y), b.step_report(y)
        assert ra == rb, (k, ra, rb)
        assert [bits(v) for v in a.x] == [bits(v) for v in b.x], k
    assert state(a) == state(b)


def stepped(method: str, **kw) -> smesc.Controller:
    c = smesc.Controller(method, [-1.2, 0.8], **kw)
    for _ in range(100):
        c.step(ch28(c.x))
    return c


@pytest.mark.parametrize("method", list(smesc.methods()))
def test_a_pickled_controller_goes_on_bit_for_bit(method):
    a = stepped(method)
    b = pickle.loads(pickle.dumps(a))
    assert type(b) is smesc.Controller and b is not a
    assert state(b) == state(a) and b.k == 100 and b.last is not None
    step_both(a, b)


def test_a_scenarios_controller_keeps_its_bounds_and_the_tables_through_a_pickle():
    a = smesc.Controller.from_scenario(
        CH28, {"controller.lower": -2.0, "controller.upper": [1.0, 1.5]}, max_rate=[2.0, 3.0]
    )
    a.upper = [0.5, 1.5]  # narrower than the table on the first input
    for _ in range(100):
        a.step(ch28(a.x))
    b = pickle.loads(pickle.dumps(a, protocol=pickle.HIGHEST_PROTOCOL))
    assert state(b) == state(a)
    assert b.upper.tolist() == [0.5, 1.5] and b.max_rate.tolist() == [2.0, 3.0]
    # The table's bounds came along: opening a side goes back to the table's, not wider.
    for c in (a, b):
        c.upper = None
        c.max_rate = None
        assert c.upper.tolist() == [1.0, 1.5] and c.max_rate is None
        assert c.lower.tolist() == [-2.0, -2.0]
    step_both(a, b)


def test_copy_and_deepcopy_are_pickles():
    a = stepped("periodic-switching", lower=-1.3, upper=[0.0, 1.0], max_rate=5.0)
    for b in (copy.copy(a), copy.deepcopy(a)):
        assert b is not a and state(b) == state(a)
        step_both(copy.deepcopy(a), b, 500)


def test_a_fresh_controller_pickles_without_a_last_step():
    a = smesc.Controller("newton", [0.3, -0.2], lambda_=1.0)
    b = pickle.loads(pickle.dumps(a))
    assert b.last is None and b.k == 0 and state(b) == state(a)


def test_step_reports_pickle_with_their_faults():
    c = smesc.Controller("monitoring", [0.0, 0.0])
    held = c.step_report(None)
    assert held.fault_kind == "non-finite-measurement"
    ok = c.step_report(1.0)
    for s in (held, ok):
        t = pickle.loads(pickle.dumps(s))
        assert t == s and hash(t) == hash(s) and repr(t) == repr(s)
        assert t.as_dict().keys() == s.as_dict().keys()
        assert t.fault == s.fault and t.fault_kind == s.fault_kind
    assert held != ok
    # NaN fields compare by their bits: a report equals itself and its copy.
    assert math.isnan(held.e) and pickle.loads(pickle.dumps(held)) == held


def test_a_damaged_pickle_is_refused_with_a_clear_error():
    a = stepped("monitoring")
    fn, (st,) = a.__reduce__()
    with pytest.raises(ValueError, match="format 99"):
        fn((99,) + st[1:])
    with pytest.raises(ValueError, match="not a pickled smesc.Controller"):
        fn(st[:3])
    snap = bytearray(st[7])
    snap[-1] ^= 1
    with pytest.raises(smesc.SnapshotError):
        fn(st[:7] + (bytes(snap),) + st[8:])


def test_ask_tell_pickles_with_its_best():
    opt = smesc.AskTell(smesc.Controller.from_scenario(CH28), names=["x1", "x2"])
    for _ in range(100):
        opt.tell(ch28(opt.ask()))
    again = pickle.loads(pickle.dumps(opt))
    assert again.names == ["x1", "x2"] and again.told == 100
    assert bits(again.best_y) == bits(opt.best_y)
    assert [bits(v) for v in again.best_x] == [bits(v) for v in opt.best_x]
    assert state(again.controller) == state(opt.controller)
    for _ in range(1_000):
        ra, rb = opt.tell(ch28(opt.ask())), again.tell(ch28(again.ask()))
        assert ra == rb
    assert again.ask_dict() == opt.ask_dict() and again.best_y == opt.best_y


@pytest.mark.parametrize(
    "exc",
    [
        smesc.SnapshotError("the snapshot has 3 bytes"),
        sp.SampleError("no reading"),
        sp.PlantError("the beam is off"),
        sp.Bye("leaving"),
    ],
    ids=lambda e: type(e).__name__,
)
def test_the_packages_exceptions_pickle(exc):
    again = pickle.loads(pickle.dumps(exc))
    assert type(again) is type(exc) and str(again) == str(exc) and again.args == exc.args


def test_a_config_error_pickles_with_its_key():
    with pytest.raises(smesc.ConfigError) as e:
        smesc.Controller("monitoring", [0.0, 0.0], mu=-1.0)
    again = pickle.loads(pickle.dumps(e.value))
    assert type(again) is smesc.ConfigError and isinstance(again, ValueError)
    assert str(again) == str(e.value) and again.key == "controller.mu"
    assert type(again).__module__ == "smesc"


def go_on(c: smesc.Controller, steps: int = 1_000):
    """In the pool's process: steps the controller on `inputs` and sends it back."""
    xs = []
    for k in range(steps):
        xs.append(c.step(inputs(k)))
    return c, np.array(xs)


def test_a_controller_goes_through_a_spawned_process_and_back():
    a = stepped("monitoring", max_rate=4.0)
    here = copy.deepcopy(a)
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        (there, xs), = pool.map(go_on, [a], chunksize=1)
    mine, xs_here = go_on(here)
    assert xs.tobytes() == xs_here.tobytes()
    assert state(there) == state(mine)
    step_both(there, mine, 500)
