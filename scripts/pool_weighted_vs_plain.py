#!/usr/bin/env python3
"""Pooled paired comparison of the weighted and plain Hamming metrics over several `mrf3d eval garment` runs.

Usage: scripts/pool_weighted_vs_plain.py [--draws VARIANT] OUT1 [OUT2 ...]
Reads OUTk/captures.csv (columns error_plain_m, error_weighted_m) of every run, or with --draws the run's
result.json (`--calibration-draws`: per capture its plain error and its weighted error under VARIANT averaged over
the draws that tested it), and prints, over all their test captures: the mean of weighted − plain geodesic error, its 95 % percentile-bootstrap interval (4000 resamples, seeded)
and a two-sided sign test over the captures where the two differ. Standard library only.
"""
import csv
import json
import math
import random
import sys


def draw_diffs(d, variant):
    path = d.rstrip("/") + "/result.json"
    try:
        with open(path) as f:
            result = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"{path}: {e}")
    for v in result.get("calibration_draws", []):
        if v.get("variant") == variant:
            return [w - p for p, w in zip(v["capture_error_plain_m"], v["capture_error_weighted_m"])]
    sys.exit(f"{path}: no calibration_draws entry for variant {variant}")


def main(dirs, variant=None):
    diffs = []
    for d in dirs:
        if variant:
            diffs.extend(draw_diffs(d, variant))
            continue
        path = d.rstrip("/") + "/captures.csv"
        try:
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError as e:
            sys.exit(f"{path}: {e.strerror}")
        for line, row in enumerate(rows, start=2):
            try:
                diffs.append(float(row["error_weighted_m"]) - float(row["error_plain_m"]))
            except (KeyError, TypeError, ValueError):
                sys.exit(f"{path}:{line}: no numeric error_plain_m / error_weighted_m")
    if not diffs:
        sys.exit("no captures")
    n = len(diffs)
    rng = random.Random(1)
    means = sorted(sum(diffs[rng.randrange(n)] for _ in range(n)) / n for _ in range(4000))
    better = sum(x < 0 for x in diffs)
    worse = sum(x > 0 for x in diffs)
    m = better + worse
    tail = sum(math.comb(m, i) for i in range(min(better, worse) + 1)) / 2**m if m else 1.0
    print(f"{n} captures in {len(dirs)} runs: weighted - plain {100 * sum(diffs) / n:+.2f} cm, "
          f"95 % interval [{100 * means[100]:+.2f}, {100 * means[3899]:+.2f}] cm; "
          f"better {better}, worse {worse}, same {n - m}; sign test p = {min(1.0, 2 * tail):.3f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    variant = None
    if args[:1] == ["--draws"]:
        if len(args) < 2:
            sys.exit(__doc__)
        variant, args = args[1], args[2:]
    if not args:
        sys.exit(__doc__)
    main(args, variant)
