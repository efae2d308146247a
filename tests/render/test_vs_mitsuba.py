"""The renderer against an independent renderer: Mitsuba 3's light tracer (`ptracer`, variant
scalar_rgb) on the exported built-in scenes `plane` (reflective caustics, chain R) and `pool`
(refractive caustics, chain T), `plane` lit by a small sphere light of the same power, and the
`slab` (chain TT, seen from below), rendered by the test.

Path space compared: Mitsuba with max_depth 3 renders light -> (one specular vertex) -> diffuse
-> camera and direct light; our renderer with chains [R] or [T] and no camera-side delta bounces
renders the same, on the pixels whose camera ray meets a diffuse surface first (the others are
masked: a light tracer cannot connect through a delta interface to a pinhole camera).

Bounds, from the noise: two independent references r1, r2 (seeds 1, 2) give the reference
ref = (r1 + r2) / 2 and an unbiased estimate of its per-pixel variance (r1 - r2)^2 / 4; with
noise = mean((r1 - r2)^2 / 4) / mean(ref^2), a correct renderer has E[relMSE] = noise + own, where
own is our own pixel-integration error (4 jittered samples against 16; with an area light it also
holds our light-sampling noise). We require
relMSE <= 2 (noise + own), and the total caustic-region energy within 3%.
"""

import os

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.bvh import Bvh
from specpoly.render import Renderer
from render.test_renderer import _camera_rays

pytest.importorskip("mitsuba")
mi = S._mitsuba()  # with the scalar_rgb variant set


def _first_hit_diffuse(sc):
    cam = sc.camera
    d = _camera_rays(cam)
    P = np.concatenate([m.positions for m in sc.meshes])
    offs = np.cumsum([0] + [len(m.positions) for m in sc.meshes])[:-1]
    F = np.concatenate([m.faces + k for m, k in zip(sc.meshes, offs)])
    which = np.concatenate([np.full(len(m.faces), i) for i, m in enumerate(sc.meshes)])
    _, face, _ = Bvh(P, F).intersect(np.tile(cam.origin, (d.size // 3, 1)), d.reshape(-1, 3))
    diffuse = np.array([not m.specular for m in sc.meshes])
    return ((face >= 0) & diffuse[which[np.maximum(face, 0)]]).reshape(cam.height, cam.width)


def _as_sphere_light(sc, radius):
    """The point light replaced by a sphere of the same power (intensity pi r^2 Le)."""
    p = sc.lights[0]
    sc.lights = [S.SphereLight(p.position, radius, tuple(np.asarray(p.intensity) / (np.pi * radius ** 2)))]
    return sc.validate()


def _references(sc, tmp_path, spp, max_depth):
    """Two independent ptracer renders of the exported scene (seeds 1 and 2)."""
    path = str(tmp_path / f"{sc.name}.xml")
    S.export_mitsuba(sc, path, spp=spp, max_depth=max_depth)
    scene = mi.load_file(path)
    return np.array(mi.render(scene, seed=1), float), np.array(mi.render(scene, seed=2), float)


def _check_against(r1, r2, ours, fine, region, label):
    """The bounds of the module docstring on `region`: relMSE <= 2 (noise + own), energy within 3%."""
    ref = 0.5 * (r1 + r2)
    scale = (ref[region] ** 2).mean()
    noise = ((r1 - r2)[region] ** 2 / 4).mean() / scale
    own = ((ours - fine)[region] ** 2).mean() / scale
    rel = ((ours - ref)[region] ** 2).mean() / scale
    energy = ours[region].sum() / ref[region].sum()
    print(f"\n{label}: relMSE {rel:.4g} (noise {noise:.4g}, own {own:.4g}), energy ratio {energy:.4f}, "
          f"{region.sum()} pixels")
    assert rel <= 2.0 * (noise + own)
    assert abs(energy - 1.0) < 0.03


@pytest.mark.parametrize("name,chain,light", [("plane", "R", "point"), ("pool", "T", "point"), ("plane", "R", "sphere")])
def test_caustics_match_mitsuba_light_tracer(tmp_path, name, chain, light):
    sc = S.builtin(name, 600, 48, 48)
    samples = 1
    if light == "sphere":  # an area light: sampled per pixel sample (16 points), soft caustics
        sc = _as_sphere_light(sc, 0.03)
        samples = 16
    r1, r2 = _references(sc, tmp_path, 768, 3)
    R = Renderer(sc)
    ours, st = R.render(chains=[chain], max_delta=0, spp=4, seed=1, light_samples=samples)
    fine, _ = R.render(chains=[chain], max_delta=0, spp=16, seed=2, light_samples=samples)
    direct, _ = R.render(chains=[], max_delta=0, spp=4, seed=1, light_samples=samples)
    region = _first_hit_diffuse(sc) & ((ours - direct).sum(-1) > 0)  # the caustic region
    assert region.sum() > 100 and st["paths"] > 1000
    _check_against(r1, r2, ours, fine, region, f"{name} ({light} light)")


def test_tt_caustic_under_the_slab_matches_mitsuba(tmp_path):
    """TT: light refracted by both wavy faces of the slab onto the floor, seen from below the
    slab (no interface between floor and camera, so the light tracer can connect), max_depth 4.
    The region is the floor under the slab's inner part: near its open sides, light also reaches
    the floor through one face only (a T path through the gap), which chain TT does not gather.
    Same bounds as above."""
    sc = S.builtin("slab", 80, 32, 24)
    sc.camera = S.PerspectiveCamera(np.array([0.0, -0.9, -0.05]), np.array([0.0, 0.1, -0.5]), np.array([0, 0, 1.0]),
                                    75.0, 32, 24)
    r1, r2 = _references(sc, tmp_path, 8192, 4)
    R = Renderer(sc)
    ours, st = R.render(chains=["TT"], max_delta=0, spp=2, seed=1)
    fine, _ = R.render(chains=["TT"], max_delta=0, spp=4, seed=2)
    d = _camera_rays(sc.camera)
    t = (-0.5 - sc.camera.origin[2]) / d[..., 2]
    x = sc.camera.origin + t[..., None] * d
    region = _first_hit_diffuse(sc) & (t > 0) & (np.abs(x[..., 0]) < 0.45) & (np.abs(x[..., 1]) < 0.45)
    assert region.sum() > 150 and st["paths"] > 500
    _check_against(r1, r2, ours, fine, region, "slab (TT)")
