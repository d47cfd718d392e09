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

import asyncio
import os
import socket

from epics_common import Plant, log, parser

p = parser("A Channel Access soft IOC serving the ch. 2.8 map on 127.0.0.1.")
p.add_argument("--y-string", action="store_true")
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

limits = {}
if args.lower is not None and args.upper is not None:
    limits = dict(lower_ctrl_limit=args.lower, upper_ctrl_limit=args.upper)
plant = Plant(args)


async def put(i, name, value):
    _, fate = plant.put(name, float(value))
    if fate == "hang":
        await asyncio.sleep(1e6)
    if fate == "refuse":
        raise ValueError(f"{name} is locked")
    plant.axes[i].set(value)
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
        return plant.axes[0].rb()

    @X2_RB.getter
    async def X2_RB(self, instance):
        return plant.axes[1].rb()

    if not args.y_string:

        @Y.getter
        async def Y(self, instance):
            return plant.y()


async def ready(async_lib):
    print(f"READY {port}", flush=True)


if __name__ == "__main__":
    ioc = Ioc(prefix=args.prefix)
    log(f"serving CA on 127.0.0.1:{port}")
    run(ioc.pvdb, interfaces=["127.0.0.1"], startup_hook=ready)
