"""Two-vertex chains on the meshes users bring, each stage's cost beside the built-in twins: the
public meshes of ../shared/meshes (Spot, fandisk, a modelling tool's UV sphere) written as Mitsuba
files by its make_scenes.py (gold: chains R,RR; glass: R,TT; under a point light and a sphere light
of radius 1% of the scene), a teapot-like gold object and a scan-like Spot of 94k triangles as
glass written alike (extra_meshes.py), and the procedural ring (RR) and ball (TT). Each scene renders once in a
child process of its own (so that its peak memory is its own, and a scene that stalls is stopped
at --timeout and reported as such), with default options at --size x --size, 1 spp, all threads.

Columns: triangles of the specular mesh; beams built and the build's wall time; shading points;
candidates (tuples given to the solver) per point; thread time per shading point (all of it, and
its solving part); the solver queries' tail: the 99th and 99.9th percentile and the slowest
query (from the render's solve-time histogram, factor-of-two buckets: the bucket's upper edge),
and the share of solving time spent in the slowest 1% of queries; truncated queries; the render's
wall time (beam build included); peak resident memory (VmHWM).

    python benchmarks/bench_real_meshes.py [--size 32] [--timeout 600] [--only spot_gold_point,ring]
        [--meshes ../shared/meshes] [--out benchmarks/results/bench_real_meshes.json]

`--quick` renders every scene at 4x4 (a test of the script) and writes bench_real_meshes_quick.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(__file__))
from bench_solve import machine, write_results  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
MESHES = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "meshes"))
REAL = [f"{m}_{mat}_{light}" for m in ("spot", "fandisk", "uv_sphere") for mat in ("gold", "glass")
        for light in ("point", "sphere")]
# written here (extra_meshes.py): a teapot-like gold object, a 94k-triangle scan-like Spot as glass
EXTRA = ["teapot_gold_point", "teapot_gold_sphere", "spot_scan_glass_point", "spot_scan_glass_sphere"]
BUILTIN = {"ring": (570, ["R", "RR"]), "ball": (2028, ["R", "TT"])}


def peak_mb():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def tail(hist, q):
    """The upper edge (seconds) of the bucket holding quantile q of the queries."""
    total = sum(hist)
    if total == 0:
        return 0.0
    acc = 0
    for b, n in enumerate(hist):
        acc += n
        if acc >= q * total:
            return 2.0 ** (b + 1) * 1e-9
    return 2.0 ** len(hist) * 1e-9


def slowest_share(hist, frac=0.01):
    """The share of the histogram's time (bucket centres) in its slowest `frac` of queries."""
    total = sum(hist)
    if total == 0:
        return 0.0
    centre = [2.0 ** (b + 0.5) for b in range(len(hist))]
    all_time = sum(n * c for n, c in zip(hist, centre))
    left, slow = frac * total, 0.0
    for b in range(len(hist) - 1, -1, -1):
        take = min(hist[b], left)
        slow += take * centre[b]
        left -= take
        if left <= 0:
            break
    return slow / all_time if all_time else 0.0


def one(name, path, size):
    """Renders one scene in this process; prints one JSON line."""
    from specpoly import scene as S
    from specpoly.render import Renderer
    if name in BUILTIN:
        tris, chains = BUILTIN[name]
        sc = S.builtin(name, tris, size, size)
    else:
        sc = S.load_mitsuba(path)
        sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, width=size, height=size))
        chains = ["R", "RR"] if "_gold_" in name else ["R", "TT"]
    faces = max(len(m.faces) for m in sc.meshes if not isinstance(m.material, S.Diffuse))
    t0 = time.perf_counter()
    r = Renderer(sc)
    _, st = r.render(chains=chains, glints=False)
    wall = time.perf_counter() - t0
    pts = max(1, st["shading_points"])
    h = st["solve_times"]
    print(json.dumps(dict(scene=name, chains=",".join(chains), triangles=faces, beams=st["beams"],
                          beam_seconds=st["beam_seconds"], shading_points=st["shading_points"],
                          candidates_per_point=st["candidates"] / pts, ms_per_point=1e3 * st["total_seconds"] / pts,
                          solve_ms_per_point=1e3 * st["solve_seconds"] / pts, queries=sum(h),
                          p99_ms=1e3 * tail(h, 0.99), p999_ms=1e3 * tail(h, 0.999), max_ms=1e3 * tail(h, 1.0),
                          slowest1_share=slowest_share(h), truncated=st["solver_truncated"],
                          chain_paths=st["chain_paths"], wall_seconds=wall, peak_mb=peak_mb(),
                          solve_times=h)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--only", default=None, help="comma-separated scene names (default: all)")
    ap.add_argument("--meshes", default=MESHES)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--one", nargs=2, help=argparse.SUPPRESS)  # child: NAME PATH
    args = ap.parse_args()
    if args.quick:
        args.size = 4
    if args.one:
        one(args.one[0], args.one[1], args.size)
        return
    names = args.only.split(",") if args.only else REAL + EXTRA + list(BUILTIN)
    out = {"machine": machine(), "config": dict(size=args.size, timeout=args.timeout, spp=1, options="defaults"),
           "rows": []}
    head = (f"{'scene':26s} {'chains':6s} {'tris':>6s} {'beams':>9s} {'build s':>8s} {'points':>6s} {'cand/pt':>8s} "
            f"{'ms/pt':>8s} {'solve':>8s} {'p99 ms':>7s} {'p99.9':>7s} {'max ms':>8s} {'slow1%':>6s} {'trunc':>5s} "
            f"{'wall s':>7s} {'peak MB':>8s}")
    print(head)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, os.path.join(args.meshes, "make_scenes.py"), tmp], check=True,
                       capture_output=True)
        if any(n in EXTRA for n in names):
            import extra_meshes
            extra_meshes.write_all(tmp)
        for name in names:
            path = os.path.join(tmp, name + ".xml")
            cmd = [sys.executable, __file__, "--size", str(args.size), "--one", name, path]
            t0 = time.perf_counter()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
                # (Mitsuba's warnings may leave a colour code before the line)
                rows = [json.loads(x[x.index("{"):]) for x in p.stdout.splitlines() if "{" in x and x.rstrip().endswith("}")]
                row = rows[-1] if rows else dict(scene=name, error=(p.stderr.strip().splitlines() or ["failed"])[-1])
            except subprocess.TimeoutExpired:
                row = dict(scene=name, error=f"did not finish in {args.timeout:.0f} s")
            row.setdefault("wall_seconds", time.perf_counter() - t0)
            out["rows"].append(row)
            if "error" in row:
                print(f"{name:26s} {row['error']}")
            else:
                print(f"{name:26s} {row['chains']:6s} {row['triangles']:6d} {row['beams']:9d} {row['beam_seconds']:8.2f} "
                      f"{row['shading_points']:6d} {row['candidates_per_point']:8.1f} {row['ms_per_point']:8.3f} "
                      f"{row['solve_ms_per_point']:8.3f} {row['p99_ms']:7.3f} {row['p999_ms']:7.3f} {row['max_ms']:8.2f} "
                      f"{row['slowest1_share']:6.2f} {row['truncated']:5d} {row['wall_seconds']:7.1f} {row['peak_mb']:8.0f}",
                      flush=True)
    default = "bench_real_meshes_quick.json" if args.quick else "bench_real_meshes.json"
    write_results(out, args.out or os.path.join(HERE, "results", default))


if __name__ == "__main__":
    main()
