"""The caustics renderer: noise-free point-light caustics on diffuse surfaces through
every specular chain the solver finds, and area lights (spheres, rectangles) sampled per pixel
sample (see src/specpoly/render/renderer.hpp for
the path space). Deterministic: the image does not depend on the thread count or the tiling.

    image, stats = render(scene, spp=1, chains=("R", "T"), threads=0)

`image`: (height, width, 3) linear RGB radiance. Ctrl-C stops the render within a pixel sample
and returns every finished row: `stats["interrupted"]` is True, `stats["rows"]` counts the
finished rows, unfinished rows are NaN.
"""

from __future__ import annotations

import numpy as np

from . import _core
from ._api import check_chains
from .scene import Checkerboard, Conductor, ConstantLight, EnvironmentMap, Dielectric, Diffuse, Plastic, PointLight, RectangleLight, RoughConductor, RoughPlastic, Scene, SceneError, SphereLight, SpotLight


def _core_scene(scene: Scene):
    """The scene as the core's Renderer takes it: vertex and face arrays, and its materials,
    lights and camera as the core's bound structs."""
    scene.validate()
    R = _core.render
    P, N, F, M = [], [], [], []
    mats, textures, uvs = [], [], []
    off = 0
    textured = any(getattr(m.material, "texture", None) is not None for m in scene.meshes)

    def add_texture(tex):  # the core's index of a material's texture, or -1
        if tex is None:
            return -1
        textures.append(core_texture(tex))
        return len(textures) - 1

    for i, m in enumerate(scene.meshes):
        if textured:  # each face's corners; barycentrics where the mesh has no texture coordinates
            faces = np.asarray(m.faces, np.int64)
            uvs.append(np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 1.0], (len(faces), 1)) if m.texcoords is None
                       else np.asarray(m.texcoords, float)[faces].reshape(-1, 6))
        P.append(np.asarray(m.positions, float))
        N.append(np.asarray(m.normals, float))
        F.append(np.asarray(m.faces, np.int64) + off)
        M.append(np.full(len(m.faces), i, np.int64))
        off += len(m.positions)
        mat, cm = m.material, R.Material()
        if isinstance(mat, Diffuse):
            cm.type, cm.albedo, cm.twosided = R.MaterialType.diffuse, mat.albedo, bool(mat.twosided)
            cm.texture = add_texture(mat.texture)
        elif isinstance(mat, Conductor):
            cm.type, cm.eta3, cm.k3, cm.specular = R.MaterialType.conductor, mat.eta, mat.k, mat.specular_reflectance
            cm.twosided = bool(mat.twosided)
        elif isinstance(mat, Dielectric):
            cm.type, cm.eta = R.MaterialType.dielectric, mat.eta
        elif isinstance(mat, (Plastic, RoughPlastic)):
            cm.type = R.MaterialType.plastic if isinstance(mat, Plastic) else R.MaterialType.rough_plastic
            cm.albedo, cm.specular = mat.diffuse_reflectance, mat.specular_reflectance
            cm.eta, cm.nonlinear, cm.twosided = float(mat.eta), bool(mat.nonlinear), bool(mat.twosided)
            cm.texture = add_texture(mat.texture)
            if isinstance(mat, RoughPlastic):
                cm.alpha, cm.ggx = float(mat.alpha), mat.distribution == "ggx"
        elif isinstance(mat, RoughConductor):
            cm.type, cm.eta3, cm.k3, cm.specular = R.MaterialType.rough_conductor, mat.eta, mat.k, mat.specular_reflectance
            cm.alpha, cm.ggx, cm.twosided = float(mat.alpha), mat.distribution == "ggx", bool(mat.twosided)
        else:
            raise SceneError(f"mesh {m.name!r}: unsupported material {type(mat).__name__}")
        mats.append(cm)
    points, areas = [], []
    environment, constant, maps = R.Environment(), np.zeros(3), 0
    for light in scene.lights:
        if isinstance(light, ConstantLight):
            constant += np.asarray(light.radiance, float)
        elif isinstance(light, EnvironmentMap):
            maps += 1
            if maps > 1:
                raise SceneError("the scene has more than one envmap (one is supported)")
            t = np.asarray(light.texels, float)
            environment.set_map(np.ascontiguousarray(np.concatenate([t[:, -1:], t, t[:, :1]], axis=1)))
            environment.to_local = np.linalg.inv(np.asarray(light.to_world, float)).ravel()
            environment.scale = float(light.scale)
        elif isinstance(light, PointLight):
            cl = R.PointLight()
            cl.position, cl.intensity = light.position, light.intensity
            if isinstance(light, SpotLight):
                d = np.asarray(light.direction, float)
                cl.spot, cl.axis = True, d / np.linalg.norm(d)
                cl.cutoff, cl.beam_width = np.radians(light.cutoff_angle), np.radians(light.beam)
            points.append(cl)
        elif isinstance(light, SphereLight):
            cl = R.AreaLight()
            cl.shape, cl.center, cl.radius, cl.radiance = R.AreaShape.sphere, light.center, light.radius, light.radiance
            areas.append(cl)
        elif isinstance(light, RectangleLight):
            cl = R.AreaLight()
            cl.shape, cl.center, cl.u, cl.v, cl.radiance = (R.AreaShape.parallelogram, light.center, light.u, light.v,
                                                            light.radiance)
            areas.append(cl)
        else:
            raise SceneError(f"{type(light).__name__}: unsupported light")
    cam, cc = scene.camera, R.Camera()
    cc.origin, cc.forward, cc.up = cam.origin, np.subtract(cam.target, cam.origin), cam.up
    cc.fov, cc.width, cc.height, cc.mirror = cam.fov, cam.width, cam.height, bool(cam.mirror)
    c = np.ascontiguousarray
    face_uv = c(np.concatenate(uvs)) if textured else np.zeros((0, 6))
    return (c(np.concatenate(P)), c(np.concatenate(N)), c(np.concatenate(F)), c(np.concatenate(M)), mats, points, areas,
            cc, textures, face_uv, _with_radiance(environment, constant))


