"""The simulated beamline as a plant over Channel Access (caproto's threading client): apply two
magnet setpoints, wait for a beam-signal reading that reflects them, return it.

The IOC's signal lags the setpoints by a readback delay; each reading carries the time it was
computed. A measurement is therefore the first signal update stamped at least `settle` seconds
after both puts were acknowledged (`settle` is the plant's known delay, or more). Every wait is
bounded by `timeout`. A failed sample raises `smesc.plant.SampleError`; `max_failures` of them
in a row raise `smesc.plant.PlantError` (the IOC is gone).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import threading
import time
from typing import List, Optional, TextIO, Tuple

from caproto import ChannelType
from caproto.threading.client import Context

import smesc.plant as sp


def check_loopback_only() -> None:
    """Refuses to run unless Channel Access is confined to 127.0.0.1: no automatic address
    lists (broadcasts), no other addresses."""
    import os

    import caproto

    want = {
        "EPICS_CA_ADDR_LIST": "127.0.0.1",
        "EPICS_CA_AUTO_ADDR_LIST": "NO",
    }
    for key, value in want.items():
        if os.environ.get(key, "").strip() != value:
            raise SystemExit(f"set {key}={value}: this example talks to 127.0.0.1 only")
    if caproto.get_local_address() != "127.0.0.1":
        raise SystemExit("caproto's local address is not 127.0.0.1 (is netifaces installed?)")


class CaPlant:
    """Two setpoint PVs and a readback PV, `{prefix}H:SP`, `{prefix}V:SP`, `{prefix}SIGNAL`."""

    def __init__(
        self,
        prefix: str = "SIM:",
        *,
        settle: float = 0.01,
        timeout: float = 0.5,
        connect_timeout: float = 10.0,
        max_failures: int = 10,
    ) -> None:
        self.settle, self.timeout, self.max_failures = settle, timeout, max_failures
        self.failures = 0
        self.context = Context(timeout=timeout)
        self.setpoints = self.context.get_pvs(
            f"{prefix}H:SP", f"{prefix}V:SP", timeout=connect_timeout
        )
        (self.readback,) = self.context.get_pvs(f"{prefix}SIGNAL", timeout=connect_timeout)
        for pv in (*self.setpoints, self.readback):
            pv.wait_for_connection(timeout=connect_timeout)
        self.names = [pv.name for pv in self.setpoints]
        self._update = threading.Condition()
        self._latest: Optional[Tuple[float, float]] = None  # (timestamp, value)
        self._subscription = self.readback.subscribe(data_type=ChannelType.TIME_DOUBLE)
        self._subscription.add_callback(self._on_update)

    def _on_update(self, sub, response) -> None:
        with self._update:
            self._latest = (response.metadata.timestamp, float(response.data[0]))
            self._update.notify_all()

    def current(self) -> Tuple[List[float], List[float], List[float], List[str]]:
        """The setpoints now, their control limits (lower, upper) and units."""
        values, lower, upper, units = [], [], [], []
        for pv in self.setpoints:
            r = pv.read(data_type=ChannelType.CTRL_DOUBLE, timeout=self.timeout)
            values.append(float(r.data[0]))
            lower.append(float(r.metadata.lower_ctrl_limit))
            upper.append(float(r.metadata.upper_ctrl_limit))
            unit = r.metadata.units
            units.append(unit.decode() if isinstance(unit, bytes) else str(unit))
        return values, lower, upper, units

    def apply(self, x: List[float]) -> float:
        """Puts both setpoints at once and waits for both acknowledgements; returns the time
        (this host's clock, as the IOC's) by which both were applied."""
        done = [threading.Event() for _ in self.setpoints]
        deadline = time.monotonic() + self.timeout
        for pv, value, event in zip(self.setpoints, x, done):
            # The timeout bounds the wait for a lost connection to come back, too.
            left = max(deadline - time.monotonic(), 1e-3)
            pv.write([value], wait=False, callback=lambda _r, e=event: e.set(), timeout=left)
        for pv, event in zip(self.setpoints, done):
            if not event.wait(max(0.0, deadline - time.monotonic())):
                raise TimeoutError(f"{pv.name}: the put was not acknowledged in {self.timeout} s")
        return time.time()

    def read_after(self, t: float) -> Tuple[float, float]:
        """The first signal update stamped at or after `t`: (value, timestamp)."""
        deadline = time.monotonic() + self.timeout
        with self._update:
            while self._latest is None or self._latest[0] < t:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(
                        f"{self.readback.name}: no reading stamped after the puts within "
                        f"{self.timeout} s"
                    )
                self._update.wait(left)
            stamp, value = self._latest
        return value, stamp

    def measure(self, x: List[float]) -> sp.Measurement:
        """Applies `x` and returns the beam signal that follows from it."""
        try:
            applied = self.apply(x)
            y, stamp = self.read_after(applied + self.settle)
        except Exception as e:  # a CA timeout, a dead circuit
            self.failures += 1
            if self.max_failures and self.failures >= self.max_failures:
                raise sp.PlantError(
                    f"the IOC did not answer {self.failures} samples in a row: {e}"
                ) from e
            raise sp.SampleError(str(e)) from e
        self.failures = 0
        return sp.Measurement(y, timestamp=stamp)

    def close(self) -> None:
        # Signal updates still in flight reach channels that are being cleared, and caproto
        # logs each as a warning with a traceback: expected here, so not shown.
        logging.getLogger("caproto.ch").setLevel(logging.ERROR)
        try:
            self.context.disconnect()
        except Exception:
            pass


def end_process(code: int = 0) -> None:
    """Ends the process now, after flushing stdout and stderr, without Python's teardown.

    Dropping the client's objects at the end of `main` clears their channels while the IOC may
    still be sending signal updates; caproto logs each update that reaches a cleared channel as a
    warning with a traceback. Ending the process here leaves the closing of the circuit to the
    operating system, and the IOC sees it close.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


class Progress:
    """A line every `every` seconds of wall-clock time while a loop runs (0: none): the samples
    taken, the sample's time t, the last measurement y, and the best so far with its input.
    A failed sample counts, with no y."""

    def __init__(self, every: float, out: TextIO, label: str, total: Optional[int] = None,
                 goal: str = "max") -> None:
        self.every, self.out, self.label, self.total = every, out, label, total
        self.sense = 1.0 if goal == "max" else -1.0
        self.samples = self.failed = 0
        self.best: Optional[Tuple[float, List[float]]] = None
        self._next = time.monotonic() + every

    def update(self, t: float, y: Optional[float], x: List[float]) -> None:
        self.samples += 1
        if y is None or not math.isfinite(y):
            self.failed += 1
        elif self.best is None or self.sense * y > self.sense * self.best[0]:
            self.best = (y, list(x))
        now = time.monotonic()
        if self.every > 0 and now >= self._next:
            self._next = now + self.every
            self.line(t, y)

    def line(self, t: float, y: Optional[float]) -> None:
        of = f"/{self.total}" if self.total else ""
        last = "-" if y is None or not math.isfinite(y) else f"{y:.4f}"
        best = "-" if self.best is None else (
            f"{self.best[0]:.4f} at ({', '.join(f'{v:.4f}' for v in self.best[1])})"
        )
        failed = f", {self.failed} failed" if self.failed else ""
        print(f"{self.label}: sample {self.samples}{of}{failed}, t = {t:.2f} s, y = {last}, "
              f"best y = {best}", file=self.out, flush=True)
