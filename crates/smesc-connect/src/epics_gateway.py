"""The EPICS gateway of smesc: a thin bridge from smesc's EPICS connector to Channel Access
(caproto's threading client) or PV Access (p4p's thread client).

Run as `python -c <this source> ca|pva [--server HOST:PORT]`. `--server` makes HOST:PORT the
only place searched (CA: the only entry of EPICS_CA_ADDR_LIST; PVA: the name server of
EPICS_PVA_NAME_SERVERS, over TCP), with the automatic address list off; without it the EPICS_*
variables of the environment apply.

It speaks JSON lines on stdin/stdout, one answer per request, in order. Its first line says
whether it is ready:

    {"ok": true, "ready": "caproto 1.3.0"}
    {"ok": false, "error": "...", "missing": "caproto"}

Requests carry an `id` that the answer repeats, and a `timeout` (s) the request ends by:

    {"id": 1, "op": "connect", "pvs": ["X1", "Y"], "timeout": 1.0}
        -> {"id": 1, "ok": true, "types": ["DOUBLE", "DOUBLE"], "numeric": [true, true]}
    {"id": 2, "op": "get", "pvs": ["X1_RB", "Y"], "timeout": 1.0}
        -> {"id": 2, "ok": true, "values": [-1.5, -4.5]}
    {"id": 3, "op": "put", "pv": "X1", "value": -1.25, "wait": true, "timeout": 1.0}
        -> {"id": 3, "ok": true}
    {"id": 4, "op": "limits", "pv": "X1", "timeout": 1.0}
        -> {"id": 4, "ok": true, "limits": [-2.0, 2.0]}      (null: the PV has none)

A failure is `{"id": n, "ok": false, "kind": K, "pv": NAME, "error": "..."}` with K one of
`timeout` (no connection or no answer in time), `refused` (the server answered with an error),
`type` (not one number), `address` (a name the protocol cannot have). The gateway exits when
stdin closes. All the logic (readbacks, settling, averaging, faults, the safe stop) is smesc's.
"""

import json
import math
import os
import sys


