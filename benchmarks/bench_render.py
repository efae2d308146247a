"""Render speed: every figure of the renderer's speed acceptance in one run, against Mitsuba 3's
light tracer (ptracer, scalar_rgb, all threads) in the same process. Prints one table per section
and writes JSON (machine, commit, config, every printed figure).

Sections (`--only` names them):
  pairs    the two-vertex chains alone: RR on the ring (570 triangles), TT on the ball (2028) and on
           the slab (2048 per face) at 64x64, max_delta 0: the beams' build (the first render of a
           fresh Renderer; later renders reuse them), then per shading point the thread time (one
           thread) and the wall time (all threads), candidates and paths. Then the hierarchy
           against the beams on the same shading points (a 16x16 film: the hierarchy costs up to
           ~0.1 s per point), and whether both give the same image.
  images   plane (R) and pool (T) at 512x512, 1 spp, 2048 triangles, pruning beams and hierarchy,
           1 thread and all threads, against ptracer at 1 spp; the one-thread time split into
           pruning, solving, rays and shading.
  equal    equal error in the caustic region at 96x96: plane (R) and pool (T) against ptracer
           max_depth 3, ring (R, RR) and ball (R, TT) against max_depth 4; ring and ball each
           budget without and with splats (render/splat.hpp, 2^18 light-side samples), their
           reference with 16 times the splat samples.
  area     the same on plane lit by a small rectangle light (0.1 x 0.1, facing the gold sheet)
           at 128x128 (the issue's film for this comparison): our spp x light-sample budgets,
           without and with splats (2^19 samples over 64 points of the light, 2^20 over 128),
           against ptracer budgets, the reference our render at 4 spp x 16 light samples with
           splats of 2^23 samples over 256 light points. Against the exported scene, where Mitsuba's
           rectangle occludes (it shadows the caustic below it; our lights are not geometry), and
           against the same with a null BSDF on the rectangle (max_depth 4 for the crossing).
  scaling  plane (R) at 2k, 130k and 1M triangles at 1280x720, 1 spp, and ball (TT) at 500, 2k and
           8k triangles at 64x64, all threads: scene and BVH construction, beam build, render,
           per shading point, peak memory (VmHWM, reset before each scene).

Equal-error protocol: the caustic region is the pixels whose camera ray (through the pixel
centre) meets a diffuse surface first and where our reference minus our direct-only image (same
spp and seed) is > 0. relMSE = mean((img - ref)^2) / mean(ref^2) over the region, against our own
reference (64 spp; with an area light, spp x light samples as above), which is pixel-integrated
and validated against ptracer by the tests. Ptracer runs at 1, 4, 16, ... spp until its relMSE is
below every one of ours (or at the largest budget); the ptracer budget matching our error
interpolates relMSE ~ 1 / spp from the budget before the first one at or below our error (* =
extrapolated beyond the largest), its time scales that budget's time per spp. Our time renders
with a fresh Renderer, so it includes the beam build ("cached": the same render again, beams
reused); neither renderer's time includes loading the scene (BVH construction, Mitsuba's load).
"floor" = b of relMSE = b + a / spp through ptracer's two largest budgets: the error that more
ptracer samples do not remove (our reference's own error, or paths one renderer has and the other
lacks); where ours is not well above it the ratio means little ("ratio-floor": the floor taken out
of both errors before interpolating; the plain ratio counts it in both, which favours ptracer).
"worst10" = the share of the squared error in the 10 worst pixels.

    python benchmarks/bench_render.py [--quick] [--only pairs,images,equal,area,scaling]
        [--repeats 3] [--out benchmarks/results/bench_render.json]

`--quick` runs every section at tiny sizes (a test of the script: ~20 s on 2 cores) and writes
bench_render_quick.json unless --out is given.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from statistics import median
from typing import NamedTuple

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_solve import machine, write_results  # noqa: E402

from specpoly import scene as S  # noqa: E402
from specpoly.bvh import Bvh  # noqa: E402
from specpoly.render import Renderer  # noqa: E402

SECTIONS = ("pairs", "images", "equal", "area", "scaling")

# The sizes. Scenes: (name, triangles, chains[, ptracer max_depth, with splats]); budgets: (spp,
# light samples[, splat samples[, an area light's splat points]]).
DEFAULT = dict(
    pair_scenes=(("ring", 570, ("RR",)), ("ball", 2028, ("TT",)), ("slab", 4096, ("TT",))),
    pair_film=64, hierarchy_film=16,
    image_scenes=(("plane", 2048, ("R",)), ("pool", 2048, ("T",))), image_size=512,
    equal_scenes=(("plane", 2048, ("R",), 3, False), ("pool", 2048, ("T",), 3, False),
                  ("ring", 570, ("R", "RR"), 4, True), ("ball", 2028, ("R", "TT"), 4, True)),
    equal_size=96, equal_budgets=((1, 1), (4, 1)), reference=(64, 1), max_ptracer_spp=16384,
    equal_splat=1 << 16,
    area_size=128, area_budgets=((1, 4), (1, 16), (4, 16), (1, 4, 1 << 19, 64), (1, 4, 1 << 20, 128)),
    area_reference=(4, 16, 1 << 23, 256), area_half_edge=0.05,
    scaling=(("plane", (2000, 130000, 1000000), ("R",), (1280, 720)), ("ball", (500, 2000, 8000), ("TT",), (64, 64))),
)
# --quick: the same scenes, tiny films and budgets
QUICK = {**DEFAULT, **dict(
    pair_film=16, hierarchy_film=4, image_size=64, equal_size=24, reference=(16, 1), max_ptracer_spp=1024,
    equal_splat=1 << 14,
    area_size=16, area_budgets=((1, 4), (1, 16), (1, 4, 1 << 14, 16)), area_reference=(4, 16, 1 << 16, 64),
    scaling=(("plane", (2000, 20000), ("R",), (160, 90)), ("ball", (500, 2000), ("TT",), (16, 16))),
)}


# --- timing helpers ------------------------------------------------------------------------------

class Run(NamedTuple):
    image: np.ndarray
    stats: dict
    seconds: float  # wall time of render() (the beam build included where this call built them)


def ours(r: Renderer, chains, threads, **kw) -> Run:
    """Our render, timed (no camera-side delta bounces: the path space the light tracer shares)."""
    t0 = time.perf_counter()
    img, st = r.render(chains=list(chains), threads=threads, max_delta=0, **kw)
    return Run(img, st, time.perf_counter() - t0)


def per_point(run: Run) -> dict:
    """A render's figures per shading point: thread time (summed over threads) and wall time (the
    beam build left out), in ms; candidates and nodes (beams or hierarchy nodes tested)."""
    st = run.stats
    pts = max(st["shading_points"], 1)
    return {"shading_points": st["shading_points"], "ms_per_point_thread": st["total_seconds"] / pts * 1e3,
            "ms_per_point_wall": (run.seconds - st["beam_seconds"]) / pts * 1e3,
            "candidates_per_point": st["candidates"] / pts, "nodes_per_point": st["nodes"] / pts, "paths": st["paths"]}


def load_ptracer(mi, sc: S.Scene, max_depth: int, transparent_lights: bool = False):
    """The scene exported to Mitsuba 3 (ptracer, `max_depth`) and loaded (meshes are read at load).
    `transparent_lights`: rectangle lights get a null BSDF (light passes through them, one bounce
    each; else an emitter's shape occludes, as ours do not)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = S.export_mitsuba(sc, os.path.join(tmp, "s.xml"), spp=1, max_depth=max_depth)
        if transparent_lights:
            with open(path) as fh:
                xml = fh.read().replace('<shape type="rectangle">', '<shape type="rectangle"><bsdf type="null"/>')
            with open(path, "w") as fh:
                fh.write(xml)
        return mi.load_file(path)


def ptracer(mi, ms, spp: int, seed: int = 1) -> Run:
    """Mitsuba's light tracer at `spp`, timed."""
    t0 = time.perf_counter()
    img = np.array(mi.render(ms, spp=spp, seed=seed), float)
    return Run(img, {}, time.perf_counter() - t0)


def repeat(repeats: int, fn) -> list:
    """`fn()` (a timed render) `repeats` times."""
    return [fn() for _ in range(repeats)]


def median_run(runs: list) -> Run:
    """The run of median wall time (the lower one of an even count)."""
    return sorted(runs, key=lambda x: x.seconds)[(len(runs) - 1) // 2]


def peak_rss_reset() -> bool:
    """Resets the process's peak resident set (Linux: VmHWM); False where it cannot."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def rss_mib(field: str = "VmHWM") -> float:
    """Resident set in MiB from /proc/self/status: VmHWM (the peak since the last reset) or VmRSS
    (now); elsewhere the process's lifetime peak."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def spec_triangles(sc: S.Scene) -> int:
    return sum(len(m.faces) for m in sc.meshes if m.specular)


# --- printing --------------------------------------------------------------------------------

def table(title: str, rows: list, cols: list, note: str = "") -> None:
    """Prints `rows` (dicts, which go to the JSON as they are) under `title`; `cols`: (header,
    key, format) with format a format spec or a function of the row."""
    cells = [["-" if r.get(k) is None else f(r) if callable(f) else format(r[k], f) for _, k, f in cols] for r in rows]
    widths = [max([len(h)] + [len(c[i]) for c in cells]) for i, (h, _, _) in enumerate(cols)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) for (h, _, _), w in zip(cols, widths)))
    for c in cells:
        print("  ".join(v.rjust(w) for v, w in zip(c, widths)))
    if note:
        print(note)
    sys.stdout.flush()


