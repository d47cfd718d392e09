#!/usr/bin/env python3
"""A simulated beamline as a Channel Access soft IOC (caproto, pure Python).

PVs (with the prefix, `SIM:` by default):

- `H:SP`, `V:SP`: the horizontal and vertical steering-magnet setpoints (A), writable within
  their control limits (-3 A to 3 A; a put outside is refused);
- `H:RB`, `V:RB`: the magnet currents read back, following the setpoints after the delay;
- `SIGNAL`: the beam signal behind an aperture downstream (arbitrary units), recomputed every
  `--scan` seconds from the magnet currents as they were `--delay` seconds before, plus
  Gaussian noise of standard deviation `--noise` (seeded). Its timestamp is the time it was
  computed, so a client knows when a reading reflects a setpoint it wrote.

`--log FILE` appends every accepted put (time, PV, value) as CSV, flushed at once.
`--lifetime S` ends the IOC after S seconds whatever happens (a bounded test fixture).

The IOC announces itself with beacons to EPICS_CAS_BEACON_ADDR_LIST on the repeater port
(EPICS_CA_REPEATER_PORT, 5065 by default), where a CA repeater passes them on to the clients of
the host. As an EPICS IOC does at start, it starts a repeater on 127.0.0.1 when none runs (in a
thread of its own); without one the beacons go to a closed port and caproto logs a traceback
for each. `--no-repeater` leaves the repeater to someone else.

Serve on loopback only, without broadcasts, e.g.:

    EPICS_CAS_INTF_ADDR_LIST=127.0.0.1 EPICS_CAS_BEACON_ADDR_LIST=127.0.0.1 \\
    EPICS_CAS_AUTO_BEACON_ADDR_LIST=NO python3 examples/epics/ioc.py --prefix SIM:
"""

import argparse
import bisect
import os
import random
import sys
import threading
import time
from pathlib import Path

# caproto batches subscription updates when they come faster than every 10 ms (a fast scan),
# letting their latency double up to 1 s: a feedback loop that waits for the reading after its
# puts would then wait up to a second. Bound the batching latency to one scan's worth, unless
# the caller chose otherwise (caproto reads this when its server module is imported).
os.environ.setdefault("CAPROTO_SERVER_MAX_LATENCY_SEC", "0.01")

from caproto.server import PVGroup, pvproperty, run  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import beam  # noqa: E402

LIMIT = 3.0


def beamline(h0: float, v0: float, scan: float):
    """The IOC's PV group, starting at the setpoints (h0, v0), the signal updated every `scan`
    seconds."""

    class Beamline(PVGroup):
        """Two steering magnets and a beam signal."""

        h = pvproperty(
            name="H:SP", value=h0, lower_ctrl_limit=-LIMIT, upper_ctrl_limit=LIMIT,
            units="A", precision=4, doc="horizontal corrector setpoint",
        )
        v = pvproperty(
            name="V:SP", value=v0, lower_ctrl_limit=-LIMIT, upper_ctrl_limit=LIMIT,
            units="A", precision=4, doc="vertical corrector setpoint",
        )
        h_rb = pvproperty(name="H:RB", value=h0, read_only=True, units="A", precision=4)
        v_rb = pvproperty(name="V:RB", value=v0, read_only=True, units="A", precision=4)
        signal = pvproperty(name="SIGNAL", value=0.0, read_only=True, units="arb", precision=5)

        def __init__(self, *args, delay, noise, seed, log, **kwargs):
            super().__init__(*args, **kwargs)
            self.delay, self.noise = delay, noise
            self.rng = random.Random(seed)
            # The setpoints' history: (time, (h, v)), appended at each put.
            self.times, self.values = [0.0], [(h0, v0)]
            self.put_log = open(log, "a", buffering=1) if log else None

        def setpoints_at(self, t):
            i = bisect.bisect_right(self.times, t) - 1
            return self.values[max(i, 0)]

        def record(self, pv, value):
            h, v = self.values[-1]
            h, v = (value, v) if pv == "H:SP" else (h, value)
            now = time.time()
            self.times.append(now)
            self.values.append((h, v))
            if self.put_log:
                self.put_log.write(f"{now!r},{pv},{float(value)!r}\n")

        @h.putter
        async def h(self, instance, value):
            self.record("H:SP", value)
            return value

        @v.putter
        async def v(self, instance, value):
            self.record("V:SP", value)
            return value

        @signal.scan(period=scan)
        async def signal(self, instance, async_lib):
            now = time.time()
            h, v = self.setpoints_at(now - self.delay)
            y = beam.signal(h, v) + self.rng.gauss(0.0, self.noise)
            await instance.write(y, timestamp=now)
            if self.h_rb.value != h:
                await self.h_rb.write(h, timestamp=now)
            if self.v_rb.value != v:
                await self.v_rb.write(v, timestamp=now)

    return Beamline


def start_repeater() -> bool:
    """Starts a CA repeater on 127.0.0.1 at EPICS_CA_REPEATER_PORT in a daemon thread, unless
    the port is taken (a repeater runs already); returns whether it started one. The port is
    bound before this returns, so the IOC's first beacon finds it."""
    import caproto
    from caproto.sync import repeater

    port = caproto.get_environment_variables()["EPICS_CA_REPEATER_PORT"]
    address = ("127.0.0.1", port)
    try:
        sock = repeater.check_for_running_repeater(address)
    except repeater.RepeaterAlreadyRunning:
        return False
    threading.Thread(
        target=repeater._run_repeater, args=(sock, address), name="ca-repeater", daemon=True
    ).start()
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prefix", default="SIM:")
    ap.add_argument("--delay", type=float, default=0.02, help="readback delay (s)")
    ap.add_argument("--noise", type=float, default=0.02, help="noise standard deviation")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scan", type=float, default=0.005, help="signal update period (s)")
    ap.add_argument("--h0", type=float, default=-0.6)
    ap.add_argument("--v0", type=float, default=0.7)
    ap.add_argument("--log", help="append every accepted put to this CSV file")
    ap.add_argument("--lifetime", type=float, default=600.0, help="exit after this many s")
    ap.add_argument(
        "--no-repeater", action="store_true",
        help="do not start a CA repeater on 127.0.0.1 when none runs",
    )
    args = ap.parse_args()

    if not args.no_repeater:
        start_repeater()

    group = beamline(args.h0, args.v0, args.scan)
    ioc = group(
        prefix=args.prefix, delay=args.delay, noise=args.noise, seed=args.seed, log=args.log
    )

    async def startup(async_lib):
        print("ready", flush=True)
        await async_lib.library.sleep(args.lifetime)
        print("lifetime over", file=sys.stderr, flush=True)
        os._exit(0)

    interfaces = os.environ.get("EPICS_CAS_INTF_ADDR_LIST", "127.0.0.1").split()
    run(ioc.pvdb, interfaces=interfaces, startup_hook=startup)


if __name__ == "__main__":
    main()
