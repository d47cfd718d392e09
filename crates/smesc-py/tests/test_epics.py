"""A real control-system test: smesc finds the optimum of a simulated beamline served by a caproto
soft IOC over Channel Access on loopback (examples/epics/).

Everything stays on 127.0.0.1: the IOC listens there only and sends its beacons there only, the
clients search there only (no automatic address lists, no broadcasts), on free ports. Every
process is bounded: the IOC ends itself after its lifetime, every wait has a timeout.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import socket
import subprocess
import time
from pathlib import Path

import pytest

from conftest import PYTHON, REPO


EPICS = REPO / "examples" / "epics"
SCENARIO = EPICS / "beamline.toml"
OPTIMUM = (0.8, -0.5)
PEAK = 10.0
START = (-0.6, 0.7)  # the IOC's setpoints at start, where the signal is 1.83
DT = 0.05
SAMPLES = 400  # the scenario's t_end / dt
LOWER, UPPER, MAX_RATE = (-1.0, -0.8), (0.95, 0.72), 0.8


def signal(h, v):
    return PEAK * math.exp(-((h - OPTIMUM[0]) ** 2 + (v - OPTIMUM[1]) ** 2) / 2.0)


def free_port() -> int:
    """A port free on 127.0.0.1 for both TCP and UDP (CA uses both on one number)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as t:
            t.bind(("127.0.0.1", 0))
            port = t.getsockname()[1]
            try:
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
                    u.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free port")


@pytest.fixture
def ca_env():
    """The environment of every process of a test: Channel Access on loopback only."""
    server, repeater = free_port(), free_port()
    env = dict(os.environ)
    env.update(
        EPICS_CA_ADDR_LIST="127.0.0.1",
        EPICS_CA_AUTO_ADDR_LIST="NO",
        EPICS_CAS_INTF_ADDR_LIST="127.0.0.1",
        EPICS_CAS_BEACON_ADDR_LIST="127.0.0.1",
        EPICS_CAS_AUTO_BEACON_ADDR_LIST="NO",
        EPICS_CA_SERVER_PORT=str(server),
        EPICS_CAS_SERVER_PORT=str(server),
        EPICS_CA_REPEATER_PORT=str(repeater),
        EPICS_CAS_BEACON_PORT=str(repeater),
    )
    return env


class Ioc:
    """The beamline IOC as a child process, with its log of accepted puts."""

    def __init__(self, env, tmp_path: Path, lifetime: float = 240.0):
        self.tmp_path = tmp_path
        self.put_log = tmp_path / "puts.csv"
        self.proc = subprocess.Popen(
            [PYTHON, str(EPICS / "ioc.py"), "--prefix", "SIM:", "--delay", "0.01",
             "--noise", "0.02", "--seed", "7", "--log", str(self.put_log),
             "--lifetime", str(lifetime)],
            env=env, stdout=subprocess.PIPE, stderr=open(tmp_path / "ioc.err", "w"), text=True,
        )
        line = self.proc.stdout.readline()  # "ready" once it serves (or EOF if it died)
        assert line.strip() == "ready", (tmp_path / "ioc.err").read_text()

    def log(self) -> str:
        """What the IOC wrote to stderr."""
        return (self.tmp_path / "ioc.err").read_text()

    def assert_clean_log(self) -> None:
        """No traceback: the beacons reach a repeater, every put is served."""
        log = self.log()
        assert "Traceback" not in log and "Failed to send" not in log, log[:2000]

    def puts(self):
        """Every accepted put: (time, pv, value)."""
        if not self.put_log.exists():
            return []
        with open(self.put_log) as f:
            return [(float(t), pv, float(v)) for t, pv, v in csv.reader(f)]

    def kill(self):
        self.proc.kill()
        self.proc.wait(timeout=10)

    def stop(self):
        if self.proc.poll() is None:
            self.kill()


@pytest.fixture
def ioc(ca_env, tmp_path):
    i = Ioc(ca_env, tmp_path)
    yield i
    i.stop()


