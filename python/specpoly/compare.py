"""Equal-time comparison of renderers (METHOD.md section 7): every method renders the same scene
progressively for the same wall-clock time, and its image at a series of budgets is scored
against a reference.

    sc = scene.builtin("plane", None, 64, 48)
    sc = with_sphere_lights(sc, default_light_radius(sc))
    ref, halves, info = render_reference(sc, passes=256, cache_dir=default_cache_dir())
    result = compare(sc, 10, ["specpoly", "mitsuba-ptracer"], reference=ref, reference_halves=halves,
                     reference_info=info)
    compare_report.write_outputs("out", result)     # figure, convergence plot, JSON, table, HTML

Errors: `relmse` (per pixel (x - ref)^2 / (ref^2 + eps) averaged over channels, eps = 1e-2, the
top 0.1% of pixel errors dropped) and `mse` (the same without the denominator): simpleimageio's
rules, over pixels rather than channel values and summed in float64 (`drop_outliers_mean`). A
light tracer is scored only on the pixels whose camera ray meets a non-specular surface first,
eroded by one pixel (`light_tracer_mask`); every method is also scored on that region, for a
like-for-like column.

Methods (`METHODS`, the one table): our renderer's integrators, each a keyword set of
`Renderer.render`, and Mitsuba 3's light tracer on the scene `export_mitsuba` writes. A pass is
one jittered sample per pixel with a seed of its own; the clock starts before the method's
construction (BVH, beams, Mitsuba's scene load), and its image at a budget is the mean of its
passes up to the first that ends at or past the budget, reported with the real time used then.

The reference, unless given, is a long run of `specpoly` with seeds disjoint from the methods'
(else the specpoly method would be scored against its own samples), in two halves whose
difference measures its own noise, cached on disk by a digest of the scene and the code.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fractions
import hashlib
import importlib.metadata
import inspect
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Callable, Optional

import numpy as np

from . import __version__
from . import scene as S

EPSILON = 1e-2  # relMSE's eps (METHOD.md section 7)
OUTLIER_PERCENT = 0.1  # the top 0.1% of pixel errors are dropped (METHOD.md section 7)
REFERENCE_SEED = 1 << 40  # the reference's passes use seeds from here: disjoint from any method's
LIGHT_RADIUS_FRACTION = 0.01  # default sphere-light radius: this fraction of the casters' box diagonal


# --- errors ------------------------------------------------------------------------------------

def _region(shape, mask):
    if mask is None:
        return np.ones(shape[:2], bool)
    mask = np.asarray(mask, bool)
    if mask.shape != tuple(shape[:2]):
        raise ValueError(f"mask: expected shape {tuple(shape[:2])}, got {mask.shape}")
    return mask


def _check_pair(img, ref):
    img, ref = np.asarray(img, float), np.asarray(ref, float)
    if img.shape != ref.shape or img.ndim != 3:
        raise ValueError(f"img, ref: expected two (height, width, channels) arrays of one shape, got {img.shape} "
                         f"and {ref.shape}")
    return img, ref


def pixel_errors(img, ref, relative=True, eps=EPSILON):
    """(height, width): each pixel's squared error averaged over channels, divided channel by
    channel by ref^2 + eps when `relative`."""
    img, ref = _check_pair(img, ref)
    d2 = (img - ref) ** 2
    return (d2 / (ref * ref + eps) if relative else d2).mean(axis=-1)


def drop_outliers_mean(errors, percent=OUTLIER_PERCENT):
    """The mean of `errors` (any shape) less its floor(n percent / 100) largest values: the rule
    of simpleimageio's relative_mse_outlier_rejection (same count, same eps convention), but over
    pixel errors, as METHOD.md asks, where simpleimageio drops single channel values, and summed
    in float64, where simpleimageio sums in float32 (its mse of 2^25 ones is 0.5; tests check
    the two agree where its definition is ours and its sum exact)."""
    e = np.asarray(errors, float).ravel()
    if e.size == 0:
        raise ValueError("no pixels to score (the region is empty)")
    if not np.all(np.isfinite(e)):
        raise ValueError("the image or the reference holds NaN or inf in the scored region")
    drop = int(e.size * fractions.Fraction(str(percent)) / 100)  # exact: 0.1% of 5000 is 5, not 4.999...
    if drop == 0:
        return float(e.mean())
    keep = e.size - drop
    return float(np.partition(e, keep - 1)[:keep].mean())


def relmse(img, ref, mask=None, eps=EPSILON, percent=OUTLIER_PERCENT):
    """Relative MSE (METHOD.md section 7) over the pixels of `mask` (default all): per pixel
    (img - ref)^2 / (ref^2 + eps) averaged over channels, the top `percent`% of those pixel
    errors dropped, the rest averaged."""
    e = pixel_errors(img, ref, True, eps)
    return drop_outliers_mean(e[_region(e.shape, mask)], percent)


def mse(img, ref, mask=None, percent=OUTLIER_PERCENT):
    """MSE by the same protocol as `relmse`: per pixel (img - ref)^2 averaged over channels, the
    top `percent`% dropped."""
    e = pixel_errors(img, ref, False)
    return drop_outliers_mean(e[_region(e.shape, mask)], percent)


def noise_relmse(half_a, half_b, mask=None, eps=EPSILON, percent=OUTLIER_PERCENT):
    """The expected relMSE of the mean of two independent half renders against the truth, from
    their difference: (a - b)^2 / 4 is an unbiased estimate of the mean's variance per pixel,
    scored like relmse with the mean as the reference."""
    a, b = _check_pair(half_a, half_b)
    ref = 0.5 * (a + b)
    e = (((a - b) ** 2 / 4) / (ref * ref + eps)).mean(axis=-1)
    return drop_outliers_mean(e[_region(e.shape, mask)], percent)


# --- regions -----------------------------------------------------------------------------------

def first_hit_diffuse(sc):
    """(height, width) bools: the pixels whose camera ray (through the pixel centre) meets a
    diffuse surface first."""
    from .bvh import Bvh

    cam = sc.camera
    d = cam.pixel_rays()
    P = np.concatenate([m.positions for m in sc.meshes])
    offs = np.cumsum([0] + [len(m.positions) for m in sc.meshes])[:-1]
    F = np.concatenate([m.faces + k for m, k in zip(sc.meshes, offs)])
    which = np.concatenate([np.full(len(m.faces), i) for i, m in enumerate(sc.meshes)])
    _, face, _ = Bvh(P, F).intersect(np.tile(cam.origin, (d.size // 3, 1)), d.reshape(-1, 3))
    diffuse = np.array([not m.specular for m in sc.meshes])
    return ((face >= 0) & diffuse[which[np.maximum(face, 0)]]).reshape(cam.height, cam.width)


def eroded(mask):
    """`mask` without the pixels that have one of their eight neighbours outside it: one pixel
    off at silhouettes (METHOD.md section 7). The film's border is no silhouette: beyond it, a
    pixel counts as its nearest inside."""
    h, w = mask.shape
    padded = np.pad(mask, 1, mode="edge")
    out = mask.copy()
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out &= padded[dy:dy + h, dx:dx + w]
    return out


def sees_area_light(sc):
    """(height, width) bools: the pixels whose centre ray meets a sphere or rectangle light
    before any mesh (the light itself is no diffuse surface)."""
    from .bvh import Bvh

    cam = sc.camera
    d = cam.pixel_rays().reshape(-1, 3)
    o = np.asarray(cam.origin, float)
    P = np.concatenate([m.positions for m in sc.meshes])
    offs = np.cumsum([0] + [len(m.positions) for m in sc.meshes])[:-1]
    F = np.concatenate([m.faces + k for m, k in zip(sc.meshes, offs)])
    t_mesh, _, _ = Bvh(P, F).intersect(np.tile(o, (len(d), 1)), d)
    seen = np.zeros(len(d), bool)
    for light in sc.lights:
        if isinstance(light, S.SphereLight):
            oc = o - np.asarray(light.center, float)
            a, b, c = (d * d).sum(1), 2 * (d @ oc), oc @ oc - light.radius ** 2
            disc = b * b - 4 * a * c
            root = np.sqrt(np.maximum(disc, 0))
            t0, t1 = (-b - root) / (2 * a), (-b + root) / (2 * a)
            t = np.where(t0 > 0, t0, t1)
            seen |= (disc >= 0) & (t > 0) & (t < t_mesh)
        elif isinstance(light, S.RectangleLight):
            u, v, c = (np.asarray(x, float) for x in (light.u, light.v, light.center))
            A = np.stack([np.broadcast_to(u, d.shape), np.broadcast_to(v, d.shape), -d], -1)
            ok = np.abs(np.linalg.det(A)) > 1e-300
            st = np.zeros_like(d)
            st[ok] = np.linalg.solve(A[ok], np.broadcast_to(o - c, d.shape)[ok][..., None])[..., 0]
            s, tt, t = st.T
            seen |= ok & (np.abs(s) <= 1) & (np.abs(tt) <= 1) & (t > 0) & (t < t_mesh)
    return seen.reshape(cam.height, cam.width)


def light_tracer_mask(sc):
    """Where a light tracer is scored (METHOD.md section 7): the pixels whose camera ray meets a
    non-specular surface first (not a specular one, not an area light), eroded by one pixel."""
    return eroded(first_hit_diffuse(sc) & ~sees_area_light(sc))


# --- lights ------------------------------------------------------------------------------------

def default_light_radius(scene) -> float:
    """The sphere-light radius `compare` uses unless told: 1% of the diagonal of the bounding box
    of the specular meshes (the caustic casters; the whole scene's box is mostly floor, and its
    1% would blur a caustic far more in one scene than in another), at most half the distance from
    any point light to the nearest surface, so that the sphere never touches a mesh. 0 where the
    scene has no point light (nothing to replace) or no specular mesh."""
    points = [light for light in scene.lights if type(light) is S.PointLight]
    casters = [m for m in scene.meshes if m.specular]
    if not points or not casters:
        return 0.0
    P = np.concatenate([np.asarray(m.positions, float) for m in casters])
    radius = LIGHT_RADIUS_FRACTION * float(np.linalg.norm(P.max(0) - P.min(0)))
    T = np.concatenate([S._triangles(m) for m in scene.meshes])
    for light in points:
        x = np.asarray(light.position, float)
        nearest = float(S._point_triangle_distance(x, T[:, 0], T[:, 1], T[:, 2]).min())
        radius = min(radius, 0.5 * nearest)
    return radius


def with_sphere_lights(scene, radius: float):
    """The scene with each point light (not a spot light, whose emission is not uniform) replaced
    by a sphere light of `radius` at its position with the same power: radiance I / (pi r^2), so
    that from afar it is the point light of intensity I (scene.SphereLight). A path tracer can
    hit a sphere, not a point. radius 0: the scene as it is. SceneError where a sphere would
    touch a mesh."""
    if not (np.isfinite(radius) and radius >= 0):
        raise S.SceneError(f"light radius: expected a finite number >= 0, got {radius!r}")
    if radius == 0:
        return dataclasses.replace(scene, lights=list(scene.lights))
    T = np.concatenate([S._triangles(m) for m in scene.meshes])
    lights = []
    for i, light in enumerate(scene.lights):
        if type(light) is not S.PointLight:
            lights.append(light)
            continue
        sphere = S.SphereLight(np.array(light.position, float), float(radius),
                               tuple(float(x) / (np.pi * radius * radius) for x in light.intensity))
        if S._light_meets(sphere, T, 0.0):
            x = np.asarray(light.position, float)
            nearest = float(S._point_triangle_distance(x, T[:, 0], T[:, 1], T[:, 2]).min())
            raise S.SceneError(f"light radius {radius:g}: the sphere around light {i} would touch a mesh (the nearest "
                               f"surface is {nearest:.4g} away); give a smaller radius")
        lights.append(sphere)
    return dataclasses.replace(scene, lights=lights)


# --- methods -----------------------------------------------------------------------------------

class MethodUnavailable(Exception):
    """A method this build cannot run (a renderer keyword it lacks, or no Mitsuba): one line."""


@dataclasses.dataclass(frozen=True)
class Method:
    """One row of METHODS. `keywords`: what `Renderer.render` takes for it (kind "renderer");
    `defaults`: those of them that are the renderer's default behaviour, left out where this
    build lacks the keyword; `light_tracer`: scored on light_tracer_mask only; `point_light`: what
    the method makes of a point light, where it cannot render its caustics (None: it can)."""
    name: str
    kind: str
    description: str
    keywords: dict = dataclasses.field(default_factory=dict)
    defaults: tuple = ()
    light_tracer: bool = False
    point_light: Optional[str] = None


METHODS = {m.name: m for m in (
    Method("specpoly", "renderer", "every specular path, by the polynomial solver", {"caustics": "solver"},
           defaults=("caustics",)),
    # the same with splats (render/splat.hpp): focused pixels integrated by a light-side
    # quadrature, built once (2^16 samples per chain and light, as benchmarks/bench_render.py's
    # equal-error runs), instead of sampled by the passes' jittered camera rays
    Method("specpoly-splat", "renderer", "specpoly with splats: focused caustics integrated over each pixel",
           {"caustics": "solver", "splat_samples": 1 << 16}, defaults=("caustics",)),
    Method("newton", "renderer", "Path Cuts: Newton's method from the triangle's centroid, the specular hierarchy",
           {"caustics": "solver", "solver": "newton", "pruning": "hierarchy"}, defaults=("caustics",)),
    Method("pt", "renderer", "a unidirectional path tracer", {"caustics": "pt"},
           point_light="no caustic: a path traced from the camera cannot hit a point light"),
    Method("mnee", "renderer", "manifold next-event estimation", {"caustics": "mnee"}),
    Method("sms", "renderer", "specular manifold sampling (unbiased)", {"caustics": "sms"}),
    Method("sms-biased", "renderer", "specular manifold sampling (biased)", {"caustics": "sms-biased"}),
    Method("mitsuba-ptracer", "mitsuba", "Mitsuba 3's light tracer (ptracer) on the exported scene",
           light_tracer=True),
)}


def check_methods(names) -> list:
    """The Methods named (a list or a comma-separated string), in that order, without repeats;
    ValueError (one line, listing the valid names) for an unknown one."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    if not names:
        raise ValueError(f"no method named; choose from: {', '.join(METHODS)}")
    out = []
    for n in names:
        if n not in METHODS:
            raise ValueError(f"unknown method {n!r}; choose from: {', '.join(METHODS)}")
        if METHODS[n] not in out:
            out.append(METHODS[n])
    return out


