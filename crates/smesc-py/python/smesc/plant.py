"""The plant side of smesc's plant protocol, version 1 (``docs/protocol.md``), in pure Python.

A plant is a function that applies the inputs it is given and returns the measurement::

    import smesc.plant

    def measure(x):
        d = x[1] - x[0] * x[0]
        return -(x[0] * x[0] + d * d)

    smesc.plant.serve(measure, inputs=[-1.5, -1.5], names=["x1", "x2"])

``serve`` answers smesc on stdin/stdout (``smesc loop --plant-cmd "python3 plant.py"``) or, with
``tcp=PORT``, as a TCP server on 127.0.0.1 (``smesc loop --connect 127.0.0.1:PORT``; port 0
takes a free port, printed on stdout). It returns when smesc stops the session (after applying
the stop's inputs through ``on_stop``), when smesc's side closes, or when the plant says
``bye``.

What ``measure(x)`` may return: a number (``None``, NaN or an infinity is sent as ``null``, a
missing measurement for which the controller holds its input), or a :class:`Measurement` with a
status (``"ok"``, ``"degraded"``, ``"error"``), a message and the plant's own timestamp. What it
may raise: :class:`SampleError` (no usable value this time: the sample is answered with status
``"error"``, and the loop goes on), :class:`PlantError` (the plant cannot go on: smesc is told
with an ``error`` message and stops the run), :class:`Bye` (the plant leaves now). Any other
exception from ``measure`` is answered as a :class:`SampleError` with its text, and logged.

Everything ``print`` writes while a stdio session runs goes to stderr: stdout is the protocol.
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import sys
import traceback
from dataclasses import dataclass, field
from typing import IO, Any, Callable, Dict, List, Optional, Sequence, Union

__all__ = [
    "Bye",
    "Input",
    "MAX_LINE_BYTES",
    "Measurement",
    "Outcome",
    "Plant",
    "PlantError",
    "PROTOCOL_VERSION",
    "SampleError",
    "Session",
    "serve",
]

#: The protocol version this module speaks.
PROTOCOL_VERSION = 1
#: The longest line either side may send, not counting the newline.
MAX_LINE_BYTES = 65536

_STATUSES = ("ok", "degraded", "error")


class SampleError(Exception):
    """Raised by ``measure``: no usable value for this sample (answered with status
    ``"error"``; smesc counts it and holds the input)."""


class PlantError(Exception):
    """Raised by ``measure``: the plant cannot go on. smesc receives an ``error`` message,
    ends the run and sends ``stop``, which is still answered."""


class Bye(Exception):
    """Raised by ``measure`` (or ``on_stop``): the plant leaves now, with a ``bye``."""


@dataclass
class Input:
    """One input of the plant, as its ``hello`` announces it."""

    name: str
    value: float
    min: Optional[float] = None
    max: Optional[float] = None
    unit: Optional[str] = None

    def message(self) -> Dict[str, Any]:
        d: Dict[str, Any] = {"name": self.name, "value": self.value}
        if self.min is not None:
            d["min"] = self.min
        if self.max is not None:
            d["max"] = self.max
        if self.unit is not None:
            d["unit"] = self.unit
        return d


@dataclass
class Measurement:
    """A measurement with more than its value: ``status`` ``"ok"`` (default), ``"degraded"``
    (usable, lower quality) or ``"error"`` (no usable value; ``y`` is ignored), a ``message``
    on the status, and the plant's own ``timestamp`` (s, any origin)."""

    y: Optional[float]
    status: str = "ok"
    message: Optional[str] = None
    timestamp: Optional[float] = None


@dataclass
class Session:
    """What smesc's ``accept`` said: the protocol in use, the input names in the order of every
    ``inputs`` array to come, the sample period, the pacing (``"realtime"`` or
    ``"lockstep"``) and how long smesc waits for each measurement."""

    protocol: int
    inputs: List[str]
    sample_period_s: float
    pacing: str
    reply_timeout_s: float
    controller: Optional[str] = None