def inputs_of(puts):
    """The setpoints after each pair of puts (H then V, as the plant writes them)."""
    h, v, out = START[0], START[1], []
    for _, pv, value in puts:
        if pv == "H:SP":
            h = value
        else:
            v = value
            out.append((h, v))
    return out


def read_trace(path: Path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def wait_for_rows(path: Path, rows: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and len(path.read_text().splitlines()) > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {rows} rows in {timeout} s")


def test_the_environment_stays_on_loopback(ca_env):
    import caproto

    assert caproto.get_local_address() == "127.0.0.1"  # no netifaces: no interface scan
    for key in ("EPICS_CA_ADDR_LIST", "EPICS_CAS_INTF_ADDR_LIST", "EPICS_CAS_BEACON_ADDR_LIST"):
        assert ca_env[key] == "127.0.0.1"
    old = {k: os.environ.get(k) for k in ca_env if k.startswith("EPICS")}
    os.environ.update({k: v for k, v in ca_env.items() if k.startswith("EPICS")})
    try:
        assert caproto.get_address_list() == ["127.0.0.1"]
        assert caproto.get_beacon_address_list() == [
            ("127.0.0.1", int(ca_env["EPICS_CAS_BEACON_PORT"]))
        ]
        assert caproto.get_server_address_list() == ["127.0.0.1"]
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# -- the pure-Python loop: ask/tell and caproto -------------------------------------------------


def pyloop(env, out: Path, *extra):
    return subprocess.Popen(
        [PYTHON, str(EPICS / "pyloop.py"), str(SCENARIO), "--prefix", "SIM:", "--out", str(out),
         "--lower", *map(str, LOWER), "--upper", *map(str, UPPER), "--max-rate", str(MAX_RATE),
         *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


PROGRESS = re.compile(
    r"(pyloop|bridge): sample (\d+)(?:/(\d+))?(?:, (\d+) failed)?, t = ([-\d.]+) s, "
    r"y = ([-\d.]+), best y = ([-\d.]+) at \(([-\d., ]+)\)$"
)


def progress_lines(text: str, who: str):
    """The progress lines of `who` in `text`: (sample, total, failed, t, y, best y, best x)."""
    out = []
    for line in text.splitlines():
        m = PROGRESS.match(line)
        if m and m.group(1) == who:
            _, k, total, failed, t, y, best, x = m.groups()
            out.append((int(k), total and int(total), int(failed or 0), float(t), float(y),
                        float(best), [float(v) for v in x.split(",")]))
    return out


def assert_progress(lines, total=None):
    """A run of about 30 s reports every second or so: samples counted up, each line's t the
    sample's, the best signal never falling and never below the last one."""
    assert len(lines) >= 5, lines
    ks = [k for k, *_ in lines]
    assert ks == sorted(ks) and len(set(ks)) == len(ks) and ks[-1] <= SAMPLES
    for k, tot, failed, t, y, best, x in lines:
        assert tot == total and failed == 0
        assert t == pytest.approx((k - 1) * DT, abs=0.006)
        assert best >= y - 1e-4 and len(x) == 2
    bests = [b for *_, b, _ in lines]
    assert bests == sorted(bests)


def test_ask_tell_finds_the_beam_over_channel_access(ca_env, ioc, tmp_path):
    """From (-0.6, 0.7) A, where the signal is 1.83, to the peak of 10 at (0.8, -0.5) A, within
    the box [-1, 0.95] x [-0.8, 0.72] A and 0.8 A/s; the magnets are left at the best input."""
    out = tmp_path / "run"
    p = pyloop(ca_env, out, "--on-stop", "best")
    stdout, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert "Traceback" not in err, err
    s = json.loads((out / "summary.json").read_text())
    # It said what it was doing while it ran, and how it ended.
    lines = progress_lines(stdout, "pyloop")
    assert_progress(lines, total=SAMPLES)
    # The lines print the best signal to 4 decimals: the last one is the final best, rounded.
    assert lines[-1][5] <= s["best_y"] + 5e-5
    assert stdout.splitlines()[-1].startswith(f"pyloop: stopped (end) after {SAMPLES} samples")
    ioc.assert_clean_log()
    assert s["stop_reason"] == "end" and s["samples"] == SAMPLES and s["faults"] == {}
    # The optimum, in numbers: the input ends within 0.2 A of the peak, where the noise-free
    # signal is within 2 % of it (10 exp(-0.2^2 / 2) = 9.80).
    x = s["x_final"]
    assert math.dist(x, OPTIMUM) < 0.2 and signal(*x) > 0.98 * PEAK
    assert math.dist(s["best_x"], OPTIMUM) < 0.2 and s["best_y"] > 0.98 * PEAK

    trace = read_trace(out / "trace.csv")
    assert len(trace) == SAMPLES == s["trace_rows"]
    assert all(r["fault"] == "" and math.isfinite(float(r["y"])) for r in trace)
    assert float(trace[0]["y"]) == pytest.approx(signal(*START), abs=0.1)

    # The bounds held at the plant: every setpoint the IOC accepted during the run.
    puts = ioc.puts()
    during, left = inputs_of(puts[:-2]), inputs_of(puts)[-1]
    assert len(during) == SAMPLES
    assert during == [(float(r["x1"]), float(r["x2"])) for r in trace]  # what the trace says
    for h, v in during:
        assert LOWER[0] <= h <= UPPER[0] and LOWER[1] <= v <= UPPER[1]
    # and they were active: the search ran into an upper bound, and moved at the rate limit.
    # (Which magnet's bound it meets depends on the noise and on when each readback arrives,
    # which varies from run to run; on a quiet machine it meets both.)
    assert max(h for h, _ in during) == UPPER[0] or max(v for _, v in during) == UPPER[1]
    moves = [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(during, during[1:])]
    assert max(moves) <= MAX_RATE * DT
    assert max(moves) == pytest.approx(MAX_RATE * DT, rel=1e-9)
    # Left at the best input measured.
    assert list(left) == s["left_at"] == s["best_x"] and s["left_applied"] is True


def test_ask_tell_stops_safely_when_the_ioc_dies(ca_env, ioc, tmp_path):
    """The IOC is killed mid-run: three samples time out, the loop stops with the reason
    "faults", tries to leave the magnets at the initial input (the IOC is gone: it says the put
    failed), and the trace holds every sample taken, the failed ones marked."""
    out = tmp_path / "run"
    p = pyloop(ca_env, out, "--on-stop", "initial", "--max-faults", "3", "--timeout", "0.5")
    wait_for_rows(out / "trace.csv", 120, timeout=300)
    ioc.assert_clean_log()
    ioc.kill()
    _, err = p.communicate(timeout=120)
    assert p.returncode == 3, err
    s = json.loads((out / "summary.json").read_text())
    assert s["stop_reason"] == "faults" and s["faults"] == {"timeout": 3}
    assert s["left_at"] == list(START) and s["left_applied"] is False and s["left_error"]
    trace = read_trace(out / "trace.csv")
    assert 120 < len(trace) == s["samples"] == s["trace_rows"] < SAMPLES
    assert [r["fault"] for r in trace[-3:]] == ["timeout"] * 3
    assert all(math.isnan(float(r["y"])) for r in trace[-3:])
    assert all(r["fault"] == "" for r in trace[:-3])
    # A failed sample holds the input.
    assert trace[-1]["x1"] == trace[-2]["x1"] == trace[-3]["x1"]


# -- the bridge: a plant of smesc's protocol, driven by smesc-link ------------------------------


def drive(drive_plant_bin, env, tmp_path, *bridge_args, samples=SAMPLES, timeout=600):
    record = tmp_path / "bridge.json"
    cmd = " ".join([PYTHON, str(EPICS / "bridge.py"), "--prefix", "SIM:", "--record",
                    str(record), *bridge_args])
    p = subprocess.Popen(
        [str(drive_plant_bin), "--scenario", str(SCENARIO), "--samples", str(samples),
         "--plant-cmd", cmd, "--reply-timeout", "5"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    return p, record


def test_smesc_link_drives_the_ioc_through_the_bridge(drive_plant_bin, ca_env, ioc, tmp_path):
    p, record = drive(drive_plant_bin, ca_env, tmp_path)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert "Traceback" not in err, err
    ioc.assert_clean_log()
    # The bridge's progress, on stderr (stdout carries the protocol).
    lines = progress_lines(err, "bridge")
    assert_progress(lines)
    assert f"bridge: session stopped after {SAMPLES} samples (0 failed)" in err
    report = json.loads(out)
    hello = report["hello"]["inputs"]
    # The loop starts from the IOC's setpoints, and knows their control limits and units.
    assert [(i["name"], i["value"], i["min"], i["max"], i["unit"]) for i in hello] == [
        ("SIM:H:SP", START[0], -3.0, 3.0, "A"),
        ("SIM:V:SP", START[1], -3.0, 3.0, "A"),
    ]
    assert report["stats"]["faults"] == {} and report["stats"]["answered"] == SAMPLES
    x = report["x_final"]
    assert math.dist(x, OPTIMUM) < 0.2 and signal(*x) > 0.98 * PEAK
    assert max(s["y"] for s in report["samples"]) > 0.98 * PEAK
    # Every measurement is the signal after the puts (stamped after them), so it is the map
    # at the inputs sent, within the noise (std 0.02: 6 sigma).
    for s in report["samples"]:
        assert abs(s["y"] - signal(*s["inputs"])) < 0.12, s
    sent = [tuple(s["inputs"]) for s in report["samples"]]
    puts = ioc.puts()
    assert inputs_of(puts[:-2]) == sent
    assert report["stop"] == {"ok": True, "stale_discarded": 0, "exit_code": 0}
    rec = json.loads(record.read_text())
    assert rec["ended"] == "stopped" and rec["stop"]["applied"] is True
    assert rec["stop"]["inputs"] == x == list(inputs_of(puts)[-1])


def test_the_bridge_ends_quietly_while_the_signal_keeps_updating(
    drive_plant_bin, ca_env, ioc, tmp_path
):
    """The IOC publishes the signal every few milliseconds, so updates are in flight when a
    session ends. Twelve short sessions in a row: each bridge exits 0 without a traceback (with
    Python's teardown clearing the channels, about one session in fifteen logged one)."""
    for k in range(12):
        run = tmp_path / f"s{k}"
        run.mkdir()
        p, _ = drive(drive_plant_bin, ca_env, run, samples=10)
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        assert "Traceback" not in err and "Invalid command" not in err, (k, err[-1500:])
        assert json.loads(out)["stats"]["answered"] == 10
    ioc.assert_clean_log()


def test_the_bridge_reports_a_dead_ioc_and_the_link_stops(drive_plant_bin, ca_env, ioc, tmp_path):
    """Killed mid-run, the IOC answers no more: the bridge reports each sample as failed, then
    after three in a row a plant error; smesc-link ends the run and sends its stop, which the
    bridge answers after trying (and failing) to put the inputs."""
    p, record = drive(
        drive_plant_bin, ca_env, tmp_path, "--max-failures", "3", "--timeout", "0.5"
    )
    deadline = time.monotonic() + 300
    while len(ioc.puts()) < 2 * 100 and time.monotonic() < deadline:
        time.sleep(0.05)
    ioc.assert_clean_log()
    ioc.kill()
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    report = json.loads(out)
    samples = report["samples"]
    assert [s.get("fault") for s in samples[-3:]] == ["SampleError", "SampleError", "PlantError"]
    assert samples[-1]["fatal"] is True and 100 <= len(samples) < SAMPLES
    assert report["stop"]["ok"] is True
    rec = json.loads(record.read_text())
    assert rec["ended"] == "stopped" and rec["stop"]["applied"] is False
    assert rec["stop"]["inputs"] == report["x_final"]


# -- the operator's console: `smesc serve` with the bridge as a live plant ----------------------


def http(url: str, body=None):
    """A GET (or a JSON POST of `body`) to the console; the JSON reply."""
    import urllib.error
    import urllib.request

    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method="GET" if body is None else "POST")
    if body is not None:
        req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read())
    except urllib.error.HTTPError as e:
        raise AssertionError(f"{url}: {e.code} {e.read().decode()}") from None


def test_the_console_runs_the_beamline_through_the_bridge(smesc_bin, ca_env, ioc, tmp_path):
    """The EPICS example from the operator's console: `smesc serve --plant beam=cmd:'... bridge.py'`
    runs examples/epics/beamline.toml on the IOC, started as the page starts it (the bounds and
    the rate limit of the ask/tell run above, tightened within the plant's own), to its end; the
    beam is found, the magnets are left at the best input, and the run is in the History."""
    record = tmp_path / "bridge.json"
    bridge = " ".join([PYTHON, str(EPICS / "bridge.py"), "--prefix", "SIM:", "--record",
                       str(record)])
    serve = subprocess.Popen(
        [str(smesc_bin), "serve", "--port", "0", "--plant", f"beam=cmd:{bridge}",
         "--plants-out", str(tmp_path / "plants"), "--archive", str(tmp_path / "archive")],
        env=ca_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = serve.stdout.readline()
        assert line.startswith("smesc serve: listening on http://"), serve.stderr.read()
        url = line.split("listening on ", 1)[1].strip().rstrip("/")
        started = http(f"{url}/api/plants/beam/start", {
            "toml": SCENARIO.read_text(), "file": "beamline.toml", "lower": list(LOWER),
            "upper": list(UPPER), "max_rate": [MAX_RATE, MAX_RATE], "on_stop": "best",
        })
        # The plant's hello, as the page shows it: the setpoints, their limits and units.
        hello = started["hello"]
        assert hello["inputs"] == ["SIM:H:SP", "SIM:V:SP"]
        assert hello["values"] == list(START)
        assert hello["lower"] == [-3.0, -3.0] and hello["upper"] == [3.0, 3.0]
        assert hello["units"] == ["A", "A"]
        deadline = time.monotonic() + 300
        while True:
            st = http(f"{url}/api/plants/beam/run")["status"]
            if st["stopped"] or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert st["stopped"], st
        assert st["stop_reason"] == "end" and st["samples"] == SAMPLES, st
        assert st["faults_total"] == 0, st
        # The beam found: the best input within 0.2 A of the peak, where the signal is within
        # 2 % of it, and the magnets left there (the stop acknowledged, the puts applied).
        assert math.dist(st["best_x"], OPTIMUM) < 0.2 and st["best_y"] > 0.98 * PEAK, st
        assert st["stop_inputs"] == st["best_x"] and st["stop_status"] == "acknowledged", st
        rec = json.loads(record.read_text())
        assert rec["stop"]["inputs"] == st["best_x"] and rec["stop"]["applied"] is True
        # Within the bounds tightened at the start, at the plant.
        applied = inputs_of(ioc.puts())
        assert len(applied) > SAMPLES
        for h, v in applied:
            assert LOWER[0] <= h <= UPPER[0] and LOWER[1] <= v <= UPPER[1]
        during = applied[:SAMPLES]
        moves = [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(during, during[1:])]
        assert max(moves) <= MAX_RATE * DT * (1 + 1e-9)
        assert list(applied[-1]) == st["best_x"]
        ioc.assert_clean_log()
        # The run is in the History, as the plant's.
        listed = http(f"{url}/api/history")["entries"]
        assert len(listed) == 1 and listed[0]["kind"] == "loop", listed
        # (its samples, as the summary's `loop.samples`, count the final measurement too)
        assert listed[0]["stop_reason"] == "end" and listed[0]["samples"] == SAMPLES + 1, listed
        assert listed[0]["scenario"] == "epics-beamline", listed
    finally:
        serve.terminate()
        serve.wait(timeout=30)
