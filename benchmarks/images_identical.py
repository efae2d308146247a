"""Renders every built-in scene (and plane under a small rectangle light) with fixed settings and
compares the images, bit for bit, and the paths per chain with those of a stored run: the check
that a change which should change no result (a refactor) changes none.

    python benchmarks/images_identical.py --write before.npz     # on the commit before
    python benchmarks/images_identical.py --check before.npz     # after: exit 1 on any difference

Each scene renders at 48x48 with 2 spp (jittered pixel samples), its default chains, 2 light
samples, seed 3 (the camera-ray image; its glints, where the code has them, are stored apart), with the beams and (where it costs seconds, not minutes) the hierarchy and
exhaustive enumeration, on all threads (the image does not depend on the thread count; tests/render check that). About a
minute on 2 cores.
"""

from __future__ import annotations

import argparse
import inspect
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_render import area_plane  # noqa: E402
from specpoly import scene as S  # noqa: E402
from specpoly.render import Renderer  # noqa: E402

SIZE, SPP, LIGHT_SAMPLES, SEED = 48, 2, 2, 3


def scenes():
    """(label, scene, prunings): the built-ins at their default sizes and the area-lit plane."""
    # the hierarchy costs up to ~0.1 s per point on the ring and the ball: beams only there
    setups = {"plane": (512, ("beams", "hierarchy")), "pool": (512, ("beams", "hierarchy")),
              "slab": (32, ("beams", "hierarchy", "exhaustive")), "ring": (570, ("beams",)),
              "ball": (528, ("beams",))}
    out = [(name, S.builtin(name, tris, SIZE, SIZE), prunings) for name, (tris, prunings) in setups.items()]
    out.append(("plane_rect", area_plane(512, SIZE, 0.05), ("beams", "hierarchy")))
    return out


def render_all() -> dict:
    results = {}
    for label, sc, prunings in scenes():
        r = Renderer(sc)
        for pruning in prunings:
            t = time.perf_counter()
            # the camera-ray image alone; the glints (where the code has them) are stored apart, so
            # that a run stored before they existed still compares
            kw = {"glints": False} if "glints" in inspect.signature(r.render).parameters else {}
            img, st = r.render(spp=SPP, chains=list(sc.chains), seed=SEED, light_samples=LIGHT_SAMPLES, pruning=pruning,
                               **kw)
            key = f"{label}/{pruning}"
            results[key + "/image"] = img
            results[key + "/paths"] = np.array([st["chain_paths"][c] for c in sc.chains], np.int64)
            results[key + "/candidates"] = np.array([st["candidates"]], np.int64)
            print(f"{key:24s} chains {','.join(sc.chains):6s} paths {st['paths']:7d} "
                  f"candidates {st['candidates']:9d}  {time.perf_counter() - t:6.1f} s", flush=True)
        glint_chains = [c for c in sc.chains if c in ("R", "RR")]
        if hasattr(r, "glints") and glint_chains:
            gimg, g, _ = r.glints(chains=glint_chains)
            results[f"{label}/glints/image"] = gimg
            results[f"{label}/glints/vertices"] = g["vertices"]
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", metavar="NPZ", help="render and store the images and counts")
    group.add_argument("--check", metavar="NPZ", help="render and compare with a stored run")
    args = ap.parse_args(argv)
    results = render_all()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                            text=True).stdout.strip()
    if args.write:
        np.savez_compressed(args.write, commit=np.array(commit), **results)
        print(f"wrote {args.write} ({len(results) // 3} renders, commit {commit})")
        return 0
    ref = np.load(args.check)
    keys = sorted(k for k in ref.files if k != "commit")
    differ = [k for k in keys if k not in results or not np.array_equal(ref[k], results[k], equal_nan=True)]
    missing = sorted(set(results) - set(keys))
    for k in differ:
        a, b = ref[k], results.get(k)
        detail = "missing" if b is None else (f"max |diff| {np.nanmax(np.abs(a - b)):.3g}" if a.shape == b.shape
                                             else f"shape {a.shape} -> {b.shape}")
        print(f"DIFFERS {k}: {detail}")
    for k in missing:
        print(f"NEW     {k} (not in {args.check}; not compared)")
    print(f"{len(keys) - len(differ)} of {len(keys)} arrays identical to {args.check} "
          f"(commit {ref['commit']}), now at {commit}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
