#!/usr/bin/env python3
"""A Modbus TCP server (pymodbus) serving the thesis' ch. 2.8 map y = -(x1^2 + (x2 - x1^2)^2).

Listens on 127.0.0.1 only and prints `READY <port>` once it does (`--port 0`: any free port).
Every address is zero-based, as in the requests:

  hr:0  x1 setpoint, f64 (4 registers)    ir:0  x1 readback, f64    ir:16  y, f64
  hr:4  x2 setpoint, f64                  ir:4  x2 readback, f64    ir:20  y, f32
  hr:8  x1 setpoint, f32 (2 registers)    ir:8  x1 readback, f32    ir:22  y, i16 (--y-scale)
  hr:10 x2 setpoint, f32                  ir:10 x2 readback, f32
  hr:12 x1 setpoint, i16 (--scale)        ir:12 x1 readback, i16
  hr:13 x2 setpoint, i16                  ir:13 x2 readback, i16
  coil:0 a coil (read/write)              di:0  a discrete input, always 1

A write to any of a setpoint's encodings sets that input; every readback and y follow it, in the
word order `--word-order`. y is computed from the readbacks (the values the plant has reached)
with the same IEEE operations as smesc (products, not **), so that a run over this server can
equal `smesc run` bit for bit.

Options: --lag TAU (s) moves each readback toward its setpoint with a first-order lag; --noise
SIGMA adds seeded (--seed) Gaussian noise to y; --fault MODE after --after N requests:
  exception  the next --count K reads of input registers answer exception --code C;
  stuck      the x1 readback stays where it is;
  hang       no request is answered any more (each still logged).
Every write is logged to stderr as a JSON line {"t", "address", "input", "value", "answered"}.
"""
import argparse
import asyncio
import json
import math
import random
import struct
import sys
import time

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

HR, IR, COIL, DI = "hr", "ir", "coil", "di"
FC_TABLE = {1: COIL, 5: COIL, 15: COIL, 2: DI, 3: HR, 6: HR, 16: HR, 22: HR, 23: HR, 4: IR}
N_REGS = 32


class Plant:
    def __init__(self, args):
        self.a = args
        self.sp = list(args.x0)
        self.rb0 = list(args.x0)
        self.t_write = [time.monotonic()] * 2
        self.rng = random.Random(args.seed)
        self.requests = 0
        self.fault_reads = 0
        self.stuck_at = None
        self.init = True

    def words(self, value, kind):
        if kind == "f64":
            w = list(struct.unpack(">4H", struct.pack(">d", value)))
        elif kind == "f32":
            w = list(struct.unpack(">2H", struct.pack(">f", value)))
        else:  # i16
            raw = max(-32768, min(32767, int(round(value))))
            w = [raw & 0xFFFF]
        return w[::-1] if self.a.word_order == "little" else w

    def value(self, words, kind):
        w = words[::-1] if self.a.word_order == "little" else list(words)
        if kind == "f64":
            return struct.unpack(">d", struct.pack(">4H", *w))[0]
        if kind == "f32":
            return struct.unpack(">f", struct.pack(">2H", *w))[0]
        raw = w[0] - 65536 if w[0] >= 32768 else w[0]
        return raw * self.a.scale

    def readback(self, i, now):
        if self.stuck_at is not None and i == 0:
            return self.stuck_at
        tau = self.a.lag
        if tau <= 0.0:
            return self.sp[i]
        return self.sp[i] + (self.rb0[i] - self.sp[i]) * math.exp(-(now - self.t_write[i]) / tau)

    def y(self, now):
        x1, x2 = self.readback(0, now), self.readback(1, now)
        d = x2 - x1 * x1  # products, not **: the same IEEE operations as smesc's
        y = -(x1 * x1 + d * d)
        if self.a.noise > 0.0:
            y += self.rng.gauss(0.0, self.a.noise)
        return y

    def input_registers(self, now):
        regs = [0] * N_REGS
        for i in range(2):
            rb = self.readback(i, now)
            regs[4 * i:4 * i + 4] = self.words(rb, "f64")
            regs[8 + 2 * i:10 + 2 * i] = self.words(rb, "f32")
            regs[12 + i:13 + i] = self.words(rb / self.a.scale, "i16")
        y = self.y(now)
        regs[16:20] = self.words(y, "f64")
        regs[20:22] = self.words(y, "f32")
        regs[22:23] = self.words(y / self.a.y_scale, "i16")
        return regs

    def set_input(self, i, value, now):
        self.rb0[i] = self.readback(i, now)
        self.sp[i] = value
        self.t_write[i] = now

    def write(self, table, address, registers, start, values, now):
        """Applies a write of `values` at `address`; returns the log entries."""
        entries = []
        if table == COIL:
            return [{"address": f"coil:{address}", "input": None, "value": float(bool(values[0]))}]
        regs = list(registers)
        off = address - start
        regs[off:off + len(values)] = values
        touched = set(range(address, address + len(values)))
        layout = [(0, 0, "f64", 4), (4, 1, "f64", 4), (8, 0, "f32", 2), (10, 1, "f32", 2),
                  (12, 0, "i16", 1), (13, 1, "i16", 1)]
        for at, i, kind, n in layout:
            if touched & set(range(at, at + n)):
                v = self.value(regs[at - start:at - start + n], kind)
                self.set_input(i, v, now)
                entries.append({"address": f"hr:{at}", "input": f"x{i + 1}", "type": kind,
                                "value": v})
        if not entries:
            entries.append({"address": f"hr:{address}", "input": None, "raw": list(values)})
        return entries


