#!/usr/bin/env python3
"""An EPICS plant for smesc: the simulated beamline's PVs behind smesc's plant protocol.

    smesc loop examples/epics/beamline.toml \\
        --plant-cmd "python3 examples/epics/bridge.py --prefix SIM:"

The bridge announces the two steering-magnet setpoints with their current values and their
control limits (smesc starts from those values and never sends more than the limits), applies
each sample's inputs over Channel Access, and answers with the first beam-signal reading taken
after them (see caplant.py). On stop it puts the inputs smesc leaves the plant at.
`--record FILE` writes how the session ended (JSON: the stop's inputs and reason, whether they
were applied). With `--tcp PORT` it serves on 127.0.0.1 instead of stdin/stdout. Every
`--progress` seconds (0: never) it prints a line to stderr: the samples answered, the sample's
time t, the last signal and the best one with its input.

Channel Access must be confined to loopback (EPICS_CA_ADDR_LIST=127.0.0.1,
EPICS_CA_AUTO_ADDR_LIST=NO); the bridge refuses to start otherwise.
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import smesc.plant as sp  # noqa: E402
from caplant import CaPlant, Progress, check_loopback_only, end_process  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prefix", default="SIM:")
    ap.add_argument("--settle", type=float, default=0.01, help="the readback delay (s)")
    ap.add_argument("--timeout", type=float, default=0.5, help="bound of every CA wait (s)")
    ap.add_argument(
        "--max-failures", type=int, default=10,
        help="failed samples in a row after which the plant reports an error (0: never)",
    )
    ap.add_argument("--record", help="write how the session ended to this JSON file")
    ap.add_argument("--tcp", type=int, help="serve on 127.0.0.1:PORT (0: any, printed)")
    ap.add_argument("--progress", type=float, default=1.0, help="s between progress lines")
    args = ap.parse_args()

    check_loopback_only()
    plant = CaPlant(
        args.prefix, settle=args.settle, timeout=args.timeout, max_failures=args.max_failures
    )
    values, lower, upper, units = plant.current()
    stop = {}
    # stderr: stdout carries the protocol.
    progress = Progress(args.progress, sys.stderr, "bridge")

    def measure(x, t):
        try:
            m = plant.measure(x)
        except (sp.SampleError, sp.PlantError):
            progress.update(t, None, x)
            raise
        progress.update(t, m.y, x)
        return m

    def on_stop(x, reason):
        stop.update(inputs=x, reason=reason)
        try:
            plant.apply(x)
            stop["applied"] = True
        except Exception as e:
            stop.update(applied=False, error=str(e))
            print(f"bridge: could not leave the plant at {x}: {e}", file=sys.stderr)

    outcome = sp.serve(
        measure,
        values,
        plant.names,
        lower=lower,
        upper=upper,
        units=units,
        name="simulated beamline over EPICS",
        description="two steering magnets, a beam signal behind an aperture (caproto IOC)",
        measurement={"name": "SIGNAL", "unit": "arb", "description": "beam signal"},
        on_stop=on_stop,
        tcp=args.tcp,
        pass_time=True,
    )
    best = "-" if progress.best is None else f"{progress.best[0]:.4f} at {progress.best[1]}"
    print(f"bridge: session {outcome.ended} after {progress.samples} samples "
          f"({progress.failed} failed), best y = {best}", file=sys.stderr, flush=True)
    if args.record:
        Path(args.record).write_text(
            json.dumps({"ended": outcome.ended, "samples": outcome.samples, "stop": stop})
        )
    # No disconnect: its teardown can outlast the grace smesc gives a plant to exit, and a late
    # signal update logs a traceback on a channel being cleared.
    end_process(0)


if __name__ == "__main__":
    main()
