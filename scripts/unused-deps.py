#!/usr/bin/env python3
"""Fails if a crate under crates/ declares a dependency its code never names.

For each Cargo.toml under crates/ (the fuzz crates included), every entry of `[dependencies]`
and `[dev-dependencies]` must be named (as `name::`, `use name`, `name!` or `extern crate name`,
with `-` read as `_`) somewhere in the crate's code: src/, the build script, tests/, benches/,
examples/ or fuzz_targets/. A dependency used only by its effect (a linked C library, a feature
switched on for another crate) or whose library has another name is listed, with the reason in a
comment, under the key cargo-machete reads:

    [package.metadata.cargo-machete]
    ignored = ["name"]

Exit 1 with one line per unused dependency; exit 0 when there is none.
"""
import os
import re
import sys
import tomllib


def sources(root, folders):
    """The text of every .rs file under the given folders of a crate."""
    out = []
    for sub in folders:
        base = os.path.join(root, sub)
        if os.path.isfile(base):
            with open(base, encoding="utf-8") as fh:
                out.append(fh.read())
            continue
        for folder, _, files in os.walk(base):
            for f in files:
                if f.endswith(".rs"):
                    with open(os.path.join(folder, f), encoding="utf-8") as fh:
                        out.append(fh.read())
    return "\n".join(out)


def named(text, crate):
    """Whether Rust code names the crate `crate` (its library name)."""
    pattern = r"(?<![\w:])(?:%s)(?:::|!|\s*;|\s+as\b|\s*\{)" % re.escape(crate)
    uses = re.search(pattern, text) or re.search(r"\bextern\s+crate\s+%s\b" % re.escape(crate), text)
    return uses is not None


def library_name(name):
    """The name code uses for a dependency: its key, with `-` as `_`."""
    return name.replace("-", "_")


def check(manifest):
    root = os.path.dirname(manifest)
    with open(manifest, "rb") as fh:
        cargo = tomllib.load(fh)
    ignored = set(
        cargo.get("package", {}).get("metadata", {}).get("cargo-machete", {}).get("ignored", [])
    )
    build = cargo.get("package", {}).get("build", "build.rs")
    text = sources(root, ["src", build, "tests", "benches", "examples", "fuzz_targets"])
    found = []
    for table in ("dependencies", "dev-dependencies"):
        for name in cargo.get(table, {}):
            if name in ignored:
                continue
            if not named(text, library_name(name)):
                found.append(f"{manifest}: [{table}] {name} is never named in the crate's code")
    return found


def main():
    crates = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates")
    problems = []
    for folder, dirs, files in os.walk(crates):
        dirs[:] = [d for d in dirs if d not in ("target", "corpus", "seeds", "artifacts")]
        if "Cargo.toml" in files:
            problems += check(os.path.join(folder, "Cargo.toml"))
    for p in sorted(problems):
        print(os.path.relpath(p.split(":")[0]) + ":" + p.split(":", 1)[1])
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