def _render_parameters():
    from .render import Renderer

    return inspect.signature(Renderer.render).parameters


def pass_keywords(method: Method) -> dict:
    """The keywords of one pass of a renderer method in this build (spp, jitter and the method's
    own), or MethodUnavailable naming the keyword this build's Renderer.render lacks."""
    params = _render_parameters()
    kw = {}
    for key, value in method.keywords.items():
        if key in params:
            kw[key] = value
        elif key not in method.defaults:
            raise MethodUnavailable(f"method {method.name!r} needs Renderer.render({key}={value!r}), which this build "
                                    "lacks (its integrator is not built in)")
    if "jitter" in params:
        kw.update(spp=1, jitter=True)
    else:
        # this build jitters pixel positions only from 2 samples per pixel on (1: the centres, which
        # would converge to point samples of the pixels, not their integrals)
        kw["spp"] = 2
    return kw


def check_available(method: Method) -> None:
    """MethodUnavailable (one line naming the method) where this build cannot run it."""
    if method.kind == "renderer":
        pass_keywords(method)
    else:
        try:
            S._mitsuba()
        except S.SceneError as exc:
            raise MethodUnavailable(f"method {method.name!r}: {exc}") from None


def mitsuba_max_depth(scene) -> int:
    """Mitsuba's max_depth for a built-in scene's light tracer: 2 + the longest chain's vertices
    (light, the chain, the receiver, the camera), `specpoly reference`'s 3 for one-vertex chains."""
    return 2 + max((len(c) for c in scene.chains), default=1)


