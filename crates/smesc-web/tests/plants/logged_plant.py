#!/usr/bin/env python3
"""The example plant (examples/plants/ch28_plant.py: the thesis' ch. 2.8 map) with a log of its
own, for the console's browser test: with --log FILE, a JSON line per event: {"pid": ...} first,
then each sample's {"seq": ..., "inputs": [...]} and the {"stop": [...]} inputs it is left at."""
import argparse, json, os, socket, sys

def serve(rd, wr, log):
    x = [-1.5, -1.5]
    def send(msg):
        wr.write(json.dumps(msg) + "\n")
        wr.flush()
    def note(msg):
        if log:
            log.write(json.dumps(msg) + "\n")
            log.flush()
    note({"pid": os.getpid()})
    for line in rd:
        msg = json.loads(line)
        if msg["type"] == "hello":
            if 1 not in msg["versions"]:
                return send({"type": "error", "message": "this plant speaks protocol 1 only"})
            send({"type": "hello", "protocol": 1, "name": "ch2.8 map",
                  "inputs": [{"name": "x1", "value": x[0]}, {"name": "x2", "value": x[1]}],
                  "measurement": {"name": "y", "description": "-(x1^2 + (x2 - x1^2)^2)"}})
        elif msg["type"] == "accept":
            send({"type": "ready"})
        elif msg["type"] == "sample":
            x = msg["inputs"]
            note({"seq": msg["seq"], "inputs": x})
            d = x[1] - x[0] * x[0]  # products, not **: the same IEEE operations as smesc's
            send({"type": "measurement", "seq": msg["seq"], "y": -(x[0] * x[0] + d * d)})
        elif msg["type"] == "stop":
            x = msg["inputs"]
            note({"stop": x})
            return send({"type": "stopped"})

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--tcp", type=int, metavar="PORT", help="serve one session on 127.0.0.1:PORT")
ap.add_argument("--log", metavar="FILE", help="write what the plant was sent to FILE")
args = ap.parse_args()
log = open(args.log, "w", encoding="utf-8") if args.log else None
if args.tcp is not None:
    server = socket.create_server(("127.0.0.1", args.tcp))
    print(server.getsockname()[1], flush=True)
    conn = server.accept()[0]
    serve(conn.makefile("r", encoding="utf-8"), conn.makefile("w", encoding="utf-8"), log)
else:
    serve(sys.stdin, sys.stdout, log)
