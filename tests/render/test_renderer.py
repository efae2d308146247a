"""The renderer (src/specpoly/render/renderer.cpp) against analytic images, and its fast paths
against reference paths (threads, bands)."""

import numpy as np
import pytest

from specpoly import contribution as C
from specpoly import scene as S
from specpoly.render import Renderer


def _quad(z, half, down, material, name, cx=0.0, cy=0.0):
    h = lambda x, y: np.zeros_like(x)  # noqa: E731
    g = lambda x, y: (np.zeros_like(x), np.zeros_like(x))  # noqa: E731
    m = S.height_field(1, 2 * half, h, g, z0=z, down=down, name=name, material=material)
    m.positions[:, 0] += cx
    m.positions[:, 1] += cy
    return m


def _mirror_scene(w=40, h=32):
    gold = S.Conductor()
    mirror = _quad(1.0, 0.35, True, gold, "mirror", 0.1, 0.05)
    floor = _quad(0.0, 3.0, False, S.Diffuse((0.5, 0.6, 0.7)), "floor")
    light = S.PointLight(np.array([0.1, 0.2, 0.5]), (2.0, 3.0, 4.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.6]), np.array([0.0, 0.3, 0.0]), np.array([0, 0, 1.0]), 50.0, w, h)
    return S.Scene([mirror, floor], [light], cam, "mirror").validate()


def _camera_rays(cam):
    f = (cam.target - cam.origin) / np.linalg.norm(cam.target - cam.origin)
    r = np.cross(f, cam.up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    tx = np.tan(np.radians(cam.fov) / 2)
    ty = tx * cam.height / cam.width
    ys, xs = np.mgrid[0:cam.height, 0:cam.width]
    sx = (2 * (xs + 0.5) / cam.width - 1) * tx
    sy = (1 - 2 * (ys + 0.5) / cam.height) * ty
    return f + sx[..., None] * r + sy[..., None] * u


def test_flat_mirror_caustic_is_the_mirrored_light():
    sc = _mirror_scene()
    img, st = Renderer(sc).render(chains=["R"], max_delta=0, threads=1)
    cam, light = sc.camera, sc.lights[0]
    d = _camera_rays(cam)
    t = -cam.origin[2] / d[..., 2]
    x0 = cam.origin + t[..., None] * d
    L = light.position
    I = np.array(light.intensity)
    rho = np.array(sc.meshes[1].material.albedo)
    # direct light
    l = L - x0
    r2 = (l * l).sum(-1)
    direct = I * (l[..., 2] / np.sqrt(r2))[..., None] / r2[..., None]
    # the caustic: the light mirrored in z = 1, seen through the mirror quad
    image = L * [1, 1, -1] + [0, 0, 2]
    v = x0 - image
    dist2 = (v * v).sum(-1)
    c = np.abs(v[..., 2]) / np.sqrt(dist2)
    s = (1.0 - image[2]) / v[..., 2]
    m = image + s[..., None] * v  # where the mirrored ray crosses the mirror plane
    mx, my = np.abs(m[..., 0] - 0.1), np.abs(m[..., 1] - 0.05)
    inside = (mx < 0.35 - 1e-6) & (my < 0.35 - 1e-6) & (t > 0)
    near_edge = (np.abs(mx - 0.35) < 1e-6) | (np.abs(my - 0.35) < 1e-6)
    gold = sc.meshes[0].material
    F = np.array([[C.fresnel_conductor(ci, gold.eta[k], gold.k[k]) for k in range(3)] for ci in c.ravel()])
    caustic = np.where(inside[..., None], I * F.reshape(c.shape + (3,)) * c[..., None] / dist2[..., None], 0.0)
    expect = rho / np.pi * (direct + caustic)
    # pixels that see the floor (not the sky, not the mirror: max_delta = 0 leaves those black)
    sm = (1.0 - cam.origin[2]) / d[..., 2]
    pm = cam.origin + sm[..., None] * d
    hits_mirror = (sm > 0) & (np.abs(pm[..., 0] - 0.1) <= 0.35) & (np.abs(pm[..., 1] - 0.05) <= 0.35)
    floor = (t > 0) & ~hits_mirror & (np.abs(x0[..., 0]) < 3.0) & (np.abs(x0[..., 1]) < 3.0)
    expect[~floor] = 0.0
    ok = ~near_edge
    np.testing.assert_allclose(img[ok], expect[ok], rtol=1e-9, atol=0)
    assert (inside & floor).sum() > 50 and st["paths"] == (inside & floor).sum()


def test_threads_and_bands_change_nothing():
    sc = S.builtin("pool", 300, 24, 20)
    r = Renderer(sc)
    a, _ = r.render(chains=["T"], threads=1, band=20)
    b, _ = r.render(chains=["T"], threads=3, band=7)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all() and a.max() > 0
    c1, _ = r.render(chains=["T"], threads=2, spp=3, seed=5)
    c2, _ = r.render(chains=["T"], threads=1, spp=3, seed=5, band=5)
    np.testing.assert_array_equal(c1, c2)


def test_bad_render_arguments():
    r = Renderer(_mirror_scene(8, 8))
    with pytest.raises(ValueError, match="chains"):
        r.render(chains=["X"])
    with pytest.raises(ValueError, match="spp"):
        r.render(spp=0)
    sc = _mirror_scene(8, 8)
    sc.lights = [S.SphereLight(np.zeros(3), 0.0)]
    with pytest.raises(S.SceneError, match="radius"):
        Renderer(sc)
    sc.lights = [S.RectangleLight(np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0]))]
    with pytest.raises(S.SceneError, match="parallel"):
        Renderer(sc)
    sc.lights = [S.PointLight(np.array([0, 0, np.nan]))]
    with pytest.raises(S.SceneError, match="position"):
        Renderer(sc)
    with pytest.raises(ValueError, match="light_samples"):
        Renderer(_mirror_scene(8, 8)).render(light_samples=0)


