#!/usr/bin/env python3
"""Fails if the modules of any crate under crates/ use each other in a cycle.

A module is a top-level `mod` of a crate's src/ (a file, or a folder with its submodules); it
uses another when its code outside tests and comments names `crate::OTHER`. Exit 1 and the
cycles, one line each; exit 0 when there are none.
"""
import os
import re
import sys


def modules(src):
    """The top-level modules of one crate and the ones each uses."""
    uses = {}
    for folder, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            path = os.path.join(folder, f)
            parts = os.path.relpath(path, src)[:-3].split(os.sep)
            if parts[-1] in ("mod", "lib", "main"):
                parts = parts[:-1]
            if not parts:
                continue
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
            cut = text.find("#[cfg(test)]")
            if cut != -1:
                text = text[:cut]
            text = re.sub(r"//.*", "", text)
            named = set(re.findall(r"crate::(\w+)", text))
            for group in re.findall(r"crate::\{([^}]*)\}", text):
                named |= set(re.findall(r"(?:^|,)\s*(\w+)", group))
            uses.setdefault(parts[0], set()).update(named - {parts[0]})
    for m in uses:
        uses[m] &= set(uses)
    return uses


def cycles(uses):
    """The strongly connected sets of more than one module (Tarjan)."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(uses[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                found.append(sorted(part))

    for v in sorted(uses):
        if v not in index:
            visit(v)
    return found


def main():
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates")
    bad = []
    for crate in sorted(os.listdir(root)):
        src = os.path.join(root, crate, "src")
        if os.path.isdir(src):
            bad += [f"{crate}: {' <-> '.join(c)}" for c in cycles(modules(src))]
    for line in bad:
        print(f"module cycle in {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
