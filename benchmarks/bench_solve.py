"""Speed of the single-vertex solvers (issue 2): ns per candidate triangle for R and T,
polynomial vs the Newton baseline in the same run, one thread and all threads, with a stage
breakdown. Prints a table and writes JSON (machine, commit, config, figures).

    python benchmarks/bench_solve.py [--repeats 7] [--out benchmarks/results/bench_solve.json]

Mixes (every triangle of a mesh is a candidate for every query point, as before any hierarchy
prunes them, so most candidates have no solution):
  caustic-R : a wavy mirror height field (3200 triangles), a light above, receivers above it.
  caustic-T : a wavy water surface (3200 triangles), a light above, receivers on a floor below.
  glint-R/T : 4096 tiny triangles (1e-3) with strongly varying normals, 16 cameras and a light
              5 away (a quarter of the R candidates hold a glint: the hardest mix for the ratio).
Medians of interleaved repeats; the machine is noisy, ratios are taken within one repeat.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

import specpoly


def height_field(grid, amp, freq, size=2.0):
    xs = np.linspace(-size / 2, size / 2, grid + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = amp * np.sin(freq * X) * np.cos(freq * 0.7 * Y)
    dzdx = amp * freq * np.cos(freq * X) * np.cos(freq * 0.7 * Y)
    dzdy = -amp * freq * 0.7 * np.sin(freq * X) * np.sin(freq * 0.7 * Y)
    P = np.stack([X, Y, Z], -1)
    Nrm = np.stack([-dzdx, -dzdy, np.ones_like(Z)], -1)
    Nrm /= np.linalg.norm(Nrm, axis=-1, keepdims=True)
    tris_p, tris_n = [], []
    for i in range(grid):
        for j in range(grid):
            for idx in (((i, j), (i + 1, j), (i + 1, j + 1)), ((i, j), (i + 1, j + 1), (i, j + 1))):
                tris_p.append([P[a, b] for a, b in idx])
                tris_n.append([Nrm[a, b] for a, b in idx])
    return np.array(tris_p), np.array(tris_n)


def glint_mesh(rng, count, size=1e-3, spread=0.05):
    centers = np.c_[rng.uniform(-spread, spread, (count, 2)), np.zeros(count)]
    p = centers[:, None, :] + size * np.c_[rng.normal(size=(count * 3, 2)), np.zeros(count * 3)].reshape(count, 3, 3)
    n = np.array([0, 0, 1.0]) + 0.35 * rng.normal(size=(count, 3, 3))
    return p, n


def make_mixes(rng):
    mixes = {}
    p, n = height_field(40, 0.05, 6.0)
    light = np.array([0.3, 0.2, 2.0])
    recv_R = np.c_[rng.uniform(-1, 1, (16, 2)), rng.uniform(0.2, 1.0, 16)]
    recv_T = np.c_[rng.uniform(-1, 1, (16, 2)), np.full(16, -1.0)]
    for name, recv in (("caustic-R", recv_R), ("caustic-T", recv_T)):
        chain = name[-1]
        P = np.tile(p, (len(recv), 1, 1))[:, None]
        N = np.tile(n, (len(recv), 1, 1))[:, None]
        start = np.repeat(recv, len(p), axis=0)
        mixes[name] = dict(chain=chain, positions=P, normals=N, start=start, end=light, eta=1.33)
    gp, gn = glint_mesh(rng, 4096)
    cams = np.c_[rng.uniform(-1, 1, (16, 2)) + [0.0, -3.0], np.full(16, 4.0)]
    for chain, light in (("R", np.array([1.0, 3.0, 4.0])), ("T", np.array([1.0, 3.0, -4.0]))):
        P = np.tile(gp, (len(cams), 1, 1))[:, None]
        N = np.tile(gn, (len(cams), 1, 1))[:, None]
        mixes[f"glint-{chain}"] = dict(chain=chain, positions=P, normals=N, start=np.repeat(cams, len(gp), axis=0),
                                       end=light, eta=1.5)
    return mixes


def run(mix, method, threads, stage=4, exclusion=True):
    cfg = specpoly.SolverConfig()
    cfg.stop_after_stage = stage
    cfg.exclusion_test = exclusion
    t0 = time.perf_counter()
    res = specpoly.solve_batch(mix["chain"], mix["positions"], mix["normals"], mix["start"], mix["end"],
                               eta=mix["eta"], method=method, threads=threads, config=cfg)
    dt = time.perf_counter() - t0
    return dt / len(mix["positions"]) * 1e9, res


def machine():
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=os.path.dirname(__file__)).stdout.strip()
    except OSError:
        commit = "unknown"
    return {"cpu": cpu, "cores": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform(),
            "commit": commit, "specpoly": specpoly.__version__}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_solve.json"))
    args = ap.parse_args()
    rng = np.random.default_rng(2024)
    mixes = make_mixes(rng)
    nthreads = os.cpu_count() or 1

    configs = [
        ("poly", "polynomial", 1, 4, True),
        ("newton", "newton", 1, 4, True),
        ("newton-noexcl", "newton", 1, 4, False),
        ("poly-noexcl", "polynomial", 1, 4, False),
        ("stage1", "polynomial", 1, 1, True),
        ("stage2", "polynomial", 1, 2, True),
        ("stage3", "polynomial", 1, 3, True),
        ("poly-mt", "polynomial", nthreads, 4, True),
        ("newton-mt", "newton", nthreads, 4, True),
    ]
    samples = {m: {c[0]: [] for c in configs} for m in mixes}
    counts = {}
    for _ in range(args.repeats):
        for mname, mix in mixes.items():
            for cname, method, threads, stage, excl in configs:
                ns, res = run(mix, method, threads, stage, excl)
                samples[mname][cname].append(ns)
                if stage == 4 and threads == 1:
                    counts[(mname, cname)] = (len(res), res.stats)
    figures = {}
    print(f"{'mix':10s} {'cands':>7s} {'paths':>6s} {'newton':>6s} | {'poly':>7s} {'newton':>7s} {'ratio':>6s} | "
          f"{'poly*':>7s} {'newton*':>7s} {'ratio*':>6s} | {'coef':>5s} {'elim':>5s} {'roots':>5s} {'polish':>6s} | "
          f"{'poly-mt':>7s} {'newt-mt':>7s}")
    for mname, mix in mixes.items():
        med = {c: statistics.median(v) for c, v in samples[mname].items()}
        ratio = statistics.median([p / n for p, n in zip(samples[mname]["poly"], samples[mname]["newton"])])
        ratio_raw = statistics.median([p / n for p, n in zip(samples[mname]["poly"], samples[mname]["newton-noexcl"])])
        stats = counts[(mname, "poly")][1]
        fig = {
            "candidates": len(mix["positions"]),
            "paths_polynomial": counts[(mname, "poly")][0],
            "paths_newton": counts[(mname, "newton")][0],
            "ns_per_candidate": med,
            "ratio_poly_over_newton_same_exclusion": ratio,
            "ratio_poly_over_plain_newton": ratio_raw,
            "stage_ns": {
                "coefficients_and_exclusion": med["stage1"],
                "elimination": med["stage2"] - med["stage1"],
                "roots": med["stage3"] - med["stage2"],
                "recovery_polish_validate": med["poly"] - med["stage3"],
            },
            "stats_polynomial": stats,
        }
        figures[mname] = fig
        st = fig["stage_ns"]
        print(f"{mname:10s} {fig['candidates']:7d} {fig['paths_polynomial']:6d} {fig['paths_newton']:6d} | "
              f"{med['poly']:7.0f} {med['newton-noexcl']:7.0f} {ratio_raw:6.2f} | "
              f"{med['poly']:7.0f} {med['newton']:7.0f} {ratio:6.2f} | "
              f"{st['coefficients_and_exclusion']:5.0f} {st['elimination']:5.0f} {st['roots']:5.0f} "
              f"{st['recovery_polish_validate']:6.0f} | {med['poly-mt']:7.0f} {med['newton-mt']:7.0f}")
    print("ns per candidate, medians of", args.repeats, "interleaved repeats; ratio = poly / plain Newton (Path Cuts);")
    print("* = both methods with the certified coplanarity exclusion; -mt =", nthreads, "threads")
    out = {"machine": machine(), "config": {"repeats": args.repeats, "threads_mt": nthreads,
                                            "newton_iterations": 5, "newton_seeds": 1}, "figures": figures}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    os.replace(tmp, args.out)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