def _random_scene(rng, material, count=150):
    """A soup of random curved specular triangles above a diffuse floor."""
    centers = np.c_[rng.uniform(-1, 1, (count, 2)), rng.uniform(0.6, 1.4, count)]
    P = (centers[:, None, :] + 0.15 * rng.normal(size=(count, 3, 3))).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    flip = g[:, 2] > 0  # face down, towards the floor
    F[flip] = F[flip][:, [0, 2, 1]]
    g[flip] *= -1
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    N = (np.repeat(g, 3, axis=0) + 0.3 * rng.normal(size=(len(P), 3)))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    spec = S.Mesh(P, N, F, material, "soup")
    floor = _quad(0.0, 3.0, False, S.Diffuse(), "floor")
    # R: the light between the soup and the floor; T: above the soup
    z = rng.uniform(0.2, 0.5) if isinstance(material, S.Conductor) else rng.uniform(1.8, 2.5)
    light = S.PointLight(np.r_[rng.uniform(-0.5, 0.5, 2), z], (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.5]), np.array([0.0, 0.0, 0.0]), np.array([0, 0, 1.0]), 60.0, 32, 24)
    return S.Scene([spec, floor], [light], cam, "soup").validate()


@pytest.mark.parametrize("chain", ["R", "T"])
def test_pruned_search_returns_exactly_the_exhaustive_paths(chain):
    rng = np.random.default_rng(ord(chain))
    for trial in range(3):
        mat = S.Conductor() if chain == "R" else S.Dielectric(1.5)
        r = Renderer(_random_scene(rng, mat))
        full, sf = r.render(chains=[chain], max_delta=0, hierarchy=False)
        pruned, sp = r.render(chains=[chain], max_delta=0, hierarchy=True)
        np.testing.assert_array_equal(pruned, full)  # same paths, summed in the same order
        assert sp["paths"] == sf["paths"] > 0
        assert sp["candidates"] < sf["candidates"]
    for name in ("plane", "pool"):
        r = Renderer(S.builtin(name, 1500, 24, 24))
        c = "R" if name == "plane" else "T"
        full, sf = r.render(chains=[c], hierarchy=False)
        pruned, sp = r.render(chains=[c], hierarchy=True)
        np.testing.assert_array_equal(pruned, full)
        assert sp["candidates"] * 10 < sf["candidates"]


