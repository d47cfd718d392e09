"""Every smesc method and Xopt's ExtremumSeekingGenerator on one orbit-steering problem.

Usage: python steering_compare.py PROBLEM.toml [--smesc PATH] [--methods a,b,...] [--no-xopt]

PROBLEM.toml is a suite problem file (benchmarks/steering-*.toml) whose scenario has
`kind = "steering"` with `distance = "orbit"`. The script

1. gets the problem's response matrix R, target b and optimum x* from
   `cargo run -p smesc-plants --example steering_matrix` (the numbers the plant uses, to the bit);
2. runs `smesc run` on the problem's scenario once per method (`--set controller.method=...`);
3. runs Xopt's ExtremumSeekingGenerator on f = ||R x - b||^2 + noise (minimized: the plant's
   y is -f) with the same evaluations (t_end / dt), the same noise standard deviation (its own
   draws, numpy's generator seeded with the scenario's noise seed), the same box and the
   scenario's bounded-ES gains (k = gain, oscillation_size, decay 1);
4. prints one Markdown table: evaluations until the orbit is within the scenario's tolerance
   for good (the suite's criterion; `-` if it never is), the final output y, the final distance
   ||x - x*|| and the final orbit distance ||R x - b||.

It runs in the environment of `crates/smesc-core/tests/xopt/requirements.txt` with
`xopt==2.6.5` installed `--no-deps` (scripts/test.sh makes it as target/xopt-venv).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "../../../.."))
METHODS = [
    "monitoring", "periodic-switching", "salamah-ozguner", "gradient", "newton",
    "monitoring-observer", "gradient-unit-vector", "newton-unit-vector", "bounded-es",
]


def scenario_text(problem_text):
    """The [scenario] part of a problem file as a scenario file."""
    out, inside = [], False
    for line in problem_text.splitlines():
        head = line.strip()
        if head.startswith("["):
            name = head.strip("[]").strip()
            if name == "scenario":
                inside = True
                continue
            if name.startswith("scenario."):
                inside = True
                out.append(line.replace("scenario.", "", 1))
                continue
            inside = False
            continue
        if inside:
            out.append(line)
    return "\n".join(out) + "\n"


def matrix(plant):
    cmd = ["cargo", "run", "-q", "-p", "smesc-plants", "--example", "steering_matrix", "--",
           str(plant["inputs"]), str(plant.get("seed", 1)), repr(float(plant.get("condition", 100.0)))]
    return json.loads(subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout)


def matvec(r, x):
    return [sum(a * b for a, b in zip(row, x)) for row in r]


def dist(a, b):
    return math.sqrt(sum((u - v) ** 2 for u, v in zip(a, b)))


def run_smesc(smesc, scenario_file, method, out):
    cmd = [smesc, "run", scenario_file, "--set", f"controller.method={method}", "--json",
           "--out", os.path.join(out, method)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 3):
        return None, p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"
    return json.loads(p.stdout), None


def run_xopt(m, evaluations, tol, std, seed, box, k, size):
    try:
        import torch  # noqa: F401
    except ImportError:
        sys.path.insert(0, os.path.join(HERE, "torch_standin"))
    import numpy as np
    import pandas as pd
    import xopt
    from xopt import VOCS
    from xopt.generators.sequential.extremumseeking import ExtremumSeekingGenerator

    r, b = np.array(m["r"]), np.array(m["b"])
    n = len(b)
    # zero-padded, so that VOCS's sorted variable names keep the correctors' order
    names = [f"x{i + 1:03d}" for i in range(n)]
    assert VOCS(variables={v: [0.0, 1.0] for v in names}, objectives={"f": "MINIMIZE"}).variable_names == names
    vocs = VOCS(variables={v: list(box) for v in names}, objectives={"f": "MINIMIZE"})
    gen = ExtremumSeekingGenerator(vocs=vocs, k=k, oscillation_size=size, decay_rate=1.0)
    rng = np.random.default_rng(seed)

    def f(x):
        d = r @ x - b
        return float(d @ d)

    def public_steps(x, steps):
        """The generator through its public API: add_data, generate."""
        g = ExtremumSeekingGenerator(vocs=vocs, k=k, oscillation_size=size, decay_rate=1.0)
        out = []
        for i in range(steps):
            g.add_data(pd.DataFrame([dict(zip(names, x), f=f(x))]))
            cand = g.generate(1)[0]
            x = np.array([cand[v] for v in names])
            out.append(x)
        return out

    def fast_step(g, x, measured, first):
        """One evaluation told and the next candidate asked, by the generator's own step
        (`_generate`) after the state update its `_add_data` makes, without the DataFrame
        bookkeeping of `add_data` (21 ms a step at 32 inputs)."""
        g._last_input = np.array(x, dtype=float)
        g._last_outcome = measured
        if first:
            g._i = 0
            g._amplitude = 1.0
        else:
            g._i += 1
        g.is_active = True
        cand = g._generate(False)[0]
        return np.array([cand[v] for v in names])

    # the fast path is the public one, to the last bit, over the first 50 steps
    check = public_steps(np.zeros(n), 50)
    g = ExtremumSeekingGenerator(vocs=vocs, k=k, oscillation_size=size, decay_rate=1.0)
    x = np.zeros(n)
    for i in range(50):
        x = fast_step(g, x, f(x), i == 0)
        assert np.array_equal(x, check[i]), f"step {i}: the fast path differs from add_data/generate"

    x = np.zeros(n)
    last_outside = None
    for i in range(evaluations):
        true = f(x)
        if not math.sqrt(true) < tol:
            last_outside = i
        measured = true + (rng.normal(0.0, std) if std > 0 else 0.0)
        if i + 1 < evaluations:
            x = fast_step(gen, x, measured, i == 0)
    reach = None if last_outside == evaluations - 1 else (0 if last_outside is None else last_outside + 1)
    return {
        "version": xopt.__version__,
        "reach": reach,
        "y_final": -f(x),
        "x_final": list(x),
        "orbit": math.sqrt(f(x)),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("problem")
    ap.add_argument("--smesc", default=os.path.join(ROOT, "target/debug/smesc"))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--no-xopt", action="store_true")
    a = ap.parse_args()
    text = open(a.problem).read()
    prob = tomllib.loads(text)
    sc = prob["scenario"]
    plant = sc["plant"]
    m = matrix(plant)
    x_star = m["x_star"]
    dt = sc.get("dt", 1e-4)
    evaluations = round(sc["t_end"] / dt)
    tol = sc.get("metrics", {}).get("tolerance", 0.1)
    noise = sc.get("noise", {})
    ctl = sc.get("controller", {})
    be = dict(ctl, **ctl.get("bounded-es", {}))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        file = os.path.join(tmp, "scenario.toml")
        with open(file, "w") as fh:
            fh.write(scenario_text(text))
        for method in a.methods.split(","):
            s, err = run_smesc(a.smesc, file, method, tmp)
            if s is None:
                rows.append((method, f"does not run: {err}", "", "", ""))
                continue
            reach = s.get("reach_time")
            steps = "-" if reach is None else f"{round(reach / dt)}"
            stop = "" if s.get("stop_reason") == "end" else f" ({s.get('stop_reason')})"
            rows.append((method, steps + stop, f"{s['y_final']:.4g}",
                         f"{dist(s['x_final'], x_star):.3f}",
                         f"{dist(matvec(m['r'], s['x_final']), m['b']):.4f}"))
    if not a.no_xopt:
        xo = run_xopt(m, evaluations, tol, noise.get("std", 0.0), noise.get("seed", 0),
                      (ctl.get("lower", -1.0), ctl.get("upper", 1.0)), be.get("gain", 2.0),
                      be.get("oscillation_size", 0.1))
        rows.append((f"Xopt {xo['version']} ExtremumSeekingGenerator",
                     "-" if xo["reach"] is None else str(xo["reach"]), f"{xo['y_final']:.4g}",
                     f"{dist(xo['x_final'], x_star):.3f}", f"{xo['orbit']:.4f}"))
    y0 = -sum(v * v for v in m["b"])
    print(f"{prob['problem']['name']}: {m['inputs']} inputs, {evaluations} evaluations, "
          f"y(0) = {y0:.4f}, orbit tolerance {tol} (|y| < {tol * tol:.4f}), noise std {noise.get('std', 0.0)}")
    print("| method | evaluations to within 10% | final y | final ‖x - x*‖ | final ‖R x - b‖ |")
    print("|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
