#!/usr/bin/env python3
"""An OPC UA server (asyncua, security None, anonymous) serving the ch. 2.8 plant of smesc.

Nodes of namespace 2 (ns=2;s=NAME):
  X1, X2        setpoints (Double, writable, with an EURange property: --low/--high)
  X1_RB, X2_RB  readbacks: the value reached, after the optional first-order lag (--tau)
  Y             the map y = -(x1^2 + (x2 - x1^2)^2) of the readbacks, plus optional noise
  NAME          a String node, for tests of a node of the wrong type
  COUNT         an Int32 node, writable

y is computed as smesc does (d = x2 - x1*x1; y = -(x1*x1 + d*d)), so a lockstep loop over
this server equals `smesc run` of the same map bit for bit.

Fault modes (requests counted are reads and writes of the plant's nodes):
  --bad-write-after N --bad-count M --bad-status NAME
        setpoint writes N+1 .. N+M are answered with the bad status NAME
  --stuck-after N   after N setpoint writes the readbacks stop following (never agree)
  --string-after N  after N reads of Y, Y holds a String
  --hang-after N    after N requests, stop answering (requests are read and logged, never answered)

Every setpoint write seen is logged on stderr as `WRITE <node> <value!r> <time>`.
Prints `READY <port>` on stdout once listening on 127.0.0.1 (--port 0: a free port).
"""

import argparse
import asyncio
import logging
import math
import random
import socket
import sys
import time

from asyncua import Server, ua
from asyncua.server.internal_session import InternalSession
from asyncua.server.uaprocessor import UaProcessor


def log(msg):
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Plant:
    def __init__(self, a):
        self.a = a
        self.sp = {"X1": a.x1, "X2": a.x2}
        # The readback's lag: its value at the last write and that write's time.
        self.rb0 = dict(self.sp)
        self.t0 = {"X1": time.monotonic(), "X2": time.monotonic()}
        self.stuck = None
        self.writes = 0
        self.y_reads = 0
        self.requests = 0
        self.mute = False
        self.rng = random.Random(a.seed)

    def readback(self, name):
        if self.stuck is not None:
            return self.stuck[name]
        sp = self.sp[name]
        if self.a.tau <= 0.0:
            return sp
        dt = time.monotonic() - self.t0[name]
        return sp + (self.rb0[name] - sp) * math.exp(-dt / self.a.tau)

    def write(self, name, value):
        self.rb0[name] = self.readback(name)
        self.t0[name] = time.monotonic()
        self.sp[name] = value
        self.writes += 1
        if self.a.stuck_after is not None and self.writes == self.a.stuck_after:
            self.stuck = {"X1": self.readback("X1") + 0.5, "X2": self.readback("X2") + 0.5}

    def y(self):
        x1 = self.readback("X1")
        x2 = self.readback("X2")
        d = x2 - x1 * x1
        y = -(x1 * x1 + d * d)
        if self.a.noise > 0.0:
            y += self.rng.gauss(0.0, self.a.noise)
        return y


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=int, default=0)
    p.add_argument("--x1", type=float, default=-1.5, help="the initial setpoint of X1 (ch. 2.8: -1.5)")
    p.add_argument("--x2", type=float, default=-1.5, help="the initial setpoint of X2 (ch. 2.8: -1.5)")
    p.add_argument("--low", type=float, default=-2.0, help="the setpoints' EURange low")
    p.add_argument("--high", type=float, default=2.0, help="the setpoints' EURange high")
    p.add_argument("--tau", type=float, default=0.0, help="the readbacks' time constant (s)")
    p.add_argument("--noise", type=float, default=0.0, help="the measurement's noise sigma")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--bad-write-after", type=int, default=None)
    p.add_argument("--bad-count", type=int, default=1_000_000_000)
    p.add_argument("--bad-status", default="BadUserAccessDenied")
    p.add_argument("--stuck-after", type=int, default=None)
    p.add_argument("--string-after", type=int, default=None)
    p.add_argument("--hang-after", type=int, default=None)
    a = p.parse_args()
    logging.basicConfig(level=logging.ERROR, stream=sys.stderr)
    asyncio.run(serve(a))