def _layer(rng, count, z, down, material, name, extent, size, flatness, noise):
    """A soup of `count` small curved triangles around the plane at height z (centres within
    +-extent, corners `size` apart, heights `flatness` of that), facing down or up, with vertex
    normals tilted by `noise`."""
    centers = np.c_[rng.uniform(-extent, extent, (count, 2)), np.full(count, z)]
    P = (centers[:, None, :] + size * np.c_[rng.normal(size=(count * 3, 2)), flatness * rng.normal(size=count * 3)]
         .reshape(count, 3, 3)).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    flip = (g[:, 2] > 0) == down
    F[flip] = F[flip][:, [0, 2, 1]]
    N = np.tile([0, 0, -1.0 if down else 1.0], (len(P), 1)) + noise * rng.normal(size=(len(P), 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return S.Mesh(P, N, F, material, name)


def _two_mirrors(rng, count=12):
    """Two soups of small curved mirror triangles facing each other, a light between them."""
    def soup(z, down):
        return _layer(rng, count, z, down, S.Conductor(), "top" if down else "bottom", 0.8, 0.12, 0.02, 0.2)
    floor = _quad(-0.5, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.array([0.1, 0.0, 0.4]), (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.3]), np.array([0.0, 0.0, -0.5]), np.array([0, 0, 1.0]), 60.0, 12, 9)
    return S.Scene([soup(1.0, True), soup(0.2, False), floor], [light], cam, "mirrors").validate()


def test_pruned_pairs_return_exactly_the_exhaustive_paths():
    """RR through two mirror soups: the pair hierarchy against every pair of triangles."""
    rng = np.random.default_rng(31)
    for _ in range(2):
        r = Renderer(_two_mirrors(rng))
        full, sf = r.render(chains=["RR"], max_delta=0, hierarchy=False)
        pruned, sp = r.render(chains=["RR"], max_delta=0, hierarchy=True)
        np.testing.assert_array_equal(pruned, full)
        assert sp["paths"] == sf["paths"]
        assert sp["candidates"] < sf["candidates"]
        print(f"\nRR pairs: {sf['candidates']} exhaustive, {sp['candidates']} after pruning, {sp['paths']} paths")


def _glass_soups(rng, count=12):
    """A rough glass slab: a soup of small curved triangles facing down (the slab's bottom, its
    outside below) under a soup facing up (its top), the light above, the floor below."""
    def soup(z, down):
        return _layer(rng, count, z, down, S.Dielectric(1.5), "bottom" if down else "top", 0.6, 0.15, 0.05, 0.25)
    floor = _quad(-0.5, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.r_[rng.uniform(-0.3, 0.3, 2), 2.0], (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.8]), np.array([0.0, 0.0, -0.5]), np.array([0, 0, 1.0]), 50.0, 12, 9)
    return S.Scene([soup(0.6, False), soup(0.2, True), floor], [light], cam, "glass").validate()


def _mirror_sheets():
    """Two wavy mirror meshes facing each other (shared vertices: touching pairs within each),
    the light between them, the floor below."""
    ht, gt = S._waves(0.05, 6.0, 5.0)
    hb, gb = S._waves(0.04, 5.0, 7.0, 0.4)
    top = S.height_field(5, 1.6, ht, gt, z0=1.0, down=True, name="top", material=S.Conductor())
    bottom = S.height_field(5, 0.8, hb, gb, z0=0.2, name="bottom", material=S.Conductor())
    floor = _quad(-0.5, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.array([0.1, 0.0, 0.4]), (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.3]), np.array([0.0, 0.0, -0.5]), np.array([0, 0, 1.0]), 60.0, 12, 9)
    return S.Scene([top, bottom, floor], [light], cam, "sheets").validate()


@pytest.mark.parametrize("case", ["TT-soups", "TT-slab", "RR-sheets"])
def test_pruned_pairs_return_exactly_the_exhaustive_paths_tt_and_meshes(case):
    """TT through random glass soups and through the slab mesh, RR between two wavy mirror
    meshes: the pair hierarchy (its node tests, and the triangle tests at the leaves, including
    touching neighbours of one mesh) against every pair of triangles, image bit for bit."""
    rng = np.random.default_rng(41)
    if case == "TT-soups":
        scenes, chain = [_glass_soups(rng), _glass_soups(rng)], "TT"
    elif case == "TT-slab":
        scenes, chain = [S.builtin("slab", 36, 10, 8)], "TT"
    else:
        scenes, chain = [_mirror_sheets()], "RR"
    for sc in scenes:
        r = Renderer(sc)
        full, sf = r.render(chains=[chain], max_delta=0, hierarchy=False)
        pruned, sp = r.render(chains=[chain], max_delta=0, hierarchy=True)
        np.testing.assert_array_equal(pruned, full)
        assert sp["paths"] == sf["paths"]
        assert sp["candidates"] < sf["candidates"]
        print(f"\n{case}: {sf['candidates']} pairs exhaustive, {sp['candidates']} after pruning, {sp['paths']} paths")
    assert sf["paths"] > 0
