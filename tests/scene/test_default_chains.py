"""The scene analysis (python/specpoly/scene.py, analyse_chains): closed and convex meshes,
containment, and the chains a scene's defaults keep or leave out; a Mitsuba file's max_depth
bounding the defaults of the scene loaded from it."""

import os

import numpy as np
import pytest

from specpoly import scene as S

GLASS, GOLD, WHITE = S.Dielectric(1.5), S.Conductor(), S.Diffuse((0.8, 0.8, 0.8))


def _mesh(P, F, material=WHITE, name="mesh"):
    """A mesh with face-averaged vertex normals (along the winding)."""
    P, F = np.asarray(P, float), np.asarray(F, np.int64)
    N = np.zeros_like(P)
    for k in range(3):
        np.add.at(N, F[:, k], np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]))
    return S.Mesh(P, N / np.linalg.norm(N, axis=1, keepdims=True), F, material, name)


def _ball(center=(0.0, 0.0, 0.75), radius=0.5, material=GLASS, triangles=48):
    return S.cube_sphere(triangles, radius, center, name="ball", material=material)


def _cube(center, half, material=WHITE):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    F = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]  # wound outwards
    return _mesh(np.asarray(center) + half * corners, F, material, "cube")


def _torus(major, minor, n=12, m=8, center=(0.0, 0.0, 0.6), material=GLASS):
    u, v = np.meshgrid(2 * np.pi * np.arange(n) / n, 2 * np.pi * np.arange(m) / m, indexing="ij")
    P = np.stack([(major + minor * np.cos(v)) * np.cos(u), (major + minor * np.cos(v)) * np.sin(u),
                  minor * np.sin(v)], -1).reshape(-1, 3) + center
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = (i * m + j).ravel(), (((i + 1) % n) * m + j).ravel()
    c, d = (((i + 1) % n) * m + (j + 1) % m).ravel(), (i * m + (j + 1) % m).ravel()
    return _mesh(P, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), material, "torus")


def _floor(z=0.0, half=3.0):
    fh, fg = S._flat()
    return S.height_field(1, 2 * half, fh, fg, z0=z, name="floor", material=WHITE)


def _scene(meshes, lights=None):
    lights = lights if lights is not None else [S.PointLight(np.array([-1.0, 0.3, 2.6]), (6.0, 6.0, 6.0))]
    cam = S.PerspectiveCamera(np.array([0.4, -2.6, 1.5]), np.array([0.3, 0.0, 0.3]), np.array([0.0, 0.0, 1.0]),
                              45.0, 8, 8)
    return S.Scene(list(meshes), list(lights), cam, "test").validate()


def _unwelded(mesh):
    """Every face with vertices of its own, as PLY files split them along normal seams."""
    F = np.asarray(mesh.faces)
    return S.Mesh(mesh.positions[F].reshape(-1, 3), mesh.normals[F].reshape(-1, 3),
                  np.arange(3 * len(F)).reshape(-1, 3), mesh.material, mesh.name)


# --- closedness, convexity, containment ------------------------------------------------------

def test_the_built_in_ball_is_closed_and_convex_an_open_sheet_neither():
    ball = _ball(triangles=2028)
    assert S.is_closed(ball) and S.is_convex(ball)
    sheet = S.make_pool(200).meshes[0]
    assert not S.is_closed(sheet) and not S.is_convex(sheet)
    # PLY-style split vertices weld back into the same closed surface
    assert S.is_closed(_unwelded(ball)) and S.is_convex(_unwelded(ball))
    # a cube: coplanar neighbours (flat edges) and flat vertices are still convex
    assert S.is_closed(_cube((0, 0, 0), 1.0)) and S.is_convex(_cube((0, 0, 0), 1.0))


