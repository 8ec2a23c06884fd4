#!/usr/bin/env python3
"""Translate a resolved hopper scene (the output of `hopper validate SCENE.json`) into the
numbers LIGGGHTS needs, one `NAME VALUE` line each (read by bench/peer.sh):

    hopper validate scenes/hopper-paper.json | scene_vars.py - SETTLED.h5

- D, D0, R (cylinder radius), R0 (orifice radius), plate_outer (the annulus reaches 0.5 d past
  the cylinder wall so that no particle meets its outer edge);
- the box: xy = +-(R + 1); zlo = removal_z (particles falling below it are dropped, as hopper
  drops them); zhi = the top of the settled bed + 5;
- E, nu, density, dt, g, mu, mu_wall;
- e: the restitution LIGGGHTS needs for hopper's c_n: LIGGGHTS damps with
  c_n = -sqrt(5/6) beta, beta = ln e / sqrt(ln^2 e + pi^2), solved here for e;
- mu_r_pair, mu_r_wall: LIGGGHTS's `rolling_friction cdt` torque is coeff * r_eff * |F_n| with
  r_eff = R* for a pair and the particle radius at a wall; hopper's mu_r is a length, so
  coeff = mu_r / r_eff for spheres of the unit diameter d = 1 (R* = 1/4, r = 1/2), the
  largest ones; smaller spheres get a little less torque than in hopper.
"""
import json
import math
import sys

import h5py
import numpy as np


def restitution_for(c_n: float) -> float:
    if c_n <= 0:
        return 1.0
    beta = -c_n / math.sqrt(5.0 / 6.0)  # beta < 0
    if beta <= -1:
        sys.exit(f"normal damping {c_n} is beyond what a restitution coefficient can express")
    return math.exp(beta * math.pi / math.sqrt(1 - beta * beta))


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit("usage: scene_vars.py RESOLVED_SCENE.json|- SETTLED.h5")
    src = sys.stdin if sys.argv[1] == "-" else open(sys.argv[1])
    s = json.load(src)
    m, h = s["material"], s["hopper"]
    g = s["gravity"]
    if abs(g[0]) > 0 or abs(g[1]) > 0 or g[2] >= 0:
        sys.exit(f"gravity {g}: only -z gravity is translated")
    with h5py.File(sys.argv[2], "r") as f:
        snap = f["snapshots"][sorted(f["snapshots"].keys())[-1]]
        snap_xy = snap["position"][:, 0:2]
        z = np.asarray(snap["position"][:, 2])
        r = np.asarray(snap["radius"][:])
    D, D0 = float(h["diameter"]), float(h["orifice_diameter"])
    # the settled file must belong to this scene (a scene edited since it was made: remake it)
    x = np.asarray(snap_xy)
    reach = float((np.hypot(x[:, 0], x[:, 1]) + r).max())
    count = s.get("particle_count")
    if reach > D / 2 + 0.1 or (count is not None and int(count) != len(r)):
        sys.exit(f"{sys.argv[2]}: {len(r)} particles reaching r = {reach:.3f} do not fit the scene "
                 f"(diameter {D:g}, {count} particles); delete the file to make it anew")
    out = {
        "D": D,
        "D0": D0,
        "R": D / 2,
        "R0": D0 / 2,
        "plate_outer": D / 2 + 0.5,
        "xlo": -(D / 2 + 1), "xhi": D / 2 + 1,
        "ylo": -(D / 2 + 1), "yhi": D / 2 + 1,
        "zlo": float(s["removal_z"]),
        "zhi": math.ceil(float(z.max()) + 5),
        "E": float(m["youngs_modulus"]),
        "nu": float(m["poisson_ratio"]),
        "density": float(m["density"]),
        "dt": float(s["time_step"]),
        "g": -float(g[2]),
        "mu": float(m["friction"]),
        "mu_wall": float(h["wall_friction"]),
        "e": restitution_for(float(m["normal_damping"])),
        "mu_r_pair": float(m["rolling_friction"]) / 0.25,
        "mu_r_wall": float(m["rolling_friction"]) / 0.5,
        "particles": len(r),
    }
    for k, v in out.items():
        print(k, f"{v:.10g}" if isinstance(v, float) else v)


if __name__ == "__main__":
    main()
