"""Pruning is exact: the light-side beams (src/specpoly/render/beams.hpp) and the specular
hierarchy (hierarchy.hpp) against exhaustive enumeration of every triangle or triangle pair of
matching materials, image bit for bit (the surviving candidates are solved in the exhaustive
order, so the sums round alike) and path counts, for every chain (R, T, RR, RT, TR, TT) on random
soups of curved triangles and on the built-in meshes (the ring's concave mirror, the closed
glass ball, the slab), with point lights and with area lights (whose beams bound the light's
box)."""

import dataclasses

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer
from render.test_renderer import _quad


def _check(sc, chains, modes=("hierarchy", "beams"), **kw):
    """Every mode against exhaustive enumeration; returns the stats per mode."""
    r = Renderer(sc)
    full, sf = r.render(chains=chains, max_delta=0, pruning="exhaustive", **kw)
    out = {"exhaustive": sf}
    for mode in modes:
        img, st = r.render(chains=chains, max_delta=0, pruning=mode, **kw)
        np.testing.assert_array_equal(img, full, err_msg=mode)
        assert st["chain_paths"] == sf["chain_paths"], mode
        assert st["candidates"] < sf["candidates"], mode
        out[mode] = st
    print(f"\n{sc.name} {','.join(chains)}: paths {sf['chain_paths']}; candidates: "
          + ", ".join(f"{m} {s['candidates']}" for m, s in out.items()) + f"; beams {out.get('beams', {}).get('beams')}")
    return out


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


def _glass_soups(rng, count=12):
    """A rough glass slab: a soup of small curved triangles facing down (the slab's bottom, its
    outside below) under a soup facing up (its top), the light above, the floor below."""
    def soup(z, down):
        return _layer(rng, count, z, down, S.Dielectric(1.5), "bottom" if down else "top", 0.6, 0.15, 0.05, 0.25)
    floor = _quad(-0.5, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.r_[rng.uniform(-0.3, 0.3, 2), 2.0], (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.8]), np.array([0.0, 0.0, -0.5]), np.array([0, 0, 1.0]), 50.0, 12, 9)
    return S.Scene([soup(0.6, False), soup(0.2, True), floor], [light], cam, "glass").validate()