@dataclass
class Outcome:
    """How a session ended: ``ended`` is ``"stopped"`` (smesc sent ``stop``), ``"closed"``
    (smesc's side ended without a stop: the inputs were left as they were), ``"refused"`` (no
    protocol version in common) or ``"bye"`` (the plant left). ``stop_inputs`` and
    ``stop_reason`` are the stop's, ``inputs`` the plant's inputs at the end, ``samples`` the
    samples answered."""

    ended: str
    inputs: List[float]
    samples: int = 0
    stop_inputs: Optional[List[float]] = None
    stop_reason: Optional[str] = None
    session: Optional[Session] = None
    log: List[str] = field(default_factory=list)


Measure = Callable[..., Union[float, int, None, Measurement]]


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class Plant:
    """A plant speaking the protocol: its inputs, how it measures, what it does on stop.

    ``measure(x)`` (or ``measure(x, t)`` with ``pass_time=True``, ``t`` being the sample's time
    on the controller's clock) applies the inputs ``x`` (a list of floats, in the order of
    ``names``) and returns the measurement. ``on_stop(x, reason)`` applies the inputs smesc
    leaves the plant at; without it the stop's inputs are only recorded (in
    :class:`Outcome`). ``lower``/``upper`` (one per input, ``None`` for an open side) are the
    plant's safe range: smesc clamps every input it sends into it.

    :meth:`handle` is the protocol itself, one message in and at most one answer out; the
    ``serve_*`` methods carry it over streams or TCP.
    """

    def __init__(
        self,
        measure: Measure,
        inputs: Sequence[float],
        names: Optional[Sequence[str]] = None,
        *,
        lower: Optional[Sequence[Optional[float]]] = None,
        upper: Optional[Sequence[Optional[float]]] = None,
        units: Optional[Sequence[Optional[str]]] = None,
        name: Optional[str] = None,
        description: Optional[str] = None,
        measurement: Optional[Dict[str, str]] = None,
        on_stop: Optional[Callable[[List[float], str], None]] = None,
        pass_time: bool = False,
        log: Optional[IO[str]] = None,
    ) -> None:
        values = [float(v) for v in inputs]
        n = len(values)
        if n == 0:
            raise ValueError("a plant has at least one input")
        names = list(names) if names is not None else [f"x{i + 1}" for i in range(n)]

        def per_input(v: Optional[Sequence[Any]], what: str) -> List[Any]:
            if v is None:
                return [None] * n
            v = list(v)
            if len(v) != n:
                raise ValueError(f"{what} has {len(v)} entries, the plant has {n} inputs")
            return v

        names = per_input(names, "names")
        lows, highs, unit_list = (
            per_input(lower, "lower"),
            per_input(upper, "upper"),
            per_input(units, "units"),
        )
        self.inputs: List[Input] = []
        for i, (nm, v, lo, hi, u) in enumerate(zip(names, values, lows, highs, unit_list)):
            if not isinstance(nm, str) or not nm:
                raise ValueError(f"input {i}: the name must be a non-empty string, got {nm!r}")
            if not math.isfinite(v):
                raise ValueError(f"input {nm!r}: the value {v} is not finite")
            for side, b in (("lower", lo), ("upper", hi)):
                if b is not None and not (_finite(b)):
                    raise ValueError(f"input {nm!r}: the {side} bound {b!r} is not a finite number")
            if lo is not None and hi is not None and lo > hi:
                raise ValueError(f"input {nm!r}: lower bound {lo} > upper bound {hi}")
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                raise ValueError(f"input {nm!r}: the value {v} is outside its bounds [{lo}, {hi}]")
            self.inputs.append(
                Input(nm, v, None if lo is None else float(lo), None if hi is None else float(hi), u)
            )
        if len({i.name for i in self.inputs}) != n:
            raise ValueError(f"input names must be unique, got {names}")
        self.measure = measure
        self.on_stop = on_stop
        self.pass_time = pass_time
        self.name = name
        self.description = description
        self.measurement_info = measurement
        self.log_stream = log if log is not None else sys.stderr
        self.x: List[float] = values
        self._reset()

    # -- state -----------------------------------------------------------------------------

    def _reset(self) -> None:
        self.session: Optional[Session] = None
        self._hello_done = False
        self._order: Optional[List[int]] = None
        self.samples = 0
        self.stop_inputs: Optional[List[float]] = None
        self.stop_reason: Optional[str] = None
        self.logged: List[str] = []

    def log(self, text: str) -> None:
        """Writes a line to the plant's log (stderr by default), never to the protocol."""
        self.logged.append(text)
        try:
            print(f"plant: {text}", file=self.log_stream, flush=True)
        except (OSError, ValueError):
            pass

    @property
    def names(self) -> List[str]:
        return [i.name for i in self.inputs]

    # -- the protocol ----------------------------------------------------------------------

    def hello(self) -> Dict[str, Any]:
        """The plant's ``hello``, with its inputs as they are now."""
        inputs = []
        for spec, v in zip(self.inputs, self.x):
            inputs.append(Input(spec.name, v, spec.min, spec.max, spec.unit).message())
        msg: Dict[str, Any] = {"type": "hello", "protocol": PROTOCOL_VERSION, "inputs": inputs}
        if self.name is not None:
            msg["name"] = self.name
        if self.description is not None:
            msg["description"] = self.description
        if self.measurement_info is not None:
            msg["measurement"] = dict(self.measurement_info)
        return msg

    def handle(self, msg: Any) -> Optional[Dict[str, Any]]:
        """Answers one message from smesc (a decoded JSON object). Returns the answer, or
        ``None`` when there is none (a message this version does not define is logged and
        ignored). Raises :class:`_Done` when the session is over."""
        if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
            self.log(f"ignored a line that is not a message: {msg!r:.200}")
            return None
        kind = msg["type"]
        if kind == "hello":
            versions = msg.get("versions")
            if not isinstance(versions, list) or PROTOCOL_VERSION not in [
                v for v in versions if isinstance(v, int) and not isinstance(v, bool)
            ]:
                answer = {
                    "type": "error",
                    "message": f"this plant speaks protocol version {PROTOCOL_VERSION} only; "
                    f"smesc offered {versions!r}",
                }
                raise _Done("refused", answer)
            self._hello_done = True
            return self.hello()
        if kind == "accept":
            return self._accept(msg)
        if kind == "sample":
            return self._sample(msg)
        if kind == "stop":
            return self._stop(msg)
        self.log(f"ignored a message of unknown type {kind!r}")
        return None

    def _accept(self, msg: Dict[str, Any]) -> Dict[str, Any]:
        if msg.get("protocol") != PROTOCOL_VERSION:
            return {
                "type": "error",
                "message": f"accept names protocol {msg.get('protocol')!r}; "
                f"this plant speaks {PROTOCOL_VERSION}",
            }
        names = msg.get("inputs", self.names)
        if not isinstance(names, list) or sorted(map(str, names)) != sorted(self.names) or len(
            names
        ) != len(self.names):
            return {
                "type": "error",
                "message": f"accept names the inputs {names!r}; this plant's are {self.names!r}",
            }
        order = [self.names.index(nm) for nm in names]
        self._order = None if order == list(range(len(order))) else order

        def num(key: str, default: float) -> float:
            v = msg.get(key, default)
            return float(v) if _finite(v) else default

        self.session = Session(
            protocol=PROTOCOL_VERSION,
            inputs=[str(nm) for nm in names],
            sample_period_s=num("sample_period_s", math.nan),
            pacing=str(msg.get("pacing", "lockstep")),
            reply_timeout_s=num("reply_timeout_s", math.nan),
            controller=msg.get("controller") if isinstance(msg.get("controller"), str) else None,
        )
        return {"type": "ready"}

    def _inputs_of(self, msg: Dict[str, Any]) -> List[float]:
        """The message's inputs in the plant's order; ``ValueError`` with the reason."""
        raw = msg.get("inputs")
        if not isinstance(raw, list) or not all(_finite(v) for v in raw):
            raise ValueError(f"`inputs` must be an array of finite numbers, got {raw!r:.200}")
        if len(raw) != len(self.inputs):
            raise ValueError(
                f"`inputs` has {len(raw)} numbers, the plant has {len(self.inputs)} inputs"
            )
        x = [float(v) for v in raw]
        if self._order is not None:
            mine = [0.0] * len(x)
            for pos, idx in enumerate(self._order):
                mine[idx] = x[pos]
            x = mine
        return x

    def _sample(self, msg: Dict[str, Any]) -> Optional[Dict[str, Any]]:
        seq = msg.get("seq")
        if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
            self.log(f"ignored a sample without a valid seq: {msg!r:.200}")
            return None
        answer: Dict[str, Any] = {"type": "measurement", "seq": seq}
        try:
            x = self._inputs_of(msg)
        except ValueError as e:
            self.log(f"sample {seq}: {e}")
            answer.update(y=None, status="error", message=str(e))
            return answer
        self.x = x
        t = msg.get("t")
        try:
            result = self.measure(x, float(t) if _finite(t) else math.nan) if self.pass_time else self.measure(x)
        except (PlantError, Bye):
            raise
        except SampleError as e:
            answer.update(y=None, status="error", message=str(e) or "no measurement")
            self.samples += 1
            return answer
        except Exception as e:  # a plant's own failure is one missing sample, logged
            self.log(f"sample {seq}: measure raised:\n{traceback.format_exc().rstrip()}")
            answer.update(y=None, status="error", message=f"{type(e).__name__}: {e}")
            self.samples += 1
            return answer
        self.samples += 1
        if isinstance(result, Measurement):
            if result.status not in _STATUSES:
                raise ValueError(
                    f"Measurement.status must be one of {_STATUSES}, got {result.status!r}"
                )
            answer["y"] = _y(result.y)
            if result.status != "ok":
                answer["status"] = result.status
            if result.message is not None:
                answer["message"] = str(result.message)
            if result.timestamp is not None and _finite(result.timestamp):
                answer["timestamp"] = float(result.timestamp)
        else:
            answer["y"] = _y(result)
        return answer

    def _stop(self, msg: Dict[str, Any]) -> Dict[str, Any]:
        reason = msg.get("reason")
        reason = reason if isinstance(reason, str) else ""
        try:
            x = self._inputs_of(msg)
        except ValueError as e:
            self.log(f"stop: {e}; the inputs are left as they are")
            x = list(self.x)
        self.stop_inputs, self.stop_reason = list(x), reason
        if self.on_stop is not None:
            try:
                self.on_stop(list(x), reason)
            except Bye:
                raise
            except Exception:
                self.log(f"on_stop raised:\n{traceback.format_exc().rstrip()}")
        self.x = list(x)
        raise _Done("stopped", {"type": "stopped"})

    # -- transports ------------------------------------------------------------------------

    def serve_streams(self, rd: IO[bytes], wr: IO[bytes]) -> Outcome:
        """One session over binary streams: reads smesc's lines from ``rd``, writes the
        answers to ``wr`` (flushed after each line)."""
        self._reset()

        def send(msg: Dict[str, Any]) -> None:
            line = json.dumps(msg, allow_nan=False, separators=(",", ":")) + "\n"
            wr.write(line.encode("utf-8"))
            wr.flush()

        ended = "closed"
        try:
            for line in _lines(rd, self.log):
                try:
                    msg = json.loads(line)
                except ValueError as e:
                    self.log(f"ignored a line that is not JSON ({e}): {line[:200]!r}")
                    continue
                try:
                    answer = self.handle(msg)
                except _Done as done:
                    send(done.answer)
                    ended = done.ended
                    break
                except PlantError as e:
                    send({"type": "error", "message": str(e) or "plant error"})
                    continue
                except Bye as e:
                    send({"type": "bye", "reason": str(e) or "the plant leaves"})
                    ended = "bye"
                    break
                if answer is not None:
                    send(answer)
        except KeyboardInterrupt:
            with contextlib.suppress(OSError, ValueError):
                send({"type": "bye", "reason": "interrupted"})
            ended = "bye"
        except (BrokenPipeError, ConnectionError):
            ended = "closed"
        return Outcome(
            ended=ended,
            inputs=list(self.x),
            samples=self.samples,
            stop_inputs=self.stop_inputs,
            stop_reason=self.stop_reason,
            session=self.session,
            log=list(self.logged),
        )

    def serve_stdio(self) -> Outcome:
        """One session on stdin/stdout; ``print`` goes to stderr meanwhile."""
        rd, wr = sys.stdin.buffer, sys.stdout.buffer
        with contextlib.redirect_stdout(sys.stderr):
            return self.serve_streams(rd, wr)

    def serve_tcp(
        self,
        port: int = 0,
        host: str = "127.0.0.1",
        *,
        sessions: int = 1,
        accept_timeout: Optional[float] = None,
        on_listen: Optional[Callable[[int], None]] = None,
    ) -> List[Outcome]:
        """Listens on ``host:port`` (port 0: a free one) and serves ``sessions`` sessions one
        after another; the inputs carry over from one to the next. ``on_listen(port)`` is
        called once listening (by default the port is printed on stdout). ``accept_timeout``
        bounds each wait for smesc to connect (``socket.timeout`` when it passes)."""
        outcomes: List[Outcome] = []
        with socket.create_server((host, port)) as server:
            bound = server.getsockname()[1]
            if on_listen is None:
                print(bound, flush=True)
            else:
                on_listen(bound)
            server.settimeout(accept_timeout)
            for _ in range(sessions):
                conn, _addr = server.accept()
                conn.settimeout(None)
                with conn, conn.makefile("rb") as rd, conn.makefile("wb") as wr:
                    outcome = self.serve_streams(rd, wr)
                outcomes.append(outcome)
                if outcome.ended == "bye":
                    break
        return outcomes