# --- sections ----------------------------------------------------------------------------------

def bench_pairs(cfg, ctx):
    """Two-vertex chains: beams at the film size, then hierarchy against beams on a small film."""
    rows, hier = [], []
    n = cfg["pair_film"]
    for name, tris, chains in cfg["pair_scenes"]:
        sc = S.builtin(name, tris, n, n)
        r = Renderer(sc)
        first = ours(r, chains, ctx.threads)  # builds the beams (all threads)
        one, many = [], []
        for _ in range(ctx.repeats):  # interleaved
            one.append(ours(r, chains, 1))
            many.append(ours(r, chains, ctx.threads))
        one_m, many_m = median_run(one), median_run(many)
        st = first.stats
        pts = max(one_m.stats["shading_points"], 1)
        rows.append({"scene": name, "chain": "+".join(chains), "triangles": spec_triangles(sc), "film": f"{n}x{n}",
                     "beam_build_seconds": st["beam_seconds"], "beams": st["beams"],
                     "beam_candidates": st["beam_candidates"], "beam_budget_hits": st["beam_budget_hits"],
                     "first_render_seconds": first.seconds, "seconds_1t": one_m.seconds,
                     "seconds_mt": many_m.seconds, **per_point(one_m),
                     "ms_per_point_wall": per_point(many_m)["ms_per_point_wall"],
                     "ms_per_point_prune": one_m.stats["prune_seconds"] / pts * 1e3,
                     "ms_per_point_solve": one_m.stats["solve_seconds"] / pts * 1e3})
        # the hierarchy on a small film, and the beams on the same shading points
        m = cfg["hierarchy_film"]
        small = Renderer(S.builtin(name, tris, m, m))
        ours(small, chains, ctx.threads)  # the beams, built
        h = median_run(repeat(ctx.repeats, lambda: ours(small, chains, ctx.threads, pruning="hierarchy")))
        b = median_run(repeat(ctx.repeats, lambda: ours(small, chains, ctx.threads)))
        hp, bp = per_point(h), per_point(b)
        hier.append({"scene": name, "chain": "+".join(chains), "film": f"{m}x{m}",
                     "shading_points": hp["shading_points"],
                     **{f"hierarchy_{k}": v for k, v in hp.items() if k != "shading_points"},
                     **{f"beams_{k}": v for k, v in bp.items() if k != "shading_points"},
                     "ratio_hierarchy_over_beams": hp["ms_per_point_thread"] / bp["ms_per_point_thread"],
                     "same_image": bool(np.array_equal(h.image, b.image))})
    table(f"two-vertex chains, beams, max_delta 0, medians of {ctx.repeats}", rows, [
        ("scene", "scene", "s"), ("chain", "chain", "s"), ("tris", "triangles", "d"), ("film", "film", "s"),
        ("build s", "beam_build_seconds", ".3f"), ("beams", "beams", "d"), ("b.cands", "beam_candidates", "d"),
        ("budget", "beam_budget_hits", "d"), ("1st s", "first_render_seconds", ".2f"), ("pts", "shading_points", "d"),
        ("ms/pt 1t", "ms_per_point_thread", ".4f"), (f"ms/pt wall {ctx.threads}t", "ms_per_point_wall", ".4f"),
        ("prune", "ms_per_point_prune", ".4f"), ("solve", "ms_per_point_solve", ".4f"),
        ("cands/pt", "candidates_per_point", ".2f"), ("paths", "paths", "d")],
        "build s = the beams' build (wall, all threads) in the first render of a fresh Renderer (1st s, wall), "
        "later renders reuse them;\nms/pt 1t = thread time per shading point on one thread (prune, solve: its parts); "
        f"ms/pt wall = wall time per point on {ctx.threads} threads; budget = candidates whose refinement hit its budget")
    table(f"hierarchy against beams on the same shading points, {ctx.threads} threads, medians of {ctx.repeats}", hier, [
        ("scene", "scene", "s"), ("chain", "chain", "s"), ("film", "film", "s"), ("pts", "shading_points", "d"),
        ("hier ms/pt", "hierarchy_ms_per_point_thread", ".3f"), ("beams ms/pt", "beams_ms_per_point_thread", ".4f"),
        ("ratio", "ratio_hierarchy_over_beams", ".0f"), ("hier wall", "hierarchy_ms_per_point_wall", ".3f"),
        ("beams wall", "beams_ms_per_point_wall", ".4f"), ("hier cands", "hierarchy_candidates_per_point", ".1f"),
        ("beams cands", "beams_candidates_per_point", ".2f"), ("hier nodes", "hierarchy_nodes_per_point", ".0f"),
        ("beams tested", "beams_nodes_per_point", ".0f"), ("paths", "hierarchy_paths", "d"),
        ("same image", "same_image", lambda r: "yes" if r["same_image"] else "NO")],
        "ms/pt = thread time per shading point; wall = wall time per point (beam build excluded); "
        "ratio = hierarchy / beams; nodes = hierarchy nodes tested, tested = beams tested")
    return {"beams": rows, "hierarchy_vs_beams": hier}


