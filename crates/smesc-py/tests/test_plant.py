"""smesc.plant, the plant side of the protocol (docs/protocol.md): the messages it answers,
read from and written to streams, and whole sessions against smesc-link's controller side
(`examples/drive_plant.rs`) over stdio and TCP."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import smesc.plant as sp
from conftest import CH28, PYTHON, bits, cli_run, read_csv_exact

HERE = Path(__file__).resolve().parent
PLANT = HERE / "plants" / "helper_plant.py"


def ch28(x):
    d = x[1] - x[0] * x[0]
    return -(x[0] * x[0] + d * d)


def converse(plant: sp.Plant, lines, raw: bytes = b""):
    """Feeds `lines` (objects, sent as JSON lines, then `raw`) to the plant; returns its
    answers (decoded) and the outcome."""
    data = b"".join(json.dumps(m).encode() + b"\n" for m in lines) + raw
    out = io.BytesIO()
    outcome = plant.serve_streams(io.BytesIO(data), out)
    answers = [json.loads(line) for line in out.getvalue().decode().splitlines()]
    for line in out.getvalue().split(b"\n")[:-1]:
        assert b"NaN" not in line and b"Infinity" not in line  # strict JSON only
    return answers, outcome


HELLO = {"type": "hello", "versions": [1], "controller": "smesc 0.1.0"}
ACCEPT = {
    "type": "accept",
    "protocol": 1,
    "controller": "smesc 0.1.0",
    "inputs": ["x1", "x2"],
    "sample_period_s": 0.001,
    "pacing": "realtime",
    "reply_timeout_s": 0.001,
}


def sample(seq, x):
    return {"type": "sample", "seq": seq, "t": seq * 0.001, "inputs": x}


def test_the_documented_exchange():
    """docs/protocol.md, "An example exchange": hello, accept, samples, stop."""
    applied = []
    p = sp.Plant(
        ch28,
        [-1.5, -1.5],
        ["x1", "x2"],
        lower=[-5.0, None],
        upper=[5.0, None],
        units=["V", None],
        name="ch2.8 map",
        measurement={"name": "y", "description": "-(x1^2 + (x2 - x1^2)^2)"},
        on_stop=lambda x, r: applied.append((x, r)),
    )
    answers, outcome = converse(
        p,
        [
            HELLO,
            ACCEPT,
            sample(0, [-1.5, -1.5]),
            sample(1, [-1.495, -1.5]),
            {"type": "stop", "inputs": [-1.49, -1.5], "reason": "finished"},
        ],
    )
    assert answers == [
        {
            "type": "hello",
            "protocol": 1,
            "inputs": [
                {"name": "x1", "value": -1.5, "min": -5.0, "max": 5.0, "unit": "V"},
                {"name": "x2", "value": -1.5},
            ],
            "name": "ch2.8 map",
            "measurement": {"name": "y", "description": "-(x1^2 + (x2 - x1^2)^2)"},
        },
        {"type": "ready"},
        {"type": "measurement", "seq": 0, "y": -16.3125},
        {"type": "measurement", "seq": 1, "y": ch28([-1.495, -1.5])},
        {"type": "stopped"},
    ]
    assert applied == [([-1.49, -1.5], "finished")]
    assert outcome.ended == "stopped" and outcome.samples == 2
    assert outcome.inputs == [-1.49, -1.5] and outcome.stop_reason == "finished"
    assert outcome.session.pacing == "realtime" and outcome.session.sample_period_s == 0.001


def test_hello_reports_the_inputs_as_they_are_now():
    p = sp.Plant(ch28, [0.0, 0.0])
    converse(p, [HELLO, ACCEPT, sample(0, [0.25, -0.5])])  # ends without a stop
    answers, outcome = converse(p, [HELLO])
    assert [i["value"] for i in answers[0]["inputs"]] == [0.25, -0.5]
    assert [i["name"] for i in answers[0]["inputs"]] == ["x1", "x2"]
    assert outcome.ended == "closed"


def test_no_version_in_common_is_refused_with_both_versions_named():
    answers, outcome = converse(sp.Plant(ch28, [0.0, 0.0]), [{"type": "hello", "versions": [2, 3]}, ACCEPT])
    assert len(answers) == 1 and answers[0]["type"] == "error"
    assert "1" in answers[0]["message"] and "[2, 3]" in answers[0]["message"]
    assert outcome.ended == "refused"


def test_measurements_that_are_not_numbers_are_null():
    ys = iter([math.nan, math.inf, None, -math.inf, 2.5, True])
    p = sp.Plant(lambda x: next(ys), [0.0])
    answers, _ = converse(p, [HELLO, {**ACCEPT, "inputs": ["x1"]}] + [sample(k, [0.0]) for k in range(6)])
    assert [a["y"] for a in answers[2:]] == [None, None, None, None, 2.5, None]


def test_statuses_and_sample_errors():
    def measure(x):
        if x[0] == 1.0:
            raise sp.SampleError("sensor saturated")
        if x[0] == 2.0:
            raise ZeroDivisionError("division by zero")
        if x[0] == 3.0:
            return sp.Measurement(0.5, status="degraded", message="warming up", timestamp=7.25)
        return sp.Measurement(None, status="error", message="no beam")

    p = sp.Plant(measure, [0.0], log=io.StringIO())
    answers, outcome = converse(
        p, [HELLO, {**ACCEPT, "inputs": ["x1"]}] + [sample(k, [float(k + 1)]) for k in range(4)]
    )
    assert answers[2:] == [
        {"type": "measurement", "seq": 0, "y": None, "status": "error", "message": "sensor saturated"},
        {"type": "measurement", "seq": 1, "y": None, "status": "error", "message": "ZeroDivisionError: division by zero"},
        {"type": "measurement", "seq": 2, "y": 0.5, "status": "degraded", "message": "warming up", "timestamp": 7.25},
        {"type": "measurement", "seq": 3, "y": None, "status": "error", "message": "no beam"},
    ]
    assert outcome.samples == 4 and any("ZeroDivisionError" in line for line in outcome.log)


def test_a_plant_error_still_answers_the_stop_and_bye_leaves():
    def measure(x):
        raise sp.PlantError("interlock tripped")

    answers, outcome = converse(
        sp.Plant(measure, [0.0, 0.0]),
        [HELLO, ACCEPT, sample(0, [0.0, 0.0]), {"type": "stop", "inputs": [0.5, 0.5], "reason": "plant error"}],
    )
    assert answers[2] == {"type": "error", "message": "interlock tripped"}
    assert answers[3] == {"type": "stopped"} and outcome.stop_inputs == [0.5, 0.5]

    def leave(x):
        raise sp.Bye("shift over")

    answers, outcome = converse(
        sp.Plant(leave, [0.0, 0.0]), [HELLO, ACCEPT, sample(0, [0.0, 0.0]), sample(1, [0.0, 0.0])]
    )
    assert answers[2:] == [{"type": "bye", "reason": "shift over"}]
    assert outcome.ended == "bye"


def test_lines_are_read_as_the_protocol_says():
    """Blank lines and CRLF are fine, unknown fields and unknown types are ignored, a line over
    64 KiB is skipped without being kept, a partial line at the end is discarded, and a sample
    with bad inputs is answered with status "error"."""
    log = io.StringIO()
    p = sp.Plant(lambda x: x[0] + 10 * x[1], [0.0, 0.0], log=log)
    raw = b"".join(
        [
            b"\n",
            json.dumps({**HELLO, "future_field": {"a": 1}}).encode() + b"\r\n",
            b"   \n",
            json.dumps(ACCEPT).encode() + b"\n",
            b'{"type":"sample","seq":0,"inputs":[1,2],"pad":"' + b"x" * 70_000 + b'"}\n',
            json.dumps({"type": "telemetry", "seq": 9}).encode() + b"\n",
            b"this is not json\n",
            json.dumps(sample(1, [1, 2])).encode() + b"\n",
            json.dumps(sample(2, [1.0])).encode() + b"\n",
            json.dumps(sample(3, [1.0, "2"])).encode() + b"\n",
            b'{"type":"sample","seq":4,"inputs":[1,2]}',  # no newline: discarded
        ]
    )
    answers, outcome = converse(p, [], raw)
    assert [a["type"] for a in answers] == ["hello", "ready", "measurement", "measurement", "measurement"]
    assert answers[2] == {"type": "measurement", "seq": 1, "y": 21.0}
    assert answers[3]["seq"] == 2 and answers[3]["status"] == "error" and "2 inputs" in answers[3]["message"]
    assert answers[4]["seq"] == 3 and answers[4]["status"] == "error"
    assert outcome.ended == "closed" and outcome.samples == 1
    text = log.getvalue()
    assert "over 65536 bytes" in text and "unknown type 'telemetry'" in text
    assert "not JSON" in text and "partial line" in text


def test_accept_may_order_the_inputs_otherwise():
    seen = []
    p = sp.Plant(lambda x: seen.append(x) or 0.0, [1.0, 2.0], ["a", "b"])
    answers, outcome = converse(
        p,
        [
            HELLO,
            {**ACCEPT, "inputs": ["b", "a"]},
            sample(0, [20.0, 10.0]),
            {"type": "stop", "inputs": [200.0, 100.0], "reason": "finished"},
        ],
    )
    assert answers[1] == {"type": "ready"}
    assert seen == [[10.0, 20.0]] and outcome.stop_inputs == [100.0, 200.0]
    answers, _ = converse(p, [HELLO, {**ACCEPT, "inputs": ["a", "c"]}])
    assert answers[1]["type"] == "error" and "'c'" in answers[1]["message"]


def test_a_plant_is_checked_as_smesc_checks_its_hello():
    for kwargs, match in [
        (dict(inputs=[]), "at least one"),
        (dict(inputs=[0.0, 0.0], names=["a", "a"]), "unique"),
        (dict(inputs=[0.0], names=[""]), "non-empty"),
        (dict(inputs=[math.nan]), "not finite"),
        (dict(inputs=[2.0], upper=[1.0]), "outside"),
        (dict(inputs=[0.0], lower=[1.0], upper=[-1.0]), "lower bound"),
        (dict(inputs=[0.0], lower=[math.inf]), "not a finite"),
        (dict(inputs=[0.0, 0.0], names=["a"]), "names has 1"),
    ]:
        with pytest.raises(ValueError, match=match):
            sp.Plant(ch28, **kwargs)


# -- against smesc-link's controller side -------------------------------------------------------


def drive(drive_plant_bin, endpoint, samples=2000, scenario=CH28, extra=()):
    cmd = [str(drive_plant_bin), "--scenario", str(scenario), "--samples", str(samples), *endpoint, *extra]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout), out.stderr


def plant_cmd(*args) -> list:
    return ["--plant-cmd", " ".join([PYTHON, str(PLANT), *args])]


def assert_equals_the_simulation(report, smesc_bin, tmp_path, samples):
    """The lockstep loop through the link is the simulation: the inputs sent are the inputs of
    `smesc run` at each step, and each y is the map at them, bit for bit."""
    cli_run(smesc_bin, CH28, tmp_path, "record_every=1", f"t_end={samples * 1e-4}")
    trace = read_csv_exact(tmp_path / "trace.csv")
    sent = report["samples"]
    assert len(sent) == samples
    for k, s in enumerate(sent):
        assert s["seq"] == k and s.get("fault") is None
        assert [bits(v) for v in s["inputs"]] == [bits(trace["x1"][k]), bits(trace["x2"][k])], k
        assert bits(s["y"]) == bits(trace["y"][k]) == bits(ch28(s["inputs"])), k
    assert [bits(v) for v in report["x_final"]] == [bits(trace["x1"][-1]), bits(trace["x2"][-1])]


def test_a_session_over_stdio_is_the_simulation(drive_plant_bin, smesc_bin, tmp_path):
    record = tmp_path / "stop.json"
    report, _ = drive(drive_plant_bin, plant_cmd("--record", str(record)))
    assert report["hello"]["name"] == "ch2.8 map"
    assert [i["value"] for i in report["hello"]["inputs"]] == [-1.5, -1.5]
    stats = report["stats"]
    assert (stats["sent"], stats["answered"], stats["faults"]) == (2000, 2000, {})
    assert report["stop"] == {"ok": True, "stale_discarded": 0, "exit_code": 0}
    assert_equals_the_simulation(report, smesc_bin, tmp_path, 2000)
    seen = json.loads(record.read_text())
    assert seen["ended"] == "stopped" and seen["samples"] == 2000 and seen["pacing"] == "lockstep"
    assert seen["applied"] == [{"inputs": report["x_final"], "reason": "finished"}]


def test_a_session_over_tcp_is_the_simulation(drive_plant_bin, smesc_bin, tmp_path):
    record = tmp_path / "stop.json"
    plant = subprocess.Popen(
        [PYTHON, str(PLANT), "--tcp", "0", "--record", str(record)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        port = int(plant.stdout.readline())
        report, _ = drive(drive_plant_bin, ["--connect", f"127.0.0.1:{port}"])
        assert plant.wait(timeout=10) == 0
    finally:
        plant.kill()
        plant.wait()
    assert report["stop"]["ok"] is True and report["stats"]["faults"] == {}
    assert_equals_the_simulation(report, smesc_bin, tmp_path, 2000)
    assert json.loads(record.read_text())["stop_inputs"] == report["x_final"]


@pytest.mark.parametrize(
    "mode, kind",
    [("nan", "NonFinite"), ("none", "NonFinite"), ("sample-error", "SampleError"), ("raise", "SampleError")],
)
def test_a_missing_measurement_is_one_fault_and_the_loop_goes_on(drive_plant_bin, mode, kind):
    report, _ = drive(drive_plant_bin, plant_cmd("--mode", mode, "--at", "3"), samples=50)
    assert report["stats"]["faults"] == {kind: 1} and report["stats"]["answered"] == 49
    s = report["samples"]
    assert s[3]["fault"] == kind and s[3]["fatal"] is False
    # The controller held its input for the missing sample.
    assert s[4]["inputs"] == s[3]["inputs"] and len(s) == 50
    assert report["stop"]["ok"] is True


def test_a_degraded_measurement_is_used_and_counted(drive_plant_bin):
    report, _ = drive(drive_plant_bin, plant_cmd("--mode", "degraded"), samples=10)
    s = report["samples"][3]
    assert (s["status"], s["message"], s["timestamp"]) == ("degraded", "warming up", 12.5)
    assert report["stats"]["degraded"] == 1 and report["stats"]["faults"] == {}


def test_print_in_measure_does_not_reach_the_protocol(drive_plant_bin):
    report, stderr = drive(drive_plant_bin, plant_cmd("--mode", "print"), samples=10)
    assert report["stats"]["faults"] == {} and report["stats"]["answered"] == 10
    assert "a debug line from measure" in stderr


def test_a_plant_error_ends_the_run_and_the_stop_is_still_answered(drive_plant_bin, tmp_path):
    record = tmp_path / "stop.json"
    report, _ = drive(drive_plant_bin, plant_cmd("--mode", "plant-error", "--record", str(record)), samples=50)
    assert report["samples"][-1]["fault"] == "PlantError" and report["samples"][-1]["fatal"] is True
    assert len(report["samples"]) == 4 and report["stop"]["ok"] is True
    seen = json.loads(record.read_text())
    assert seen["ended"] == "stopped" and seen["stop_inputs"] == report["x_final"]


def test_bye_ends_the_run(drive_plant_bin):
    report, _ = drive(drive_plant_bin, plant_cmd("--mode", "bye"), samples=50)
    assert report["samples"][-1]["fault"] == "Bye" and len(report["samples"]) == 4
    assert report["stop"]["ok"] is False


def test_the_plants_bounds_are_kept(drive_plant_bin):
    """The plant announces x1 <= -1.47, x2 <= -1.47; smesc-link never sends more. Both
    bounds lie uphill of the start (the optimum is at (0, 0)), so the search of each input
    in its half of the first period (0.5 s, 5000 samples) runs into its bound."""
    report, _ = drive(drive_plant_bin, plant_cmd("--upper", "-1.47", "-1.47"), samples=10_000)
    hello = report["hello"]["inputs"]
    assert [i.get("max") for i in hello] == [-1.47, -1.47]
    xs = [s["inputs"] for s in report["samples"]]
    assert all(x[0] <= -1.47 and x[1] <= -1.47 for x in xs)
    assert any(x[0] == -1.47 for x in xs) and any(x[1] == -1.47 for x in xs)
