#!/usr/bin/env python3
"""Procedural shapes for the retrieval demo (ours, no third-party data): OUT/<category>/<name>.obj.

Four categories with seeded per-model variations of their proportions — box (cuboids), can (capped cylinders),
ring (tori), table (a top on four legs) — VARIANTS models each. Usage: make_demo_shapes.py OUT [VARIANTS] [SEED]
"""
import math
import os
import random
import sys


def box(cx, cy, cz, sx, sy, sz):
    v = [(cx + dx * sx / 2, cy + dy * sy / 2, cz + dz * sz / 2) for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)]
    q = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [t for a, b, c, d in q for t in ((a, b, c), (a, c, d))]
    return v, f


def cylinder(r, h, n=48, rings=12):
    v, f = [], []
    for k in range(rings + 1):
        for i in range(n):
            a = 2 * math.pi * i / n
            v.append((r * math.cos(a), r * math.sin(a), -h / 2 + h * k / rings))
    for k in range(rings):
        for i in range(n):
            a, b = k * n + i, k * n + (i + 1) % n
            f += [(a, b, b + n), (a, b + n, a + n)]
    for z, base, flip in ((-h / 2, 0, True), (h / 2, rings * n, False)):
        c = len(v)
        v.append((0, 0, z))
        for i in range(n):
            t = (c, base + i, base + (i + 1) % n)
            f.append((t[0], t[2], t[1]) if flip else t)
    return v, f


def torus(R, r, n=48, m=24):
    v = [((R + r * math.cos(b)) * math.cos(a), (R + r * math.cos(b)) * math.sin(a), r * math.sin(b))
         for i in range(n) for j in range(m) for a, b in [(2 * math.pi * i / n, 2 * math.pi * j / m)]]
    f = []
    for i in range(n):
        for j in range(m):
            a, b = i * m + j, i * m + (j + 1) % m
            c, d = ((i + 1) % n) * m + j, ((i + 1) % n) * m + (j + 1) % m
            f += [(a, c, d), (a, d, b)]
    return v, f


def merge(parts):
    v, f = [], []
    for pv, pf in parts:
        o = len(v)
        v += pv
        f += [(a + o, b + o, c + o) for a, b, c in pf]
    return v, f


def make(category, rng):
    u = rng.uniform
    if category == "box":
        return box(0, 0, 0, 1.0, u(0.4, 1.0), u(0.2, 0.9))
    if category == "can":
        return cylinder(u(0.25, 0.5), 1.0)
    if category == "ring":
        return torus(1.0, u(0.2, 0.45))
    if category == "table":
        w, d, h, t, leg = 1.0, u(0.5, 1.0), u(0.5, 0.9), u(0.04, 0.1), u(0.05, 0.1)
        parts = [box(0, 0, h, w, d, t)]
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(box(sx * (w / 2 - leg), sy * (d / 2 - leg), h / 2, leg, leg, h))
        return merge(parts)
    raise ValueError(category)


def main():
    out = sys.argv[1]
    variants = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    seed = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    for category in ("box", "can", "ring", "table"):
        os.makedirs(os.path.join(out, category), exist_ok=True)
        for k in range(variants):
            rng = random.Random(f"{seed}/{category}/{k}")
            v, f = make(category, rng)
            with open(os.path.join(out, category, f"{category}{k}.obj"), "w") as fh:
                fh.write(f"# mrf3d procedural demo shape ({category}, variant {k}, seed {seed})\n")
                fh.writelines(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v)
                fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)


if __name__ == "__main__":
    main()
