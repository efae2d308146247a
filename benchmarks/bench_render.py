"""Render speed (issue 4): `plane` and `pool` at 512x512, 1 spp, 1 thread and all threads, against
Mitsuba 3's light tracer (ptracer, scalar_rgb) at the same sample budget (1 spp) in the same run;
triangles visited (hierarchy nodes) and candidates solved per shading point; the one-thread time
split into pruning (hierarchy tests), solving (the solver), rays (BVH traversals: camera and shadow
rays) and shading (the rest: path weights, Fresnel, light sampling). `--slab N` adds the `slab`
(chain TT) at N x N pixels, which is much slower per pixel. `--equal-error N` adds the
equal-error comparison at N x N: the caustic region's relative MSE of our 1 and 4 spp images and
of ptracer at 1, 4, 16, ... spp against our 64-spp image (pixel-integrated; validated against
ptracer by the tests), and the ptracer time that matches our error (relMSE ~ 1 / spp between the
two budgets that bracket it).

    python benchmarks/bench_render.py [--size 512] [--triangles 2048] [--repeats 3] [--slab 64]
        [--equal-error 128] [--out benchmarks/results/bench_render.json]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_solve import machine, write_results  # noqa: E402

from specpoly import scene as S  # noqa: E402
from specpoly.render import Renderer  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--triangles", type=int, default=2048)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--slab", type=int, default=0, help="also the slab (TT) at this film size (0: no)")
    ap.add_argument("--equal-error", type=int, default=0, help="also the equal-error comparison at this size (0: no)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_render.json"))
    args = ap.parse_args()
    mi = S._mitsuba()
    mi.logger().clear_appenders()  # no progress bars (errors still raise)
    nthreads = os.cpu_count() or 1
    figures = {}
    print(f"{'scene':6s} {'tris':>6s} | {'ours 1t':>8s} {'ours mt':>8s} {'ptracer':>8s} {'ratio':>6s} | "
          f"{'shade pts':>9s} {'nodes/pt':>8s} {'cands/pt':>8s} {'paths':>7s} | {'prune':>6s} {'solve':>6s} "
          f"{'rays':>6s} {'shade':>6s}")
    runs = [("plane", ["R"], args.size), ("pool", ["T"], args.size)]
    if args.slab:
        runs.append(("slab", ["TT"], args.slab))
    for name, chains, size in runs:
        sc = S.builtin(name, args.triangles, size, size)
        with tempfile.TemporaryDirectory() as tmp:
            xml = S.export_mitsuba(sc, os.path.join(tmp, "s.xml"), spp=1, max_depth=3)
            ms = mi.load_file(xml)
            r = Renderer(sc)
            t1, tm, tp, st = [], [], [], None
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                _, st = r.render(chains=chains, threads=1, max_delta=0)
                t1.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                r.render(chains=chains, threads=nthreads, max_delta=0)
                tm.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                np.array(mi.render(ms, spp=1, seed=1))
                tp.append(time.perf_counter() - t0)
        med = {k: statistics.median(v) for k, v in (("ours_1t", t1), ("ours_mt", tm), ("ptracer", tp))}
        ratio = statistics.median([a / b for a, b in zip(t1, tp)])
        pts = max(st["shading_points"], 1)
        fig = {"triangles": sum(len(m.faces) for m in sc.meshes if m.specular), "size": size, "chains": chains, "spp": 1,
               "seconds": med, "ratio_ours_1t_over_ptracer": ratio, "shading_points": st["shading_points"],
               "nodes_per_point": st["nodes"] / pts, "candidates_per_point": st["candidates"] / pts,
               "ratio_ours_mt_over_ptracer": statistics.median([a / b for a, b in zip(tm, tp)]),
               "paths": st["paths"], "split_seconds_1t": {"pruning": st["prune_seconds"], "solving": st["solve_seconds"],
                                                           "rays": st["ray_seconds"], "shading": st["shading_seconds"]}}
        figures[name] = fig
        sp = fig["split_seconds_1t"]
        print(f"{name:6s} {fig['triangles']:6d} | {med['ours_1t']:8.2f} {med['ours_mt']:8.2f} {med['ptracer']:8.2f} "
              f"{ratio:6.2f} | {st['shading_points']:9d} {fig['nodes_per_point']:8.1f} {fig['candidates_per_point']:8.2f} "
              f"{st['paths']:7d} | {sp['pruning']:6.2f} {sp['solving']:6.2f} {sp['rays']:6.2f} {sp['shading']:6.2f}")
    print(f"seconds per image (medians of {args.repeats}); mt = {nthreads} threads; ptracer = Mitsuba 3 light tracer, "
          "1 spp, scalar_rgb, all threads; ratio = ours (1 thread) / ptracer")
    equal = {}
    if args.equal_error:
        print(f"\nequal error, {args.equal_error}x{args.equal_error}, caustic region, relMSE against our 64 spp; "
              f"times on {nthreads} threads")
        print(f"{'scene':6s} | {'ours spp':>8s} {'relMSE':>9s} {'time':>7s} | {'ptracer spp':>11s} {'time':>7s} | "
              f"{'ptracer spp at equal error':>26s} {'time':>7s} {'ratio':>7s}   (* extrapolated, relMSE ~ 1/spp)")
        for name, chains in (("plane", ["R"]), ("pool", ["T"])):
            equal[name] = equal_error(S.builtin(name, args.triangles, args.equal_error, args.equal_error), chains, mi,
                                      nthreads, name)
    write_results({"machine": machine(), "config": vars(args), "figures": figures, "equal_error": equal}, args.out)


def equal_error(sc, chains, mi, nthreads, name):
    r = Renderer(sc)
    ref, _ = r.render(chains=chains, max_delta=0, spp=64, seed=7, threads=nthreads)
    direct, _ = r.render(chains=[], max_delta=0, spp=64, seed=7, threads=nthreads)
    region = (ref - direct).sum(-1) > 0
    scale = (ref[region] ** 2).mean()

    def rel(img):
        return float(((img - ref)[region] ** 2).mean() / scale)

    with tempfile.TemporaryDirectory() as tmp:
        ms = mi.load_file(S.export_mitsuba(sc, os.path.join(tmp, "s.xml"), spp=1, max_depth=3))
        tracer = []  # (spp, relMSE, seconds)
        spp = 1
        while spp <= 16384:
            t0 = time.perf_counter()
            img = np.array(mi.render(ms, spp=spp, seed=3), float)
            tracer.append((spp, rel(img), time.perf_counter() - t0))
            spp *= 4
    out = []
    for ours_spp in (1, 4):
        t0 = time.perf_counter()
        img, _ = r.render(chains=chains, max_delta=0, spp=ours_spp, seed=11, threads=nthreads)
        seconds = time.perf_counter() - t0
        target = rel(img)
        # the first budget at or below our error, and relMSE ~ 1 / spp from the one before it
        # (beyond the largest budget: extrapolated from it, marked)
        match = next((k for k, t in enumerate(tracer) if t[1] <= target), None)
        extrapolated = match is None
        if extrapolated:
            match = len(tracer) - 1
        k = match if extrapolated else max(match - 1, 0)
        eq_spp = tracer[k][0] * tracer[k][1] / target
        eq_time = tracer[match][2] * eq_spp / tracer[match][0]
        row = {"ours_spp": ours_spp, "ours_relmse": target, "ours_seconds": seconds, "ptracer_spp_at_equal_error": eq_spp,
               "ptracer_seconds_at_equal_error": eq_time, "extrapolated": extrapolated,
               "ratio_ours_over_ptracer": seconds / eq_time}
        out.append(row)
        print(f"{name:6s} | {ours_spp:8d} {target:9.2e} {seconds:7.2f} | "
              f"{'':>11s} {'':>7s} | {eq_spp:25.0f}{'*' if extrapolated else ' '} {eq_time:7.2f} {seconds / eq_time:7.3f}")
    for spp, e, t in tracer:
        print(f"{'':6s} | {'':8s} {e:9.2e} {'':7s} | {spp:11d} {t:7.2f} |")
    return {"ours": out, "ptracer": [{"spp": a, "relmse": b, "seconds": c} for a, b, c in tracer]}


if __name__ == "__main__":
    main()
