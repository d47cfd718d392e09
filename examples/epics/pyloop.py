#!/usr/bin/env python3
"""Extremum seeking on the simulated beamline from Python alone: smesc's controller behind
ask/tell, Channel Access through caproto.

    python3 examples/epics/pyloop.py examples/epics/beamline.toml --prefix SIM: --out out/epics \\
        --lower -1.0 -0.8 --upper 0.95 0.72 --max-rate 0.8 --on-stop best

The loop starts from the magnets' current setpoints, takes the scenario's t_end / dt samples in
lockstep (or `--samples`), and stops early after `--max-faults` failed samples in a row (the IOC
is gone) or on Ctrl-C. On every stop the magnets are put to the configured input: `last`, `best`
(the input of the best signal measured) or `initial`. Every sample is appended to DIR/trace.csv
as it happens (smesc's trace columns and a `fault` column) and flushed; DIR/summary.json is
written at the stop. While it runs it prints a line every `--progress` seconds (0: none): the
samples taken, the sample's time t, the last signal and the best one with its input.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import smesc  # noqa: E402
import smesc.plant as sp  # noqa: E402
from caplant import CaPlant, Progress, check_loopback_only  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--prefix", default="SIM:")
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, help="default: the scenario's t_end / dt")
    ap.add_argument("--lower", type=float, nargs="+")
    ap.add_argument("--upper", type=float, nargs="+")
    ap.add_argument("--max-rate", type=float, nargs="+")
    ap.add_argument("--on-stop", choices=["last", "best", "initial"], default="best")
    ap.add_argument("--max-faults", type=int, default=3, help="failed samples in a row")
    ap.add_argument("--settle", type=float, default=0.01)
    ap.add_argument("--timeout", type=float, default=0.5)
    ap.add_argument("--progress", type=float, default=1.0, help="s between progress lines")
    args = ap.parse_args()

    check_loopback_only()
    plant = CaPlant(args.prefix, settle=args.settle, timeout=args.timeout, max_failures=0)
    x0, lo, hi, _units = plant.current()
    n = len(x0)

    def per_input(v, default):
        if v is None:
            return default
        if len(v) not in (1, n):
            raise SystemExit(f"give one bound for every input or one per input ({n})")
        return v * n if len(v) == 1 else v

    # The plant's own limits and the configured bounds: the tighter of the two.
    lower = [max(a, b) for a, b in zip(lo, per_input(args.lower, lo))]
    upper = [min(a, b) for a, b in zip(hi, per_input(args.upper, hi))]
    # The loop starts from the plant's setpoints, not from the scenario's x0.
    controller = smesc.Controller.from_scenario(
        args.scenario, {"plant.x0": x0}, lower=lower, upper=upper,
        max_rate=per_input(args.max_rate, None),
    )
    opt = smesc.AskTell(controller)
    samples = args.samples or round(_t_end(args.scenario) / controller.dt)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = (
        ["t", "y", "r", "e"] + [f"x{i + 1}" for i in range(n)] + [f"u{i + 1}" for i in range(n)]
        + [controller.signal_name, "direction", "fault"]
    )
    interrupted = []
    signal.signal(signal.SIGTERM, lambda *_: interrupted.append("SIGTERM"))
    signal.signal(signal.SIGINT, lambda *_: interrupted.append("SIGINT"))

    faults, in_a_row, reason, taken = {}, 0, "end", 0
    progress = Progress(args.progress, sys.stdout, "pyloop", total=samples, goal=controller.goal)
    print(f"pyloop: {samples} samples at dt = {controller.dt} s from "
          f"({', '.join(f'{v:.4f}' for v in x0)}), {controller.method} ESC", flush=True)
    started = time.time()
    with open(out / "trace.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        f.flush()
        for k in range(samples):
            if interrupted:
                reason = "interrupted"
                break
            x = opt.ask()
            fault = ""
            try:
                y = plant.measure(x.tolist()).y
            except sp.SampleError as e:
                y, fault = None, "timeout"
                print(f"pyloop: sample {k}: {e}", file=sys.stderr)
            step = opt.tell(y)
            taken = k + 1
            progress.update(k * controller.dt, y, x.tolist())
            w.writerow(
                [repr(k * controller.dt), repr(math.nan if y is None else y),
                 repr(step.reference), repr(step.e)]
                + [repr(v) for v in x.tolist()] + [repr(v) for v in controller.u.tolist()]
                + [repr(step.signal), step.direction + 1, fault]
            )
            f.flush()
            if fault:
                faults[fault] = faults.get(fault, 0) + 1
                in_a_row += 1
                if in_a_row >= args.max_faults:
                    reason = "faults"
                    break
            else:
                in_a_row = 0

    left_at = {
        "last": controller.x.tolist(),
        "best": (opt.best_x if opt.best_x is not None else controller.x0).tolist(),
        "initial": controller.x0.tolist(),
    }[args.on_stop]
    try:
        plant.apply(left_at)
        applied, error = True, None
    except Exception as e:
        applied, error = False, str(e)
        print(f"pyloop: could not leave the plant at {left_at}: {e}", file=sys.stderr)
    summary = {
        "name": Path(args.scenario).stem,
        "method": controller.method,
        "n": n,
        "samples": taken,
        "dt": controller.dt,
        "stop_reason": reason,
        "x_final": controller.x.tolist(),
        "best_x": None if opt.best_x is None else opt.best_x.tolist(),
        "best_y": opt.best_y,
        "faults": faults,
        "on_stop": args.on_stop,
        "left_at": left_at,
        "left_applied": applied,
        "left_error": error,
        "lower": lower,
        "upper": upper,
        "max_rate": None if controller.max_rate is None else controller.max_rate.tolist(),
        "trace_rows": taken,
        "wall_time_s": time.time() - started,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"pyloop: stopped ({reason}) after {taken} samples in {summary['wall_time_s']:.1f} s, "
          f"best y = {opt.best_y}, magnets left at {left_at} ({args.on_stop}"
          f"{'' if applied else ', not applied'})", flush=True)
    plant.close()
    return 0 if reason == "end" else 3


def _t_end(scenario: str) -> float:
    try:
        import tomllib  # Python 3.11
    except ImportError:  # pragma: no cover
        import tomli as tomllib
    with open(scenario, "rb") as f:
        return float(tomllib.load(f)["t_end"])


if __name__ == "__main__":
    sys.exit(main())