def bench_images(cfg, ctx):
    """plane and pool at 512x512, 1 spp: beams and hierarchy, 1 thread and all, against ptracer 1 spp."""
    rows = []
    n = cfg["image_size"]
    for name, tris, chains in cfg["image_scenes"]:
        sc = S.builtin(name, tris, n, n)
        r = Renderer(sc)
        ms = load_ptracer(ctx.mi, sc, 3)
        build = ours(r, chains, ctx.threads).stats["beam_seconds"]
        runs = {p: {"1t": [], "mt": []} for p in ("beams", "hierarchy")}
        tracer = []
        for _ in range(ctx.repeats):  # interleaved, ratios within a repeat
            for p in runs:
                runs[p]["1t"].append(ours(r, chains, 1, pruning=p))
                runs[p]["mt"].append(ours(r, chains, ctx.threads, pruning=p))
            tracer.append(ptracer(ctx.mi, ms, 1).seconds)
        for p, v in runs.items():
            mid = median_run(v["1t"])
            st = mid.stats
            one, many = [x.seconds for x in v["1t"]], [x.seconds for x in v["mt"]]
            rows.append({"scene": name, "chain": "+".join(chains), "triangles": spec_triangles(sc), "size": n, "spp": 1,
                         "pruning": p, "beam_build_seconds": build if p == "beams" else None,
                         "seconds_1t": median(one), "seconds_mt": median(many), "ptracer_seconds": median(tracer),
                         "ratio_1t_over_ptracer": median([a / b for a, b in zip(one, tracer)]),
                         "ratio_mt_over_ptracer": median([a / b for a, b in zip(many, tracer)]), **per_point(mid),
                         "pruning_seconds_1t": st["prune_seconds"], "solving_seconds_1t": st["solve_seconds"],
                         "rays_seconds_1t": st["ray_seconds"], "shading_seconds_1t": st["shading_seconds"]})
    table(f"images at {n}x{n}, 1 spp, max_delta 0, seconds per image, medians of {ctx.repeats}", rows, [
        ("scene", "scene", "s"), ("chain", "chain", "s"), ("tris", "triangles", "d"), ("pruning", "pruning", "s"),
        ("build", "beam_build_seconds", ".3f"), ("ours 1t", "seconds_1t", ".2f"),
        (f"ours {ctx.threads}t", "seconds_mt", ".2f"),
        ("ptracer", "ptracer_seconds", ".3f"), ("1t/pt", "ratio_1t_over_ptracer", ".1f"),
        (f"{ctx.threads}t/pt", "ratio_mt_over_ptracer", ".1f"), ("pts", "shading_points", "d"),
        ("nodes/pt", "nodes_per_point", ".1f"), ("cands/pt", "candidates_per_point", ".2f"), ("paths", "paths", "d"),
        ("prune", "pruning_seconds_1t", ".2f"), ("solve", "solving_seconds_1t", ".2f"), ("rays", "rays_seconds_1t", ".2f"),
        ("shade", "shading_seconds_1t", ".2f")],
        f"ptracer = Mitsuba 3 light tracer, 1 spp, scalar_rgb, all threads; x/pt = ours / ptracer; build = the beams' "
        "build (once per Renderer, not in the image times);\nnodes = beams or hierarchy nodes tested per point; "
        "prune .. shade: the one-thread time's parts (s)")
    return rows