# --- the progressive engine --------------------------------------------------------------------

@dataclasses.dataclass
class Snapshot:
    """A method's image at a budget: the mean of the passes finished when the clock first passed
    `budget` (None: the work kept at an interrupt), `time` the real time used then."""
    budget: Optional[float]
    time: float
    passes: int
    samples: int  # the passes' weights summed (Mitsuba's passes grow in samples per pixel)
    image: np.ndarray
    errors: dict = dataclasses.field(default_factory=dict)  # region -> {"relmse", "mse"}


def budgets(seconds: float, count: int = 6) -> list:
    """`count` budgets in geometric progression from seconds / 32 to `seconds` (6: halving)."""
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"time: expected a number of seconds > 0, got {seconds!r}")
    if not 2 <= count <= 10:
        raise ValueError(f"budgets: expected 2 to 10, got {count!r}")
    return [float(seconds) * 32.0 ** (i / (count - 1) - 1.0) for i in range(count)]


def run_progressive(setup: Callable, run_pass: Callable, budget_list, clock=time.perf_counter,
                    stop: Optional[Callable] = None):
    """Runs passes until the clock passes the last budget. `setup()` (its time counts) gives a
    state; `run_pass(state, k)` gives pass k as (image, weight). After each pass, every budget
    the clock has passed gets a Snapshot of the weighted mean so far. `stop()` true, or
    KeyboardInterrupt, ends the run at once; a pass under way is dropped, and the passes since
    the last snapshot are kept in one more (budget None). An error in setup or a pass, or a pass
    with NaN or inf pixels, ends the run as a failure (one line; the snapshots before it kept):
    one method's fault must not lose the others' results. Returns (snapshots, seconds,
    interrupted, failure or None)."""
    marks = sorted(float(b) for b in budget_list)
    snaps, acc, weight, passes = [], None, 0, 0
    interrupted, failure = False, None
    t0 = clock()
    try:
        state = setup()
        j = 0
        while j < len(marks):
            if stop is not None and stop():
                interrupted = True
                break
            image, w = run_pass(state, passes)
            if stop is not None and stop():  # a pass the interrupt cut short is no sample
                interrupted = True
                break
            image = np.asarray(image, float)
            if not np.all(np.isfinite(image)):
                failure = f"pass {passes} has {int((~np.isfinite(image)).any(-1).sum())} NaN or inf pixels"
                break
            acc = image * w if acc is None else acc + image * w
            weight += w
            passes += 1
            t = clock() - t0
            while j < len(marks) and t >= marks[j]:
                snaps.append(Snapshot(marks[j], t, passes, weight, acc / weight))
                j += 1
    except KeyboardInterrupt:
        interrupted = True
    except Exception as exc:  # noqa: BLE001 (any error of a method's renderer: reported, not raised)
        failure = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
    seconds = clock() - t0
    if (interrupted or failure) and passes and (not snaps or snaps[-1].passes < passes):
        snaps.append(Snapshot(None, seconds, passes, weight, acc / weight))
    return snaps, seconds, interrupted, failure


