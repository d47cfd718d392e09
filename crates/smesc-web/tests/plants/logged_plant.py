#!/usr/bin/env python3
"""A plant with a log of its own, for the console's browser test: runs the example plant
(examples/plants/ch28_plant.py) behind it and passes every line through both ways, writing to
--log FILE a JSON line per event: {"pid": ...} (its own) first, then each sample's
{"seq": ..., "inputs": [...]} and the {"stop": [...]} inputs the plant is left at."""
import argparse, json, os, subprocess, sys, threading
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--log", metavar="FILE", required=True)
args = ap.parse_args()
example = Path(__file__).resolve().parents[4] / "examples" / "plants" / "ch28_plant.py"
plant = subprocess.Popen([sys.executable, str(example)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, bufsize=1)
log = open(args.log, "w", encoding="utf-8")

def note(msg):
    log.write(json.dumps(msg) + "\n")
    log.flush()

def answers():
    for line in plant.stdout:
        sys.stdout.write(line)
        sys.stdout.flush()

note({"pid": os.getpid()})
relay = threading.Thread(target=answers)
relay.start()
for line in sys.stdin:
    msg = json.loads(line)
    if msg.get("type") == "sample":
        note({"seq": msg["seq"], "inputs": msg["inputs"]})
    elif msg.get("type") == "stop":
        note({"stop": msg["inputs"]})
    plant.stdin.write(line)
    plant.stdin.flush()
plant.stdin.close()
relay.join()
