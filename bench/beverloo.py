#!/usr/bin/env python3
"""Steady discharge rate of a finished hopper run against Beverloo's law.

usage: bench/beverloo.py RUN_DIR [--from 0.1] [--to 0.6] [-k 1.5] [-C 0.58]

The rate is the least-squares slope of the discharged count over the window where 10-60% of
the initial particles have left (series.csv); Beverloo: W = C rho_b sqrt(g) (D0 - k d)^(5/2),
rho_b the bulk density measured when the orifice opened (status.json "packing"), d the mean
diameter, converted to particles per time unit with the mean particle mass.
"""
import argparse, csv, json, math, os

ap = argparse.ArgumentParser()
ap.add_argument("run_dir")
ap.add_argument("--from", dest="lo", type=float, default=0.1)
ap.add_argument("--to", dest="hi", type=float, default=0.6)
ap.add_argument("-k", type=float, default=1.5)
ap.add_argument("-C", type=float, default=0.58)
a = ap.parse_args()

scene = json.load(open(os.path.join(a.run_dir, "scene.json")))
status = json.load(open(os.path.join(a.run_dir, "status.json")))
fill = scene["particles"]["fill"]
n0 = fill["count"]
dmin, dmax = fill["diameter_min"], fill["diameter_max"]
mean_d = 0.5 * (dmin + dmax)
mean_d3 = (dmax**4 - dmin**4) / (4 * (dmax - dmin)) if dmax > dmin else dmin**3
mean_mass = scene["material"]["density"] * math.pi / 6 * mean_d3
rho_b = status["packing"]["bulk_density"]
d0 = scene["hopper"]["orifice_diameter"]

ts, ds = [], []
with open(os.path.join(a.run_dir, "series.csv")) as f:
    for row in csv.DictReader(f):
        n = float(row["discharged"])
        if a.lo * n0 <= n <= a.hi * n0:
            ts.append(float(row["time"]))
            ds.append(n)
if len(ts) < 2:
    raise SystemExit("the run never got through the %.0f-%.0f%% window" % (100 * a.lo, 100 * a.hi))
mt, md = sum(ts) / len(ts), sum(ds) / len(ds)
rate = sum((t - mt) * (d - md) for t, d in zip(ts, ds)) / sum((t - mt) ** 2 for t in ts)
w = a.C * rho_b * (d0 - a.k * mean_d) ** 2.5 / mean_mass
print(json.dumps({"rate_particles_per_time": rate, "beverloo_particles_per_time": w,
                  "ratio": rate / w, "bulk_density": rho_b,
                  "packing_fraction": status["packing"]["packing_fraction"],
                  "bed_height": status["packing"]["bed_height"],
                  "window": [ts[0], ts[-1]]}))
