#!/usr/bin/env python3
"""Write an ASCII STL of a flat annulus in the plane z = Z: the hopper's bottom plate with its
central orifice, for LIGGGHTS's `fix mesh/surface` + `fix wall/gran mesh`.

    annulus_stl.py OUT.stl --inner R0 --outer R1 [--z 0] [--segments 96] [--band 1.0]

The inner edge (the orifice rim) is a regular polygon of `segments` sides, fine enough that its
largest radial deviation, R0 (1 - cos(pi/segments)), is far below a particle radius. The ring is
split radially into bands at most `band` wide, so that no triangle is very thin.
"""
import argparse
import math


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--inner", type=float, required=True, help="orifice radius")
    ap.add_argument("--outer", type=float, required=True, help="outer radius (>= cylinder radius)")
    ap.add_argument("--z", type=float, default=0.0)
    ap.add_argument("--segments", type=int, default=96, help="sides of the rim polygon")
    ap.add_argument("--band", type=float, default=1.0, help="largest radial width of a band")
    a = ap.parse_args()
    if not 0 < a.inner < a.outer:
        ap.error("need 0 < inner < outer")
    n = a.segments
    bands = max(1, math.ceil((a.outer - a.inner) / a.band))
    radii = [a.inner + (a.outer - a.inner) * k / bands for k in range(bands + 1)]

    def pt(r: float, k: int) -> tuple:
        t = 2 * math.pi * (k % n) / n
        return (r * math.cos(t), r * math.sin(t), a.z)

    tris = []
    for b in range(bands):
        r0, r1 = radii[b], radii[b + 1]
        for k in range(n):
            p00, p01 = pt(r0, k), pt(r0, k + 1)
            p10, p11 = pt(r1, k), pt(r1, k + 1)
            # counter-clockwise seen from above: normals point up (+z), into the hopper
            tris.append((p00, p10, p11))
            tris.append((p00, p11, p01))
    with open(a.out, "w") as f:
        f.write("solid annulus\n")
        for tri in tris:
            f.write("  facet normal 0 0 1\n    outer loop\n")
            for p in tri:
                f.write("      vertex %.9g %.9g %.9g\n" % p)
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid annulus\n")


if __name__ == "__main__":
    main()
