#!/usr/bin/env python3
"""A planner's ablations against the planner itself, run for run (issue 21: does language pay?).

Usage: python3 scripts/ablation_report.py REFERENCE/runs.jsonl --planner gain
                                          NAME=ABLATION/runs.jsonl [NAME=ABLATION/runs.jsonl ...]

An ablation is the same planner run with one config change (its records carry the same
planner name), so it cannot be merged into a Table II store beside the planner. Each of its
runs is paired with REFERENCE's run of --planner at the same mission, seed and start point;
a run with no partner is an error, so every difference compares the same worlds from the
same places. Prints a Markdown table: per mission, the reference's mean CR, each ablation's,
and the paired difference (ablation minus reference) with a seeded bootstrap 95 % interval,
the count of runs that gain and lose, and a two-sided sign test's p-value.
"""

import argparse
import json
import math
import random
import sys
from collections import defaultdict


def load(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def bootstrap(diffs, draws=4000, seed=21):
    rng = random.Random(seed)
    n = len(diffs)
    means = sorted(sum(rng.choice(diffs) for _ in range(n)) / n for _ in range(draws))
    return means[int(0.025 * draws)], means[int(0.975 * draws) - 1]


def sign_test(wins, losses):
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("reference")
    ap.add_argument("ablations", nargs="+", help="NAME=path/to/runs.jsonl")
    ap.add_argument("--planner", default="gain")
    args = ap.parse_args()
    reference = {
        (r["mission"], r["seed"], r["start"]): r["mean_cr"]
        for r in load(args.reference)
        if r["planner"] == args.planner
    }
    rows = defaultdict(dict)  # mission -> name -> [(ablation cr, reference cr)]
    names = []
    for spec in args.ablations:
        name, sep, path = spec.partition("=")
        if not sep:
            sys.exit(f"{spec!r}: expected NAME=path/to/runs.jsonl")
        names.append(name)
        for r in load(path):
            if r["planner"] != args.planner:
                continue
            key = (r["mission"], r["seed"], r["start"])
            if key not in reference:
                sys.exit(f"{path}: {key} has no {args.planner} run in {args.reference}")
            rows[r["mission"]].setdefault(name, []).append((r["mean_cr"], reference[key]))

    print(f"| mission | runs | {args.planner} | " + " | ".join(
        f"{n} | {n} - {args.planner} (95 %) | gain:loss | p" for n in names) + " |")
    print("|---|---|---|" + "---|---|---|---|" * len(names))
    for mission in sorted(rows):
        cells = []
        runs = None
        ref = None
        for name in names:
            pairs = rows[mission].get(name)
            if not pairs:
                cells.append("- | - | - | -")
                continue
            runs = len(pairs)
            ref = mean([b for _, b in pairs])
            diffs = [a - b for a, b in pairs]
            lo, hi = bootstrap(diffs)
            wins = sum(d > 1e-12 for d in diffs)
            losses = sum(d < -1e-12 for d in diffs)
            cells.append(
                f"{mean([a for a, _ in pairs]):.3f} | {mean(diffs):+.3f} ({lo:+.3f} to {hi:+.3f})"
                f" | {wins}:{losses} | {sign_test(wins, losses):.3g}"
            )
        print(f"| {mission} | {runs} | {ref:.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
