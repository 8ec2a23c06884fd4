#!/usr/bin/env python3
"""A finished run against its cost estimate (run/estimate.hpp).

    python3 bench/estimate_vs_measured.py ESTIMATE.json RUN_DIR [TIME_V.log]

ESTIMATE.json: `hopper validate SCENE --json [--set ...]` of the scene the run was made of.
RUN_DIR: the run directory (status.json, series.csv, the files). TIME_V.log: the output of
`/usr/bin/time -v` around `hopper run`, for the wall time and the peak RSS.
Prints one markdown table: each figure estimated (expected and bound) and measured, and their
ratio measured / expected.
"""
import csv
import json
import os
import re
import sys


def dir_bytes(d, pred=lambda name: True):
    total = 0
    for root, _, files in os.walk(d):
        for f in files:
            if pred(f):
                total += os.path.getsize(os.path.join(root, f))
    return total


def main():
    est = json.load(open(sys.argv[1]))
    run = sys.argv[2]
    st = json.load(open(os.path.join(run, "status.json")))
    rows = list(csv.DictReader(open(os.path.join(run, "series.csv"))))
    dt = None
    scene = json.load(open(os.path.join(run, "scene.json")))
    dt = scene.get("time_step", 0.001)
    # particle-steps from series.csv: each row's particles times the steps to the next
    ps = 0.0
    for a, b in zip(rows, rows[1:]):
        ps += int(a["particles"]) * (float(b["time"]) - float(a["time"])) / dt
    wall = peak = None
    if len(sys.argv) > 3:
        text = open(sys.argv[3]).read()
        m = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", text)
        if m:
            wall = int(m.group(1) or 0) * 3600 + int(m.group(2)) * 60 + float(m.group(3))
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
        if m:
            peak = int(m.group(1)) * 1024
    e, b = est["expected"], est["bound"]
    av = st.get("averaging", {})
    rd = st.get("render", {})
    measured = {
        "simulated time": st["time"],
        "steps": st["step"],
        "particle-steps": ps,
        "particles at the end": st["particles"],
        "frames": av.get("frames_written", 0),
        "images": rd.get("images_written", 0),
        "VTUs": rd.get("files_written", 0),
        "averaging s (busy)": av.get("busy_seconds", 0),
        "rendering s (busy)": rd.get("busy_seconds", 0),
        "wall s": wall if wall is not None else st.get("wall_seconds"),
        "snapshots.h5 bytes": dir_bytes(run, lambda f: f == "snapshots.h5"),
        "fields.h5 bytes": dir_bytes(run, lambda f: f == "fields.h5"),
        "images bytes": dir_bytes(os.path.join(run, "images")),
        "VTU bytes": dir_bytes(run, lambda f: f.endswith(".vtu")),
        "output bytes": dir_bytes(run),
        "peak memory bytes": peak,
    }
    estimated = {
        "simulated time": (e["simulated_time"], b["simulated_time"]),
        "steps": (e["steps"], b["steps"]),
        "particle-steps": (e["particle_steps"], b["particle_steps"]),
        "particles at the end": (e["particles_end"], b["particles_end"]),
        "frames": (e["frames"], b["frames"]),
        "images": (e["images"], b["images"]),
        "VTUs": (e["vtus"], b["vtus"]),
        "averaging s (busy)": (e["seconds"]["averaging"], b["seconds"]["averaging"]),
        "rendering s (busy)": (e["seconds"]["rendering"], b["seconds"]["rendering"]),
        "wall s": (e["seconds"]["total"], b["seconds"]["total"]),
        "snapshots.h5 bytes": (e["output_bytes"]["snapshots"] + e["output_bytes"]["contacts"],
                               b["output_bytes"]["snapshots"] + b["output_bytes"]["contacts"]),
        "fields.h5 bytes": (e["output_bytes"]["fields"], b["output_bytes"]["fields"]),
        "images bytes": (e["output_bytes"]["images"], b["output_bytes"]["images"]),
        "VTU bytes": (e["output_bytes"]["vtus"], b["output_bytes"]["vtus"]),
        "output bytes": (e["output_bytes"]["total"], b["output_bytes"]["total"]),
        "peak memory bytes": (e["peak_memory_bytes"], b["peak_memory_bytes"]),
    }
    print("| figure | expected | bound | measured | measured / expected |")
    print("|---|---|---|---|---|")
    for k, (ex, bo) in estimated.items():
        m = measured[k]
        ratio = "" if m is None or not ex else f"{m / ex:.2f}"
        fmt = lambda x: "–" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))
        print(f"| {k} | {fmt(ex)} | {fmt(bo)} | {fmt(m)} | {ratio} |")


if __name__ == "__main__":
    main()
