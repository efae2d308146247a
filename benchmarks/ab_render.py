"""A/B render timing of two builds of specpoly (two Python interpreters, each with its own
install), interleaved in one run so that the machine's drift falls on both alike: the check that
a change which should cost nothing (a refactor) costs nothing.

    python benchmarks/ab_render.py --a /path/to/base/venv/bin/python --b python

Each workload renders a built-in scene, one thread, fixed settings (seeded), without glints
where the build has them, in a fresh process per repeat; prints per workload the median seconds of each build, the median of the per-repeat
ratios b / a, and whether the images are identical; writes JSON (machine, builds, config, runs)
to benchmarks/results/ab_render.json. Label each build with --a-label / --b-label when it is an
install rather than a checkout (a checkout is labelled by its commit).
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

HERE = os.path.dirname(os.path.abspath(__file__))

# (scene, triangles, size, chains, pruning, spp, light_samples)
WORKLOADS = (
    ("plane", 2048, 256, ["R"], "beams", 1, 1),
    ("plane", 2048, 192, ["R"], "hierarchy", 1, 1),
    ("pool", 2048, 256, ["T"], "beams", 1, 1),
    ("ring", 570, 96, ["R", "RR"], "beams", 1, 1),
    ("slab", 32, 64, ["TT"], "beams", 1, 1),
    ("ball", 528, 48, ["R", "TT"], "beams", 1, 1),
)

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from specpoly import scene as S
from specpoly.render import Renderer
name, tris, n, chains, pruning, spp, ls = json.loads(sys.argv[1])
import inspect
r = Renderer(S.builtin(name, tris, n, n))
# the camera-ray image alone where the build also draws glints (a separate pass; bench_glints.py)
kw = {"glints": False} if "glints" in inspect.signature(r.render).parameters else {}
r.render(spp=spp, chains=chains, threads=1, pruning=pruning, light_samples=ls, **kw)  # builds the beams: not timed
t = time.perf_counter()
img, st = r.render(spp=spp, chains=chains, threads=1, pruning=pruning, light_samples=ls, **kw)
sec = time.perf_counter() - t
print(json.dumps({"seconds": sec, "paths": st["paths"], "digest": hashlib.sha256(np.ascontiguousarray(img).tobytes()).hexdigest()}))
"""


def commit_of(python):
    code = "import os, specpoly; print(os.path.dirname(os.path.dirname(os.path.abspath(specpoly.__file__))))"
    where = subprocess.run([python, "-c", code], capture_output=True, text=True).stdout.strip()
    try:
        return subprocess.run(["git", "-C", where, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip() or None
    except (subprocess.CalledProcessError, FileNotFoundError):
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--a", required=True, help="the baseline build's Python")
    ap.add_argument("--b", default=sys.executable, help="the changed build's Python (default: this one)")
    ap.add_argument("--a-label", help="what build a is (default: the commit of its checkout, if it is one)")
    ap.add_argument("--b-label", help="what build b is (likewise)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "ab_render.json"))
    args = ap.parse_args(argv)
    rows = []
    print(f"{'workload':34s} {'a (s)':>8s} {'b (s)':>8s} {'b/a':>6s}  images")
    for w in WORKLOADS:
        runs = {"a": [], "b": []}
        for _ in range(args.repeats):
            for side in ("a", "b"):  # interleaved
                py = getattr(args, side)
                out = subprocess.run([py, "-c", CHILD, json.dumps(w)], capture_output=True, text=True, check=True)
                runs[side].append(json.loads(out.stdout.strip().splitlines()[-1]))
        a = [x["seconds"] for x in runs["a"]]
        b = [x["seconds"] for x in runs["b"]]
        same = len({x["digest"] for x in runs["a"] + runs["b"]}) == 1
        row = {"workload": w, "a_seconds": statistics.median(a), "b_seconds": statistics.median(b),
               "ratio": statistics.median([y / x for x, y in zip(a, b)]), "images_identical": same, "runs": runs}
        rows.append(row)
        label = f"{w[0]} {'+'.join(w[3])} {w[2]}x{w[2]} {w[4]}"
        print(f"{label:34s} {row['a_seconds']:8.3f} {row['b_seconds']:8.3f} {row['ratio']:6.3f}  "
              f"{'identical' if same else 'DIFFER'}", flush=True)
    result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
              "builds": {"a": args.a_label or commit_of(args.a) or args.a, "b": args.b_label or commit_of(args.b) or args.b},
              "config": {"repeats": args.repeats, "threads": 1}, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "rows": rows}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f, indent=1)
    os.replace(tmp, args.out)
    return 0 if all(r["images_identical"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