def _renderer_runner(scene, kw, threads, light_samples, seed0=0):
    from .render import Renderer

    def run_pass(renderer, k):
        image, stats = renderer.render(seed=seed0 + k, light_samples=light_samples, threads=threads,
                                       chains=list(scene.chains), **kw)
        if stats["interrupted"]:  # Ctrl-C inside the render: the pass is unfinished
            raise KeyboardInterrupt
        return image, 1

    return (lambda: Renderer(scene)), run_pass


def _mitsuba_runner(scene, threads, tmp, first_budget):
    """Mitsuba's light tracer in passes of growing samples per pixel: doubled while a pass takes
    under min(0.25 s, the first budget / 8), so that its per-call cost stays small against the
    render and a pass never overshoots a budget by much."""
    mi = S._mitsuba()
    target = min(0.25, first_budget / 8)
    state = {"spp": 1}

    def setup():
        xml = S.export_mitsuba(scene, os.path.join(tmp, "scene.xml"), spp=1, max_depth=mitsuba_max_depth(scene),
                               integrator="ptracer")
        state["scene"] = mi.load_file(xml)
        return state

    def run_pass(st, k):
        spp = st["spp"]
        t = time.perf_counter()
        image = np.array(mi.render(st["scene"], seed=k, spp=spp), float)[..., :3]
        if time.perf_counter() - t < target and spp < (1 << 16):
            st["spp"] = 2 * spp
        return image, spp

    return setup, run_pass


