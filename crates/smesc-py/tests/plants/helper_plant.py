"""The ch. 2.8 map as a plant written with smesc.plant, misbehaving once on request.

--mode nan|none|sample-error|raise|plant-error|bye|degraded|print at sample --at K (3);
--tcp PORT serves on 127.0.0.1 (0: any, printed); --upper U1 U2 announces upper bounds;
--record FILE writes how the session ended (JSON).
"""

import argparse
import json
import math
import sys

import smesc.plant as sp

ap = argparse.ArgumentParser()
ap.add_argument("--tcp", type=int)
ap.add_argument("--mode", default="normal")
ap.add_argument("--at", type=int, default=3)
ap.add_argument("--upper", type=float, nargs=2)
ap.add_argument("--record")
args = ap.parse_args()


def ch28(x):
    d = x[1] - x[0] * x[0]  # products, not **: the IEEE operations of smesc's expressions
    return -(x[0] * x[0] + d * d)


count = 0


def measure(x):
    global count
    k, count = count, count + 1
    if k == args.at:
        m = args.mode
        if m == "nan":
            return math.nan
        if m == "none":
            return None
        if m == "sample-error":
            raise sp.SampleError("sensor saturated")
        if m == "raise":
            raise RuntimeError("boom")
        if m == "plant-error":
            raise sp.PlantError("interlock tripped")
        if m == "bye":
            raise sp.Bye("shift over")
        if m == "degraded":
            return sp.Measurement(ch28(x), status="degraded", message="warming up", timestamp=12.5)
        if m == "print":
            print("a debug line from measure")
    return ch28(x)


stops = []
outcome = sp.serve(
    measure,
    [-1.5, -1.5],
    ["x1", "x2"],
    tcp=args.tcp,
    upper=args.upper,
    on_stop=lambda x, reason: stops.append({"inputs": x, "reason": reason}),
    name="ch2.8 map",
    measurement={"name": "y", "description": "-(x1^2 + (x2 - x1^2)^2)"},
)
if args.record:
    with open(args.record, "w") as f:
        json.dump(
            {
                "ended": outcome.ended,
                "inputs": outcome.inputs,
                "samples": outcome.samples,
                "stop_inputs": outcome.stop_inputs,
                "stop_reason": outcome.stop_reason,
                "applied": stops,
                "pacing": outcome.session.pacing if outcome.session else None,
            },
            f,
        )
