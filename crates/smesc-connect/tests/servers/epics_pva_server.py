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

import threading
import time

from epics_common import Plant, log, parser
from p4p.nt import NTScalar
from p4p.server import Server
from p4p.server.thread import SharedPV

p = parser("A PV Access server serving the ch. 2.8 map on 127.0.0.1.")
p.add_argument("--y-string-after", type=int, default=-1)
args = p.parse_args()

lock = threading.Lock()
DOUBLE = NTScalar("d", control=True, display=True)
STRING = NTScalar("s")


def scalar(v, limits=None):
    d = {"value": v}
    if limits:
        d["control"] = {"limitLow": limits[0], "limitHigh": limits[1]}
        d["display"] = {"limitLow": limits[0], "limitHigh": limits[1]}
    return DOUBLE.wrap(d)


plant = Plant(args)
axes = plant.axes
limits = (args.lower, args.upper) if args.lower is not None and args.upper is not None else None
rbs = [SharedPV(initial=scalar(a.rb())) for a in axes]
y_is_string = False
ypv = SharedPV(initial=scalar(plant.y()))


def refresh():
    """Posts the readbacks and Y of the current state."""
    for pv, a in zip(rbs, axes):
        pv.post(scalar(a.rb()))
    if not y_is_string:
        ypv.post(scalar(plant.y()))


class Setpoint:
    def __init__(self, i, name):
        self.i, self.name = i, name

    def put(self, pv, op):
        global y_is_string
        value = float(op.value().value)
        with lock:
            n, fate = plant.put(self.name, value)
        if fate == "hang":
            return  # never done: the client's put times out
        if fate == "refuse":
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