@contextlib.contextmanager
def _mitsuba_threads(threads: int):
    """Mitsuba's worker threads (Dr.Jit's pool) set to `threads` for a while (0: as they are)."""
    if not threads:
        yield
        return
    import drjit as dr

    before = dr.thread_count()
    dr.set_thread_count(threads)
    try:
        yield
    finally:
        dr.set_thread_count(before)


@dataclasses.dataclass
class MethodRun:
    """One method's run: `region` the pixels it is scored on ("all" or "light_tracer"),
    `status` ok, interrupted, failed or not run, `notes` what the table should say about it."""
    name: str
    region: str
    status: str = "not run"
    seconds: float = 0.0
    snapshots: list = dataclasses.field(default_factory=list)
    notes: list = dataclasses.field(default_factory=list)

    @property
    def final(self) -> Optional[Snapshot]:
        return self.snapshots[-1] if self.snapshots else None


@dataclasses.dataclass
class Comparison:
    """Everything behind the outputs: the reference (and its two halves, when we rendered it),
    the regions (name -> (height, width) bools), each method's run, the configuration."""
    scene: str
    width: int
    height: int
    seconds: float
    budgets: list
    reference: np.ndarray
    regions: dict
    runs: list
    reference_halves: Optional[tuple] = None
    reference_info: dict = dataclasses.field(default_factory=dict)
    config: dict = dataclasses.field(default_factory=dict)
    machine: dict = dataclasses.field(default_factory=dict)
    interrupted: bool = False

    def reference_noise(self) -> dict:
        """region -> the reference's own expected relMSE (None without halves)."""
        if self.reference_halves is None:
            return {r: None for r in self.regions}
        a, b = self.reference_halves
        return {r: noise_relmse(a, b, m) for r, m in self.regions.items()}


