#!/usr/bin/env python3
"""The claims of Zhu & Yu's section 3 and conclusions, measured on one reproduction.

usage: /usr/bin/python3 docs/paper/claims.py OUT_DIR

OUT_DIR is docs/paper/reproduce.sh's: OUT_DIR/run (the run of scenes/hopper-paper.json, its
fields.h5 at discharge times 60, 120, 180, 240, series.csv, status.json) and OUT_DIR/replay (the
replays of `hopper average`: lt*/ and lp*/ on the row z = 12, t0/ the settled bed). Writes
OUT_DIR/claims.md (the table of docs/paper.md), OUT_DIR/claims.json (every number) and
OUT_DIR/charts/fig5.json, fig6.json (the line charts, for `hopper chart`).

Conventions (README "Averaging"): fields in the cylindrical basis (r, theta, z); stress is
Cauchy stress, tension positive, so a compressive normal stress is reported as p = -T; units
are the paper's (density in pi rho_p / 6, stress in pi rho_p d g / 6, couple stress in
pi rho_p d^2 g / 6; rho_p = 6/pi in the scene, so each unit is 1). Every threshold is set here,
before looking at the run, and printed in the table's "how" column.
"""
import csv
import json
import math
import os
import sys

import h5py
import numpy as np

OUT = sys.argv[1] if len(sys.argv) > 1 else "paper-out"
RUN = os.path.join(OUT, "run")
REPLAY = os.path.join(OUT, "replay")

scene = json.load(open(os.path.join(RUN, "scene.json")))
status = json.load(open(os.path.join(RUN, "status.json")))
R = scene["hopper"]["diameter"] / 2.0
R0 = scene["hopper"]["orifice_diameter"] / 2.0
MU_WALL = scene["hopper"]["wall_friction"]
N0 = scene["particles"]["fill"]["count"]
TIMES = (60.0, 120.0, 180.0)
# The kernel's reach (the scene's L_p): a wall's effect on an averaged field spreads over it, and
# a field is cut by the wall within it, so "near a wall" means within LP of it here.
LP = scene["averaging"]["spatial_width"]


# ---- reading -----------------------------------------------------------------------------------
class Fields:
    """One fields.h5: its grid and frames by discharge time."""

    def __init__(self, path):
        self.f = h5py.File(path, "r")
        self.r = self.f["grid/r"][:]
        self.z = self.f["grid/z"][:]
        self.frames = {}
        for key in self.f["frames"]:
            g = self.f["frames"][key]
            self.frames[round(float(g.attrs["discharge_time"]), 6)] = g

    def at(self, t, name):
        return self.frames[round(t, 6)][name][:]

    def ir(self, r):
        return int(np.argmin(np.abs(self.r - r)))

    def iz(self, z):
        return int(np.argmin(np.abs(self.z - z)))

    def rs(self, lo, hi):
        return np.where((self.r >= lo - 1e-9) & (self.r <= hi + 1e-9))[0]

    def zs(self, lo, hi):
        return np.where((self.z >= lo - 1e-9) & (self.z <= hi + 1e-9))[0]


run = Fields(os.path.join(RUN, "fields.h5"))
t0 = Fields(os.path.join(REPLAY, "t0", "fields.h5"))
RHO_BULK = status["packing"]["bulk_density"]


def comp(a, i, j=None):
    return a[..., i] if j is None else a[..., i, j]


def surface(fields, t):
    """The bed's free surface: the highest row whose mean density over r <= R/2 is at least half
    the settled bulk density (the kernel smears the surface over about L_p)."""
    rho = fields.at(t, "density")[:, fields.rs(0, R / 2)].mean(axis=1)
    rows = np.where(rho >= 0.5 * RHO_BULK)[0]
    return float(fields.z[rows.max()]) if len(rows) else float("nan")