def first_hit_diffuse(sc: S.Scene) -> np.ndarray:
    """Pixels whose camera ray through the pixel centre meets a diffuse surface first (not a
    specular one, nor a rectangle light)."""
    cam = sc.camera
    d = cam.pixel_rays().reshape(-1, 3)
    P, F, diffuse = [], [], []
    for m in sc.meshes:
        F.append(np.asarray(m.faces) + sum(len(p) for p in P))
        P.append(np.asarray(m.positions, float))
        diffuse += [not m.specular] * len(m.faces)
    for light in sc.lights:
        if isinstance(light, S.RectangleLight):
            c, u, v = (np.asarray(x, float) for x in (light.center, light.u, light.v))
            F.append(np.array([[0, 1, 2], [0, 2, 3]]) + sum(len(p) for p in P))
            P.append(np.array([c - u - v, c + u - v, c + u + v, c - u + v]))
            diffuse += [False, False]
    _, face, _ = Bvh(np.concatenate(P), np.concatenate(F)).intersect(np.tile(cam.origin, (len(d), 1)), d)
    return ((face >= 0) & np.array(diffuse)[np.maximum(face, 0)]).reshape(cam.height, cam.width)


def padded(budget) -> tuple:
    """A budget (spp, light samples[, splat samples[, an area light's splat points]]) in full:
    no splats, 64 points by default."""
    return tuple(budget) + (0, 64)[len(budget) - 2:]


