#!/usr/bin/env python3
"""Random drops of the paper's Case I over the values it leaves unstated, scored against the bands
the paper's rows set (../shared/paper/calibration-case-I.md, reference-case.md).

Each drop is one `flywheel-hil sweep --cases I` with a random draw of `--set`s inside the ranges
below; it prints one JSON line per drop (the draw, the PIs, and each band's use, 1 = at the edge).
`--front` then reads those lines back and prints how I-3's PI 2 trades against its ball rise.

    cargo build --release
    python3 tools/case_i_search.py --space drop --drops 400 --seed 1 > drops.jsonl
    python3 tools/case_i_search.py --front drops.jsonl

Only the standard library; the binary is target/release/flywheel-hil unless --bin names one.
"""

import argparse
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile

# Case I, paper: PI 1 (N), PI 3 (mm) of I-1…I-4.
CASE_I = {"I-1": (866.7, 0.1904), "I-2": (868.0, 0.1904), "I-3": (997.9, 0.1837), "I-4": (4296.4, 0.1248)}
# I-3, paper (reference-case.md): value, band kind, band.
I3 = {
    "peak_impulse_n_s": (160.8, "pct", 0.25),
    "rub_heat_j": (1964.4, "pct", 0.25),
    "total_heat_j": (2032.2, "pct", 0.25),
    "max_drag_power_w": (346.2, "pct", 0.30),
    "dt_inner_race_c": (55.6, "pct", 0.30),
    "dt_ball_c": (29.3, "factor", 1.5),
    "dt_outer_lubricant_c": (9.3, "factor", 1.5),
}
FLYWHEEL_MASS_KG, FLYWHEEL_TRANSVERSE_MOI = 26.71, 0.446


def log_uniform(rng, a, b):
    return math.exp(rng.uniform(math.log(a), math.log(b)))


def draw(rng, space):
    """One draw of `--set`s: `drop` moves only what acts in contact (the rig is untouched);
    `hub` also moves the flywheel hub, which the levitated rig feels."""
    d = {
        "scenario.initial_radial_velocity_m_s": rng.uniform(0.045, 0.085),
        "scenario.initial_velocity_direction_deg": rng.uniform(0.0, 360.0),
        "catcher.assembly_polar_moi_kg_m2": rng.uniform(1.3e-4, 1.75e-4),
        "contact.hunt_crossley_alpha_s_per_m": rng.uniform(0.08, 0.2),
        "contact.radial_stiffness_n_per_m_pow": log_uniform(rng, 1e9, 2.5e9),
        "sfd.housing_contact_stiffness_n_per_m": log_uniform(rng, 2e8, 2e9),
    }
    if space == "hub":
        k, zeta = log_uniform(rng, 1.6e8, 2.0e8), log_uniform(rng, 0.003, 0.02)
        kr = log_uniform(rng, 5e4, 4e5)
        c = 2.0 * zeta * math.sqrt(k * FLYWHEEL_MASS_KG)
        cr = 2.0 * 0.022 * math.sqrt(kr * FLYWHEEL_TRANSVERSE_MOI)
        for axis in ("x", "y"):
            d[f"flywheel.hub.kt_{axis}{axis}_n_per_m"] = k
            d[f"flywheel.hub.ct_{axis}_n_s_per_m"] = c
            d[f"flywheel.hub.kr_{axis}{axis}_n_m_per_rad"] = kr
            d[f"flywheel.hub.cr_{axis}_n_m_s_per_rad"] = cr
        # 1% skew cross-coupling, as config/rig.toml [flywheel.hub].
        d["flywheel.hub.kt_xy_n_per_m"], d["flywheel.hub.kt_yx_n_per_m"] = 0.01 * k, -0.01 * k
        d["flywheel.hub.kr_xy_n_m_per_rad"], d["flywheel.hub.kr_yx_n_m_per_rad"] = 0.01 * kr, -0.01 * kr
    return d


