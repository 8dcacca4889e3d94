#!/usr/bin/env python3
"""A procedural flat T-shirt for the garment demo (ours, no third-party data): one layer of cloth, OBJ in metres.

The T lies in the y = 0 plane (the garment files' y-up convention: x across, z along the body): a 0.25 m wide body
of 0.45 m and a 0.15 m band of sleeves across 0.55 m, on a grid of SPACING metres. Usage:
make_demo_garment.py OUT.obj [SPACING]
"""
import sys


def main(out, spacing):
    width, height = 0.55, 0.60
    nx, nz = round(width / spacing), round(height / spacing)

    def inside(i, k):  # cell (i, k) of the grid belongs to the T
        x, z = (i + 0.5) * spacing, (k + 0.5) * spacing
        return z >= 0.45 or abs(x - width / 2) <= 0.125

    index, verts, faces = {}, [], []

    def vertex(i, k):
        if (i, k) not in index:
            index[(i, k)] = len(verts) + 1
            verts.append((i * spacing, 0.0, k * spacing))
        return index[(i, k)]

    for k in range(nz):
        for i in range(nx):
            if inside(i, k):
                a, b, c, d = vertex(i, k), vertex(i + 1, k), vertex(i + 1, k + 1), vertex(i, k + 1)
                faces += [(a, b, c), (a, c, d)]
    with open(out, "w") as f:
        f.write("# mrf3d demo T-shirt (scripts/make_demo_garment.py)\n")
        f.writelines(f"v {x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in verts)
        f.writelines(f"f {a} {b} {c}\n" for a, b, c in faces)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 0.05)
