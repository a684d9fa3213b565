#!/usr/bin/env python3
"""Compares two experiments' per-run records (runs.jsonl of `halo experiment`) run by run.

Runs are matched by key (mission, planner, seed, start). A run is the same when every field
both records have, but the machine-dependent ones (wall time), is equal; for the others the script prints what
changed: success, mean CR, time, path length, explored area, per-task results.

Usage: python3 scripts/compare-runs.py OLD/runs.jsonl NEW/runs.jsonl [--tolerance 1e-9]
Exit status 0 either way; the summary line says how many runs differ.
"""

import argparse
import json
import sys

MACHINE_DEPENDENT = {"wall_time_s"}


def load(path):
    runs = {}
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as e:
                sys.exit(f"{path}:{n}: not JSON: {e}")
            runs[record["key"]] = record
    return runs


def differences(old, new, tolerance, prefix=""):
    """(field, old, new) for every field that differs beyond `tolerance`."""
    out = []
    for field in sorted(set(old) | set(new)):
        if field in MACHINE_DEPENDENT:
            continue
        if (field in old) != (field in new):
            # A field one version does not write (a newer record's addition) is no change
            # in the run itself.
            continue
        a, b = old.get(field), new.get(field)
        name = f"{prefix}{field}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, tolerance, name + ".")
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for i, (x, y) in enumerate(zip(a, b)):
                if isinstance(x, dict) and isinstance(y, dict):
                    out += differences(x, y, tolerance, f"{name}[{i}].")
                elif x != y:
                    out.append((f"{name}[{i}]", x, y))
        elif isinstance(a, float) and isinstance(b, float):
            if abs(a - b) > tolerance * max(1.0, abs(a), abs(b)):
                out.append((name, a, b))
        elif a != b:
            out.append((name, a, b))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--tolerance", type=float, default=1e-9)
    args = parser.parse_args()
    old, new = load(args.old), load(args.new)
    common = sorted(set(old) & set(new))
    changed = 0
    for key in common:
        diff = differences(old[key], new[key], args.tolerance)
        if diff:
            changed += 1
            print(f"{key}:")
            for field, a, b in diff[:8]:
                print(f"  {field}: {a} -> {b}")
            if len(diff) > 8:
                print(f"  ... {len(diff) - 8} more fields")
    only_old = len(set(old) - set(new))
    only_new = len(set(new) - set(old))
    print(
        f"{len(common)} runs in both: {len(common) - changed} the same, {changed} differ"
        f" ({only_old} only in {args.old}, {only_new} only in {args.new})"
    )


if __name__ == "__main__":
    main()
