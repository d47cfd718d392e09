#!/usr/bin/env python3
"""Times the whole `smesc run` process of the ch. 2.8 scenario against a C program of the same
loop (crates/smesc-bench/c/reference.c, gcc -O2), both as whole processes, alternating, in one
command; prints the median wall time of each and their ratio (C time / smesc time: 1.0 is as
fast as C), and the same for the CPU time (user + system), which a loaded machine disturbs less. With --rss, also the peak resident memory of one `smesc run` (/usr/bin/time -v).

    cargo build --release -p smesc-cli
    python3 crates/smesc-cli/scripts/run_vs_c.py --steps 2e7 --repeat 7
    python3 crates/smesc-cli/scripts/run_vs_c.py --steps 2e7 --repeat 7 --map builtin
    python3 crates/smesc-cli/scripts/run_vs_c.py --steps 1e9 --repeat 1 --rss --trace-format parquet
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]

MAIN_C = r"""
#include <stdio.h>
#include <stdlib.h>
double smesc_reference_run(double x1, double x2, long steps, double dt);
int main(int argc, char **argv) {
    long steps = (long)strtod(argv[1], NULL);
    printf("%.17g\n", smesc_reference_run(-1.5, -1.5, steps, 1e-4));
    return 0;
}
"""


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of one process, in s."""
    start = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - start
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{cmd[0]} exited {p.returncode}")
    return wall, usage.ru_utime + usage.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smesc", default=str(REPO / "target/release/smesc"))
    ap.add_argument("--steps", type=float, default=2e7)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--trace-format", default="csv", choices=["csv", "parquet"])
    ap.add_argument("--rss", action="store_true", help="also measure smesc's peak RSS")
    ap.add_argument(
        "--map", default="expression", choices=["expression", "builtin"],
        help="the scenario's map as its expression (as shipped) or as the built-in "
        "`map = \"rosenbrock\"`, the same function evaluated in Rust",
    )
    a = ap.parse_args()
    steps = int(a.steps)
    with tempfile.TemporaryDirectory(prefix="smesc-vs-c-") as tmp:
        tmp = Path(tmp)
        (tmp / "main.c").write_text(MAIN_C)
        c_exe = tmp / "c_reference"
        subprocess.run(["gcc", "-O2", "-o", str(c_exe), str(tmp / "main.c"),
                        str(REPO / "crates/smesc-bench/c/reference.c"), "-lm"], check=True)
        c_cmd = [str(c_exe), str(steps)]
        scenario = REPO / "scenarios/thesis-fig-2.8.toml"
        if a.map == "builtin":
            text = scenario.read_text()
            line = 'objective = "-(x1^2 + (x2 - x1^2)^2)"'
            assert line in text, f"{scenario} no longer holds {line}"
            scenario = tmp / "builtin.toml"
            scenario.write_text(text.replace(line, 'map = "rosenbrock"'))
        s_cmd = [a.smesc, "run", str(scenario),
                 "--set", f"t_end={steps * 1e-4!r}", "--trace-format", a.trace_format,
                 "--out", str(tmp / "out")]
        c_runs, s_runs = [], []
        for _ in range(a.repeat):
            c_runs.append(timed(c_cmd))
            s_runs.append(timed(s_cmd))
        c_times, s_times = [w for w, _ in c_runs], [w for w, _ in s_runs]
        c_med, s_med = statistics.median(c_times), statistics.median(s_times)
        c_cpu = statistics.median(c for _, c in c_runs)
        s_cpu = statistics.median(c for _, c in s_runs)
        rows = sum(1 for _ in open(tmp / "out/trace.csv")) - 1 if a.trace_format == "csv" else None
        print(f"steps {steps:.3g}, {a.repeat} alternating runs of each, median wall time:")
        print(f"  C loop process : {c_med:.3f} s  (all: {', '.join(f'{t:.3f}' for t in c_times)})")
        print(f"  smesc run      : {s_med:.3f} s  (all: {', '.join(f'{t:.3f}' for t in s_times)})"
              + (f", trace {rows} rows" if rows is not None else ""))
        print(f"  ratio C / smesc: {c_med / s_med:.2f}x by wall time, "
              f"{c_cpu / s_cpu:.2f}x by CPU time (C {c_cpu:.3f} s, smesc {s_cpu:.3f} s)")
        if a.rss:
            done = subprocess.run(["/usr/bin/time", "-v", *s_cmd], check=True,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            peak = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
            elapsed = re.search(r"Elapsed \(wall clock\) time.*: (\S+)", done.stderr)
            print(f"  smesc run peak RSS: {int(peak.group(1)) / 1024:.1f} MiB "
                  f"(wall {elapsed.group(1)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
