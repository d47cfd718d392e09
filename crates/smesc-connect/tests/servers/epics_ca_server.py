"""A Channel Access soft IOC (caproto) serving the thesis' ch. 2.8 map on 127.0.0.1 only.

PVs (with --prefix, default none): X1, X2 the setpoints (control limits --lower/--upper, which
an ao record's DRVL/DRVH give), X1_RB, X2_RB their readbacks (a first-order lag of time
constant --lag s toward the setpoint; 0: at once), Y = -(x1^2 + (x2 - x1^2)^2) of the
readbacks, computed with the same IEEE operations as smesc, plus seeded Gaussian noise of
--noise.

Fault modes: --refuse-after N --refuse-count M (puts N+1..N+M are refused), --stuck (the
readbacks stay 0.5 off the setpoints), --y-string (Y is a string PV), --hang-after N (every put
after the N-th never completes).

Prints `READY <port>` once it serves (--port 0, the default, picks a port free for TCP and UDP);
logs every put it sees to stderr as `put <pv> <value> <time>`. Everything on 127.0.0.1:

    python3 crates/smesc-connect/tests/servers/epics_ca_server.py --port 5064
"""

import argparse
import asyncio
import math
import os
import random
import socket
import sys
import time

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
p.add_argument("--y-string", action="store_true")
p.add_argument("--hang-after", type=int, default=-1)
args = p.parse_args()


def free_port():
    """A port free on 127.0.0.1 for both TCP and UDP (CA uses both on one number)."""
    for _ in range(100):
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


port = args.port or free_port()
beacon = free_port()
os.environ.update(
    EPICS_CA_SERVER_PORT=str(port),
    EPICS_CAS_SERVER_PORT=str(port),
    EPICS_CAS_INTF_ADDR_LIST="127.0.0.1",
    EPICS_CAS_BEACON_ADDR_LIST="127.0.0.1",
    EPICS_CAS_AUTO_BEACON_ADDR_LIST="NO",
    EPICS_CAS_BEACON_PORT=str(beacon),
    EPICS_CA_REPEATER_PORT=str(beacon),
)

from caproto import ChannelType  # noqa: E402
from caproto.server import PVGroup, pvproperty, run  # noqa: E402

rng = random.Random(args.seed)
limits = {}
if args.lower is not None and args.upper is not None:
    limits = dict(lower_ctrl_limit=args.lower, upper_ctrl_limit=args.upper)


def log(*words):
    print(*words, file=sys.stderr, flush=True)


class Axis:
    """A setpoint and its lagged readback."""

    def __init__(self, x0):
        self.sp = x0
        self.start = x0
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
puts = 0


def y_now():
    x1, x2 = axes[0].rb(), axes[1].rb()
    d = x2 - x1 * x1
    y = -(x1 * x1 + d * d)
    if args.noise > 0.0:
        y += rng.gauss(0.0, args.noise)
    return y


async def put(i, name, value):
    global puts
    puts += 1
    log(f"put {name} {float(value)!r} {time.time():.6f}")
    if 0 <= args.hang_after < puts:
        await asyncio.sleep(1e6)
    if args.refuse_after >= 0 and args.refuse_after < puts <= args.refuse_after + args.refuse_count:
        log(f"refused {name} {float(value)!r}")
        raise ValueError(f"{name} is locked")
    axes[i].set(value)
    return value


class Ioc(PVGroup):
    X1 = pvproperty(value=args.x0[0], dtype=float, precision=6, **limits)
    X2 = pvproperty(value=args.x0[1], dtype=float, precision=6, **limits)
    X1_RB = pvproperty(value=args.x0[0], dtype=float, read_only=True)
    X2_RB = pvproperty(value=args.x0[1], dtype=float, read_only=True)
    if args.y_string:
        Y = pvproperty(value="n/a", dtype=ChannelType.STRING, read_only=True)
    else:
        Y = pvproperty(value=0.0, dtype=float, read_only=True)

    @X1.putter
    async def X1(self, instance, value):
        return await put(0, "X1", value)

    @X2.putter
    async def X2(self, instance, value):
        return await put(1, "X2", value)

    @X1_RB.getter
    async def X1_RB(self, instance):
        return axes[0].rb()

    @X2_RB.getter
    async def X2_RB(self, instance):
        return axes[1].rb()

    if not args.y_string:

        @Y.getter
        async def Y(self, instance):
            return y_now()


async def ready(async_lib):
    print(f"READY {port}", flush=True)


if __name__ == "__main__":
    ioc = Ioc(prefix=args.prefix)
    log(f"serving CA on 127.0.0.1:{port}")
    run(ioc.pvdb, interfaces=["127.0.0.1"], startup_hook=ready)
