"""Ctrl-C during a long call: `smesc.run` raises KeyboardInterrupt within a few tens of
milliseconds, not when the simulation would have ended, and the process is usable after."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from conftest import CH28, PYTHON

# A run of 300 million steps (about half a minute), interrupted after 1 s. The child prints
# the moment it saw KeyboardInterrupt on the system's monotonic clock, which the test's
# own clock shares.
CHILD = r"""
import sys, time
import smesc

print("ready", flush=True)
try:
    smesc.run(sys.argv[1], {"t_end": 30000.0}, record=%s)
except KeyboardInterrupt:
    print("interrupted", repr(time.monotonic()), flush=True)
    # The interpreter goes on: another run works.
    r = smesc.run(sys.argv[1], {"t_end": 0.01})
    print("again", r.summary["steps"], r.summary["stop_reason"], flush=True)
    sys.exit(42)
print("finished", flush=True)
"""


def interrupt_after(record: bool, wait: float = 1.0):
    child = subprocess.Popen(
        [PYTHON, "-c", CHILD % record, str(CH28)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline() == "ready\n"
        time.sleep(wait)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    lines = out.splitlines()
    assert child.returncode == 42, (out, err)
    word, at = lines[0].split()
    assert word == "interrupted"
    assert lines[1] == "again 100 end"
    return float(at) - sent


def test_ctrl_c_stops_a_long_run_at_once():
    delays = [interrupt_after(record=False), interrupt_after(record=True)]
    # Well under the 100 ms a user would notice on an idle machine; the bound leaves room for
    # a loaded one.
    assert all(0 <= d < 0.5 for d in delays), delays
    print(f"KeyboardInterrupt {1e3 * min(delays):.1f} to {1e3 * max(delays):.1f} ms after SIGINT")


def test_a_run_on_another_thread_is_left_alone_by_signals():
    """Signals are Python's main thread's: a run on a worker thread finishes whole."""
    code = r"""
import signal, sys, threading, smesc
got = []
signal.signal(signal.SIGINT, lambda *a: got.append("sigint"))
out = {}
t = threading.Thread(target=lambda: out.update(r=smesc.run(sys.argv[1], {"t_end": 2.0}, record=False)))
t.start()
signal.raise_signal(signal.SIGINT)
t.join()
print(out["r"].summary["stop_reason"], out["r"].summary["steps"], got)
"""
    r = subprocess.run(
        [PYTHON, "-c", code, str(CH28)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["end", "20000", "['sigint']"]
