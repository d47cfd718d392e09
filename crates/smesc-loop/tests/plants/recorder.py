#!/usr/bin/env python3
"""A test plant for smesc-loop: the ch. 2.8 map, which logs every message it receives.

    recorder.py --log FILE [--x0 A,B] [--bounds LO,HI] [--mute] [--no-stopped]
                [--stray garbage|long] [--stray-at K]

--log FILE appends each message received, as one JSON line, to FILE. --x0: the inputs the
plant says it is at (default -1.5,-1.5). --bounds: min and max of every input. --mute: never
answers hello. --no-stopped: receives the stop (logged) but exits without answering it.
--stray: before the answer to the sample with seq K (--stray-at, default 3), a stray line (a
line that is not JSON, or one over 64 KiB), then the answer at once.
"""
import argparse
import json
import sys
import time

p = argparse.ArgumentParser()
p.add_argument("--log", required=True)
p.add_argument("--x0", default="-1.5,-1.5")
p.add_argument("--bounds")
p.add_argument("--mute", action="store_true")
p.add_argument("--no-stopped", action="store_true")
p.add_argument("--stray")
p.add_argument("--stray-at", type=int, default=3)
args = p.parse_args()

x = [float(v) for v in args.x0.split(",")]


def send(msg):
    sys.stdout.write(json.dumps(msg) + "\n")
    sys.stdout.flush()


with open(args.log, "a") as log:
    for line in sys.stdin:
        msg = json.loads(line)
        log.write(json.dumps(msg) + "\n")
        log.flush()
        kind = msg["type"]
        if kind == "hello":
            if args.mute:
                time.sleep(3600)
                continue
            inputs = [{"name": "x%d" % (i + 1), "value": v} for i, v in enumerate(x)]
            if args.bounds:
                lo, hi = (float(v) for v in args.bounds.split(","))
                for i in inputs:
                    i.update(min=lo, max=hi)
            send({"type": "hello", "protocol": 1, "name": "recorder", "inputs": inputs})
        elif kind == "accept":
            send({"type": "ready"})
        elif kind == "sample":
            x = msg["inputs"]
            if args.stray and msg["seq"] == args.stray_at:
                sys.stdout.write("not json\n" if args.stray == "garbage" else "x" * 70000 + "\n")
            d = x[1] - x[0] * x[0]
            send({"type": "measurement", "seq": msg["seq"], "y": -(x[0] * x[0] + d * d)})
        elif kind == "stop":
            if not args.no_stopped:
                send({"type": "stopped"})
            sys.exit(0)
