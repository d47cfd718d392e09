"""Runs Xopt's ExtremumSeekingGenerator on one problem and prints its trajectory as CSV.

Usage: python bounded_es_xopt.py STEPS K OSCILLATION_SIZE DECAY X0_1,X0_2,...

The problem: minimize f(x) = sum_i c_i (x_i - x*_i)^2 with c = (1, 2, 0.5, 1.5, ...) and
x*_i = 0.3 (-1)^i, every variable bounded to [-1, 1] (so Xopt's normalized coordinates are the
variables themselves). Row k is x_k and f(x_k): row 0 is the start, row k + 1 the candidate the
generator proposed after seeing rows 0..k. The same map is written in the Rust test.
"""
import os
import sys

try:
    import torch  # noqa: F401
except ImportError:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "torch_standin"))

import pandas as pd
import xopt
from xopt import VOCS
from xopt.generators.sequential.extremumseeking import ExtremumSeekingGenerator


def f(x):
    total = 0.0
    for i, xi in enumerate(x):
        c = (1.0, 2.0, 0.5, 1.5)[i % 4]
        target = 0.3 if i % 2 == 0 else -0.3
        total += c * (xi - target) ** 2
    return total


def main():
    steps = int(sys.argv[1])
    k = float(sys.argv[2])
    size = float(sys.argv[3])
    decay = float(sys.argv[4])
    x0 = [float(v) for v in sys.argv[5].split(",")]
    names = [f"x{i}" for i in range(len(x0))]
    vocs = VOCS(variables={n: [-1.0, 1.0] for n in names}, objectives={"f": "MINIMIZE"})
    gen = ExtremumSeekingGenerator(vocs=vocs, k=k, oscillation_size=size, decay_rate=decay)
    point = dict(zip(names, x0))
    point["f"] = f(x0)
    gen.add_data(pd.DataFrame([point]))
    print("# xopt " + xopt.__version__)
    print(",".join(names + ["f"]))
    rows = [x0 + [point["f"]]]
    for _ in range(steps):
        cand = gen.generate(1)[0]
        x = [cand[n] for n in names]
        value = f(x)
        rows.append(x + [value])
        gen.add_data(pd.DataFrame([dict(cand, f=value)]))
    for r in rows:
        print(",".join(repr(v) for v in r))


if __name__ == "__main__":
    main()