def log(entry):
    print(json.dumps(entry), file=sys.stderr, flush=True)


def make_action(plant):
    a = plant.a

    async def action(fc, start, address, count, registers, set_values):
        if plant.init:
            return None
        now = time.monotonic()
        table = FC_TABLE.get(fc)
        plant.requests += 1
        faulty = a.fault is not None and plant.requests > a.after
        if faulty and a.fault == "stuck" and plant.stuck_at is None:
            plant.stuck_at = plant.readback(0, now)
        hang = faulty and a.fault == "hang"
        refuse = (faulty and a.fault == "exception" and table == IR and set_values is None
                  and plant.fault_reads < a.count)
        if set_values is not None:
            for e in plant.write(table, address, registers, start, set_values, now) if not (
                    hang or refuse) else [{"address": f"{table}:{address}",
                                           "raw": list(set_values)}]:
                e.update({"t": now, "answered": not hang})
                log(e)
        if hang:
            await asyncio.sleep(3600.0)
        if refuse:
            plant.fault_reads += 1
            return ExcCodes(a.code)
        if table == IR and set_values is None:
            regs = plant.input_registers(now)
            registers[0:N_REGS] = regs
        return None

    return action


async def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (0: any free one)")
    p.add_argument("--unit", type=int, default=1, help="the unit id it answers (default 1)")
    p.add_argument("--x0", type=float, nargs=2, default=[-1.5, -1.5], help="initial inputs")
    p.add_argument("--scale", type=float, default=1e-4, help="x per count of an i16 register")
    p.add_argument("--y-scale", type=float, default=1e-3, help="y per count of ir:22")
    p.add_argument("--word-order", choices=["big", "little"], default="big")
    p.add_argument("--lag", type=float, default=0.0, help="readback time constant (s)")
    p.add_argument("--noise", type=float, default=0.0, help="std. dev. of the noise on y")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--fault", choices=["exception", "stuck", "hang"])
    p.add_argument("--after", type=int, default=0, help="requests answered before the fault")
    p.add_argument("--count", type=int, default=1 << 30, help="exception: reads refused")
    p.add_argument("--code", type=int, default=4, help="exception: its code (1..11)")
    a = p.parse_args()
    plant = Plant(a)
    blocks = (
        [SimData(0, count=16, values=False, datatype=DataType.BITS)],
        [SimData(0, count=16, values=True, datatype=DataType.BITS)],
        [SimData(0, count=N_REGS, values=0, datatype=DataType.REGISTERS)],
        [SimData(0, count=N_REGS, values=0, datatype=DataType.REGISTERS)],
    )
    device = SimDevice(a.unit, simdata=blocks, action=make_action(plant))
    server = ModbusTcpServer(device, address=("127.0.0.1", a.port))
    await server.serve_forever(background=True)
    # The holding registers start at x0, as if written.
    rt = server.context
    now = time.monotonic()
    regs = plant.input_registers(now)[:14]
    await rt.async_setValues(a.unit, 16, 0, regs)
    plant.init = False
    port = server.transport.sockets[0].getsockname()[1]
    print(f"READY {port}", flush=True)
    await server.serving


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