class Caustic:
    """Our reference image of a scene and its caustic region (the module docstring), and the
    errors of other images against it there."""

    def __init__(self, ctx, sc: S.Scene, chains, reference):
        self.renderer = Renderer(sc)
        spp, ls, splat, points = padded(reference)
        self.ref = ours(self.renderer, chains, ctx.threads, spp=spp, light_samples=ls, seed=7, splat_samples=splat,
                        splat_light_points=points)
        direct = ours(self.renderer, (), ctx.threads, spp=spp, light_samples=ls, seed=7)
        self.region = first_hit_diffuse(sc) & ((self.ref.image - direct.image).sum(-1) > 0)
        self._scale = (self.ref.image[self.region] ** 2).mean()

    def errors(self, img) -> dict:
        """relMSE (the squared error over the mean squared reference), the share of its squared
        error in the 10 worst pixels, METHOD.md section 7's per-pixel relative MSE
        (x - ref)^2 / (ref^2 + 1e-2) with the top 0.1% of pixels dropped, and the energy against
        ours."""
        d = (img - self.ref.image)[self.region]
        e = (d ** 2).sum(-1)
        px = np.sort(((d ** 2) / (self.ref.image[self.region] ** 2 + 1e-2)).mean(-1))
        keep = px[:max(1, int(np.floor(len(px) * 0.999)))]
        return {"relmse": float(e.mean() / 3 / self._scale),
                "worst10": float(np.sort(e)[-10:].sum() / max(e.sum(), 1e-300)),
                "relmse_px": float(keep.mean()),
                "energy_ratio": float(img[self.region].sum() / self.ref.image[self.region].sum())}


def our_budgets(ctx, sc: S.Scene, chains, budgets, caustic: Caustic) -> list:
    """Our renders at `budgets` (spp, light samples): with a fresh Renderer (the beam build
    included) and again with the reference's (beams reused)."""
    rows = []
    for spp, ls, splat, points in map(padded, budgets):
        kw = dict(spp=spp, light_samples=ls, seed=11, splat_samples=splat, splat_light_points=points)
        fresh = median_run(repeat(ctx.repeats, lambda: ours(Renderer(sc), chains, ctx.threads, **kw)))
        cached = median_run(repeat(ctx.repeats, lambda: ours(caustic.renderer, chains, ctx.threads, **kw)))
        err = caustic.errors(fresh.image)
        del err["energy_ratio"]
        label = f" splat 2^{splat.bit_length() - 1}" + (f"/{points}" if sc.lights and not isinstance(sc.lights[0], S.PointLight) else "")
        rows.append({"budget": f"ours {spp}x{ls}" + (label if splat else ""), "spp": spp,
                     "light_samples": ls, "splat_samples": splat, **err, "seconds": fresh.seconds,
                     "beam_build_seconds": fresh.stats["beam_seconds"], "splat_seconds": fresh.stats["splat_seconds"],
                     "splat_pixels": fresh.stats["splat_pixels"], "seconds_cached": cached.seconds,
                     "paths": fresh.stats["paths"]})
    return rows


def ptracer_budgets(ctx, ms, caustic: Caustic, targets: dict, max_spp: int):
    """Ptracer at 1, 4, 16, ... spp until every error metric is below its target (or at
    `max_spp`), and its floor: b of relMSE = b + a / spp through the two largest budgets."""
    rows = []
    spp = 1
    while spp <= max_spp:
        t = ptracer(ctx.mi, ms, spp, seed=3)
        rows.append({"budget": f"ptracer {spp}", "spp": spp, **caustic.errors(t.image), "seconds": t.seconds})
        if all(rows[-1][k] < v for k, v in targets.items()):
            break
        spp *= 4
    floor = 0.0
    if len(rows) >= 2:
        (s0, e0), (s1, e1) = ((t["spp"], t["relmse"]) for t in rows[-2:])
        floor = max(0.0, e1 - (e0 - e1) / (1 / s0 - 1 / s1) / s1)
    return rows, floor


