#!/usr/bin/env python3
"""Built-in against paraphrased CR per task (issue 21, step 6), from two experiments' runs.jsonl.

Usage: python3 scripts/paraphrase_report.py BUILTIN/runs.jsonl PARAPHRASED/runs.jsonl [--planners halo,gain]
                                           [--against OTHER/runs.jsonl]

The paraphrased experiment's missions are named `<builtin mission>-<style>` (as in
config/missions/paraphrases.toml); task i of a paraphrased mission is the builtin's task i.
Builtin runs count only at the seeds and start points the paraphrased runs have, so every
ratio compares the same worlds from the same places. Prints a Markdown table: per task and
planner, the builtin CR, each style's, their mean, and the mean over the builtin's, with a
95 % interval of that ratio from a seeded bootstrap over the (seed, start) places (a place's
builtin run and all its paraphrased runs are drawn together, so the interval is paired).
With --against (the same paraphrases under another `task_form`), also the paired difference
in task CR, PARAPHRASED minus OTHER, with a seeded bootstrap 95 % interval.
"""

import argparse
import json
import random
import sys
from collections import defaultdict


def load(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("builtin")
    ap.add_argument("paraphrased")
    ap.add_argument("--planners", default="halo,gain")
    ap.add_argument("--against")
    args = ap.parse_args()
    planners = args.planners.split(",")
    builtin = load(args.builtin)
    paraphrased = load(args.paraphrased)
    missions = {r["mission"] for r in builtin}

    # (builtin mission, planner, task index) -> style -> [cr]; and the (seed, start) pairs seen.
    para = defaultdict(lambda: defaultdict(list))
    para_at = defaultdict(lambda: defaultdict(list))  # key -> (seed, start) -> [cr]
    places = defaultdict(set)
    styles = []
    for r in paraphrased:
        base, _, style = r["mission"].rpartition("-")
        if base not in missions:
            sys.exit(f"{args.paraphrased}: mission {r['mission']!r} is not <builtin>-<style>")
        if style not in styles:
            styles.append(style)
        places[(base, r["planner"])].add((r["seed"], r["start"]))
        for i, t in enumerate(r["tasks"]):
            para[(base, r["planner"], i)][style].append(t["cr"])
            para_at[(base, r["planner"], i)][(r["seed"], r["start"])].append(t["cr"])
    base_cr = defaultdict(list)
    base_at = defaultdict(dict)  # key -> (seed, start) -> cr
    text = {}
    for r in builtin:
        if (r["seed"], r["start"]) not in places.get((r["mission"], r["planner"]), ()):
            continue
        for i, t in enumerate(r["tasks"]):
            base_cr[(r["mission"], r["planner"], i)].append(t["cr"])
            base_at[(r["mission"], r["planner"], i)][(r["seed"], r["start"])] = t["cr"]
            text[(r["mission"], i)] = t["text"]

    # Columns in one order whatever order the runs finished in.
    styles.sort()
    head = ["task", "planner", "runs", "builtin"] + styles + ["paraphrased", "ratio", "95 %"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    ratios = defaultdict(list)
    clear_losses = defaultdict(int)
    for key in sorted(para, key=lambda k: (k[0], k[2], planners.index(k[1]) if k[1] in planners else 99)):
        mission, planner, i = key
        if planner not in planners or key not in base_cr:
            continue
        b = mean(base_cr[key])
        per_style = [mean(para[key][s]) for s in styles]
        p = mean([cr for s in styles for cr in para[key][s]])
        ratio = p / b if b > 0 else float("nan")
        ratios[planner].append(ratio)
        low, high = ratio_interval(base_at[key], para_at[key])
        clear_losses[planner] += high < 0.9
        row = [f"{mission} #{i + 1}: {text[(mission, i)]}", planner, str(len(base_cr[key])), f"{b:.3f}"]
        row += [f"{x:.3f}" for x in per_style] + [f"{p:.3f}", f"{ratio:.2f}", f"{low:.2f}-{high:.2f}"]
        print("| " + " | ".join(row) + " |")
    print()
    for planner in planners:
        rs = [r for r in ratios[planner] if r == r]
        if rs:
            print(f"{planner}: paraphrased / builtin CR per task: mean {mean(rs):.2f}, "
                  f"min {min(rs):.2f}; tasks within 10 %: {sum(r >= 0.9 for r in rs)}/{len(rs)}; "
                  f"tasks whose whole interval is below 0.9: {clear_losses[planner]}")
    if args.against:
        paired(paraphrased, load(args.against), planners)


def ratio_interval(base_at, para_at, draws=2000):
    """95 % bootstrap interval of paraphrased / builtin CR, resampling the places both have."""
    places = sorted(base_at.keys() & para_at.keys())
    rng = random.Random(0)
    boots = []
    for _ in range(draws):
        drawn = rng.choices(places, k=len(places))
        b = mean([base_at[p] for p in drawn])
        p = mean([cr for q in drawn for cr in para_at[q]])
        boots.append(p / b if b > 0 else float("inf"))
    boots.sort()
    return boots[int(0.025 * draws)], boots[int(0.975 * draws) - 1]


def task_crs(records, planners):
    return {
        (r["key"], i): t["cr"]
        for r in records
        if r["planner"] in planners
        for i, t in enumerate(r["tasks"])
    }


def paired(records, other, planners):
    a, b = task_crs(records, planners), task_crs(other, planners)
    keys = sorted(a.keys() & b.keys())
    if not keys:
        sys.exit("--against: no task run in common")
    diff = [a[k] - b[k] for k in keys]
    rng = random.Random(0)
    boots = sorted(mean(rng.choices(diff, k=len(diff))) for _ in range(5000))
    print(f"\npaired over {len(keys)} task runs: mean CR {mean([a[k] for k in keys]):.3f} "
          f"against {mean([b[k] for k in keys]):.3f}, difference {mean(diff):+.3f} "
          f"(95 % interval {boots[125]:+.3f} to {boots[-126]:+.3f}); "
          f"higher in {sum(d > 1e-9 for d in diff)}, lower in {sum(d < -1e-9 for d in diff)}, "
          f"equal in {sum(abs(d) <= 1e-9 for d in diff)}")


if __name__ == "__main__":
    main()
