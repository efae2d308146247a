"""Glints benchmark: the cost of finding every glint (src/specpoly/render/glints.hpp) on the
built-in `foil` and `mirror-pair`, and what the Newton baseline misses on the same candidates.
Prints tables and writes JSON (machine, commit, config, every printed figure).

    python benchmarks/bench_glints.py [--quick] [--repeats 3] [--out benchmarks/results/bench_glints.json]

Rows: `foil` at 16,928 triangles and 256 x 256 (the nearest grid to the Specular Polynomials
paper's tin foil, 16,809 triangles at 256 x 256) and at 200k triangles and 512 x 512, chains R
and R,RR; `mirror-pair` (20k triangles) with R,RR; each on 1 and 2 threads; the foil strongly
crushed (`FOIL_CRUSHED`, 16,928 triangles) with R,RR on 2 threads; and the foil's
scaling with 10k, 50k and 200k triangles (R). Per row: the search's wall time (median of
--repeats, or one run where a search exceeds 20 s; the first search of a Renderer builds the
specular hierarchy, timed apart as
`setup`), its split (candidates found by the hierarchy: prune, wall time (its pair visit shared by the threads); solves and shadow rays:
summed over threads), candidates, glints per chain, queries the solver stopped at its budget,
and the Newton baseline's glints and misses (its glints that are not ours: must be 0).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from statistics import median

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_render import table, uncommitted  # noqa: E402
from bench_solve import machine, write_results  # noqa: E402
from specpoly import scene as S  # noqa: E402
from specpoly.render import Renderer  # noqa: E402

# (scene, triangles, size, chains, threads)
DEFAULT = {
    "rows": [("foil", 16928, 256, ["R"], t) for t in (1, 2)] + [("foil", 16928, 256, ["R", "RR"], t) for t in (1, 2)]
    + [("foil", 200000, 512, ["R"], t) for t in (1, 2)] + [("foil", 200000, 512, ["R", "RR"], 2)]
    + [("mirror-pair", 20000, 256, ["R", "RR"], t) for t in (1, 2)]
    + [("foil-crushed", 16928, 256, ["R", "RR"], 2)],
    "scaling": [10000, 50000, 200000],
}
QUICK = {"rows": [("foil", 2000, 64, ["R"], 1), ("foil", 2000, 64, ["R", "RR"], 2), ("mirror-pair", 1200, 64, ["R", "RR"], 2)],
         "scaling": [1000, 4000]}


def _key(g, i):
    return (int(g["chain"][i]), tuple(int(f) for f in g["faces"][i]), tuple(np.round(g["vertices"][i].ravel(), 7)))


def run_row(name, triangles, size, chains, threads, repeats, newton=True):
    if name == "foil-crushed":  # the foil at its strongly crushed setting (issue 25's glint row)
        sc = S.make_foil(triangles, size, size, crumple=S.FOIL_CRUSHED)
    else:
        sc = S.builtin(name, triangles, size, size)
    r = Renderer(sc)
    t = time.perf_counter()
    _, g, st = r.glints(chains=chains, threads=threads)  # the first: builds the hierarchy
    first = time.perf_counter() - t
    times, stats = [st["seconds"]], [st]
    # a search longer than 20 s is measured once (its figures are that run's, not a median)
    repeats = repeats if st["seconds"] < 20 else 1
    for _ in range(repeats - 1):
        _, g2, st2 = r.glints(chains=chains, threads=threads)
        times.append(st2["seconds"])
        stats.append(st2)
    mid = stats[int(np.argsort(times)[len(times) // 2])]
    per = np.bincount(g["chain"], minlength=len(chains))
    row = {"scene": name, "triangles": int(sum(len(m.faces) for m in sc.meshes if m.specular)), "size": size,
           "chains": ",".join(chains), "threads": threads, "seconds": median(times),
           "setup_seconds": max(0.0, first - st["seconds"]), "prune_seconds": mid["prune_seconds"],
           "solve_seconds": mid["solve_seconds"], "ray_seconds": mid["ray_seconds"], "candidates": mid["candidates"],
           "nodes": mid["nodes"], "glints": int(len(g["value"])),
           "per_chain": ", ".join(f"{c} {int(n)}" for c, n in zip(chains, per)), "truncated": mid["solver_truncated"],
           "outside": mid["outside"], "repeats": repeats}
    if newton:
        _, gn, stn = r.glints(chains=chains, threads=threads, method="newton")
        ours = {_key(g, i) for i in range(len(g["value"]))}
        theirs = {_key(gn, i) for i in range(len(gn["value"]))}
        row.update(newton_glints=len(theirs), newton_missed=len(ours - theirs), newton_not_ours=len(theirs - ours),
                   newton_seconds=stn["seconds"])
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a test of the script)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats for medians (default 3; --quick 1)")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/bench_glints.json; "
                    "--quick: bench_glints_quick.json)")
    args = ap.parse_args()
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    if repeats < 1:
        ap.error("--repeats: must be at least 1")
    out = args.out or os.path.join(HERE, "results", "bench_glints_quick.json" if args.quick else "bench_glints.json")
    cfg = QUICK if args.quick else DEFAULT
    info = machine()
    info["uncommitted_changes"] = uncommitted()
    print(f"{info['cpu']}, {info['cores']} cores, commit {info['commit']}; repeats {repeats}")
    rows = [run_row(*r, repeats) for r in cfg["rows"]]
    cols = [("scene", "scene", "s"), ("tris", "triangles", "d"), ("size", "size", "d"), ("chains", "chains", "s"),
            ("thr", "threads", "d"), ("search s", "seconds", ".3f"), ("setup s", "setup_seconds", ".2f"),
            ("prune s", "prune_seconds", ".3f"), ("solve s", "solve_seconds", ".3f"), ("rays s", "ray_seconds", ".3f"),
            ("cands", "candidates", "d"), ("glints", "glints", "d"), ("per chain", "per_chain", "s"),
            ("trunc", "truncated", "d"), ("Newton", "newton_glints", "d"), ("missed", "newton_missed", "d"),
            ("not ours", "newton_not_ours", "d")]
    table("glints: every path from the camera's centre to the point light", rows, cols,
          "search s = the glint search's wall time (median of the repeats; one run where it exceeds 20 s), setup s = the first search's extra (the hierarchy's "
          "build); prune s is wall time, solve s and rays s are summed over threads; trunc = solver queries stopped at "
          "their budget (paths there may be missing); Newton = the Path Cuts baseline on the same candidates, "
          "missed = our glints it does not find, not ours = its glints we do not have")
    scaling = [run_row("foil", n, 256, ["R"], 2, repeats, newton=False) for n in cfg["scaling"]]
    table("foil R on 2 threads, by triangle count", scaling,
          [("tris", "triangles", "d"), ("search s", "seconds", ".4f"), ("setup s", "setup_seconds", ".2f"),
           ("cands", "candidates", "d"), ("nodes", "nodes", "d"), ("glints", "glints", "d")])
    write_results({"machine": info, "config": {"quick": args.quick, "repeats": repeats, "sizes": cfg, "out": out},
                   "rows": rows, "scaling": scaling}, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