class _Done(Exception):
    """The session ends after sending ``answer``."""

    def __init__(self, ended: str, answer: Dict[str, Any]) -> None:
        super().__init__(ended)
        self.ended = ended
        self.answer = answer


def _y(v: Any) -> Optional[float]:
    """A measurement as JSON: a finite number, or ``null``."""
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _lines(rd: IO[bytes], log: Callable[[str], None]):
    """The lines of ``rd`` as text without their newline: at most ``MAX_LINE_BYTES`` each (a
    longer one is skipped up to its newline without being stored), blank lines skipped, a
    partial line at the end discarded."""
    while True:
        chunk = rd.readline(MAX_LINE_BYTES + 2)
        if not chunk:
            return
        if not chunk.endswith(b"\n"):
            if len(chunk) <= MAX_LINE_BYTES + 1:
                # The end of the stream, in the middle of a line.
                if chunk.strip():
                    log("discarded a partial line at the end of the input")
                return
            # Too long: skip the rest of it.
            while True:
                more = rd.readline(MAX_LINE_BYTES + 2)
                if not more or more.endswith(b"\n"):
                    break
            log(f"skipped a line over {MAX_LINE_BYTES} bytes")
            if not more:
                return
            continue
        line = chunk[:-1]
        if line.endswith(b"\r"):
            line = line[:-1]
        if len(line) > MAX_LINE_BYTES:
            log(f"skipped a line over {MAX_LINE_BYTES} bytes")
            continue
        if not line.strip():
            continue
        try:
            yield line.decode("utf-8")
        except UnicodeDecodeError:
            log("skipped a line that is not UTF-8")