def emit(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


class Fault(Exception):
    def __init__(self, kind, pv, message):
        super().__init__(message)
        self.kind = kind
        self.pv = pv


def number(pv, value):
    """`value` as one float, or a `type` fault naming the PV."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) != 1:
            raise Fault("type", pv, f"{pv} holds {len(value)} elements, not one number")
        value = value[0]
    if isinstance(value, bytes):
        value = value.decode("latin-1")
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, (int, float)):
        return float(value)
    raise Fault("type", pv, f"{pv} holds {type(value).__name__} {value!r}, not a number")


class Ca:
    """Channel Access through caproto's threading client."""

    NUMERIC = {"DOUBLE", "FLOAT", "LONG", "INT", "CHAR", "ENUM"}

    def __init__(self, server):
        if server:
            os.environ["EPICS_CA_ADDR_LIST"] = server
            os.environ["EPICS_CA_AUTO_ADDR_LIST"] = "NO"
        import caproto
        from caproto.threading import client

        self.version = f"caproto {caproto.__version__}"
        self.ca = caproto
        self._answer_error_responses(client, caproto)
        self.errors = (caproto.ErrorResponseReceived, caproto.CaprotoError)
        self.ctx = client.Context()
        self.pvs = {}

    @staticmethod
    def _answer_error_responses(client, ca):
        """Hands a server's CA_PROTO_ERROR (a put or read it refused) to the request waiting
        for it, which caproto's threading client would otherwise leave to time out."""
        manager = client.VirtualCircuitManager
        original = manager._process_command

        def process(self, command):
            if isinstance(command, ca.ErrorResponse):
                ioid = command.original_request.parameter2
                info = self.ioids.pop(ioid, None)
                if info is not None:
                    info["response"] = command
                    if info.get("event") is not None:
                        info["event"].set()
                    return
            return original(self, command)

        manager._process_command = process

    def refusal(self, name, what, response):
        """A `refused` fault for an ErrorResponse or a response of a failed status."""
        status = getattr(response, "status", None)
        code = getattr(status, "name", str(status))
        text = ""
        if isinstance(response, self.ca.ErrorResponse):
            text = bytes(response.error_message).split(b"\0")[0].decode("latin-1", "replace")
        return Fault("refused", name, f"CA {what} {name} refused: {code} {text}".strip())

    def pv(self, name, timeout):
        pv = self.pvs.get(name)
        if pv is None:
            (pv,) = self.ctx.get_pvs(name, timeout=max(timeout, 0.01))
            self.pvs[name] = pv
        try:
            pv.wait_for_connection(timeout=max(timeout, 0.001))
        except TimeoutError:
            raise Fault(
                "timeout", name, f"CA channel {name} did not connect within {timeout:.3g} s"
            ) from None
        return pv

    def connect(self, names, timeout):
        types = []
        for name in names:
            pv = self.pv(name, timeout)
            types.append(pv.channel.native_data_type.name)
        return {"types": types, "numeric": [t in self.NUMERIC for t in types]}

    def get(self, names, timeout):
        values = []
        for name in names:
            pv = self.pv(name, timeout)
            try:
                r = pv.read(timeout=max(timeout, 0.001))
            except TimeoutError:
                raise Fault("timeout", name, f"CA read of {name}: no answer within {timeout:.3g} s") from None
            except self.errors as e:
                # A refusal is an ErrorResponse (below); any other error is the channel lost.
                raise Fault("timeout", name, f"CA read of {name}: the channel is lost ({e})") from None
            if isinstance(r, self.ca.ErrorResponse):
                raise self.refusal(name, "read of", r)
            values.append(number(name, r.data))
        return {"values": values}

    def put(self, name, value, wait, timeout):
        pv = self.pv(name, timeout)
        try:
            r = pv.write([value], wait=wait, timeout=max(timeout, 0.001))
        except TimeoutError:
            raise Fault("timeout", name, f"CA put to {name}: no completion within {timeout:.3g} s") from None
        except self.errors as e:
            raise Fault("timeout", name, f"CA put to {name}: the channel is lost ({e})") from None
        status = getattr(r, "status", None)
        if isinstance(r, self.ca.ErrorResponse) or getattr(status, "success", 1) != 1:
            raise self.refusal(name, f"put of {value!r} to", r)
        return {}

    def limits(self, name, timeout):
        pv = self.pv(name, timeout)
        try:
            r = pv.read(data_type="control", timeout=max(timeout, 0.001))
        except TimeoutError:
            raise Fault("timeout", name, f"CA read of {name}'s limits: no answer within {timeout:.3g} s") from None
        except self.errors as e:
            raise Fault("refused", name, f"CA read of {name}'s limits failed: {e}") from None
        md = r.metadata
        lo = getattr(md, "lower_ctrl_limit", 0)
        hi = getattr(md, "upper_ctrl_limit", 0)
        # Equal control limits (0, 0 by default) mean none, as in EPICS.
        if lo == hi or not (math.isfinite(lo) and math.isfinite(hi)):
            return {"limits": None}
        return {"limits": [float(lo), float(hi)]}


class Pva:
    """PV Access through p4p's thread client."""

    def __init__(self, server):
        conf = None
        if server:
            conf = {
                "EPICS_PVA_NAME_SERVERS": server,
                "EPICS_PVA_ADDR_LIST": "",
                "EPICS_PVA_AUTO_ADDR_LIST": "NO",
            }
        import p4p
        from p4p.client.thread import Context, RemoteError, Disconnected

        self.version = f"p4p {getattr(p4p, '__version__', '')}".strip()
        self.remote = RemoteError
        self.disconnected = Disconnected
        if conf is None:
            self.ctx = Context("pva", nt=False)
        else:
            self.ctx = Context("pva", conf=conf, useenv=False, nt=False)

    def _get(self, name, timeout, request=None):
        try:
            return self.ctx.get(name, request=request, timeout=max(timeout, 0.001))
        except TimeoutError:
            raise Fault("timeout", name, f"PVA get of {name}: no answer within {timeout:.3g} s") from None
        except self.remote as e:
            raise Fault("refused", name, f"PVA get of {name} failed: {e}") from None
        except self.disconnected:
            raise Fault("timeout", name, f"PVA channel {name} disconnected") from None

    def connect(self, names, timeout):
        types, numeric = [], []
        for name in names:
            v = self._get(name, timeout)
            try:
                t = v.type()["value"]
            except (KeyError, TypeError):
                t = "?"
            types.append(str(t))
            numeric.append(isinstance(t, str) and t in "?bBhHiIlLfd")
        return {"types": types, "numeric": numeric}

    def get(self, names, timeout):
        values = []
        for name in names:
            v = self._get(name, timeout)
            try:
                raw = v["value"]
            except (KeyError, TypeError):
                raise Fault("type", name, f"{name} has no value field") from None
            values.append(number(name, raw))
        return {"values": values}

    def put(self, name, value, wait, timeout):
        try:
            self.ctx.put(name, value, timeout=max(timeout, 0.001), wait=wait)
        except TimeoutError:
            raise Fault("timeout", name, f"PVA put to {name}: no completion within {timeout:.3g} s") from None
        except self.remote as e:
            raise Fault("refused", name, f"PVA put of {value!r} to {name} refused: {e}") from None
        except self.disconnected:
            raise Fault("timeout", name, f"PVA channel {name} disconnected") from None
        except (TypeError, ValueError) as e:
            raise Fault("type", name, f"PVA put of {value!r} to {name}: {e}") from None
        return {}

    def limits(self, name, timeout):
        v = self._get(name, timeout, request="field(value,control,display)")
        for field in ("control", "display"):
            try:
                lo, hi = float(v[field + ".limitLow"]), float(v[field + ".limitHigh"])
            except (KeyError, TypeError, ValueError):
                continue
            if lo != hi and math.isfinite(lo) and math.isfinite(hi):
                return {"limits": [lo, hi]}
        return {"limits": None}


def main(argv):
    if not argv or argv[0] not in ("ca", "pva"):
        emit({"ok": False, "error": "usage: gateway ca|pva [--server HOST:PORT]"})
        return 2
    proto = argv[0]
    server = None
    if len(argv) >= 3 and argv[1] == "--server":
        server = argv[2]
    package = "caproto" if proto == "ca" else "p4p"
    try:
        bus = Ca(server) if proto == "ca" else Pva(server)
    except ImportError as e:
        emit({"ok": False, "missing": package,
              "error": f"the Python package {package} is not installed in {sys.executable} ({e})"})
        return 3
    except Exception as e:  # noqa: BLE001 - any start-up failure is reported, not raised
        emit({"ok": False, "error": f"{package} did not start: {type(e).__name__}: {e}"})
        return 3
    emit({"ok": True, "ready": bus.version})
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        rid = None
        try:
            req = json.loads(line)
            rid = req.get("id")
            op = req.get("op")
            timeout = float(req.get("timeout", 1.0))
            if op == "get":
                ans = bus.get(list(req["pvs"]), timeout)
            elif op == "put":
                ans = bus.put(req["pv"], float(req["value"]), bool(req.get("wait", True)), timeout)
            elif op == "limits":
                ans = bus.limits(req["pv"], timeout)
            elif op == "connect":
                ans = bus.connect(list(req["pvs"]), timeout)
            else:
                raise Fault("address", None, f"unknown op {op!r}")
            ans.update(id=rid, ok=True)
            emit(ans)
        except Fault as f:
            emit({"id": rid, "ok": False, "kind": f.kind, "pv": f.pv, "error": str(f)})
        except Exception as e:  # noqa: BLE001 - an answer for every request
            emit({"id": rid, "ok": False, "kind": "refused", "pv": None,
                  "error": f"{type(e).__name__}: {e}"})
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    sys.stdout.flush()
    # Leave at once: the client libraries' threads must not keep the process alive.
    os._exit(code)
