"""Speed of the solvers: ns per candidate triangle for R and T and us per candidate
triangle pair for RR, RT, TR, TT, polynomial vs the Newton baseline in the same run, one
thread and all threads, with a stage breakdown. Prints tables and writes JSON (machine, commit,
config, figures).

    python benchmarks/bench_solve.py [--repeats 7] [--only single|pair] [--out benchmarks/results/bench_solve.json]

Mixes (every triangle of a mesh is a candidate for every query point, as before any hierarchy
prunes them, so most candidates have no solution):
  caustic-R : a wavy mirror height field (3200 triangles), a light above, receivers above it.
  caustic-T : a wavy water surface (3200 triangles), a light above, receivers on a floor below.
  glint-R/T : 4096 tiny triangles (1e-3) with strongly varying normals, 16 cameras and a light
              5 away (a quarter of the R candidates hold a glint: the hardest mix for the ratio).
Pair mixes (every pair of triangles of two meshes, for a few endpoint pairs, as before any
hierarchy prunes them):
  scene-RR : two wavy mirrors 1 apart facing each other (128 triangles each), a light between.
  scene-RT : light between a wavy mirror above and a water surface below, receivers under water.
  scene-TR : the same paths traced from the receivers' side.
  scene-TT : a glass slab with two wavy faces, a light above, receivers below.
  hard-XX  : the 250 cases per chain of the two-vertex oracle (tests/data/oracle_double.npz): large
             curved triangles close to the endpoints, most holding one or more paths.
The authors' RR design is timed on hard-RR as a reference: the numeric 15x15 Bezout determinant
at 101 values of v1 per pair (its elimination alone; bracketing and recovery not included).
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


def flipped(p, n, z):
    """A height field mirrored to face down at height z (winding kept consistent with the normals)."""
    p, n = p.copy(), n.copy()
    p[..., 2] = z - p[..., 2]
    n[..., 2] *= -1
    return p[:, [0, 2, 1]], n[:, [0, 2, 1]]


def all_pairs(P1, N1, P2, N2, starts, ends, chain, eta):
    i, j = (a.ravel() for a in np.meshgrid(np.arange(len(P1)), np.arange(len(P2)), indexing="ij"))
    P, N = np.stack([P1[i], P2[j]], 1), np.stack([N1[i], N2[j]], 1)
    k = len(starts)
    return dict(chain=chain, positions=np.tile(P, (k, 1, 1, 1)), normals=np.tile(N, (k, 1, 1, 1)),
                start=np.repeat(starts, len(P), axis=0), end=np.repeat(ends, len(P), axis=0),
                eta=np.full((k * len(P), 2), eta))


def make_pair_mixes(rng, grid=8):
    mixes = {}
    lo_p, lo_n = height_field(grid, 0.03, 5.0)
    hi_p, hi_n = flipped(*height_field(grid, 0.03, 4.0), 1.0)
    light = np.array([0.2, 0.1, 0.5])
    recv = np.c_[rng.uniform(-0.8, 0.8, (2, 2)), rng.uniform(0.2, 0.8, 2)]
    mixes["scene-RR"] = all_pairs(lo_p, lo_n, hi_p, hi_n, recv, np.array([light] * 2), "RR", 1.5)
    lights = np.array([light, light + [0.3, -0.2, 0.1]])
    under = np.c_[rng.uniform(-0.8, 0.8, (2, 2)), np.full(2, -0.5)]
    mixes["scene-RT"] = all_pairs(hi_p, hi_n, lo_p, lo_n, lights, under, "RT", 1.33)
    mixes["scene-TR"] = all_pairs(lo_p, lo_n, hi_p, hi_n, under, lights, "TR", 1.33)
    bot_p, bot_n = flipped(*height_field(grid, 0.02, 4.0), -0.3)
    mixes["scene-TT"] = all_pairs(lo_p, lo_n, bot_p, bot_n, np.array([[0.1, 0.2, 1.0], [-0.3, 0.1, 1.2]]),
                                  np.array([[0.2, -0.1, -1.0]] * 2), "TT", 1.5)
    data = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "oracle_double.npz")
    cases = dict(np.load(data))
    for chain in ("RR", "RT", "TR", "TT"):
        rows = np.flatnonzero(cases["chain"] == chain)
        mixes[f"hard-{chain}"] = dict(chain=chain, positions=cases["p"][rows], normals=cases["n"][rows],
                                      start=cases["start"][rows], end=cases["end"][rows], eta=cases["eta"][rows])
    return mixes


def run(mix, method, threads, stage=4, exclusion=True, seeds=None):
    """ns per candidate of one batch solve of `mix`, and its result."""
    cfg = specpoly.SolverConfig()
    cfg.stop_after_stage = stage
    cfg.exclusion_test = exclusion
    if seeds is not None:
        cfg.newton_seeds = seeds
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


def bench_pairs(repeats, nthreads):
    """us per candidate pair: polynomial, Newton (centroids, and 4 seeds per triangle), the pair
    exclusion test alone (stage 1), and on hard-RR the authors' elimination design."""
    from specpoly import _core

    mixes = make_pair_mixes(np.random.default_rng(2026))
    configs = [("poly", "polynomial", 1, 4, 1), ("newton", "newton", 1, 4, 1), ("newton4", "newton", 1, 4, 4),
               ("stage1", "polynomial", 1, 1, 1), ("poly-mt", "polynomial", nthreads, 4, 1)]
    samples = {m: {c[0]: [] for c in configs} for m in mixes}
    samples["hard-RR"]["authors"] = []
    counts = {}
    for _ in range(repeats):
        for mname, mix in mixes.items():
            for cname, method, threads, stage, seeds in configs:
                ns, res = run(mix, method, threads, stage, seeds=seeds)
                samples[mname][cname].append(ns / 1000.0)
                if stage == 4 and threads == 1:
                    counts[(mname, cname)] = (len(res), res.stats)
            if mname == "hard-RR":
                sec, used, _ = _core.solver.bezout_sampling_reference(
                    np.ascontiguousarray(mix["positions"]), np.ascontiguousarray(mix["normals"]),
                    np.ascontiguousarray(mix["start"]), np.ascontiguousarray(mix["end"]), 101)
                samples[mname]["authors"].append(sec / used * 1e6)
    figures = {}
    print(f"\n{'mix':9s} {'pairs':>6s} {'paths':>5s} {'n1':>4s} {'n4':>4s} | {'poly':>8s} {'newton':>7s} {'newt4':>7s} "
          f"{'ratio':>6s} | {'pairtest':>8s} {'subdiv':>8s} {'us/surv':>8s} {'pc/surv':>7s} | {'poly-mt':>8s} {'authors':>8s}")
    for mname, mix in mixes.items():
        med = {c: statistics.median(v) for c, v in samples[mname].items()}
        ratio = statistics.median([p / n for p, n in zip(samples[mname]["poly"], samples[mname]["newton"])])
        n, st = counts[(mname, "poly")]
        survivors = st["queries"] - st["excluded"] - st["side_rejected"]
        subdiv = med["poly"] - med["stage1"]
        per_surv = subdiv * len(mix["positions"]) / max(survivors, 1)
        fig = {
            "pairs": len(mix["positions"]),
            "paths_polynomial": n,
            "paths_newton": counts[(mname, "newton")][0],
            "paths_newton4": counts[(mname, "newton4")][0],
            "us_per_pair": med,
            "ratio_poly_over_newton": ratio,
            "stage_us_per_pair": {"pair_exclusion": med["stage1"], "subdivision_polish_validate": subdiv},
            "pairs_surviving_pair_test": survivors,
            "us_per_surviving_pair": per_surv,
            "pieces_per_surviving_pair": st["pieces"] / max(survivors, 1),
            "stats_polynomial": st,
        }
        if "authors" in med:
            fig["authors_design_elimination_us_per_pair"] = med["authors"]
        figures[mname] = fig
        print(f"{mname:9s} {fig['pairs']:6d} {n:5d} {fig['paths_newton']:4d} {fig['paths_newton4']:4d} | "
              f"{med['poly']:8.2f} {med['newton']:7.2f} {med['newton4']:7.2f} {ratio:6.2f} | {med['stage1']:8.2f} "
              f"{subdiv:8.2f} {per_surv:8.1f} {fig['pieces_per_surviving_pair']:7.1f} | {med['poly-mt']:8.2f} "
              f"{med.get('authors', float('nan')):8.1f}")
    print("us per candidate pair, medians of", repeats, "interleaved repeats; n1/n4 = paths Newton finds from the")
    print("centroids / 4 seeds per triangle; ratio = poly / newton (centroids); pairtest = the pair exclusion")
    print("test alone; us/surv, pc/surv = subdivision time and pieces per pair that survives it; -mt =", nthreads,
          "threads; authors = their RR elimination design (101 Bezout determinants per pair)")
    return figures


def write_results(out: dict, path: str) -> None:
    """JSON results, written atomically."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    os.replace(tmp, path)
    print("wrote", path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--only", choices=["single", "pair"], default=None)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_solve.json"))
    args = ap.parse_args()
    rng = np.random.default_rng(2024)
    mixes = make_mixes(rng) if args.only != "pair" else {}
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
    if mixes:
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
    if mixes:
        print("ns per candidate, medians of", args.repeats, "interleaved repeats; ratio = poly / plain Newton (Path Cuts);")
        print("* = both methods with the certified coplanarity exclusion; -mt =", nthreads, "threads")
    pair_figures = bench_pairs(args.repeats, nthreads) if args.only != "single" else {}
    out = {"machine": machine(), "config": {"repeats": args.repeats, "threads_mt": nthreads,
                                            "newton_iterations": 5, "newton_seeds": 1}, "figures": figures,
           "pair_figures": pair_figures}
    write_results(out, args.out)


if __name__ == "__main__":
    main()