def score(result: Comparison) -> Comparison:
    """Fills every snapshot's errors (relMSE and MSE against the reference) on every region."""
    for run in result.runs:
        for snap in run.snapshots:
            snap.errors = {r: {"relmse": relmse(snap.image, result.reference, m), "mse": mse(snap.image, result.reference, m)}
                           for r, m in result.regions.items()}
    return result


def machine_info() -> dict:
    """The machine and the code: CPU, cores, Python, platform, git commit, versions."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), cpu)
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform(),
            "specpoly": __version__, "numpy": np.__version__, **git_commit()}
    for package in ("mitsuba", "simpleimageio", "matplotlib"):  # versions without importing them
        try:
            info[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            info[package] = None
    return info


def git_commit() -> dict:
    """{"commit", "uncommitted_changes"} of the checkout holding this package, or else (an
    installed package) of the one the command runs in; None outside any."""
    for where in (os.path.dirname(os.path.abspath(__file__)), os.getcwd()):
        try:
            commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=where,
                                    timeout=10).stdout.strip() or None
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                   text=True, cwd=where, timeout=10).stdout.strip() if commit else ""
        except (OSError, subprocess.SubprocessError):
            commit, dirty = None, ""
        if commit:
            return {"commit": commit, "uncommitted_changes": bool(dirty)}
    return {"commit": None, "uncommitted_changes": None}


# --- the reference -----------------------------------------------------------------------------

def _digest(obj, h) -> None:
    """Feeds a scene (dataclasses, arrays, numbers, strings, containers) into the hash h."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__name__.encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode())
            _digest(getattr(obj, f.name), h)
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(obj, (list, tuple)):
        h.update(f"[{len(obj)}".encode())
        for x in obj:
            _digest(x, h)
    elif isinstance(obj, dict):
        h.update(f"{{{len(obj)}".encode())
        for k in sorted(obj, key=str):
            _digest(k, h)
            _digest(obj[k], h)
    else:
        h.update(repr(obj).encode())