def _with_radiance(environment, radiance):
    environment.radiance = tuple(float(x) for x in radiance)
    return environment


def core_texture(tex):
    """A Checkerboard or Bitmap as the core's bound Texture (render/texture.hpp)."""
    R = _core.render
    t = R.Texture()
    t.to_uv = np.asarray(tex.to_uv, float)[:2].ravel()
    if isinstance(tex, Checkerboard):
        t.type, t.color0, t.color1 = R.TextureType.checkerboard, tex.color0, tex.color1
    else:
        t.type, t.bilinear, t.wrap = R.TextureType.bitmap, bool(tex.bilinear), getattr(R.WrapMode, tex.wrap)
        t.set_bitmap(np.ascontiguousarray(tex.texels, float))
    return t


def _integer(name, value, lo, hi):
    """value as an int of the core, ValueError naming `name` unless an integer in lo..hi."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{name}: expected an integer in {lo}..{hi}, got {value!r}")
    return int(value)


class Renderer:
    """A scene prepared for rendering (BVH built once)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self._r = _core.render.Renderer(*_core_scene(scene))
        self._glints = {}  # the last glint search of render(), by (chains, pruning, solver)

    def glints(self, chains=("R", "RR"), pruning="hierarchy", threads=0, method="polynomial"):
        """Every glint: each specular path from the camera's centre to a point light through
        `chains` (R: one mirror vertex; RR: two, on one mesh or on two), with every segment
        unoccluded, and what it adds to the pixel its direction crosses (src/specpoly/render/
        glints.hpp: the light's intensity times the Fresnel factors over the area the path's
        pencil covers, times the camera's importance; a box filter). `pruning`: the specular
        hierarchy's tests, or every face and ordered pair ("exhaustive"): the same glints.
        `method`: the polynomial solver, or "newton" (the Path Cuts baseline, which misses some).
        Returns (image, glints, stats): the (height, width, 3) image of the glints alone; glints
        as arrays (position (n, 2) on the film in pixels, value (n, 3), faces (n, 2) and vertices
        (n, 2, 3) counted from the camera, -1 and 0 as a one-vertex chain's second, light (n,),
        chain (n,) into `chains`); stats (candidates, paths, outside: paths whose direction
        misses the film, behind_one_sided: candidates not solved because the camera or the light
        lies behind every shading normal of a one-sided conductor vertex, nodes, shadow_rays, the
        wall time and its prune, solve and ray parts,
        solver_truncated, solver_dropped, solver_pieces: the two-vertex searches' pieces,
        interrupted). Ctrl-C is not raised: the search stops,
        stats["interrupted"] is True and nothing is returned but empty arrays."""
        return self._r.find_glints(_glint_config(chains, pruning, method), _integer("threads", threads, 0, 4096))

    def render(self, spp=1, chains=("R", "T"), threads=0, max_delta=4, seed=0, band=16, progress=None,
               pruning="beams", light_samples=1, beams=None, splat_samples=0, splat_min_count=16,
               splat_light_points=64, glints=True, caustics="solver", solver="polynomial", jitter=None, manifold=None,
               phase=None, closed_bodies=True):
        """Renders the whole image in bands of `band` rows. `spp`: samples per pixel (1: the
        pixel centres); `light_samples`: points on each area light per pixel sample; `chains`:
        the specular chains gathered at diffuse points; `max_delta`: camera-side delta bounces;
        `pruning`: how shading points find their candidate triangles and pairs: "beams" (the
        light-side beams, built once per light and chain and kept for later renders),
        "hierarchy" (the specular hierarchy's tests at every point) or "exhaustive" (every
        tuple); all give the same image. `beams`: a dict overriding the beams' refinement
        (target: the widest direction cone in radians, max_depth, max_pieces, light_grid: an area
        light's beams per cell of a light_grid^2 grid, 0 automatic; max_memory_mb: the most the
        beams may hold, 0 (default) half the machine's or its container's memory: coarser beams
        beyond it, then a RuntimeError naming it; see
        src/specpoly/render/beams.hpp). `splat_samples`: light-side samples per chain and point
        light for the splat (src/specpoly/render/splat.hpp: pixel integration of focused
        caustics by a quadrature over the light's side, traced forward through the chain; 0:
        off); a pixel seen directly takes a chain's splat instead of its point samples where at
        least `splat_min_count` samples land in it; an area light's splat is a quadrature over
        `splat_light_points` points of it. `glints`: the chains among `chains` made of reflections
        alone (R, RR) also join the camera's centre to each point light directly (the glints of
        Renderer.glints, added to the pixels they cross; searched once per chains, pruning and
        solver and kept for the next renders); False: camera rays alone. `caustics`: how the chains are estimated at diffuse points: "solver" (every path the
        solver finds; `solver="newton"` makes it the Newton baseline from the centroids of the
        pruning's candidates, the Specular Polynomials paper's ablation), or a sampling baseline
        (src/specpoly/render/sampled_caustics.hpp): "pt" (path tracing: BSDF sampling from the
        point to area lights), "mnee" (manifold next-event estimation), "sms" or "sms-biased"
        (specular manifold sampling). The baselines draw no glints. `manifold`: a dict overriding
        the walks' parameters (mnee_iterations, mnee_threshold, mnee_step, sms_iterations,
        sms_threshold, sms_step, min_step, uniqueness, max_trials, biased_seeds; see
        src/specpoly/render/manifold_config.hpp). `jitter`: pixel positions seeded and uniform
        in the pixel even at spp 1 (for progressive renders of 1-spp passes); None: when spp > 1.
        `closed_bodies`: candidates through which every path would cross the surface of a closed
        dielectric mesh (a body: it then blocks the path) are not solved, and the beams skip
        them; `stats["body_occluded"]` counts them. The same image (the visibility test drops
        those paths) unless a body intersects itself; False: every candidate is solved.
        Candidates with the receiver or the light behind every shading normal of a one-sided
        conductor vertex carry no light and are not solved either: `stats["behind_one_sided"]`.
        `progress(rows)` is called after each band with the rows it
        finished; `phase(name)` as each stage starts: "glints" (the glint search, when not kept
        from an earlier render), "prepare" (what the render builds on first use: the
        light-side beams, hierarchies and splats) and "rows". Ctrl-C (KeyboardInterrupt, during a band or between bands) is not raised: the
        render stops at once and keeps every finished row, `stats["interrupted"]` is True and the
        unfinished rows are NaN. Returns (image, stats); `stats["rows"]` counts the finished rows;
        `stats["solve_times"][b]` the solver queries that took [2^b, 2^(b+1)) ns (the tail);
        `stats["solver_pieces"]` the pieces the two-vertex searches examined."""
        chains = check_chains(chains)
        if not isinstance(glints, (bool, np.bool_)):
            raise ValueError(f"glints: expected True or False, got {glints!r}")
        if not isinstance(closed_bodies, (bool, np.bool_)):
            raise ValueError(f"closed_bodies: expected True or False, got {closed_bodies!r}")

        # ints of the core; max_delta: the dielectrics' two branches make 2^max_delta rays at most
        spp = _integer("spp", spp, 1, 1 << 20)
        light_samples = _integer("light_samples", light_samples, 1, 1 << 16)
        threads = _integer("threads", threads, 0, 4096)
        max_delta = _integer("max_delta", max_delta, 0, 16)
        seed = _integer("seed", seed, 0, 2**64 - 1)
        band = _integer("band", band, 1, 1 << 20)
        splat_samples = _integer("splat_samples", splat_samples, 0, 1 << 30)
        splat_min_count = _integer("splat_min_count", splat_min_count, 1, 2**62)
        splat_light_points = _integer("splat_light_points", splat_light_points, 1, 1 << 16)
        if pruning not in ("beams", "hierarchy", "exhaustive"):
            raise ValueError(f"pruning: expected 'beams', 'hierarchy' or 'exhaustive', got {pruning!r}")
        R = _core.render
        cfg = R.RenderConfig()
        if caustics not in CAUSTICS:
            raise ValueError(f"caustics: expected one of {', '.join(map(repr, CAUSTICS))}, got {caustics!r}")
        if solver not in ("polynomial", "newton"):
            raise ValueError(f"solver: expected 'polynomial' or 'newton', got {solver!r}")
        if caustics != "solver" and solver != "polynomial":
            raise ValueError(f"solver: {solver!r} applies to caustics='solver' only, got caustics={caustics!r}")
        if jitter is not None and not isinstance(jitter, (bool, np.bool_)):
            raise ValueError(f"jitter: expected True, False or None, got {jitter!r}")
        cfg.caustics, cfg.solver.method = CAUSTICS[caustics], getattr(_core.solver.Method, solver)
        cfg.jitter = bool(jitter) if jitter is not None else spp > 1
        _set_manifold(cfg.manifold, manifold)
        if caustics != "solver":
            glints = False
        cfg.spp, cfg.light_samples, cfg.max_delta, cfg.seed, cfg.chains = spp, light_samples, max_delta, seed, chains
        cfg.pruning = getattr(R.Pruning, pruning)
        for key, value in (beams or {}).items():  # cfg.beams and cfg.splat are the config's own structs
            if key not in ("target", "max_depth", "max_pieces", "light_grid", "max_memory_mb"):
                raise ValueError(f"beams: unknown option {key!r} (target, max_depth, max_pieces, light_grid, max_memory_mb)")
            setattr(cfg.beams, "target_half" if key == "target" else key, value)
        cfg.closed_bodies = bool(closed_bodies)
        cfg.splat.samples, cfg.splat.min_count, cfg.splat.light_points = splat_samples, splat_min_count, splat_light_points
        w, h = self.scene.camera.width, self.scene.camera.height
        image = np.full((h, w, 3), np.nan)
        cfg.glint_chains = [c for c in chains if c in ("R", "RR")] if glints else []
        total = {"camera_rays": 0, "shading_points": 0, "candidates": 0, "body_occluded": 0, "behind_one_sided": 0, "paths": 0, "shadow_rays": 0, "nodes": 0,
                 "total_seconds": 0.0, "prune_seconds": 0.0, "solve_seconds": 0.0, "ray_seconds": 0.0,
                 "shading_seconds": 0.0, "beams": 0, "beam_candidates": 0, "beam_unbounded": 0, "beam_budget_hits": 0, "beam_memory_mb": 0.0, "beam_coarsened": 0,
                 "beam_seconds": 0.0, "splat_samples": 0, "splat_pixels": 0, "splat_seconds": 0.0, "solver_truncated": 0, "solver_dropped": 0, "solver_pieces": 0, "walks": 0, "walks_converged": 0, "sms_trials": 0, "sms_capped": 0, "chain_paths": {c: 0 for c in chains}, "interrupted": False, "rows": 0,
                 "solve_times": [0] * 48}
        total["glints"] = {"chains": list(cfg.glint_chains), "paths": 0, "candidates": 0, "seconds": 0.0,
                           "chain_paths": {c: 0 for c in cfg.glint_chains}}
        added = 0.0
        try:
            if cfg.glint_chains:
                # a Ctrl-C during the search comes back as st["interrupted"], with no glint kept
                # the glints do not depend on the pass's seed or samples: one search serves every
                # render of the same chains, pruning and solver (progressive passes, bands)
                gkey = (tuple(cfg.glint_chains), pruning, solver)
                fresh = gkey not in self._glints
                if fresh:
                    if phase is not None:
                        phase("glints")
                    added, found, gst = self._r.find_glints(cfg, threads)
                    if gst["interrupted"]:
                        total["interrupted"] = True
                        return image, total
                    self._glints = {gkey: (added, found, gst)}
                added, found, gst = self._glints[gkey]
                per = np.bincount(found["chain"], minlength=len(cfg.glint_chains))
                total["glints"].update(paths=len(found["value"]), candidates=gst["candidates"],
                                       seconds=gst["seconds"] if fresh else 0.0, cached=not fresh,
                                       chain_paths={c: int(n) for c, n in zip(cfg.glint_chains, per)})
                total["solver_truncated"] += gst["solver_truncated"]
                total["solver_dropped"] += gst["solver_dropped"]
            def add(st):
                for k in st:
                    if k.startswith("beam") and k != "beam_seconds":  # the same tables serve every band
                        total[k] = max(total[k], st[k])
                    elif k == "chain_paths":
                        for c, n in st[k].items():
                            total[k][c] = total[k].get(c, 0) + n
                    elif k == "solve_times":  # queries per [2^b, 2^(b+1)) ns of solving
                        total[k] = [a + b for a, b in zip(total[k], st[k])]
                    elif k != "interrupted":
                        total[k] += st[k]

            # a region of no rows builds what the render needs on first use (hierarchies,
            # beams, splats), as a stage of its own: a Ctrl-C there finishes no row
            if phase is not None:
                phase("prepare")
            _, st, _ = self._r.render_region(0, 0, w, 0, cfg, threads)
            add(st)
            if st["interrupted"]:
                total["interrupted"] = True
                return image, total
            if phase is not None:
                phase("rows")
            for y in range(0, h, band):
                # a Ctrl-C inside the band comes back as st["interrupted"], with the rows it finished
                img, st, done = self._r.render_region(0, y, w, min(h, y + band), cfg, threads)
                image[y:y + len(done)][done] = img[done] + (added[y:y + len(done)][done] if cfg.glint_chains else 0.0)
                add(st)
                if progress is not None and done.any():
                    progress(int(done.sum()))
                if st["interrupted"]:
                    total["interrupted"] = True
                    break
        except KeyboardInterrupt:  # between bands (in Python code, or a progress callback's)
            total["interrupted"] = True
        # counted from the image itself, which an interrupt at any point leaves consistent
        total["rows"] = int((~np.isnan(image).all(axis=(1, 2))).sum())
        return image, total