def test_what_is_not_closed_or_not_convex():
    ball = _ball()
    flipped = S.Mesh(ball.positions, ball.normals, ball.faces.copy(), GLASS)
    flipped.faces[0] = flipped.faces[0, [0, 2, 1]]  # one face wound against its neighbours
    assert not S.is_closed(flipped)
    holed = S.Mesh(ball.positions, ball.normals, ball.faces[1:], GLASS)
    assert not S.is_closed(holed)
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    doubled = _mesh(np.concatenate([P, P]), [[0, 1, 2], [3, 5, 4]], GLASS)  # back to back: no inside
    assert not S.is_closed(doubled)
    # closed but not convex: a dent (one vertex pushed in), a torus, two balls in one mesh
    dented = S.Mesh(ball.positions.copy(), ball.normals, ball.faces, GLASS)
    k = int(np.argmax(dented.positions[:, 2]))
    dented.positions[k] += [0.0, 0.0, -0.3]
    assert S.is_closed(dented) and not S.is_convex(dented)
    torus = _torus(0.5, 0.2)
    assert S.is_closed(torus) and not S.is_convex(torus)
    other = _ball(center=(2.0, 0.0, 0.75))
    pair = S.Mesh(np.concatenate([ball.positions, other.positions]), np.concatenate([ball.normals, other.normals]),
                  np.concatenate([ball.faces, other.faces + len(ball.positions)]), GLASS)
    assert S.is_closed(pair) and not S.is_convex(pair)
    # inwards winding: still convex (outside comes from the enclosed volume's sign)
    inward = S.Mesh(ball.positions, -ball.normals, ball.faces[:, [0, 2, 1]], GLASS)
    assert S.is_closed(inward) and S.is_convex(inward)