def code_digest() -> str:
    """A digest of this package's code (its Python files and the compiled core): what the
    reference depends on, also in a checkout with uncommitted changes or outside git."""
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in sorted(os.listdir(here)):
        if name.endswith((".py", ".so", ".pyd")):
            h.update(name.encode())
            with open(os.path.join(here, name), "rb") as fh:
                h.update(fh.read())
    return h.hexdigest()


def reference_key(scene, passes: int, light_samples: int) -> tuple:
    """(directory name, what it stands for) of a cached reference: the scene (name, size, lights
    with their radius, chains, and a digest of all its content), the passes, the light samples,
    the pass keywords and the code (version, commit, digest)."""
    h = hashlib.sha256()
    _digest(scene, h)
    radii = [float(light.radius) for light in scene.lights if isinstance(light, S.SphereLight)]
    what = {"scene": scene.name, "size": [scene.camera.width, scene.camera.height], "light_radii": radii,
            "chains": list(scene.chains), "passes": passes, "light_samples": light_samples,
            "pass": {k: v for k, v in pass_keywords(METHODS["specpoly"]).items()}, "version": __version__,
            "commit": git_commit()["commit"], "code": code_digest()[:16], "scene_digest": h.hexdigest()[:16]}
    key = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]
    radius = f"-r{radii[0]:.4g}" if radii else ""
    return f"{scene.name}-{scene.camera.width}x{scene.camera.height}{radius}-{key}", what


def default_cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "specpoly", "compare")