# the render's caustics methods by name, as the core's enum
CAUSTICS = {"solver": _core.render.CausticMethod.solver, "pt": _core.render.CausticMethod.path_tracing,
            "mnee": _core.render.CausticMethod.mnee, "sms": _core.render.CausticMethod.sms,
            "sms-biased": _core.render.CausticMethod.sms_biased}

_WALK_OPTIONS = ("iterations", "threshold", "step")


def _set_manifold(mc, options):
    """Applies a dict of manifold options (Renderer.render's `manifold`) to the core's
    ManifoldConfig mc; ValueError naming an unknown option or a value of the wrong type (the
    core's check_render_config checks ranges)."""
    for key, value in (options or {}).items():
        walk, _, field = key.partition("_")
        if walk in ("mnee", "sms") and field in _WALK_OPTIONS:
            target, name = getattr(mc, walk), field
        elif key == "min_step":
            for w in (mc.mnee, mc.sms):
                w.min_step = _float(key, value)
            continue
        elif key in ("uniqueness", "max_trials", "biased_seeds"):
            target, name = mc, key
        else:
            raise ValueError(f"manifold: unknown option {key!r} (mnee_/sms_ + iterations, threshold or step; "
                             "min_step, uniqueness, max_trials, biased_seeds)")
        if name in ("iterations", "max_trials", "biased_seeds"):
            setattr(target, name, _integer(f"manifold.{key}", value, 1, 1 << 24))
        else:
            setattr(target, name, _float(f"manifold.{key}", value))


def _float(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return float(value)


def _glint_config(chains, pruning, method):
    chains = check_chains(chains, "chains")
    for c in chains:
        if c not in ("R", "RR"):
            raise ValueError(f"chains: {c!r} is not a glint chain (glints are chains of reflections: R, RR)")
    if pruning not in ("hierarchy", "exhaustive"):
        raise ValueError(f"pruning: expected 'hierarchy' or 'exhaustive', got {pruning!r}")
    if method not in ("polynomial", "newton"):
        raise ValueError(f"method: expected 'polynomial' or 'newton', got {method!r}")
    R = _core.render
    cfg = R.RenderConfig()
    cfg.chains, cfg.glint_chains, cfg.pruning = [], chains, getattr(R.Pruning, pruning)
    cfg.solver.method = getattr(_core.solver.Method, method)
    return cfg


def render(scene: Scene, **kwargs):
    return Renderer(scene).render(**kwargs)