def serve(
    measure: Measure,
    inputs: Sequence[float],
    names: Optional[Sequence[str]] = None,
    *,
    tcp: Optional[int] = None,
    host: str = "127.0.0.1",
    sessions: int = 1,
    accept_timeout: Optional[float] = None,
    on_listen: Optional[Callable[[int], None]] = None,
    **plant: Any,
) -> Outcome:
    """Serves a plant whose ``measure(x)`` applies the inputs and returns the measurement.

    ``inputs`` are the plant's inputs now (the loop starts from them), ``names`` their names
    (``x1, x2, ...`` by default). Without ``tcp`` the session runs on stdin/stdout; with
    ``tcp=PORT`` the plant listens on ``host:PORT`` (0: a free port, printed on stdout unless
    ``on_listen`` is given) for ``sessions`` sessions. Other keyword arguments go to
    :class:`Plant` (``lower``, ``upper``, ``units``, ``name``, ``description``,
    ``measurement``, ``on_stop``, ``pass_time``, ``log``). Returns the last session's
    :class:`Outcome`.
    """
    p = Plant(measure, inputs, names, **plant)
    if tcp is None:
        return p.serve_stdio()
    outcomes = p.serve_tcp(
        tcp, host, sessions=sessions, accept_timeout=accept_timeout, on_listen=on_listen
    )
    return outcomes[-1]