def render_reference(scene, passes: int = 256, threads: int = 0, light_samples: int = 1, cache_dir=None,
                     progress: Optional[Callable] = None, stop: Optional[Callable] = None):
    """The reference: `passes` passes of specpoly (seeds from REFERENCE_SEED), as two halves
    (even and odd passes). Cached in cache_dir (None: no cache) under reference_key, written
    whole or not at all (a directory renamed into place). Returns (reference, (half_a, half_b),
    info); KeyboardInterrupt where stopped (nothing cached)."""
    from .imageio import read_exr, write_exr

    if passes < 2 or passes % 2:
        raise ValueError(f"reference passes: expected an even number >= 2, got {passes!r}")
    name, what = reference_key(scene, passes, light_samples)
    path = os.path.join(cache_dir, name) if cache_dir else None
    if path and all(os.path.isfile(os.path.join(path, f)) for f in ("a.exr", "b.exr", "key.json")):
        a, b = read_exr(os.path.join(path, "a.exr")), read_exr(os.path.join(path, "b.exr"))
        return 0.5 * (a + b), (a, b), {"source": "cache", "path": path, **what}
    setup, run_pass = _renderer_runner(scene, pass_keywords(METHODS["specpoly"]), threads, light_samples,
                                       seed0=REFERENCE_SEED)
    t0 = time.perf_counter()
    renderer = setup()
    halves = [0.0, 0.0]
    for k in range(passes):
        if stop is not None and stop():
            raise KeyboardInterrupt
        image, _ = run_pass(renderer, k)
        if stop is not None and stop():
            raise KeyboardInterrupt
        halves[k % 2] = halves[k % 2] + image
        if progress is not None:
            progress(k + 1)
    seconds = time.perf_counter() - t0
    a, b = (np.asarray(x, float) / (passes // 2) for x in halves)
    # float32 as stored, so that a cached reference and a fresh one are the same numbers
    a, b = a.astype(np.float32).astype(float), b.astype(np.float32).astype(float)
    info = {"source": "rendered", "seconds": seconds, **what}
    if path:
        os.makedirs(cache_dir, exist_ok=True)
        tmp = tempfile.mkdtemp(dir=cache_dir, prefix=".tmp-")
        try:
            write_exr(os.path.join(tmp, "a.exr"), a)
            write_exr(os.path.join(tmp, "b.exr"), b)
            with open(os.path.join(tmp, "key.json"), "w") as fh:
                json.dump({**what, "seconds": seconds}, fh, indent=1)
            try:
                os.rename(tmp, path)
            except OSError:  # another run cached the same reference meanwhile: keep theirs
                pass
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        info["path"] = path
    return 0.5 * (a + b), (a, b), info


# --- a comparison ------------------------------------------------------------------------------

def compare(scene, seconds: float, methods, reference=None, reference_halves=None, budget_count: int = 6,
            threads: int = 0, light_samples: int = 1, reference_info=None, log: Optional[Callable] = None,
            stop: Optional[Callable] = None, clock=time.perf_counter) -> Comparison:
    """Runs each method (names or Methods, check_methods) on `scene` for `seconds` of wall-clock
    time, in passes, with snapshots at `budgets(seconds, budget_count)`, and scores them against
    `reference` ((height, width, 3); its two halves, when known, give its own noise). Ctrl-C
    (KeyboardInterrupt, or `stop()` true) ends the run within a pass and returns what finished,
    `interrupted` True. `log(line)`: a line per method."""
    methods = check_methods(methods if isinstance(methods, str) else
                            [m.name if isinstance(m, Method) else m for m in methods])
    for m in methods:
        check_available(m)
    marks = budgets(seconds, budget_count)
    w, h = scene.camera.width, scene.camera.height
    reference = np.asarray(reference, float)
    if reference.shape != (h, w, 3):
        raise ValueError(f"reference: expected a {w}x{h} RGB image, got shape {reference.shape}")
    regions = {"all": np.ones((h, w), bool)}
    lt = light_tracer_mask(scene)
    if lt.any():  # none on a scene without a diffuse surface in view (foil's glints): all pixels then
        regions["light_tracer"] = lt
    point_lights = any(type(light) is S.PointLight for light in scene.lights)
    runs = [MethodRun(m.name, "light_tracer" if m.light_tracer and "light_tracer" in regions else "all") for m in methods]
    result = Comparison(scene.name, w, h, float(seconds), marks, reference, regions, runs,
                        reference_halves=reference_halves, reference_info=dict(reference_info or {}),
                        config={"scene": scene.name, "size": [w, h], "time": float(seconds), "budgets": marks,
                                "methods": [m.name for m in methods], "threads": threads,
                                "light_samples": light_samples, "chains": list(scene.chains),
                                "lights": [_light_info(light) for light in scene.lights],
                                "mitsuba_max_depth": mitsuba_max_depth(scene), "epsilon": EPSILON,
                                "outlier_percent": OUTLIER_PERCENT},
                        machine=machine_info())
    for m, run in zip(methods, runs):
        if log is not None:
            log(f"{m.name}: running for {seconds:g} s")
        if point_lights and m.point_light:
            run.notes.append(m.point_light)
        with tempfile.TemporaryDirectory() as tmp:
            if m.kind == "renderer":
                kw = pass_keywords(m)
                if kw.get("spp") == 2 and "jitter" not in kw:
                    run.notes.append("a pass is 2 jittered samples per pixel (this build has no jitter at 1)")
                setup, run_pass = _renderer_runner(scene, kw, threads, light_samples)
            else:
                setup, run_pass = _mitsuba_runner(scene, threads, tmp, marks[0])
                run.notes.append(f"ptracer, max_depth {mitsuba_max_depth(scene)}; " +
                                 ("scored on the diffuse-first pixels eroded by one (METHOD.md 7)" if run.region != "all" else
                                  "no pixel sees a diffuse surface first: scored on all pixels (a light tracer cannot "
                                  "reach a pinhole camera through a delta surface)"))
            with _mitsuba_threads(threads if m.kind == "mitsuba" else 0):
                snaps, used, interrupted, failure = run_progressive(setup, run_pass, marks, clock=clock, stop=stop)
        run.snapshots, run.seconds = snaps, used
        run.status = "interrupted" if interrupted else "failed" if failure else "ok"
        if failure:
            run.notes.append(failure)
        if log is not None:
            last = run.final
            log(f"{m.name}: {last.passes if last else 0} passes in {used:.2f} s"
                + (" (interrupted)" if interrupted else f" (failed: {failure})" if failure else ""))
        if interrupted:
            result.interrupted = True
            break
    return score(result)


def _light_info(light) -> dict:
    d = {"type": type(light).__name__}
    for f in dataclasses.fields(light):
        v = getattr(light, f.name)
        d[f.name] = np.asarray(v, float).tolist() if isinstance(v, (np.ndarray, tuple, list)) else v
    return d