async def serve(a):
    plant = Plant(a)
    port = a.port or free_port()
    server = Server()
    await server.init()
    server.set_endpoint(f"opc.tcp://127.0.0.1:{port}/smesc/")
    server.set_server_name("smesc ch. 2.8 plant")
    server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
    idx = await server.register_namespace("urn:smesc:ch28")
    objects = server.nodes.objects
    plant_obj = await objects.add_object(ua.NodeId("Plant", idx), ua.QualifiedName("Plant", idx))
    for name in ("X1", "X2"):
        v = await plant_obj.add_variable(ua.NodeId(name, idx), ua.QualifiedName(name, idx), plant.sp[name], varianttype=ua.VariantType.Double)
        await v.set_writable()
        await v.add_property(
            ua.NodeId(name + "_EURange", idx),
            ua.QualifiedName("EURange", 0),
            ua.Range(Low=a.low, High=a.high),
            datatype=ua.NodeId(ua.ObjectIds.Range),
        )
    for name in ("X1_RB", "X2_RB", "Y"):
        await plant_obj.add_variable(ua.NodeId(name, idx), ua.QualifiedName(name, idx), 0.0, varianttype=ua.VariantType.Double)
    await plant_obj.add_variable(ua.NodeId("NAME", idx), ua.QualifiedName("NAME", idx), "ch28", varianttype=ua.VariantType.String)
    c = await plant_obj.add_variable(ua.NodeId("COUNT", idx), ua.QualifiedName("COUNT", idx), 0, varianttype=ua.VariantType.Int32)
    await c.set_writable()

    def plant_name(nodeid):
        if nodeid.NamespaceIndex == idx and isinstance(nodeid.Identifier, str):
            return nodeid.Identifier
        return None

    async def hang_if_due(names):
        if not names:
            return
        plant.requests += 1
        if a.hang_after is not None and plant.requests > a.hang_after and not plant.mute:
            # Requests are still read (and writes logged), never answered.
            log(f"HANG after {a.hang_after} requests")
            plant.mute = True

    orig_read = InternalSession.read
    orig_write = InternalSession.write

    async def read(self, params):
        names = [plant_name(r.NodeId) for r in params.NodesToRead if r.AttributeId == ua.AttributeIds.Value]
        names = [n for n in names if n in ("X1", "X2", "X1_RB", "X2_RB", "Y")]
        await hang_if_due(names)
        results = await orig_read(self, params)
        for i, r in enumerate(params.NodesToRead):
            n = plant_name(r.NodeId)
            if r.AttributeId != ua.AttributeIds.Value or n not in ("X1", "X2", "X1_RB", "X2_RB", "Y"):
                continue
            if n in ("X1", "X2"):
                value = ua.Variant(plant.sp[n], ua.VariantType.Double)
            elif n.endswith("_RB"):
                value = ua.Variant(plant.readback(n[:2]), ua.VariantType.Double)
            else:
                plant.y_reads += 1
                if a.string_after is not None and plant.y_reads > a.string_after:
                    value = ua.Variant("no reading", ua.VariantType.String)
                else:
                    value = ua.Variant(plant.y(), ua.VariantType.Double)
            results[i] = ua.DataValue(value)
        return results

    async def write(self, params):
        names = [plant_name(w.NodeId) for w in params.NodesToWrite]
        for w, n in zip(params.NodesToWrite, names):
            if n in ("X1", "X2") and w.AttributeId == ua.AttributeIds.Value:
                log(f"WRITE {n} {w.Value.Value.Value!r} {time.monotonic():.6f}")
        await hang_if_due([n for n in names if n in ("X1", "X2")])
        results = []
        rest = []
        for w, n in zip(params.NodesToWrite, names):
            if n in ("X1", "X2") and w.AttributeId == ua.AttributeIds.Value:
                v = w.Value.Value
                if v is None or v.VariantType != ua.VariantType.Double:
                    results.append(ua.StatusCode(ua.StatusCodes.BadTypeMismatch))
                    continue
                k = plant.writes + 1
                if a.bad_write_after is not None and a.bad_write_after < k <= a.bad_write_after + a.bad_count:
                    plant.writes += 1
                    log(f"REFUSED {n} {a.bad_status}")
                    results.append(ua.StatusCode(getattr(ua.StatusCodes, a.bad_status)))
                    continue
                plant.write(n, v.Value)
                results.append(ua.StatusCode(ua.StatusCodes.Good))
            else:
                results.append(None)
                rest.append(w)
        if rest:
            sub = ua.WriteParameters()
            sub.NodesToWrite = rest
            more = iter(await orig_write(self, sub))
            results = [r if r is not None else next(more) for r in results]
        return results

    orig_send = UaProcessor.send_response

    def send_response(self, *args, **kwargs):
        if plant.mute:
            return None
        return orig_send(self, *args, **kwargs)

    InternalSession.read = read
    InternalSession.write = write
    UaProcessor.send_response = send_response

    async with server:
        print(f"READY {port}", flush=True)
        while True:
            await asyncio.sleep(3600)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        pass
