#!/usr/bin/env python3
"""Fails if the Python wheel's build would compile a dependency again after the test build.

`scripts/test.sh` builds the wheel (`smesc-py` with the feature `reuse-test-build`, dev profile)
after `cargo test --workspace`. The two share every compiled dependency only if each one has
the same features, profile settings and dependencies in both builds; `reuse-test-build` turns
on the features the test build has. When a dependency changes, the lists in
crates/smesc-py/Cargo.toml may no longer match, and the wheel then compiles much of the
workspace again (68 crates, about 5 minutes on two cores, instead of 4).

This compares the two builds' unit graphs (`cargo +nightly ... --unit-graph`, an unstable
option: without a nightly toolchain, a warning and exit 0) and lists every unit of the wheel's
build, other than the extension module and PyO3's crates (their build script reads the Python
interpreter's configuration), that the test build does not have, with the features that differ.

Exit 1 when there is one; 0 otherwise.
"""
import json
import subprocess
import sys

# Rebuilt for the wheel whatever the features: PyO3's build scripts read the interpreter's
# configuration from the environment maturin sets.
EXPECTED = {"smesc-py", "pyo3", "pyo3-ffi", "pyo3-macros", "pyo3-macros-backend", "numpy"}


def unit_graph(args):
    cmd = ["cargo", "+nightly", *args, "-Z", "unstable-options", "--unit-graph"]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return None, done.stderr.strip().splitlines()[-1:] or ["(no message)"]
    return json.loads(done.stdout)["units"], None


def keys(units):
    """A key per unit: its package, target, mode, features, platform, profile settings and,
    recursively, its dependencies' keys."""
    memo = {}

    def key(i):
        if i in memo:
            return memo[i]
        u = units[i]
        p = u["profile"]
        profile = tuple(sorted((k, json.dumps(v, sort_keys=True)) for k, v in p.items() if k != "name"))
        deps = tuple(sorted(key(d["index"]) for d in u["dependencies"]))
        memo[i] = hash(
            (
                u["pkg_id"],
                u["target"]["name"],
                tuple(u["target"]["kind"]),
                u["mode"],
                tuple(sorted(u["features"])),
                u["platform"],
                profile,
                deps,
            )
        )
        return memo[i]

    return [key(i) for i in range(len(units))]


def package(unit):
    """`name` of a unit's package id (`registry+...#name@1.2.3` or `path+file:///.../name#0.1.0`)."""
    pid = unit["pkg_id"]
    tail = pid.rsplit("#", 1)[-1]
    if "@" in tail:
        return tail.split("@", 1)[0]
    return pid.split("#", 1)[0].rstrip("/").rsplit("/", 1)[-1]


def main():
    nightly = subprocess.run(["cargo", "+nightly", "--version"], capture_output=True, check=False)
    if nightly.returncode != 0:
        print("warning: wheel-reuse: no nightly toolchain for --unit-graph; not checked", file=sys.stderr)
        return 0
    wheel, err = unit_graph(["build", "-p", "smesc-py", "--lib", "--features", "reuse-test-build"])
    test, err2 = unit_graph(["test", "--workspace", "--no-run"])
    if wheel is None or test is None:
        print(f"wheel-reuse: cargo failed: {(err or err2)[0]}", file=sys.stderr)
        return 1
    have = set(keys(test))
    causes, follows = [], []
    for u, k in zip(wheel, keys(wheel)):
        if k in have or package(u) in EXPECTED:
            continue
        name = f"{package(u)} ({u['target']['name']}, {u['mode']})"
        ours = set(u["features"])
        same = [
            set(t["features"])
            for t in test
            if t["pkg_id"] == u["pkg_id"] and t["target"]["name"] == u["target"]["name"]
        ]
        if ours in same:
            follows.append(name)
            continue
        diffs = [
            " ".join(["+" + f for f in sorted(t - ours)] + ["-" + f for f in sorted(ours - t)])
            for t in same
        ]
        causes.append(f"{name}: the test build's features differ by {' or '.join(diffs) or 'nothing: no such unit there'}")
    if causes or follows:
        print(
            "the wheel's build compiles these again after the test build; add to the feature "
            "`reuse-test-build` of crates/smesc-py/Cargo.toml what the test build turns on:",
            file=sys.stderr,
        )
        for c in causes:
            print("  " + c, file=sys.stderr)
        if follows:
            print(f"and, with the same features but a dependency above: {', '.join(follows)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
