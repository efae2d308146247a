"""The scenes in scenes/, written the way Mitsuba 3's documentation and exporters write theirs,
loaded by us and rendered against Mitsuba's light tracer from the same file (bounds of
tests/mitsuba_compare.py: relMSE <= 2 (noise + own) over the pixels whose camera ray meets a
diffuse surface first, eroded by one, and their energy within 3%):

- scenes/textured.xml: a checkerboard floor (rectangle) under a tilted gold mirror.
- scenes/exported/scene.xml: OBJ meshes, a camera matrix with a reflection, a twosided floor, a
  concave silver mirror (its file integrator is `path`; the light tracer renders the same file).
- scenes/cbox.xml: a Cornell box of twosided diffuse rectangles and a cube, an area light, a gold
  sphere. Mitsuba's light tracer at max_depth 3 also renders one diffuse interreflection
  (light -> wall -> wall -> camera), which our caustics renderer does not: with every diffuse
  reflectance scaled by s, Mitsuba's image is s X + s^2 Y (X: direct light and caustics, Y: the
  interreflection), so X = 4 I(1/2) - I(1) from renders at s = 1 and 1/2, and X is what ours
  must match.
"""

import os
import re

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer
from mitsuba_compare import check_against, eroded, first_hit_diffuse

pytest.importorskip("mitsuba")
mi = S._mitsuba()

SCENES = os.path.join(os.path.dirname(__file__), "..", "..", "scenes")


def _ours(sc, width, height, chains=("R",), light_samples=1):
    sc.camera.width, sc.camera.height = width, height
    R = Renderer(sc)
    ours, st = R.render(chains=list(chains), max_delta=0, spp=4, seed=1, light_samples=light_samples)
    fine, _ = R.render(chains=list(chains), max_delta=0, spp=16, seed=2, light_samples=light_samples)
    direct, _ = R.render(chains=[], max_delta=0, spp=4, seed=1, light_samples=light_samples)
    return ours, fine, direct, st


def _ptracer(scene, seed, spp):
    integrator = mi.load_dict({"type": "ptracer", "max_depth": 3})
    return np.array(mi.render(scene, integrator=integrator, seed=seed, spp=spp), float)


def test_textured_floor_under_a_mirror():
    path = os.path.join(SCENES, "textured.xml")
    sc = S.load_mitsuba(path)
    floor = next(m for m in sc.meshes if m.name == "floor")
    assert isinstance(floor.material.texture, S.Checkerboard) and floor.texcoords is not None
    scene = mi.load_file(path, res="48")
    r1, r2 = _ptracer(scene, 1, 1024), _ptracer(scene, 2, 1024)
    ours, fine, direct, st = _ours(sc, 48, 48)
    region = eroded(first_hit_diffuse(sc))
    assert region.sum() > 1000 and st["paths"] > 1000
    check_against(r1, r2, ours, fine, region, "textured floor under a mirror")
    assert (ours - direct)[region].sum() > 0.03 * ours[region].sum()  # the caustic is there


def test_exported_scene_with_a_mirroring_camera():
    path = os.path.join(SCENES, "exported", "scene.xml")
    sc = S.load_mitsuba(path)
    assert sc.camera.mirror and {m.name for m in sc.meshes} == {"Floor", "Mirror"}
    scene = mi.load_file(path, resx="48", resy="36")
    r1, r2 = _ptracer(scene, 1, 1024), _ptracer(scene, 2, 1024)
    ours, fine, direct, st = _ours(sc, 48, 36)
    region = eroded(first_hit_diffuse(sc))
    assert region.sum() > 800 and st["paths"] > 1000
    check_against(r1, r2, ours, fine, region, "exported scene, mirroring camera")
    assert (ours - direct)[region].sum() > 0.1 * ours[region].sum()


def _sees_light(sc):
    """The pixels whose centre ray meets an area light (a parallelogram) before any mesh."""
    cam = sc.camera
    d = cam.pixel_rays().reshape(-1, 3)
    seen = np.zeros(len(d), bool)
    for light in sc.lights:
        u, v, c = (np.asarray(x, float) for x in (light.u, light.v, light.center))
        A = np.stack([np.broadcast_to(u, d.shape), np.broadcast_to(v, d.shape), -d], -1)
        s, t, dist = np.linalg.solve(A, np.broadcast_to(np.asarray(cam.origin) - c, d.shape)[..., None])[..., 0].T
        seen |= (np.abs(s) <= 1) & (np.abs(t) <= 1) & (dist > 0)
    return seen.reshape(cam.height, cam.width)


@pytest.mark.heavy
def test_cornell_box_of_twosided_walls(tmp_path):
    path = os.path.join(SCENES, "cbox.xml")
    sc = S.load_mitsuba(path, segments=128)
    walls = [m for m in sc.meshes if isinstance(m.material, S.Diffuse)]
    assert walls and all(m.material.twosided for m in walls) and len(sc.lights) == 1
    with open(path) as fh:
        text = fh.read()
    # every diffuse reflectance at half its value
    half = re.sub(r'(<rgb name="reflectance" value=")([^"]*)"',
                  lambda m: m.group(1) + ", ".join(f"{0.5 * float(x):.9g}" for x in m.group(2).split(",")) + '"', text)
    assert half != text
    half_path = tmp_path / "cbox-half.xml"  # the file names no other file
    half_path.write_text(half)
    full_scene, half_scene = mi.load_file(path, res="40"), mi.load_file(str(half_path), res="40")
    # single-bounce part of Mitsuba's image, from two independent pairs of renders
    x1 = 4 * _ptracer(half_scene, 1, 4096) - _ptracer(full_scene, 2, 4096)
    x2 = 4 * _ptracer(half_scene, 3, 4096) - _ptracer(full_scene, 4, 4096)
    ours, fine, direct, st = _ours(sc, 40, 40, light_samples=16)
    region = eroded(first_hit_diffuse(sc) & ~_sees_light(sc))
    assert region.sum() > 600 and st["paths"] > 1000
    check_against(x1, x2, ours, fine, region, "Cornell box (direct light and caustics)")