def ptracer_at(target: float, tracer: list, floor: float = 0.0, key: str = "relmse"):
    """The ptracer budget (spp, seconds, extrapolated) at error `target` (metric `key`): error -
    floor ~ 1 / spp from the budget before the first one at or below it (beyond the largest: from
    it, flagged); (None, None, False) where the target is not above the floor."""
    if target <= floor:
        return None, None, False
    match = next((k for k, t in enumerate(tracer) if t[key] <= target), None)
    extrapolated = match is None
    if extrapolated:
        match = len(tracer) - 1
    k = match if extrapolated else max(match - 1, 0)
    spp = tracer[k]["spp"] * (tracer[k][key] - floor) / (target - floor)
    return spp, tracer[match]["seconds"] * spp / tracer[match]["spp"], extrapolated


def at_equal_error(mine: list, tracer: list, floor: float) -> list:
    """Per budget of ours, the ptracer budget and time at its error and the time ratios: by the
    protocol (relMSE ~ 1 / spp), and with ptracer's floor taken out of both errors."""
    rows = []
    for m in mine:
        spp, seconds, extrapolated = ptracer_at(m["relmse"], tracer)
        _, floored, _ = ptracer_at(m["relmse"], tracer, floor)
        spp_px, seconds_px, extrapolated_px = ptracer_at(m["relmse_px"], tracer, key="relmse_px")
        rows.append({"spp": m["spp"], "light_samples": m["light_samples"], "splat_samples": m.get("splat_samples", 0),
                     "ptracer_spp_at_equal_error": spp,
                     "ptracer_seconds_at_equal_error": seconds, "extrapolated": extrapolated,
                     "ratio_ours_over_ptracer": m["seconds"] / seconds,
                     "ratio_cached_over_ptracer": m["seconds_cached"] / seconds,
                     "ratio_floor_removed": m["seconds"] / floored if floored else None,
                     "over_floor": m["relmse"] / floor if floor else None,
                     "ptracer_spp_at_equal_error_px": spp_px, "extrapolated_px": extrapolated_px,
                     "ratio_px": m["seconds"] / seconds_px})
    return rows


EQUAL_COLUMNS = [
    ("budget", "budget", "s"), ("relMSE", "relmse", ".2e"), ("worst10", "worst10", ".2f"), ("time", "seconds", ".2f"),
    ("build", "beam_build_seconds", ".3f"), ("splat", "splat_seconds", ".2f"), ("cached", "seconds_cached", ".2f"),
    ("ptracer spp at equal error", "ptracer_spp_at_equal_error",
     lambda r: f"{r['ptracer_spp_at_equal_error']:.0f}{'*' if r['extrapolated'] else ''}"),
    ("its time", "ptracer_seconds_at_equal_error", ".2f"), ("ratio", "ratio_ours_over_ptracer", ".3f"),
    ("ratio cached", "ratio_cached_over_ptracer", ".3f"), ("ratio-floor", "ratio_floor_removed", ".3f"),
    ("/floor", "over_floor", ".1f"), ("relMSE-px", "relmse_px", ".2e"),
    ("ptracer spp (px)", "ptracer_spp_at_equal_error_px",
     lambda r: f"{r['ptracer_spp_at_equal_error_px']:.0f}{'*' if r['extrapolated_px'] else ''}"),
    ("ratio-px", "ratio_px", ".3f"), ("energy", "energy_ratio", ".3f")]
EQUAL_NOTE = ("ours AxB = A spp x B light samples with a fresh Renderer (time: the beam build, build, and the splats, "
              "splat, included; cached: beams and splats reused); ratio = our time / ptracer's time at equal error\n(* extrapolated), ratio-floor the same "
              "with ptracer's floor taken out of both errors; /floor = our relMSE / the floor; relMSE-px = METHOD.md "
              "section 7's per-pixel relative MSE (eps 1e-2, top 0.1% dropped),\nratio-px = the ratio at equal relMSE-px; "
              "energy = ptracer / our reference in the region; {t} threads for both")


