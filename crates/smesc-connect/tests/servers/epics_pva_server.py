"""A PV Access server (p4p) serving the thesis' ch. 2.8 map on 127.0.0.1 only.

PVs (NTScalar doubles, with --prefix): X1, X2 the setpoints (control limits --lower/--upper),
X1_RB, X2_RB their readbacks (a first-order lag of time constant --lag s; 0: at once), Y =
-(x1^2 + (x2 - x1^2)^2) of the readbacks, with the same IEEE operations as smesc, plus seeded
Gaussian noise of --noise.

Fault modes: --refuse-after N --refuse-count M (puts N+1..N+M are refused), --stuck (the
readbacks stay 0.5 off), --y-string-after N (after the N-th put Y becomes a string),
--hang-after N (every put after the N-th never completes).

Prints `READY <port>` (the TCP port; clients reach it as a name server,
EPICS_PVA_NAME_SERVERS=127.0.0.1:<port>) once it serves; logs every put to stderr as
`put <pv> <value> <time>`:

    python3 crates/smesc-connect/tests/servers/epics_pva_server.py --port 5075
"""

import argparse
import math
import random
import sys
import threading
import time

from p4p.nt import NTScalar
from p4p.server import Server
from p4p.server.thread import SharedPV

p = argparse.ArgumentParser()
p.add_argument("--port", type=int, default=0)
p.add_argument("--prefix", default="")
p.add_argument("--x0", type=float, nargs=2, default=[-1.5, -1.5])
p.add_argument("--lower", type=float, default=None)
p.add_argument("--upper", type=float, default=None)
p.add_argument("--lag", type=float, default=0.0)
p.add_argument("--noise", type=float, default=0.0)
p.add_argument("--seed", type=int, default=1)
p.add_argument("--refuse-after", type=int, default=-1)
p.add_argument("--refuse-count", type=int, default=0)
p.add_argument("--stuck", action="store_true")
p.add_argument("--y-string-after", type=int, default=-1)
p.add_argument("--hang-after", type=int, default=-1)
args = p.parse_args()

rng = random.Random(args.seed)
lock = threading.Lock()
puts = 0
DOUBLE = NTScalar("d", control=True, display=True)
STRING = NTScalar("s")


def log(*words):
    print(*words, file=sys.stderr, flush=True)


def scalar(v, limits=None):
    d = {"value": v}
    if limits:
        d["control"] = {"limitLow": limits[0], "limitHigh": limits[1]}
        d["display"] = {"limitLow": limits[0], "limitHigh": limits[1]}
    return DOUBLE.wrap(d)


class Axis:
    def __init__(self, x0):
        self.sp = self.start = x0
        self.t = time.monotonic()

    def set(self, v):
        self.start = self.rb()
        self.sp = v
        self.t = time.monotonic()

    def rb(self):
        if args.stuck:
            return self.sp + 0.5
        if args.lag <= 0.0:
            return self.sp
        a = math.exp(-(time.monotonic() - self.t) / args.lag)
        return self.sp + (self.start - self.sp) * a


axes = [Axis(args.x0[0]), Axis(args.x0[1])]
limits = (args.lower, args.upper) if args.lower is not None and args.upper is not None else None
rbs = [SharedPV(initial=scalar(a.rb())) for a in axes]
y_is_string = False


def y_now():
    x1, x2 = axes[0].rb(), axes[1].rb()
    d = x2 - x1 * x1
    y = -(x1 * x1 + d * d)
    if args.noise > 0.0:
        y += rng.gauss(0.0, args.noise)
    return y


ypv = SharedPV(initial=scalar(y_now()))


def refresh():
    """Posts the readbacks and Y of the current state."""
    for pv, a in zip(rbs, axes):
        pv.post(scalar(a.rb()))
    if not y_is_string:
        ypv.post(scalar(y_now()))


class Setpoint:
    def __init__(self, i, name):
        self.i, self.name = i, name

    def put(self, pv, op):
        global puts, y_is_string
        value = float(op.value().value)
        with lock:
            puts += 1
            n = puts
        log(f"put {self.name} {value!r} {time.time():.6f}")
        if 0 <= args.hang_after < n:
            return  # never done: the client's put times out
        if args.refuse_after >= 0 and args.refuse_after < n <= args.refuse_after + args.refuse_count:
            log(f"refused {self.name} {value!r}")
            op.done(error=f"{self.name} is locked")
            return
        with lock:
            axes[self.i].set(value)
            pv.post(scalar(value, limits))
            if 0 <= args.y_string_after < n and not y_is_string:
                y_is_string = True
                ypv.close()
                ypv.open(STRING.wrap("n/a"))
            refresh()
        op.done()


sps = [SharedPV(initial=scalar(a.sp, limits), handler=Setpoint(i, f"X{i + 1}")) for i, a in enumerate(axes)]


def lag_loop():
    while True:
        time.sleep(0.002)
        with lock:
            refresh()


if __name__ == "__main__":
    pre = args.prefix
    provider = {pre + "X1": sps[0], pre + "X2": sps[1], pre + "X1_RB": rbs[0], pre + "X2_RB": rbs[1],
                pre + "Y": ypv}
    conf = {
        "EPICS_PVAS_INTF_ADDR_LIST": "127.0.0.1",
        "EPICS_PVAS_BEACON_ADDR_LIST": "127.0.0.1",
        "EPICS_PVAS_AUTO_BEACON_ADDR_LIST": "NO",
        "EPICS_PVAS_SERVER_PORT": str(args.port),
        "EPICS_PVAS_BROADCAST_PORT": "0",
    }
    with Server(providers=[provider], conf=conf, useenv=False) as server:
        port = server.conf()["EPICS_PVAS_SERVER_PORT"]
        log(f"serving PVA on 127.0.0.1:{port}: {server.conf()}")
        if args.lag > 0.0 or args.stuck:
            threading.Thread(target=lag_loop, daemon=True).start()
        print(f"READY {port}", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
