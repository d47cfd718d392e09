"""What the two EPICS test servers (epics_ca_server.py, epics_pva_server.py) share: their
command line, the ch. 2.8 map of two setpoints and their lagged readbacks, and the log of puts.

Both import it from beside them (a script's own folder is first on Python's path).
"""

import argparse
import math
import random
import sys
import time


def parser(description):
    """The options both servers take; each adds the form of its Y-as-a-string fault."""
    p = argparse.ArgumentParser(description=description)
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
    p.add_argument("--hang-after", type=int, default=-1)
    return p


def log(*words):
    print(*words, file=sys.stderr, flush=True)


class Axis:
    """A setpoint and its readback: a first-order lag of time constant `lag` s toward the
    setpoint (0: at once), or 0.5 off it for good when `stuck`."""

    def __init__(self, x0, lag, stuck):
        self.sp = self.start = x0
        self.t = time.monotonic()
        self.lag, self.stuck = lag, stuck

    def set(self, v):
        self.start = self.rb()
        self.sp = v
        self.t = time.monotonic()

    def rb(self):
        if self.stuck:
            return self.sp + 0.5
        if self.lag <= 0.0:
            return self.sp
        a = math.exp(-(time.monotonic() - self.t) / self.lag)
        return self.sp + (self.start - self.sp) * a


class Plant:
    """The two axes from --x0, Y = -(x1^2 + (x2 - x1^2)^2) of their readbacks with smesc's IEEE
    operations plus seeded Gaussian noise of --noise, and the puts counted."""

    def __init__(self, args):
        self.args = args
        self.rng = random.Random(args.seed)
        self.axes = [Axis(x, args.lag, args.stuck) for x in args.x0]
        self.puts = 0

    def y(self):
        x1, x2 = self.axes[0].rb(), self.axes[1].rb()
        d = x2 - x1 * x1
        y = -(x1 * x1 + d * d)
        if self.args.noise > 0.0:
            y += self.rng.gauss(0.0, self.args.noise)
        return y

    def put(self, name, value):
        """Counts and logs (`put <pv> <value> <time>`) a put; returns its number and what the
        faults make of it: "hang" (it never completes), "refuse" (logged as refused) or "take"."""
        a = self.args
        self.puts += 1
        n = self.puts
        log(f"put {name} {value!r} {time.time():.6f}")
        if 0 <= a.hang_after < n:
            return n, "hang"
        if a.refuse_after >= 0 and a.refuse_after < n <= a.refuse_after + a.refuse_count:
            log(f"refused {name} {value!r}")
            return n, "refuse"
        return n, "take"