def _cloud(rng, count=40):
    """A cloud of randomly oriented curved triangles, half mirrors and half glass, around a light
    above the floor: every chain finds paths (RT and TR through a mirror and a glass triangle,
    at both index sides of the glass)."""
    centers = np.c_[rng.uniform(-0.8, 0.8, (count, 2)), rng.uniform(0.2, 1.2, count)]
    P = (centers[:, None, :] + 0.15 * rng.normal(size=(count, 3, 3))).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    N = np.repeat(g, 3, axis=0) + 0.3 * rng.normal(size=(len(P), 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    h = count // 2
    mirror = S.Mesh(P[:3 * h], N[:3 * h], F[:h], S.Conductor(), "mirror")
    glass = S.Mesh(P[3 * h:], N[3 * h:], F[h:] - 3 * h, S.Dielectric(1.5), "glass")
    floor = _quad(-0.3, 3.0, False, S.Diffuse(), "floor")
    light = S.PointLight(np.r_[rng.uniform(-0.2, 0.2, 2), 0.7], (3.0, 3.0, 3.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.8, 0.6]), np.array([0.0, 0.0, -0.3]), np.array([0, 0, 1.0]), 60.0, 14, 10)
    return S.Scene([mirror, glass, floor], [light], cam, "cloud").validate()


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


@pytest.mark.parametrize("chain", ["R", "T"])
def test_one_vertex_soups(chain):
    rng = np.random.default_rng(ord(chain))
    for _ in range(3):
        mat = S.Conductor() if chain == "R" else S.Dielectric(1.5)
        st = _check(_random_scene(rng, mat), [chain])
        assert st["exhaustive"]["paths"] > 0


def test_one_vertex_builtin_meshes():
    for name, chain in (("plane", "R"), ("pool", "T"), ("ring", "R"), ("ball", "R")):
        st = _check(S.builtin(name, 1500 if name in ("plane", "pool") else 600, 20, 20), [chain])
        assert st["beams"]["candidates"] * 10 < st["exhaustive"]["candidates"]
        assert st["exhaustive"]["paths"] > 0


@pytest.mark.parametrize("case", [pytest.param("RR-soups", marks=pytest.mark.heavy), "RR-sheets",
                                  pytest.param("TT-soups", marks=pytest.mark.heavy),
                                  pytest.param("cloud", marks=pytest.mark.heavy)])
def test_two_vertex_soups(case):
    rng = np.random.default_rng(43 if case == "RR-soups" else 41)
    if case == "RR-soups":
        scenes, chains = [_two_mirrors(rng, 30), _two_mirrors(rng, 30)], ["RR"]
    elif case == "RR-sheets":
        scenes, chains = [_mirror_sheets()], ["RR"]
    elif case == "TT-soups":
        scenes, chains = [_glass_soups(rng), _glass_soups(rng)], ["TT"]
    else:
        scenes, chains = [_cloud(np.random.default_rng(1)), _cloud(np.random.default_rng(2))], ["R", "T", "RR", "RT", "TR", "TT"]
    total = {c: 0 for c in chains}
    modes = ("hierarchy", "beams") if case in ("RR-sheets", "TT-soups") else ("beams",)  # the hierarchy where it is quick
    for sc in scenes:
        st = _check(sc, chains, modes=modes)
        for c in chains:
            total[c] += st["exhaustive"]["chain_paths"][c]
    assert all(n > 0 for c, n in total.items() if c != "TT" or case != "cloud"), total


def _aim(sc, px, py, zoom, width, height):
    """The camera narrowed by `zoom` around pixel (px, py) of its film, with a new film size:
    a window onto the part of the image that matters, at few shading points."""
    cam = sc.camera
    d = cam.pixel_rays()[py, px]
    sc.camera = S.PerspectiveCamera(cam.origin, cam.origin + d, cam.up, cam.fov / zoom, width, height)
    return sc


@pytest.mark.parametrize("name,chains,triangles,window", [
    ("slab", ["TT"], 36, None),
    ("ring", ["RR"], 48, (20, 15, 4, 4, 3)),   # on the RR arcs (exhaustive: ~1 s per point)
    ("ball", ["TT"], 192, (28, 30, 2, 6, 6)),  # the focused caustic and the floor around it
])
def test_two_vertex_builtin_meshes(name, chains, triangles, window):
    """The slab's touching pairs, the ring's concave mirror (every pair of one mesh, seen at many
    angles) and the closed glass ball (every pair of one mesh; an odd grid has coplanar
    neighbours): the hierarchy only on the slab, where it is quick enough."""
    sc = S.builtin(name, triangles, 10, 8) if window is None else _aim(S.builtin(name, triangles, 40, 40), *window)
    st = _check(sc, chains, modes=("hierarchy", "beams") if name == "slab" else ("beams",))
    assert st["exhaustive"]["paths"] > 0
    assert st["beams"]["candidates"] * 20 < st["exhaustive"]["candidates"]


@pytest.mark.parametrize("grid", [0, 1, 3])
@pytest.mark.parametrize("light", ["sphere", "rectangle"])
def test_area_lights(light, grid):
    """An area light's beams are built per cell of a grid over its sample parameters (each for
    its cell's box) and serve every sample in their cell: the automatic grid (0) and grids of 1
    and 3 (a sphere's cells of 120 degrees in phi hold extremes of cos and sin inside them);
    two-vertex chains with one cell (their default) and with the grid."""
    sc = S.builtin("plane", 800, 14, 12)
    p = sc.lights[0].position
    if light == "sphere":
        sc.lights = [S.SphereLight(p, 0.05, (100.0,) * 3)]
    else:
        sc.lights = [S.RectangleLight(p, np.array([0.06, 0.0, 0.0]), np.array([0.0, 0.04, 0.0]), (100.0,) * 3)]
    st = _check(sc.validate(), ["R"], light_samples=5, spp=2, seed=3, beams={"light_grid": grid})
    assert st["beams"]["candidates"] < st["hierarchy"]["candidates"] or grid == 1
    sc = S.builtin("slab", 36, 10, 8)
    p = sc.lights[0].position
    sc.lights = [S.SphereLight(p, 0.1, (50.0,) * 3)] if light == "sphere" else \
        [S.RectangleLight(p, np.array([0.1, 0.0, 0.0]), np.array([0.0, -0.08, 0.0]), (50.0,) * 3)]
    _check(sc.validate(), ["T", "TT"], modes=("beams",), light_samples=3, beams={"light_grid": grid})


def test_light_cells_narrow_the_candidates():
    """Cells of a rectangle light hold fewer light points than the whole light: their beams
    are narrower, and a sample's candidates fewer (the same image, tested above)."""
    sc = S.builtin("plane", 800, 14, 12)
    sc.lights = [S.RectangleLight(sc.lights[0].position, np.array([0.06, 0.0, 0.0]), np.array([0.0, 0.06, 0.0]),
                                  (100.0,) * 3)]
    r = Renderer(sc.validate())
    cands = [r.render(chains=["R"], max_delta=0, light_samples=8, beams={"light_grid": g})[1]["candidates"]
             for g in (1, 2, 4)]
    assert cands[0] > cands[1] > cands[2]


def test_beams_do_not_depend_on_threads():
    """The light-side build splits its triangles into fixed chunks and concatenates their beams in
    order: one thread and three build the same beams, and render the same image."""
    sc = S.builtin("ring", 300, 16, 12)
    out = []
    for threads in (1, 3):
        img, st = Renderer(sc).render(chains=["R", "RR"], max_delta=0, threads=threads)
        out.append((img, st["beams"], st["candidates"]))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    assert out[0][1:] == out[1][1:] and out[0][1] > 0


@pytest.mark.parametrize("material,chains,center", [
    ("gold", ["R", "RR"], (-0.117, 0.482, -0.182)),      # the neck under the head: facing facets
    ("gold-twosided", ["R", "RR"], (-0.117, 0.482, -0.182)),
    pytest.param("glass", ["T", "TT"], (0.088, 0.016, 0.244), marks=pytest.mark.heavy),  # a leg: through both sides
])
def test_real_mesh_patches(material, chains, center):
    """Patches of Spot (tests/data, a public scan-like mesh: small triangles, curved, concave)
    under the light and camera a user would set up: a one-sided gold patch (light reaching the
    back of a facet is dropped, and so are the beams it would start), the same patch twosided
    (no such pruning), and a glass leg (two-vertex paths through near-parallel facets, near
    grazing). Every pruning must render the exhaustive image bit for bit."""
    from real_meshes import spot
    mat = {"gold": S.Conductor(), "gold-twosided": S.Conductor(twosided=True), "glass": S.Dielectric(1.5)}[material]
    st = _check(spot(mat, 16, 16, center, 0.12), chains, modes=("beams",), glints=False)
    assert st["exhaustive"]["chain_paths"][chains[1]] > 0
    assert st["beams"]["candidates"] * 1000 < st["exhaustive"]["candidates"]
    if material == "gold":  # the one-sided prune: fewer beams than the same patch twosided
        _, two = Renderer(spot(S.Conductor(twosided=True), 2, 2, center, 0.12)).render(chains=chains, max_delta=0,
                                                                                   glints=False)
        assert st["beams"]["beams"] < 0.6 * two["beams"]


# Two faces of a UV sphere of 960 faces (../shared/meshes/uv_sphere.obj, scaled and placed by
# make_scenes.py, as Mitsuba stores them: single precision): one planar quad split in two.
_QUAD_P = np.array([[[0.40775731205940247, 0.2797924876213074, 0.08110799640417099],
                     [0.34567999839782715, 0.2019934058189392, 0.1431853026151657],
                     [0.3669719099998474, 0.2019934058189392, 0.07299529761075974]],
                    [[0.40775731205940247, 0.2797924876213074, 0.08110799640417099],
                     [0.38409900665283203, 0.2797924876213074, 0.15909899771213531],
                     [0.34567999839782715, 0.2019934058189392, 0.1431853026151657]]])
_QUAD_N = np.array([[[0.906127439, -0.382683425, 0.180240006], [0.768177811, -0.555570188, 0.318189593],
                     [0.815493198, -0.555570166, 0.162211696]],
                    [[0.906127439, -0.382683425, 0.180240006], [0.853553402, -0.382683391, 0.353553409],
                     [0.768177811, -0.555570188, 0.318189593]]])


def test_one_plane_pairs_carry_no_light():
    """Two triangles of one plane, as stored in single precision, hold no two-vertex path: its
    middle segment would run inside the plane (render_context.hpp, one_plane). Exactly
    coplanar they are excluded by the solver's sides; rounded to float32 they are not, and the
    solver spends its whole budget on a grazing path along their shared edge (truncated, ~0.5 s
    per query). Rendered, every pruning skips the pair: no TT light, no query truncated."""
    import specpoly
    L = np.array([-1.0, 2.6, 0.8])
    res = specpoly.solve_batch("TT", _QUAD_P[None], _QUAD_N[None], np.array([-2.5, 0.0, -2.5]), L, eta=1.5, threads=1)
    assert res.stats["truncated"] == 1  # the class this test is for
    g = np.cross(_QUAD_P[0, 1] - _QUAD_P[0, 0], _QUAD_P[0, 2] - _QUAD_P[0, 0])
    assert 0 < abs((_QUAD_P[1, 1] - _QUAD_P[0, 0]) @ g) / np.linalg.norm(g) < 1e-7  # one plane to rounding
    glass = S.Mesh(_QUAD_P.reshape(6, 3), _QUAD_N.reshape(6, 3), np.array([[0, 1, 2], [3, 4, 5]]),
                   S.Dielectric(1.5), "quad")
    floor = S.Mesh(np.array([[-4, 0, -4], [4, 0, -4], [4, 0, 4], [-4, 0, 4.0]]), np.tile([0, 1.0, 0], (4, 1)),
                   np.array([[0, 2, 1], [0, 3, 2]]), S.Diffuse(), "floor")
    cam = S.PerspectiveCamera(np.array([-1.5, 1.0, -1.0]), np.array([-2.6, 0.0, -2.6]), np.array([0, 1.0, 0]), 20.0, 6, 6)
    sc = S.Scene([glass, floor], [S.PointLight(L, (12.0,) * 3)], cam, "quad").validate()
    r = Renderer(sc)
    for mode in ("exhaustive", "hierarchy", "beams"):
        img, st = r.render(chains=["TT"], max_delta=0, pruning=mode, glints=False)
        assert st["shading_points"] == 36 and st["chain_paths"]["TT"] == 0 and st["solver_truncated"] == 0, (mode, st)
        assert st["candidates"] == 0, mode


def test_beams_fit_their_memory_cap():
    """beams={"max_memory_mb": ...} bounds what the beams hold (render/beams.hpp): under a cap
    the full build would pass, the beams are built coarser (wider, never a lost path: the same
    image bit for bit, more candidates), the cached tables the render does not use are dropped
    first, and a cap that even the coarsest beams pass stops the render with an error naming the
    option."""
    sc = S.builtin("ball", 192, 10, 10)
    r = Renderer(sc)
    full, sf = r.render(chains=["TT"], max_delta=0, glints=False)
    assert sf["beam_coarsened"] == 0 and sf["beam_memory_mb"] > 0
    cap = sf["beam_memory_mb"] / 3 + 1
    img, st = Renderer(sc).render(chains=["TT"], max_delta=0, glints=False, beams={"max_memory_mb": cap})
    np.testing.assert_array_equal(img, full)
    assert st["beam_coarsened"] == 1 and st["beam_memory_mb"] <= cap and st["candidates"] > sf["candidates"]
    print(f"\nball TT: {sf['beams']} beams, {sf['beam_memory_mb']:.1f} MiB, {sf['candidates']} candidates; under "
          f"{cap:.1f} MiB: {st['beams']} beams, {st['beam_memory_mb']:.1f} MiB, {st['candidates']} candidates")
    # a second chain: the first chain's table, unused by this render, makes room
    _, st2 = r.render(chains=["T"], max_delta=0, glints=False, beams={"max_memory_mb": cap})
    assert st2["beam_memory_mb"] <= cap
    big = S.builtin("ball", 2028, 8, 8)
    with pytest.raises(RuntimeError, match=r"beams.max_memory_mb: .* chain TT .* even unrefined"):
        Renderer(big).render(chains=["TT"], max_delta=0, glints=False, beams={"max_memory_mb": 1})


def _moved(sc, offset):
    """The scene translated by `offset` (meshes, point lights and camera)."""
    o = np.asarray(offset, dtype=float)
    meshes = [dataclasses.replace(m, positions=m.positions + o) for m in sc.meshes]
    lights = [dataclasses.replace(l, position=l.position + o) for l in sc.lights]
    cam = sc.camera
    camera = S.PerspectiveCamera(cam.origin + o, cam.target + o, cam.up, cam.fov, cam.width, cam.height)
    return S.Scene(meshes, lights, camera, sc.name + " moved", sc.chains).validate()


@pytest.mark.parametrize("chain", ["R", "T", "RR"])
def test_beams_far_from_the_origin(chain):
    """The beams' first tests read single-precision records rounded to wider tests (the cone
    and side of LightBeams::Cone, the law of LightBeams::Law): far from the origin, where a
    float's rounding (2.4e-4 at 4,000, 0.06 at a million) is a visible part of a 0.15-wide
    triangle, they must still reject only beams the exact tests reject. The same scenes at the
    origin and moved 4,000 and a million away: beams against exhaustive enumeration, bit for
    bit. (Measured: without the ball's growth by its centre's rounding, or the side test's
    margin, the million fails.)"""
    rng = np.random.default_rng(7 + ord(chain[0]))
    if chain == "RR":
        base = _mirror_sheets()
    else:
        base = _random_scene(rng, S.Conductor() if chain == "R" else S.Dielectric(1.5))
    for offset in ((0.0, 0.0, 0.0), (4096.37, -3071.13, 2048.91), (1048576.3, -786431.7, 524288.9)):
        st = _check(_moved(base, offset), [chain], modes=("beams",))
        assert st["exhaustive"]["paths"] > 0