def sweep(binary, sets):
    out = tempfile.mkdtemp()
    try:
        args = [binary, "sweep", "--cases", "I", "--jobs", "2", "--out", out]
        for s in sets:
            args += ["--set", s]
        r = subprocess.run(args, capture_output=True, text=True)
        if r.returncode:
            return None, r.stderr.strip().splitlines()[-1:]
        with open(f"{out}/summary.json") as f:
            return json.load(f)["cases"], None
    finally:
        shutil.rmtree(out, ignore_errors=True)


def bands(cases):
    """Each band's use: |error| / band, 1 at the band's edge."""
    u = {}
    for case, (force, gap) in CASE_I.items():
        p = cases[case]["pis"]
        u[f"{case} PI1"] = abs(p["peak_normal_force_n"] / force - 1.0) / (0.20 if case == "I-3" else 0.35)
        u[f"{case} PI3"] = abs(p["min_mb_air_gap_mm"] - gap) / 0.03
    p = cases["I-5"]["pis"]
    u["I-5 PI1>=10kN"] = 1e4 / max(p["peak_normal_force_n"], 1.0)
    u["I-5 PI3<0"] = 1.0 + p["min_mb_air_gap_mm"] / 0.02
    u["I-5 PI4<=-4000"] = -4000.0 / min(p["final_whirl_rev_per_min"], -1.0)
    p = cases["I-3"]["pis"]
    for key, (paper, kind, band) in I3.items():
        r = p[key] / paper
        u[f"I-3 {key}"] = abs(r - 1.0) / band if kind == "pct" else abs(math.log(r)) / math.log(band)
    return u


def search(a):
    if not os.access(a.bin, os.X_OK):
        print(f"case_i_search: no flywheel-hil binary at {a.bin} (cargo build --release, or --bin PATH)", file=sys.stderr)
        return 2
    rng = random.Random(a.seed)
    for _ in range(a.drops):
        d = draw(rng, a.space)
        sets = a.set + [f"{k}={v:.6g}" for k, v in d.items()]
        cases, err = sweep(a.bin, sets)
        if cases is None:
            print(json.dumps({"set": sets, "error": err}), flush=True)
            continue
        pis = {c: cases[c]["pis"] for c in sorted(cases)}
        print(json.dumps({"set": sets, "pis": pis, "bands": bands(cases)}), flush=True)
    return 0


def front(path):
    """I-3's PI 2 against its ball rise over the drops that meet every other band."""
    rows, n = [], 0
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            if "bands" not in r:
                continue
            n += 1
            rest = [v for k, v in r["bands"].items() if not k.startswith(("I-3 peak_impulse", "I-3 dt_ball", "I-3 dt_outer"))]
            if max(rest) <= 1.0:
                p = r["pis"]["I-3"]
                rows.append((p["peak_impulse_n_s"], p["dt_ball_c"], p["dt_outer_lubricant_c"]))
    rows.sort()
    print(f"{n} drops, {len(rows)} meet every band but I-3's PI 2, dT_b and dT_Le")
    print("front (the warmest ball at each impulse or less): PI 2 (N s), dT_b, dT_Le (C)")
    best = -1.0
    for pi2, tb, tle in rows:
        if tb > best:
            best = tb
            print(f"  {pi2:7.1f} {tb:6.2f} {tle:6.2f}")
    both = [r for r in rows if r[0] <= 160.8 * 1.25 and r[1] >= 29.3 / 1.5]
    print(f"{len(both)} inside both PI 2 (<= 201.0 N s) and dT_b (>= 19.53 C) bands")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="target/release/flywheel-hil")
    ap.add_argument("--space", choices=["drop", "hub"], default="drop")
    ap.add_argument("--drops", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], help="a fixed --set for every drop")
    ap.add_argument("--front", metavar="JSONL", help="summarise drops written earlier")
    a = ap.parse_args()
    if a.front:
        front(a.front)
        return 0
    return search(a)


if __name__ == "__main__":
    sys.exit(main())
