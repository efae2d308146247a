"""One-sided conductors reflect no light that arrives behind their shading normals (Mitsuba's
conductor is one-sided), so a candidate whose receiver (or camera) or light lies behind every
shading normal of such a vertex's triangle carries no light and is not solved
(behind_one_sided, src/specpoly/render/chain_gather.hpp). The reference path solves every
candidate and leaves those paths to path_irradiance's front test: the images, path counts and
glints must be the same bit for bit, with the culled candidates counted."""

import numpy as np
import pytest

from specpoly import _core
from specpoly import scene as S
from specpoly.render import Renderer


def _region(sc, chains, cull, pruning="beams"):
    """The whole image from the core renderer, with the cull on or off."""
    r = Renderer(sc)
    cfg = _core.render.RenderConfig()
    cfg.chains, cfg.max_delta, cfg.cull_one_sided = chains, 0, cull
    cfg.pruning = getattr(_core.render.Pruning, pruning)
    img, st, done = r._r.render_region(0, 0, sc.camera.width, sc.camera.height, cfg, 2)
    assert np.asarray(done).all()
    return np.asarray(img), st


def _mirrors(rng, count=120, width=32, height=24, noise=0.4):
    """Small one-sided mirrors, facing every way, between a point light and a diffuse floor, their
    vertex normals tilted by `noise`: many have the floor (or the light) behind all their shading
    normals, and the rest carry R and RR paths."""
    from render.test_renderer import _quad
    centres = np.c_[rng.uniform(-1, 1, (count, 2)), rng.uniform(0.4, 1.2, count)]
    P = (centres[:, None, :] + 0.2 * rng.normal(size=(count, 3, 3))).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    N = np.repeat(g, 3, axis=0) + noise * rng.normal(size=(len(P), 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    mirrors = S.Mesh(P, N, F, S.Conductor(), "mirrors")
    floor = _quad(0.0, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.6, 1.0)], (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 1.5]), np.array([0.0, 0.0, 0.3]), np.array([0, 0, 1.0]), 60.0, width, height)
    return S.Scene([mirrors, floor], [light], cam, "mirrors").validate()


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("pruning", ["beams", "hierarchy"])
def test_culling_one_sided_candidates_keeps_the_image(seed, pruning):
    # (the hierarchy keeps 50 times the beams' candidates: a smaller film)
    sc = _mirrors(np.random.default_rng(seed), *((120, 32, 24) if pruning == "beams" else (120, 12, 9)))
    ref, sr = _region(sc, ["R", "RR"], False, pruning)
    img, st = _region(sc, ["R", "RR"], True, pruning)
    np.testing.assert_array_equal(img, ref)
    assert st["chain_paths"] == sr["chain_paths"] and sr["chain_paths"]["RR"] > 0
    assert sr["behind_one_sided"] == 0 and st["behind_one_sided"] > 0
    assert st["candidates"] + st["behind_one_sided"] == sr["candidates"]
    print(f"\nseed {seed} {pruning}: paths {st['chain_paths']}, candidates {sr['candidates']} -> {st['candidates']}")


@pytest.mark.parametrize("seed", [7, 11])
def test_normals_leaning_behind_their_plane(seed):
    """Shading normals tilted past the geometric plane: a mirror then reflects in front of them
    with both neighbours behind the plane, so only the shading-normal test may cull there, in
    the renderer and in the light-side beams: against every pair solved, none culled."""
    sc = _mirrors(np.random.default_rng(seed), 40, 12, 9, noise=1.5)
    ref, sr = _region(sc, ["R", "RR"], False, "exhaustive")
    img, st = _region(sc, ["R", "RR"], True)
    np.testing.assert_array_equal(img, ref)
    assert st["chain_paths"] == sr["chain_paths"] and st["behind_one_sided"] > 0


def test_twosided_conductors_are_not_culled():
    sc = _mirrors(np.random.default_rng(1), 120, 12, 9)
    m = sc.meshes[0]
    two = S.Scene([S.Mesh(m.positions, m.normals, m.faces, S.Conductor(twosided=True), m.name), sc.meshes[1]],
                  sc.lights, sc.camera, sc.name).validate()
    _, st = _region(two, ["R", "RR"], True)
    assert st["behind_one_sided"] == 0


def test_spot_gold_patch_culls_and_keeps_the_image():
    """A patch of Spot as one-sided gold (tests/data): the neck under the head, whose facing
    facets see the floor from behind. (The light-side beams build no beam from behind such a
    facet, so the hierarchy's candidates are the ones culled here.)"""
    from real_meshes import spot
    sc = spot(S.Conductor(), 16, 16, (-0.117, 0.482, -0.182), 0.12)
    ref, sr = _region(sc, ["R", "RR"], False, "hierarchy")
    img, st = _region(sc, ["R", "RR"], True, "hierarchy")
    np.testing.assert_array_equal(img, ref)
    assert st["chain_paths"] == sr["chain_paths"] and st["behind_one_sided"] > 0


def test_glints_behind_one_sided_mirrors_are_culled_alike():
    sc = _mirrors(np.random.default_rng(3))
    out = []
    for cull in (False, True):
        r = Renderer(sc)
        cfg = _core.render.RenderConfig()
        cfg.chains, cfg.glint_chains, cfg.pruning, cfg.cull_one_sided = [], ["R", "RR"], _core.render.Pruning.hierarchy, cull
        added, found, st = r._r.find_glints(cfg, 2)
        out.append((np.asarray(added), {k: np.asarray(v) for k, v in found.items()}, st))
    (a0, f0, s0), (a1, f1, s1) = out
    np.testing.assert_array_equal(a1, a0)
    for k in f0:
        np.testing.assert_array_equal(f1[k], f0[k])
    assert len(f0["value"]) > 0
    assert s0["behind_one_sided"] == 0 and s1["behind_one_sided"] > 0
    assert s1["candidates"] + s1["behind_one_sided"] == s0["candidates"]