def equal_error(ctx, sc: S.Scene, chains, budgets, reference, tracers, max_spp: int, title: str) -> dict:
    """The equal-error protocol (module docstring): our `budgets` (spp, light samples) against
    ptracer at 1, 4, 16, ... spp, for each of `tracers`: (label, max_depth, transparent lights)."""
    caustic = Caustic(ctx, sc, chains, reference)
    mine = our_budgets(ctx, sc, chains, budgets, caustic)
    out = {"scene": sc.name, "chains": list(chains), "size": [sc.camera.width, sc.camera.height],
           "reference": {"spp": reference[0], "light_samples": reference[1],
                         "splat_samples": reference[2] if len(reference) > 2 else 0,
                         "splat_light_points": reference[3] if len(reference) > 3 else 64, "seconds": caustic.ref.seconds},
           "region_pixels": int(caustic.region.sum()), "ours": mine, "ptracer": {}}
    for label, depth, transparent in tracers:
        ms = load_ptracer(ctx.mi, sc, depth, transparent)
        targets = {k: min(m[k] for m in mine) for k in ("relmse", "relmse_px")}
        tracer, floor = ptracer_budgets(ctx, ms, caustic, targets, max_spp)
        eq = at_equal_error(mine, tracer, floor)
        out["ptracer"][label] = {"max_depth": depth, "transparent_lights": transparent, "floor": floor,
                                 "budgets": tracer, "equal_error": eq}
        table(f"{title}; ptracer max_depth {depth}{', ' + label if len(tracers) > 1 else ''}: "
              f"{caustic.region.sum()} caustic pixels of {caustic.region.size}, ptracer floor {floor:.2e}",
              [{**m, **e} for m, e in zip(mine, eq)] + tracer, EQUAL_COLUMNS)
    return out


def bench_equal(cfg, ctx):
    n = cfg["equal_size"]
    out = {}
    for name, tris, chains, depth, splat in cfg["equal_scenes"]:
        # with splats: each budget without and with them, the reference with 16 times the samples
        s = cfg["equal_splat"] if splat else 0
        budgets = list(cfg["equal_budgets"]) + ([(*b, s) for b in cfg["equal_budgets"]] if s else [])
        reference = (*cfg["reference"], 16 * s)
        out[name] = equal_error(ctx, S.builtin(name, tris, n, n), chains, budgets, reference,
                                [("exported", depth, False)], cfg["max_ptracer_spp"],
                                f"equal error, {name} ({'+'.join(chains)}) at {n}x{n}, reference ours "
                                f"{cfg['reference'][0]} spp" + (f", splat {16 * s}" if s else ""))
    print(EQUAL_NOTE.format(t=ctx.threads))
    return out


def area_plane(tris: int, size: int, half: float) -> S.Scene:
    """plane lit by a small rectangle (half-edges `half`) at the point light's position, facing up
    to the gold sheet (the sheet hangs above the light, facing down). Radiance I / A: along its
    normal, towards the sheet, its intensity Le A matches the point light's I."""
    sc = S.builtin("plane", tris, size, size)
    p = sc.lights[0]
    area = (2 * half) ** 2
    sc.lights = [S.RectangleLight(np.asarray(p.position, float), np.array([half, 0.0, 0.0]), np.array([0.0, half, 0.0]),
                                  tuple(np.asarray(p.intensity, float) / area))]
    sc.name = "plane_rect"
    return sc.validate()


def bench_area(cfg, ctx):
    n, half = cfg["area_size"], cfg["area_half_edge"]
    sc = area_plane(2048, n, half)
    s, ls = cfg["area_reference"][:2]
    # Mitsuba's rectangle is geometry (it shadows the caustic under it); ours is not: the second
    # comparison gives it a null BSDF, which passes light through at the cost of one bounce.
    res = equal_error(ctx, sc, ("R",), cfg["area_budgets"], cfg["area_reference"],
                      [("as exported", 3, False), ("null BSDF", 4, True)], cfg["max_ptracer_spp"],
                      f"equal error, plane (R) lit by a {2 * half:g} x {2 * half:g} rectangle at {n}x{n}, "
                      f"reference ours {s} spp x {ls} light samples, splat {cfg['area_reference'][2]} samples over "
                      f"{cfg['area_reference'][3]} light points")
    print(EQUAL_NOTE.format(t=ctx.threads))
    print("as exported: Mitsuba's rectangle occludes (it shadows the caustic below it; ours is not geometry); "
          "null BSDF: the rectangle lets light through, max_depth 4 for that crossing")
    light = sc.lights[0]
    res["light"] = {"center": light.center.tolist(), "u": light.u.tolist(), "v": light.v.tolist(),
                    "radiance": list(light.radiance)}
    return res


def scale_one(ctx, name, tris, chains, w, h) -> dict:
    """One scene of the scaling table, from building it (its memory is freed on return)."""
    reset, before = peak_rss_reset(), rss_mib("VmRSS")
    t0 = time.perf_counter()
    sc = S.builtin(name, tris, w, h)
    t1 = time.perf_counter()
    r = Renderer(sc)
    t2 = time.perf_counter()
    first = ours(r, chains, ctx.threads)
    mid = median_run(repeat(ctx.repeats, lambda: ours(r, chains, ctx.threads)))
    st = first.stats
    return {"scene": name, "chain": "+".join(chains), "triangles": spec_triangles(sc), "film": f"{w}x{h}",
            "scene_seconds": t1 - t0, "renderer_seconds": t2 - t1, "beam_build_seconds": st["beam_seconds"],
            "beams": st["beams"], "beam_candidates": st["beam_candidates"], "beam_budget_hits": st["beam_budget_hits"],
            "first_render_seconds": first.seconds, "render_seconds": mid.seconds, **per_point(mid),
            "rss_before_mib": before, "peak_rss_mib": rss_mib(), "peak_rss_since_scene": reset}