def test_containment_through_vertices_edges_and_holes():
    ball = _ball(center=(0.0, 0.0, 0.0), radius=1.0)  # 48 triangles: vertices on the axes
    axis = np.array([[0, 0, 0.5], [0, 0, -0.99], [0, 0, 1.01], [0, 0, -3.0], [0.7, 0.0, 0.0], [1.2, 0.0, 0.0]])
    np.testing.assert_array_equal(S.contains(ball, axis), [True, True, False, False, True, False])
    w = S.winding_number(ball, axis)
    np.testing.assert_allclose(w, np.rint(w), atol=1e-9)  # integers, even on lines through vertices
    # points seen across an edge (between two vertices on the equator) and a face diagonal
    edge_mid = 0.5 * (ball.positions[ball.faces[0, 0]] + ball.positions[ball.faces[0, 1]])
    np.testing.assert_array_equal(S.contains(ball, [0.9 * edge_mid, 1.1 * edge_mid / np.linalg.norm(edge_mid)]),
                                  [True, False])
    inward = S.Mesh(ball.positions, -ball.normals, ball.faces[:, [0, 2, 1]], GLASS)
    np.testing.assert_array_equal(S.contains(inward, axis), S.contains(ball, axis))
    torus = _torus(0.5, 0.2, center=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(S.contains(torus, [[0, 0, 0], [0.5, 0, 0], [0, -0.52, 0.05], [0.8, 0, 0]]),
                                  [False, True, True, False])
    with pytest.raises(S.SceneError, match="not closed"):
        S.contains(S.make_pool(50).meshes[0], [[0, 0, 0]])


# --- the default chains ----------------------------------------------------------------------

def test_a_glass_ball_gets_r_and_tt():
    analysis = S.analyse_chains(S.make_ball(48, 8, 8), 2)
    assert analysis.chains == ("R", "TT")
    assert {c: why for c, why in analysis.left_out.items()} == {
        "T": S.WHY_REFRACTIONS_PAIR, "RT": S.WHY_REFRACTIONS_PAIR, "TR": S.WHY_REFRACTIONS_PAIR, "RR": S.WHY_CONVEX}
    assert S.default_chains(S.make_ball(48, 8, 8), 1) == ("R",)
    assert S.default_chains(S.make_ball(48, 8, 8), 0) == ()
    # split vertices change nothing
    sc = S.make_ball(48, 8, 8)
    sc.meshes[0] = _unwelded(sc.meshes[0])
    assert S.default_chains(sc, 2) == ("R", "TT")


def test_the_renderer_agrees_on_t():
    """T left out of the ball finds no path in a render; with the light inside, it does."""
    from specpoly.render import render

    sc = S.make_ball(48, 8, 8)
    assert render(sc, chains=["T"])[1]["chain_paths"]["T"] == 0
    sc.lights = [S.PointLight(np.array([0.1, 0.0, 0.8]), (1.0, 1.0, 1.0))]
    assert "T" in S.default_chains(sc, 1) and render(sc, chains=["T"])[1]["chain_paths"]["T"] > 0


def test_a_glass_torus_gets_tt_and_r_off_its_outside():
    # not convex: a ray reflected off the inside of the ring can meet it again (RR stays)
    assert S.default_chains(_scene([_torus(0.5, 0.2), _floor()]), 2) == ("R", "RR", "TT")


@pytest.mark.parametrize("where", ["point light inside", "sphere light across the surface",
                                   "rectangle light inside", "diffuse cube inside", "floor through the ball",
                                   "ball resting on the floor"])
def test_something_inside_or_touching_a_glass_ball_allows_odd_refractions(where):
    ball, floor, lights = _ball(), _floor(), None
    meshes = [ball, floor]
    if where == "point light inside":
        lights = [S.PointLight(np.array([0.1, 0.0, 0.8]), (1.0, 1.0, 1.0))]
    elif where == "sphere light across the surface":
        lights = [S.SphereLight(np.array([0.0, 0.0, 1.3]), 0.1)]
    elif where == "rectangle light inside":
        lights = [S.RectangleLight(np.array([0.0, 0.0, 0.8]), np.array([0.1, 0, 0]), np.array([0, 0.1, 0]))]
    elif where == "diffuse cube inside":
        meshes.append(_cube((0.0, 0.0, 0.7), 0.1))
    elif where == "floor through the ball":  # no vertex of the floor inside, but its middle is
        meshes[1] = _floor(z=0.6)
    else:  # the ball's lowest vertex on the floor: receivers on its surface
        meshes[0] = _ball(center=(0.0, 0.0, 0.5), radius=0.5)
    chains = S.default_chains(_scene(meshes, lights), 2)
    assert {"T", "RT", "TR", "TT", "R"} <= set(chains)
    # RR stays too (the convex argument needs everything outside as well)
    assert "RR" in chains


def test_clear_of_the_ball_the_rules_hold():
    lights = [S.SphereLight(np.array([0.0, 0.0, 1.5]), 0.2),
              S.RectangleLight(np.array([1.0, 0.0, 1.0]), np.array([0.2, 0, 0]), np.array([0, 0.2, 0]))]
    sc = _scene([_ball(), _floor(), _cube((1.0, 1.0, 0.7), 0.1)], lights)
    assert S.default_chains(sc, 2) == ("R", "TT")


@pytest.mark.parametrize("radius,clear", [(0.503, True), (0.4995, False)])
def test_a_diffuse_shell_around_the_ball(radius, clear):
    """Thousands of triangles on each side, close everywhere: the search halves space until few
    pairs remain. A shell clear of the ball holds the light and the ball; one that cuts through
    the ball's facets (a finer tessellation, a hair smaller) puts receivers inside it."""
    ball = _ball(center=(0.0, 0.0, 0.0), triangles=3000)
    shell = S.cube_sphere(4000, radius, (0.0, 0.0, 0.0), name="shell", material=WHITE)
    sc = _scene([ball, shell], [S.PointLight(np.array([0.0, 0.0, 0.5015]))])
    assert ("T" not in S.default_chains(sc, 2)) == clear


def test_the_pool_keeps_t():
    # an open water sheet: a path can refract once on its way to the floor
    analysis = S.analyse_chains(S.make_pool(200, 8, 8), 1)
    assert analysis.chains == ("R", "T") and analysis.left_out == {}


def test_conductors_only():
    gold_ball = _scene([_ball(material=GOLD), _floor()])
    assert S.default_chains(gold_ball, 1) == ("R",)
    analysis = S.analyse_chains(gold_ball, 2)
    assert analysis.chains == ("R",) and analysis.left_out == {"RR": S.WHY_CONVEX}
    # the ring's concave mirror reflects twice
    assert S.default_chains(S.make_ring(100, 8, 8), 2) == ("R", "RR")
    assert S.default_chains(S.make_ring(100, 8, 8), 1) == ("R",)


def test_a_flat_mirror_has_no_second_vertex():
    fh, fg = S._flat()
    mirror = S.height_field(4, 1.0, fh, fg, z0=1.0, down=True, name="mirror", material=GOLD)
    analysis = S.analyse_chains(_scene([mirror, _floor()], [S.PointLight(np.array([0.3, 0.0, 0.5]))]), 2)
    assert analysis.chains == ("R",) and analysis.left_out == {"RR": S.WHY_PLANAR}
    flat_pool = S.make_pool(50, 8, 8)
    flat_pool.meshes[0] = S.height_field(5, 2.0, fh, fg, name="water", material=S.Dielectric(1.33))
    analysis = S.analyse_chains(flat_pool, 2)
    assert analysis.chains == ("R", "T") and set(analysis.left_out) == {"RR", "RT", "TR", "TT"}


def test_materials_bound_the_chains_and_bad_max_vertices():
    assert S.default_chains(_scene([_floor()]), 2) == ()  # nothing specular: direct light only
    for bad in (-1, 3, 1.5, "2"):
        with pytest.raises(S.SceneError, match="max_vertices"):
            S.analyse_chains(S.make_ball(48, 8, 8), bad)


@pytest.mark.parametrize("name", sorted(S.BUILTIN))
def test_the_analysis_keeps_the_built_in_scenes_own_chains(name):
    sc = S.builtin(name, 100, 8, 8)
    chains = S.default_chains(sc, 2)
    assert set(sc.chains) <= set(chains)
    if name in ("ball", "ring"):  # where the analysis decides every chain, it agrees exactly
        assert chains == sc.chains


# --- a Mitsuba file's max_depth ----------------------------------------------------------------

@pytest.fixture(scope="module")
def mi():
    return pytest.importorskip("mitsuba")


@pytest.mark.parametrize("depth,chains", [(2, ()), (3, ("R",)), (4, ("R", "TT")), (-1, ("R", "TT"))])
def test_mitsuba_max_depth_bounds_the_ball(tmp_path, mi, depth, chains):
    path = S.export_mitsuba(S.make_ball(48, 8, 8), str(tmp_path / "ball.xml"), max_depth=depth)
    # what Mitsuba itself reports (the integrator prints it; traverse() does not expose it)
    assert f"max_depth = {depth}" in str(S._mitsuba().load_file(path).integrator())
    assert S.integrator_max_depth(path) == depth
    sc = S.load_mitsuba(path)
    assert sc.chains == chains
    assert set(sc.left_out) == {c for c in ("T", "RT", "TR", "RR") if len(c) <= S.specular_vertices(depth)}


@pytest.mark.parametrize("depth,chains", [(3, ("R",)), (4, ("R", "RR"))])
def test_mitsuba_max_depth_conductors(tmp_path, mi, depth, chains):
    assert S.load_mitsuba(S.export_mitsuba(S.make_ring(100, 8, 8), str(tmp_path / "ring.xml"),
                                           max_depth=depth)).chains == chains
    gold = S.load_mitsuba(S.export_mitsuba(_scene([_ball(material=GOLD), _floor()]), str(tmp_path / "gold.xml"),
                                           max_depth=depth))
    assert gold.chains == ("R",) and set(gold.left_out) == ({"RR"} if depth == 4 else set())


def test_mitsuba_integrators_and_their_defaults(tmp_path, mi, monkeypatch):
    """Each integrator's max_depth as Mitsuba reads the file (its parser: defaults and
    $parameters resolved), and the same from the loaded integrator's description (older
    Mitsuba)."""
    xml = open(S.export_mitsuba(S.make_ball(48, 8, 8), str(tmp_path / "ball.xml"), max_depth=3)).read()
    element = '<integrator type="ptracer"><integer name="max_depth" value="3"/></integrator>'
    assert element in xml
    cases = {
        "path": ('<integrator type="path"/>', -1),  # every path tracer defaults to -1
        "volpath": ('<integrator type="volpath"><integer name="max_depth" value="4"/></integrator>', 4),
        "none": ("", -1),
        "direct": ('<integrator type="direct"/>', 2),  # direct light only: no max_depth
        "moment": ('<integrator type="moment"><integrator type="path"><integer name="max_depth" value="3"/>'
                   '</integrator></integrator>', 3),  # the wrapped integrator's
        "default": ('<default name="depth" value="3"/><integrator type="ptracer">'
                    '<integer name="max_depth" value="$depth"/></integrator>', 3),
    }
    paths = {}
    for name, (text, depth) in cases.items():
        paths[name] = tmp_path / f"{name}.xml"
        paths[name].write_text(xml.replace(element, text))
        assert S.integrator_max_depth(str(paths[name])) == depth, name
    assert S.load_mitsuba(str(paths["direct"])).chains == ()
    assert S.load_mitsuba(str(paths["path"])).chains == ("R", "TT")
    monkeypatch.delattr(S._mitsuba(), "parser")
    for name, (_, depth) in cases.items():
        assert S.integrator_max_depth(str(paths[name])) == depth, name
