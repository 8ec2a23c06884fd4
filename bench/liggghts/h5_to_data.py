#!/usr/bin/env python3
"""Convert a hopper snapshot file (HDF5) to a LIGGGHTS data file (atom_style granular).

    h5_to_data.py SETTLED.h5 OUT.data --box XLO XHI YLO YHI ZLO ZHI [--density RHO] [--snapshot last]

Reads /snapshots/NNNNNN/{id, radius, position, velocity, angular_velocity} (the last snapshot
unless told) and writes

    Atoms section:      id type diameter density x y z      (all particles type 1)
    Velocities section: id vx vy vz wx wy wz

with 2 atom types declared (type 2 is the walls' material, carried by no atom). Ids are made
1-based if the file's start at 0. Particles outside the box are an error, not silently dropped.
Prints the particle count and the bed's extent on stderr.
"""
import argparse
import sys

import h5py
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("h5")
    ap.add_argument("out")
    ap.add_argument("--box", type=float, nargs=6, required=True,
                    metavar=("XLO", "XHI", "YLO", "YHI", "ZLO", "ZHI"))
    ap.add_argument("--density", type=float, default=6 / np.pi, help="6/pi: a d = 1 sphere has mass 1")
    ap.add_argument("--snapshot", default="last", help="snapshot name, or 'last'")
    a = ap.parse_args()

    with h5py.File(a.h5, "r") as f:
        snaps = f["snapshots"]
        name = sorted(snaps.keys())[-1] if a.snapshot == "last" else a.snapshot
        g = snaps[name]
        ids = np.asarray(g["id"][:], dtype=np.int64)
        r = np.asarray(g["radius"][:], dtype=float)
        x = np.asarray(g["position"][:], dtype=float)
        v = np.asarray(g["velocity"][:], dtype=float)
        w = np.asarray(g["angular_velocity"][:], dtype=float)
        t = float(g.attrs.get("time", float("nan")))
    n = len(r)
    if not (x.shape == v.shape == w.shape == (n, 3) and ids.shape == (n,)):
        sys.exit(f"{a.h5}: inconsistent dataset shapes in snapshot {name}")
    if len(np.unique(ids)) != n:
        sys.exit(f"{a.h5}: duplicate ids in snapshot {name}")
    if ids.min() <= 0:
        ids = ids - ids.min() + 1
    lo = np.array(a.box[0::2])
    hi = np.array(a.box[1::2])
    outside = np.any((x < lo) | (x >= hi), axis=1)
    if outside.any():
        sys.exit(f"{a.h5}: {outside.sum()} particles outside the box {a.box}")

    with open(a.out, "w") as out:
        out.write(f"LIGGGHTS data file from {a.h5} snapshot {name} (t = {t:.6g})\n\n")
        out.write(f"{n} atoms\n2 atom types\n\n")
        out.write(f"{lo[0]:.9g} {hi[0]:.9g} xlo xhi\n{lo[1]:.9g} {hi[1]:.9g} ylo yhi\n"
                  f"{lo[2]:.9g} {hi[2]:.9g} zlo zhi\n\n")
        out.write("Atoms\n\n")
        for k in range(n):
            out.write(f"{ids[k]} 1 {2 * r[k]:.17g} {a.density:.17g} "
                      f"{x[k, 0]:.17g} {x[k, 1]:.17g} {x[k, 2]:.17g}\n")
        out.write("\nVelocities\n\n")
        for k in range(n):
            out.write(f"{ids[k]} {v[k, 0]:.17g} {v[k, 1]:.17g} {v[k, 2]:.17g} "
                      f"{w[k, 0]:.17g} {w[k, 1]:.17g} {w[k, 2]:.17g}\n")
    print(f"{a.out}: {n} particles from {a.h5} snapshot {name} (t = {t:.6g}); "
          f"z {x[:, 2].min():.3f}..{x[:, 2].max():.3f}, r_xy max {np.hypot(x[:, 0], x[:, 1]).max():.3f}, "
          f"d {2 * r.min():.3f}..{2 * r.max():.3f}", file=sys.stderr)


if __name__ == "__main__":
    main()