def fmt(x, nd=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return ("%%.%dg" % nd) % x


rows = []  # the table: (number, claim, how, measured, verdict, note)
numbers = {}


def claim(key, text, how, measured, ok, note=""):
    rows.append((len(rows) + 1, text, how, measured, "agree" if ok else "**disagree**", note))
    numbers[key] = {"measured": measured, "agree": bool(ok), "note": note}


# ---- the bed -----------------------------------------------------------------------------------
bed = status["packing"]["bed_height"]
claim("bed_height", "The settled packing is about 47 d high (sec. 3.2).",
      "status.json `packing.bed_height` (particle volume / (packing fraction x pi R^2)) when the "
      "orifice opens; agree within 10 %",
      "%.1f d (top particle surface %.1f d, packing fraction %.3f); %+.0f %%" % (
          bed, status["packing"]["top"], status["packing"]["packing_fraction"],
          100 * (bed / 47 - 1)),
      abs(bed / 47 - 1) <= 0.10)
surf = {t: surface(run, t) for t in TIMES + (240.0,)}
surf0 = surface(t0, 0.0)
numbers["surface"] = {"0": surf0, **{str(int(t)): surf[t] for t in surf}}


# ---- flow patterns -----------------------------------------------------------------------------
def q_profile(t):
    """u_z(r = 6) / u_z(r = 0) per row: ~1 in plug flow, small where the flow converges."""
    uz = comp(run.at(t, "velocity"), 2)
    return uz[:, run.ir(R - 4)] / np.where(np.abs(uz[:, 0]) > 1e-9, uz[:, 0], np.nan)


zones = {}
for t in TIMES + (240.0,):
    q = q_profile(t)
    top = surf[t] - 4  # below the surface's smearing
    inside = [k for k in range(len(run.z)) if 1 <= run.z[k] <= top]
    plug = [k for k in inside if q[k] >= 0.8]
    conv = [k for k in inside if q[k] < 0.5]
    # Transition height: the lowest row from which every row up to `top` is plug flow.
    z_pc = float("nan")
    for k in reversed(inside):
        if q[k] >= 0.8:
            z_pc = float(run.z[k])
        else:
            break
    z_conv = float(max(run.z[k] for k in conv)) if conv else float("nan")
    zones[t] = {"surface": surf[t], "plug_from": z_pc, "converging_to": z_conv,
                "plug_rows": len(plug), "converging_rows": len(conv)}
numbers["zones"] = {str(int(t)): v for t, v in zones.items()}


def corner_ratio(t):
    v = run.at(t, "velocity")
    speed = np.linalg.norm(v, axis=-1)
    return float(speed[run.iz(1), run.ir(R - 1)] / abs(v[run.iz(1), 0, 2]))


z = zones
three = all(not math.isnan(z[t]["plug_from"]) and z[t]["converging_rows"] > 0 and
            corner_ratio(t) < 0.05 for t in TIMES[:2])
claim("flow_patterns",
      "Three flow patterns and a transition: plug flow in the upper part, converging (V-shaped) "
      "flow in the lower part, a stagnant bottom corner; a transition zone between plug and "
      "converging flow (sec. 3.2, Figs. 1-2, 8).",
      "q(z) = u_z(r = 6) / u_z(r = 0) on each grid row up to 4 d below the free surface (density "
      "half the bulk's, r <= 5): plug where q >= 0.8, converging where q < 0.5; transition height "
      "= lowest row from which q >= 0.8 up to the top; agree if both zones and a stagnant corner "
      "(as in the stagnant-corner row) exist at t = 60 and 120",
      "; ".join("t = %d: converging up to z = %s, plug from z = %s to the surface at %s" % (
          t, fmt(z[t]["converging_to"]), fmt(z[t]["plug_from"]), fmt(z[t]["surface"]))
          for t in TIMES),
      three)
# A plug zone that has gone (no row with q >= 0.8 below the top) has height 0.
plug_h = [0.0 if math.isnan(z[t]["plug_from"]) else z[t]["surface"] - z[t]["plug_from"]
          for t in TIMES]
conv_h = [z[t]["converging_to"] for t in TIMES + (240.0,)]
claim("zones_in_time",
      "The plug-flow zone shrinks with the discharge; the converging zone varies little before "
      "t = 180 and then shrinks (sec. 3.2, conclusions).",
      "plug zone = surface - transition height (0 when no row is plug flow); converging zone = "
      "its top row (the flow-pattern row's thresholds); agree if the plug zone shrinks 60 -> 120 -> 180 and the converging top "
      "changes by <= 2 d from 60 to 180",
      "plug zone %s d; converging zone up to %s d (t = 60, 120, 180, 240)" % (
          " / ".join(fmt(h) for h in plug_h), " / ".join(fmt(h) for h in conv_h)),
      all(b < a for a, b in zip(plug_h, plug_h[1:])) and
      (max(conv_h[:3]) - min(conv_h[:3]) <= 2.0))

# Wall shear zone in the plug region.
wall_lag = []
for t in TIMES[:2]:
    uz = comp(run.at(t, "velocity"), 2)
    ks = run.zs(z[t]["plug_from"], z[t]["surface"] - 4)
    wall_lag.append(float(np.mean(uz[ks, run.ir(R - 0.5)] / uz[ks, run.ir(R - 4)])))
claim("wall_shear",
      "In the upper part particles move down layer by layer, uniformly across the hopper, except "
      "in a narrow shear zone at the vertical wall (sec. 3.2).",
      "u_z(r = 9.5) / u_z(r = 6), mean over the plug rows (claim 2); agree if < 0.9 (slower by "
      "the wall) while q >= 0.8 inside",
      "t = 60: %.2f; t = 120: %.2f" % tuple(wall_lag), max(wall_lag) < 0.9)

corner = [corner_ratio(t) for t in TIMES]
left = N0 - int(float(list(csv.DictReader(open(os.path.join(RUN, "series.csv"))))[-1]["discharged"]))
claim("stagnant_corner",
      "A stagnant zone at the bottom corner; a few particles stay there (sec. 3.2).",
      "speed at (r = 9, z = 1) over |u_z| at the orifice (r = 0, z = 1); agree if < 0.05 at "
      "t = 60, 120, 180; particles left in the hopper at the end (series.csv)",
      "%s; %d of %d particles left at t = 240" % (
          " / ".join("%.3f" % c for c in corner), left, N0), max(corner) < 0.05)

v60 = run.at(60.0, "velocity")
ur = np.abs(comp(v60, 0))
ur[:, run.r > R - 1] = 0  # the wall's own layer aside
kz, kr = np.unravel_index(np.argmax(ur), ur.shape)
claim("radial_velocity",
      "Large radial velocities concentrate at the two sides of the orifice (sec. 3.2, Fig. 2).",
      "where |u_r| is largest at t = 60 (r < 9); agree if within 2 d of the orifice's edge "
      "(r = 4, z = 0)",
      "|u_r| = %.3f at r = %.1f, z = %.1f" % (ur[kz, kr], run.r[kr], run.z[kz]),
      math.hypot(run.r[kr] - R0, run.z[kz]) <= 2.0)


# ---- density -----------------------------------------------------------------------------------
def rho(fields, t):
    return fields.at(t, "density")


rho0 = rho(t0, 0.0)
lo = {}
for t in TIMES:
    norm = rho(run, t) / np.where(rho0 > 0.1, rho0, np.nan)
    ks = run.zs(0, surf[t] - 4)
    sub = norm[ks][:, run.rs(0, R - 1)]
    a, b = np.unravel_index(np.nanargmin(sub), sub.shape)
    lo[t] = (float(np.nanmin(sub)), float(run.z[ks][a]), float(run.r[b]),
             float(rho(run, t)[run.iz(1), 0]), float(rho(run, t)[run.iz(1), run.ir(R - 2)]))
claim("density_orifice",
      "Density is lowest at the orifice and rises away from it in the lower part (sec. 3.3, "
      "Fig. 7).",
      "rho(t) / rho(t = 0, the settled bed: this removes the kernel cut by the walls) over the bed "
      "(r <= 9, up to 4 d below the surface): where it is lowest; agree if at r < 4, z < 4 at "
      "t = 60, 120, 180. Also raw rho at (0, 1) and (8, 1)",
      "; ".join("t = %d: min %.2f at (r %.1f, z %.1f), rho(0, 1) = %.2f, rho(8, 1) = %.2f" % (
          (t,) + lo[t]) for t in TIMES),
      all(lo[t][2] < R0 and lo[t][1] < 4 for t in TIMES))

lower = [float(rho(run, t)[run.zs(2, 6)][:, run.rs(0, R - 2)].mean()) for t in TIMES]
claim("density_lower_steady",
      "In the lower part the density changes little with time (sec. 3.3).",
      "mean rho over r <= 8, 2 <= z <= 6; agree if it changes by < 5 % from t = 60 to 180",
      " / ".join("%.3f" % x for x in lower) + " (%+.1f %%)" % (100 * (lower[-1] / lower[0] - 1)),
      abs(lower[-1] / lower[0] - 1) < 0.05)

dil = {}
for t in TIMES[:2]:
    ks = run.zs(z[t]["plug_from"], surf[t] - 4)
    ratio = lambda f, tt: float(np.mean(rho(f, tt)[ks, f.ir(R - 1)] / rho(f, tt)[ks, 0]))
    dil[t] = (ratio(run, t), ratio(t0, 0.0))
claim("dilatancy",
      "In the upper part the density is almost constant in the centre and falls towards the wall, "
      "by dilatancy in the shear zone (sec. 3.3).",
      "rho(r = 9) / rho(r = 0), mean over the plug rows, against the same ratio in the settled bed "
      "(t = 0: the wall's layering and the kernel's cut alone); agree if lower by > 1 %",
      "; ".join("t = %d: %.3f (settled bed %.3f)" % ((t,) + dil[t]) for t in dil),
      all(a < b - 0.01 for a, b in dil.values()))

# Central upper density against time: r = 0, z = 12 from the replay with L_t = 4 (every frame).
probe_lt4 = json.load(open(os.path.join(REPLAY, "lt4", "probe_r0_z12.json")))
ts = np.array([f["discharge_time"] for f in probe_lt4["frames"] if f.get("complete", True)])
rs = np.array([f["density"] for f in probe_lt4["frames"] if f.get("complete", True)])
cen = [float(rho(run, t)[run.zs(10, 14)][:, run.rs(0, 4)].mean()) for t in TIMES]
sel = (ts >= 10) & (ts <= 120)
slope = float(np.polyfit(ts[sel], rs[sel], 1)[0]) if sel.sum() > 2 else float("nan")
claim("density_falls",
      "The density in the central upper part falls as the particles discharge (sec. 3.3).",
      "mean rho over r <= 4, 10 <= z <= 14 at t = 60, 120, 180; and the slope of rho(r = 0, z = 12) "
      "against t over 10-120 (the L_t = 4 replay, a frame every 2 time units); agree if it falls",
      "%s; slope %.2e per time unit" % (" / ".join("%.3f" % x for x in cen), slope),
      cen[1] < cen[0] and slope < 0)


# ---- stress ------------------------------------------------------------------------------------
def p(fields, t, i, j):
    return -comp(fields.at(t, "stress"), i, j)


def corner_peak(i, j, name):
    out = []
    for t in TIMES:
        a = p(run, t, i, j)
        ks = run.zs(0, surf[t])
        sub = a[ks]
        kz_, kr_ = np.unravel_index(np.argmax(sub), sub.shape)
        out.append((t, float(sub[kz_, kr_]), float(run.r[kr_]), float(run.z[ks][kz_]),
                    float(a[run.iz(1), 0])))
    ok = all(r_ >= R - LP and z_ <= LP and orf < 0.2 * mx for _, mx, r_, z_, orf in out)
    text = "; ".join("t = %d: max %.1f at (r %.1f, z %.1f), at the orifice (0, 1) %.2f" % o for o in out)
    return text, ok


HOW_CORNER = ("compression p = -T over the grid up to the surface: where it is largest and its "
              "value at (r = 0, z = 1); agree if the largest is within the kernel's reach "
              "L_p = 4 d of both walls (r >= 6, z <= 4) and the orifice's < 20 % of it, at "
              "t = 60, 120, 180")
for (i, j), name in (((2, 2), "zz"), ((0, 0), "rr")):
    txt, ok = corner_peak(i, j, name)
    claim("T%s_corner" % name,
          "T_%s is low near the orifice and largest near the bottom corner (sec. 3.3, Fig. 9%s)."
          % (name, "a" if name == "zz" else "b"), HOW_CORNER, "p_%s: %s" % (name, txt), ok)


def janssen(fields, t):
    """Fit p(z) = p_inf (1 - exp(-(z_s - z) / lam)) to the cross-section mean of p_zz (area
    weights r) over 8 <= z <= z_s - 2; K = T_rr / T_zz and mu = |T_rz / T_rr| at r = 9.5 over the
    same rows; Janssen's lam_J = D / (4 mu K)."""
    zs_ = surface(fields, t)
    ks = fields.zs(8, zs_ - 2)
    ir = fields.rs(0, R)
    w = np.maximum(fields.r[ir], 0.25)
    pzz = (p(fields, t, 2, 2)[ks][:, ir] * w).sum(axis=1) / w.sum()
    h = zs_ - fields.z[ks]
    best = None
    for lam in np.linspace(1, 200, 1991):
        basis = 1 - np.exp(-h / lam)
        pin = float(basis @ pzz / (basis @ basis))
        err = float(((pin * basis - pzz) ** 2).sum())
        if best is None or err < best[0]:
            best = (err, lam, pin)
    iw = fields.ir(R - 0.5)
    st = fields.at(t, "stress")
    K = float(np.mean(st[ks, iw, 0, 0] / st[ks, iw, 2, 2]))
    mu = float(np.mean(np.abs(st[ks, iw, 0, 2] / st[ks, iw, 0, 0])))
    # The hydrostatic slope rho_b g for comparison: p would be rho_b (z_s - z) without walls.
    return {"surface": zs_, "lambda_fit": best[1], "p_inf": best[2],
            "rms": math.sqrt(best[0] / len(ks)), "K_wall": K, "mu_mobilised": mu,
            "lambda_janssen_mu_wall": 2 * R / (4 * MU_WALL * K),
            "lambda_janssen_mu_mobilised": 2 * R / (4 * mu * K),
            "p_bottom_hydrostatic": RHO_BULK * (zs_ - 8), "p_bottom": float(pzz[0])}


jan = {"0": janssen(t0, 0.0), "60": janssen(run, 60.0)}
numbers["janssen"] = jan
j0, j60 = jan["0"], jan["60"]
claim("janssen",
      "T_zz grows with depth and saturates, as in Janssen's analysis of a silo (the paper's "
      "upper part: normal stresses vary little in the centre).",
      "fit p_zz = p_inf (1 - exp(-(z_s - z) / lambda)) to the area-weighted cross-section mean of "
      "p_zz over 8 <= z <= z_s - 2 (z_s: the surface); Janssen: lambda_J = D / (4 mu K) with "
      "K = T_rr / T_zz and the mobilised mu = |T_rz / T_rr| measured at r = 9.5 over those rows "
      "(and with the scene's wall friction 0.5); agree if it saturates (lambda < bed height) and "
      "lambda is within 30 % of lambda_J (mobilised mu)",
      "settled bed: lambda = %.1f d (p_inf %.1f; p at z = 8: %.1f, hydrostatic %.1f), K = %.2f, "
      "mu = %.2f, lambda_J = %.1f d (mu = 0.5: %.1f d); t = 60: lambda = %.1f d, K = %.2f, "
      "mu = %.2f, lambda_J = %.1f d (mu = 0.5: %.1f d)" % (
          j0["lambda_fit"], j0["p_inf"], j0["p_bottom"], j0["p_bottom_hydrostatic"], j0["K_wall"],
          j0["mu_mobilised"], j0["lambda_janssen_mu_mobilised"], j0["lambda_janssen_mu_wall"],
          j60["lambda_fit"], j60["K_wall"], j60["mu_mobilised"],
          j60["lambda_janssen_mu_mobilised"], j60["lambda_janssen_mu_wall"]),
      all(j["lambda_fit"] < bed and
          abs(j["lambda_fit"] / j["lambda_janssen_mu_mobilised"] - 1) <= 0.3 for j in (j0, j60)))

kk = {}
for t in TIMES[:2]:
    ks = run.zs(z[t]["plug_from"], surf[t] - 4)
    st = run.at(t, "stress")
    kk[t] = (float(np.mean(st[ks, 0, 0, 0] / st[ks, 0, 2, 2])),
             float(np.mean(st[ks, run.ir(R - 0.5), 0, 0] / st[ks, run.ir(R - 0.5), 2, 2])))
claim("trr_eq_tzz",
      "In the upper part T_rr and T_zz are almost the same in the centre, but not by the wall "
      "(sec. 3.3).",
      "T_rr / T_zz at r = 0 and at r = 9.5, mean over the plug rows; agree if within 0.15 of 1 at "
      "the axis and further from 1 by the wall",
      "; ".join("t = %d: axis %.2f, wall %.2f" % ((t,) + kk[t]) for t in kk),
      all(abs(a - 1) <= 0.15 and abs(b - 1) > abs(a - 1) for a, b in kk.values()))

mid = {}
for t in TIMES[:2]:
    ks = run.zs(4, surf[t] - 4)
    prr = p(run, t, 0, 0)[ks][:, run.rs(0, 4)].mean(axis=1)
    k = int(np.argmax(prr))
    mid[t] = (float(run.z[ks][k]), float(prr[k]), float(prr[0]), float(prr[-1]),
              0 < k < len(ks) - 1)
claim("trr_mid_height",
      "T_rr is large at mid-height too, where the flow turns from plug to converging (sec. 3.3, "
      "with the force network of Fig. 3).",
      "p_rr averaged over r <= 4 against z, for 4 <= z <= surface - 4: where it is largest; agree "
      "if that is an interior maximum (above the lowest row and below the highest)",
      "; ".join("t = %d: max %.1f at z = %.1f (%.1f at z = 4, %.1f at the top row; transition "
                "height %s)" % (t, m[1], m[0], m[2], m[3], fmt(z[t]["plug_from"]))
                for t, m in mid.items()),
      all(m[4] for m in mid.values()))

shear = {}
for t in TIMES:
    st = run.at(t, "stress")
    ks = run.zs(4, surf[t] - 4)
    prof = np.abs(st[ks][:, :, 0, 2]).mean(axis=0)
    bottom = float(np.abs(st[run.iz(0.5), run.rs(R0, R - 2), 0, 2]).mean())
    shear[t] = (float(run.r[int(np.argmax(prof))]), float(prof.max()), float(prof[0]), bottom)
claim("trz_wall",
      "T_rz is largest by the vertical wall and falls away from it; it is very low by the bottom "
      "and the axis (sec. 3.3, Fig. 9c).",
      "|T_rz| averaged over 4 <= z <= surface - 4 against r: where it is largest, its value at the "
      "axis (0 by symmetry); |T_rz| on the bottom row z = 0.5 over 4 <= r <= 8; agree if the "
      "largest is within L_p = 4 d of the wall (r >= 6) and the axis and bottom values < 25 % of it",
      "; ".join("t = %d: max %.2f at r = %.1f, axis %.2f, bottom %.2f" % (t, s[1], s[0], s[2], s[3])
                for t, s in shear.items()),
      all(s[0] >= R - LP and s[2] < 0.25 * s[1] and s[3] < 0.25 * s[1] for s in shear.values()))


def pick(t, a, r_, z_):
    return float(a[run.iz(z_), run.ir(r_)])


points = {"orifice (0, 2)": (0, 2), "corner (8.5, 1.5)": (R - 1.5, 1.5), "centre (0, 12)": (0, 12)}
change = {}
for name, (r_, z_) in points.items():
    v = [pick(t, p(run, t, 2, 2), r_, z_) for t in TIMES]
    change[name] = (v, v[-1] / v[0] - 1)
tz = [pick(t, np.abs(comp(run.at(t, "stress"), 0, 2)), R - 0.5, 12) for t in TIMES]
change["T_rz wall (9.5, 12)"] = (tz, tz[-1] / tz[0] - 1)
numbers["stress_in_time"] = change
orifice_steady = abs(change["orifice (0, 2)"][1]) < 0.2
others_fall = change["corner (8.5, 1.5)"][1] < -0.2 and change["centre (0, 12)"][1] < -0.2
claim("stress_in_time",
      "The stress distributions keep their shape in time; the normal stresses change little at "
      "the orifice but fall elsewhere; the shear stress falls away from the bottom and the axis "
      "(sec. 3.3, conclusions).",
      "p_zz at three points and |T_rz| by the wall at t = 60, 120, 180; agree if the orifice "
      "changes by < 20 % while the corner, the centre and the wall shear fall by > 20 %",
      "; ".join("%s: %s (%+.0f %%)" % (k, " / ".join("%.2f" % x for x in v[0]), 100 * v[1])
                for k, v in change.items()),
      orifice_steady and others_fall and change["T_rz wall (9.5, 12)"][1] < -0.2)


# ---- couple stress -----------------------------------------------------------------------------
def band(profile, coord, from_wall, share):
    """Width of the band next to a wall where |M| is above the interior level (the mean beyond 6 d
    from the wall) by more than `share` of the wall's excess over it."""
    d = np.abs(from_wall(coord))
    inner = profile[d >= 6].mean()
    wall = profile[np.argmin(d)]
    thr = inner + share * (wall - inner)
    width = 0.0
    for k in np.argsort(d):
        if profile[k] >= thr:
            width = float(d[k])
        else:
            break
    return width, float(wall), float(inner)


cs = {}
for t in TIMES:
    m = run.at(t, "couple_stress")
    ks = run.zs(4, surf[t] - 4)
    m_rt = np.abs(m[ks][:, :, 0, 1]).mean(axis=0)
    irs = run.rs(R0 + 1, R - 1)
    kz_ = run.zs(0, min(12, surf[t] - 4))
    m_zt = np.abs(m[kz_][:, irs, 2, 1]).mean(axis=1)
    w_rt = [band(m_rt, run.r, lambda r: R - r, share) for share in (0.1, 0.5)]
    w_zt = [band(m_zt, run.z[kz_], lambda zz: zz, share) for share in (0.1, 0.5)]
    # Which component dominates by each wall: the mean |M| of each on the wall's own grid line.
    by_wall = (float(np.abs(m[ks, run.ir(R), 0, 1]).mean()), float(np.abs(m[ks, run.ir(R), 2, 1]).mean()))
    by_bottom = (float(np.abs(m[run.iz(0), irs, 2, 1]).mean()), float(np.abs(m[run.iz(0), irs, 0, 1]).mean()))
    cs[t] = (w_rt, w_zt, by_wall, by_bottom)
numbers["couple_stress"] = {str(int(t)): c for t, c in cs.items()}
claim("couple_stress_bands",
      "M_rtheta dominates next to the vertical wall and M_ztheta next to the bottom, in bands of "
      "about 4 d and 2 d whose width does not change with time (sec. 3.3, Fig. 10).",
      "|M_rtheta| averaged over 4 <= z <= surface - 4 against the distance from the vertical wall; "
      "|M_ztheta| averaged over 5 <= r <= 9 against the height: the band where it departs from the "
      "interior level (the mean beyond 6 d) by more than 10 % of the wall's excess (the edge a "
      "contour map shows; in brackets: by more than 50 %); agree if the 10 % bands are 4 +- 1 d "
      "and 2 +- 1 d at each time and each component is the larger on its own wall's grid line",
      "; ".join("t = %d: M_rtheta band %.1f d [%.1f] (%.3g on the wall, M_ztheta there %.3g), "
                "M_ztheta band %.1f d [%.1f] (%.3g on the bottom, M_rtheta there %.3g)" % (
                    t, c[0][0][0], c[0][1][0], c[2][0], c[2][1], c[1][0][0], c[1][1][0],
                    c[3][0], c[3][1])
                for t, c in cs.items()),
      all(abs(c[0][0][0] - 4) <= 1 and abs(c[1][0][0] - 2) <= 1 and c[2][0] > c[2][1] and
          c[3][0] > c[3][1] for c in cs.values()))


# ---- discharge rate ----------------------------------------------------------------------------
series = list(csv.DictReader(open(os.path.join(RUN, "series.csv"))))
tt = np.array([float(s["discharge_time"]) if s.get("discharge_time") not in (None, "") else
               float("nan") for s in series])
dd = np.array([float(s["discharged"]) for s in series])


def rate(lo_, hi_):
    sel = (dd >= lo_ * N0) & (dd <= hi_ * N0) & np.isfinite(tt)
    if sel.sum() < 3:
        return float("nan"), (float("nan"), float("nan"))
    return float(np.polyfit(tt[sel], dd[sel], 1)[0]), (float(tt[sel][0]), float(tt[sel][-1]))


windows = [(0.1, 0.3), (0.3, 0.5), (0.5, 0.7)]
rates = [rate(*w) for w in windows]
full = rate(0.1, 0.6)
fill = scene["particles"]["fill"]
dmin, dmax = fill["diameter_min"], fill["diameter_max"]
mean_d3 = (dmax ** 4 - dmin ** 4) / (4 * (dmax - dmin))
mean_mass = scene["material"]["density"] * math.pi / 6 * mean_d3
beverloo = 0.58 * RHO_BULK * (2 * R0 - 1.5 * 0.5 * (dmin + dmax)) ** 2.5 / mean_mass
vals = [r_ for r_, _ in rates]
spread = (max(vals) - min(vals)) / np.mean(vals) if all(math.isfinite(v) for v in vals) else float("nan")
numbers["rates"] = {"windows": windows, "rates": rates, "rate_10_60": full, "beverloo": beverloo}
claim("discharge_rate",
      "The discharge rate is constant in time while the bed drains, as Beverloo's law has it "
      "(the rate does not depend on the bed height).",
      "least-squares slope of `discharged` against discharge time (series.csv) in the windows "
      "10-30 %, 30-50 %, 50-70 % discharged; agree if they differ by < 10 %. Beverloo "
      "W = C rho_b sqrt(g) (D0 - k d)^2.5, C = 0.58, k = 1.5, d the mean diameter, rho_b the "
      "settled bulk density (as bench/beverloo.py)",
      "%s per time unit (t = %s; spread %.1f %%); 10-60 %%: %.1f, Beverloo %.1f (ratio %.2f); "
      "the surface fell from %.1f (t = 0) to %.1f d (t = 180)" % (
          " / ".join("%.1f" % v for v in vals),
          ", ".join("%.0f-%.0f" % w for _, w in rates), 100 * spread, full[0], beverloo,
          full[0] / beverloo, surf0, surf[180.0]),
      spread < 0.10)


# ---- Figs. 5-6: the replays ------------------------------------------------------------------
def series_time(lt):
    pr = json.load(open(os.path.join(REPLAY, "lt%g" % lt, "probe_r0_z12.json")))
    fr = [f for f in pr["frames"] if f.get("complete", True)]
    t_ = [f["discharge_time"] for f in fr]
    return t_, [f["velocity"][2] for f in fr], [sum(f["stress"][i][i] for i in range(3)) for f in fr]


def series_radius(lp):
    r_, vz, tr = [], [], []
    for i in range(int(round(2 * R)) + 1):
        path = os.path.join(REPLAY, "lp%g" % lp, "probe_r%g_z12.json" % (0.5 * i))
        pr = json.load(open(path))
        f = pr["frames"][0]
        r_.append(pr["grid_r"])
        vz.append(f["velocity"][2])
        tr.append(sum(f["stress"][k][k] for k in range(3)))
    return r_, vz, tr


LT = [1, 2, 4, 6]
LP = [1, 2, 4, 6]
by_t = {lt: series_time(lt) for lt in LT}
by_r = {lp: series_radius(lp) for lp in LP}
os.makedirs(os.path.join(OUT, "charts"), exist_ok=True)


def chart(title, panels):
    return {"title": title, "panels": panels}


def panel(title, x_title, y_title, series_):
    return {"title": title, "x_title": x_title, "y_title": y_title,
            "series": [{"name": n, "x": finite(x), "y": finite(y)} for n, x, y in series_]}


def finite(values):
    """Numbers for JSON: NaN (which json.dump would write as the non-JSON NaN) as null, a point
    `hopper chart` leaves out."""
    return [float(v) if v is not None and math.isfinite(v) else None for v in values]


for fig, idx, qty, unit in (("fig5", 1, "v_z", "sqrt(dg)"),
                            ("fig6", 2, "tr(T)", "pi rho_p d g / 6")):
    spec = chart(
        "Fig. %s: %s at z = 12 d (replays of the run's snapshots; %s)" % (
            fig[-1], qty, "tension positive" if fig == "fig6" else "downward negative"),
        [panel("(a) r = 0, L_p = 4 d, several L_t", "discharge time t [sqrt(d/g)]",
               "%s [%s]" % (qty, unit), [("L_t = %g" % lt, by_t[lt][0], by_t[lt][idx]) for lt in LT]),
         panel("(b) t = 50, L_t = 4, several L_p", "r [d]", "%s [%s]" % (qty, unit),
               [("L_p = %g" % lp, by_r[lp][0], by_r[lp][idx]) for lp in LP])])
    json.dump(spec, open(os.path.join(OUT, "charts", fig + ".json"), "w"))

# Noise of the time series against L_t: the rms of the second difference of consecutive frames (2 apart).
noise = {}
for lt in LT:
    t_, vz, tr = by_t[lt]
    sel = [k for k in range(len(t_)) if 20 <= t_[k] <= 120]
    v = np.array(vz)[sel]
    noise[lt] = float(np.sqrt(np.mean(np.diff(v, 2) ** 2))) if len(v) > 3 else float("nan")
numbers["fig5_noise_vz"] = noise
claim("kernel_widths",
      "L_p and L_t do not change the trend of v_z and tr(T); too small widths fluctuate; "
      "L_p = 4 d, L_t = 4 balance noise against locality (sec. 3.3, Figs. 5-6).",
      "noise of v_z(r = 0, z = 12) against t: rms of its second difference over t = 20-120 (a "
      "frame every 2 time units), per L_t; and v_z(r = 0) at t = 50 per L_p; agree if the noise falls "
      "as L_t grows and the L_p curves share their trend",
      "noise %s (L_t = %s); v_z(0, 12, t = 50) %s (L_p = %s)" % (
          " / ".join("%.3g" % noise[lt] for lt in LT), ", ".join(map(str, LT)),
          " / ".join("%.3f" % by_r[lp][1][0] for lp in LP), ", ".join(map(str, LP))),
      all(noise[a] >= noise[b] for a, b in zip(LT, LT[1:])) and
      all(by_r[lp][1][0] < 0 for lp in LP))


# ---- the table ---------------------------------------------------------------------------------
agree = sum(1 for r_ in rows if r_[4] == "agree")
with open(os.path.join(OUT, "claims.md"), "w") as f:
    f.write("| # | the paper | how it is measured | measured | verdict |\n|---|---|---|---|---|\n")
    cell = lambda x: x.replace("|", "\\|")  # |u_z| inside a table cell
    for n, text, how, measured, verdict, note in rows:
        f.write("| %d | %s | %s | %s | %s |\n" % (n, cell(text), cell(how), cell(measured), verdict))
    f.write("\n%d of %d agree.\n" % (agree, len(rows)))
json.dump(numbers, open(os.path.join(OUT, "claims.json"), "w"), indent=1, default=float)
print("claims: %d of %d agree; %s" % (agree, len(rows), os.path.join(OUT, "claims.md")))