def bench_scaling(cfg, ctx):
    rows = [scale_one(ctx, name, tris, chains, w, h)
            for name, counts, chains, (w, h) in cfg["scaling"] for tris in counts]
    table(f"scaling, 1 spp, max_delta 0, {ctx.threads} threads, medians of {ctx.repeats}", rows, [
        ("scene", "scene", "s"), ("chain", "chain", "s"), ("tris", "triangles", "d"), ("film", "film", "s"),
        ("scene s", "scene_seconds", ".2f"), ("Renderer s", "renderer_seconds", ".2f"),
        ("build s", "beam_build_seconds", ".2f"), ("beams", "beams", "d"), ("b.cands", "beam_candidates", "d"),
        ("1st s", "first_render_seconds", ".2f"), ("render s", "render_seconds", ".2f"), ("pts", "shading_points", "d"),
        ("ms/pt thread", "ms_per_point_thread", ".4f"), ("ms/pt wall", "ms_per_point_wall", ".4f"),
        ("cands/pt", "candidates_per_point", ".2f"), ("paths", "paths", "d"), ("RSS before", "rss_before_mib", ".0f"),
        ("peak MiB", "peak_rss_mib", ".0f")],
        "scene s = building the scene (Python); Renderer s = its BVH and tables; 1st s = the first render (the beam "
        "build, build s, included); render s = later renders;\nRSS before = the process's resident set (MiB) before "
        "the scene's build, peak MiB = its peak from then (VmHWM, reset per scene)")
    return rows


def uncommitted() -> bool | None:
    """Whether the checkout differs from its commit (the JSON's commit then does not say it all)."""
    try:
        return bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                   text=True, cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip())
    except OSError:
        return None


# --- main ----------------------------------------------------------------------------------------

class Context(NamedTuple):
    mi: object
    threads: int
    repeats: int


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="every section at tiny sizes (a test of the script)")
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"sections to run, comma-separated: {','.join(SECTIONS)}")
    ap.add_argument("--repeats", type=int, default=None, help="repeats for medians (default 3; --quick 1)")
    ap.add_argument("--out", default=None, help="JSON path (default benchmarks/results/bench_render.json; "
                    "--quick: bench_render_quick.json)")
    args = ap.parse_args()
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = set(only) - set(SECTIONS)
    if unknown or not only:
        ap.error(f"--only: expected some of {','.join(SECTIONS)}, got {args.only!r}")
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    if repeats < 1:
        ap.error("--repeats: must be at least 1")
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                                   "bench_render_quick.json" if args.quick else "bench_render.json")
    cfg = QUICK if args.quick else DEFAULT
    mi = S._mitsuba()
    mi.logger().clear_appenders()  # no progress bars (errors still raise)
    ctx = Context(mi, os.cpu_count() or 1, repeats)
    info = machine()
    info["uncommitted_changes"] = uncommitted()
    print(f"{info['cpu']}, {info['cores']} cores, commit {info['commit']}; Mitsuba {mi.__version__}; "
          f"{'quick sizes' if args.quick else 'the issue sizes'}; sections {','.join(only)}; repeats {repeats}")
    results = {"machine": info, "mitsuba": mi.__version__,
               "config": {"quick": args.quick, "only": only, "repeats": repeats, "threads": ctx.threads, "out": out,
                          "sizes": cfg},
               "section_seconds": {}}
    run = {"pairs": bench_pairs, "images": bench_images, "equal": bench_equal, "area": bench_area,
           "scaling": bench_scaling}
    t0 = time.perf_counter()
    for name in SECTIONS:
        if name in only:
            s0 = time.perf_counter()
            results[name] = run[name](cfg, ctx)
            results["section_seconds"][name] = time.perf_counter() - s0
            print(f"[{name}: {results['section_seconds'][name]:.0f} s]")
            write_results(results, out)  # after every section: a long run keeps what it finished
    results["run_seconds"] = time.perf_counter() - t0
    print("\nsections: " + ", ".join(f"{k} {v:.0f} s" for k, v in results["section_seconds"].items()) +
          f"; whole run {results['run_seconds']:.0f} s ({results['run_seconds'] / 60:.1f} min)")
    write_results(results, out)


if __name__ == "__main__":
    main()
