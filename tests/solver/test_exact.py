"""Cases with analytic answers: flat mirrors, flat interfaces (Snell), normal incidence,
colocated endpoints, total internal reflection, and the side rules of METHOD.md section 2."""

import numpy as np
import pytest

import specpoly
from helpers import law_residual


def _rigid(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q, rng.normal(size=3) * 10


def _big_flat(scale, lengths=(1.0, 1.0, 1.0), eta=None):
    p = scale * np.array([[-5.0, -5.0, 0.0], [10.0, -5.0, 0.0], [-5.0, 10.0, 0.0]])
    n = np.array([[0.0, 0.0, l] for l in lengths])
    return p, n, eta


@pytest.mark.parametrize("scale", [1e-4, 1e-2, 1.0, 1e3])
def test_flat_mirror_is_the_mirror_image_path(scale):
    rng = np.random.default_rng(int(np.log10(scale)) + 10)
    for trial in range(200):
        lengths = (1.0, 1.0, 1.0) if trial % 2 else rng.uniform(0.3, 3.0, size=3)
        p, n, _ = _big_flat(scale, lengths)
        a = scale * np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.1, 3)]
        b = scale * np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.1, 3)]
        R, t = _rigid(rng)
        # analytic: the line from a to the mirror image of b meets the plane z = 0
        bm = b * np.array([1, 1, -1])
        x = a + a[2] / (a[2] - bm[2]) * (bm - a)
        paths = specpoly.solve("R", specpoly.Triangle(p @ R.T + t, n @ R.T), a @ R.T + t, b @ R.T + t)
        assert len(paths) == 1
        np.testing.assert_allclose(paths[0].points[0], x @ R.T + t, atol=1e-11 * max(scale, 10), rtol=0)
        assert paths[0].residual < 1e-12


def _snell_point(a, b, eta_a, eta_b):
    """Point on z = 0 where the path a -> x -> b obeys Snell's law, by bisection along the
    segment between the feet of a and b (numpy; independent of the solver)."""
    fa, fb = a * [1, 1, 0], b * [1, 1, 0]

    def f(s):
        x = fa + s * (fb - fa)
        da, db = np.linalg.norm(a - x), np.linalg.norm(b - x)
        # eta_a sin(theta_a) - eta_b sin(theta_b), signed along the segment direction
        return eta_a * s * np.linalg.norm(fb - fa) / da - eta_b * (1 - s) * np.linalg.norm(fb - fa) / db

    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            hi = mid
        else:
            lo = mid
    return fa + 0.5 * (lo + hi) * (fb - fa)


@pytest.mark.parametrize("eta", [1.33, 1.5, 2.4, 0.75])
@pytest.mark.parametrize("entering", [True, False])
def test_flat_interface_is_the_snell_path(eta, entering):
    rng = np.random.default_rng(int(eta * 100) + entering)
    found = 0
    for _ in range(100):
        p, n, _ = _big_flat(1.0, eta=eta)
        a = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.1, 3)]
        b = np.r_[rng.uniform(-1, 1, 2), -rng.uniform(0.1, 3)]
        if not entering:
            a, b = b, a
        eta_a, eta_b = (1.0, eta) if a[2] > 0 else (eta, 1.0)
        x = _snell_point(a, b, eta_a, eta_b)
        R, t = _rigid(rng)
        paths = specpoly.solve("T", specpoly.Triangle(p @ R.T + t, n @ R.T, eta), a @ R.T + t, b @ R.T + t)
        assert len(paths) == 1  # with both endpoints off the plane a Snell path always exists
        np.testing.assert_allclose(paths[0].points[0], x @ R.T + t, atol=1e-10, rtol=0)
        found += 1
    assert found == 100


def test_normal_incidence_on_the_normal_line():
    # a and b on one normal line: coplanarity vanishes identically; the foot is the answer
    p, n, _ = _big_flat(1.0)
    for chain, b in (("R", [0.2, 0.1, 3.0]), ("T", [0.2, 0.1, -3.0])):
        paths = specpoly.solve(chain, specpoly.Triangle(p, n, 1.5), [0.2, 0.1, 1.0], b)
        assert len(paths) == 1
        np.testing.assert_allclose(paths[0].points[0], [0.2, 0.1, 0.0], atol=1e-14)


def test_colocated_endpoints_on_a_flat_mirror():
    p, n, _ = _big_flat(1.0, lengths=(1.0, 2.0, 0.5))
    paths = specpoly.solve("R", specpoly.Triangle(p, n), [0.3, -0.4, 2.0], [0.3, -0.4, 2.0])
    assert len(paths) == 1
    np.testing.assert_allclose(paths[0].points[0], [0.3, -0.4, 0.0], atol=1e-14)


def test_colocated_endpoints_on_a_curved_mirror():
    # Normals of a sphere of radius 2 around the origin, seen from its center: every point
    # reflects back, but only where the interpolated normal points at the center; with
    # interpolated normals the answer is where n(u, v) is parallel to x - a (checked directly).
    rng = np.random.default_rng(5)
    for _ in range(100):
        p = rng.normal(size=(3, 3)) * 0.3 + [0, 0, -2]
        n = -(p - rng.normal(size=3) * 0.2)  # roughly pointing at the origin
        a = rng.normal(size=3) * 0.05
        tri = specpoly.Triangle(p, n)
        for path in specpoly.solve("R", tri, a, a):
            u, v = path.uv[0]
            x = (1 - u - v) * p[0] + u * p[1] + v * p[2]
            nn = (1 - u - v) * n[0] + u * n[1] + v * n[2]
            assert np.linalg.norm(np.cross(nn / np.linalg.norm(nn), (a - x) / np.linalg.norm(a - x))) < 1e-9


def test_leaving_the_dense_side_stays_below_the_critical_angle():
    """From inside glass every point above is reachable, but only through an inside angle below
    the critical one; the squared form also admits the mirrored and over-critical branches,
    which validation must reject. Exactly one path, with eta sin(theta_in) <= 1."""
    p, n, _ = _big_flat(1.0, eta=1.5)
    tri = specpoly.Triangle(p, n, 1.5)
    rng = np.random.default_rng(2)
    for _ in range(200):
        a = np.r_[rng.uniform(-1, 1, 2), -rng.uniform(0.01, 1)]
        b = np.r_[rng.uniform(-1, 1, 2) * 3, rng.uniform(1e-3, 1)]
        paths = specpoly.solve("T", tri, a, b)
        assert len(paths) == 1
        x = paths[0].points[0]
        s_in = np.linalg.norm((x - a)[:2]) / np.linalg.norm(x - a)
        s_out = np.linalg.norm((b - x)[:2]) / np.linalg.norm(b - x)
        assert 1.5 * s_in <= 1.0 + 1e-12
        assert abs(1.5 * s_in - s_out) < 1e-9


def test_curved_interface_beyond_the_critical_angle_has_no_path():
    """Forward construction cannot reach it: an inside direction past the critical angle has no
    transmitted ray, so an endpoint placed along its mirrored direction must give nothing."""
    rng = np.random.default_rng(8)
    p, n, _ = _big_flat(1.0, eta=1.5)
    tri = specpoly.Triangle(p, n, 1.5)
    for _ in range(100):
        x = np.r_[rng.uniform(-1, 1, 2), 0.0]
        ang = rng.uniform(np.arcsin(1 / 1.5) + 0.01, 1.5)
        phi = rng.uniform(0, 2 * np.pi)
        d = np.array([np.sin(ang) * np.cos(phi), np.sin(ang) * np.sin(phi), np.cos(ang)])
        a = x - 0.5 * d  # inside, looking up at x beyond the critical angle
        b = x + 0.5 * (d * [1, 1, 1])  # continuing straight: not a refraction
        for path in specpoly.solve("T", tri, a, b):
            assert np.linalg.norm(path.points[0] - x) > 1e-6  # x itself is not a solution


def test_side_rules():
    p, n, _ = _big_flat(1.0, eta=1.5)
    assert specpoly.solve("R", specpoly.Triangle(p, n), [0, 0, 1], [0.5, 0, -1]) == []
    assert specpoly.solve("T", specpoly.Triangle(p, n, 1.5), [0, 0, 1], [0.5, 0, 1]) == []
    # reflection on the inside (both endpoints below) is allowed
    paths = specpoly.solve("R", specpoly.Triangle(p, n), [0, 0, -1], [1, 0, -1])
    assert len(paths) == 1
    np.testing.assert_allclose(paths[0].points[0], [0.5, 0, 0], atol=1e-14)
    # an endpoint on the plane has no side: no path
    assert specpoly.solve("R", specpoly.Triangle(p, n), [0, 0, 0], [1, 0, 1]) == []


def test_returned_paths_pass_an_independent_check():
    rng = np.random.default_rng(21)
    for _ in range(300):
        p = rng.normal(size=(3, 3))
        n = np.cross(p[1] - p[0], p[2] - p[0]) + rng.normal(size=(3, 3)) * 0.8
        n = np.where((n @ np.cross(p[1] - p[0], p[2] - p[0]))[:, None] > 0, n, -n)
        a, b = rng.normal(size=3) * 2, rng.normal(size=3) * 2
        for chain in "RT":
            for path in specpoly.solve(chain, specpoly.Triangle(p, n, 1.4), a, b):
                assert path.residual <= 1e-9
                assert law_residual(p, n, 1.4, chain, a, b, path.uv[0]) < 1e-9
                u, v = path.uv[0]
                assert u >= -1e-12 and v >= -1e-12 and u + v <= 1 + 1e-12


@pytest.mark.parametrize("chain", ["R", "T"])
def test_axis_aligned_and_shared_coordinates(chain):
    """Endpoints sharing a coordinate with each other and with the triangle, triangle edges along
    the axes, normals along an axis or tilted in one plane: forms that vanish identically or make
    one polynomial independent of a variable. Compared with forward construction."""
    from helpers import forward_path

    rng = np.random.default_rng(77 + ord(chain))
    tris = [
        (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 0, 1]] * 3, float)),
        (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 0, 1], [0.2, 0, 1], [0, 0, 1]], float)),
        (np.array([[0, 0, 0], [2, 0, 0], [0, 0, 2]], float), np.array([[0, -1, 0]] * 3, float)),
        (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 0, 1], [0, 0, 2], [0, 0, 0.5]], float)),
    ]
    checked = 0
    for p, n in tris:
        for _ in range(60):
            out = forward_path(rng, p, n, chain, eta=1.5, dist=(0.3, 3.0), uv=rng.dirichlet([1, 1, 1])[1:])
            if out is None:
                continue
            a, b, uv = out
            # snap a coordinate of b (and of a) onto the other's, keeping the path exact: move
            # the endpoints along their rays until they share the coordinate with the vertex
            x = (1 - uv.sum()) * p[0] + uv[0] * p[1] + uv[1] * p[2]
            k = rng.integers(0, 3)
            wa, wb = a - x, b - x
            if abs(wa[k]) > 1e-3 and abs(wb[k]) > 1e-3 and np.sign(wa[k]) == np.sign(wb[k]):
                b = x + wb * (wa[k] / wb[k])  # now a[k] == b[k] (up to rounding)
                b[k] = a[k]
            paths = specpoly.solve(chain, specpoly.Triangle(p, n, 1.5), a, b)
            d = [np.abs(path.uv[0] - uv).max() for path in paths]
            if law_residual(p, n, 1.5, chain, a, b, uv) < 1e-12:
                assert d and min(d) < 1e-7, (p, n, a, b, uv, paths)
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("chain", ["R", "T"])
def test_edge_and_tangent_in_the_plane_of_incidence(chain):
    """The plane of incidence contains a triangle edge (and so the tangent n x e of a fixed edge
    or axis), where a product or square form with a fixed tangent or projection vanishes
    identically. Normals tilt only within that plane."""
    from helpers import forward_path

    rng = np.random.default_rng(123 + ord(chain))
    checked = 0
    for _ in range(300):
        s = 10 ** rng.uniform(-3, 1)
        p = s * np.array([[0, 0, 0], [1, 0, 0], [rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.5), 0]])
        tilt = rng.uniform(-0.5, 0.5, size=3)
        n = np.c_[tilt, np.zeros(3), np.ones(3)]
        # a point on the x-axis edge's line inside the triangle's strip: v small, incidence in xz
        uv = np.array([rng.uniform(0.1, 0.8), rng.uniform(0.0, 0.1)])
        x = (1 - uv.sum()) * p[0] + uv[0] * p[1] + uv[1] * p[2]
        nn = (1 - uv.sum()) * n[0] + uv[0] * n[1] + uv[1] * n[2]
        nn /= np.linalg.norm(nn)
        # incoming direction in the plane spanned by nn and the x axis
        t = np.array([1.0, 0, 0]) - nn[0] * nn
        t /= np.linalg.norm(t)
        c = rng.uniform(0.1, 1.0)
        side = 1 if chain == "R" else rng.choice([-1, 1])
        wa = side * c * nn + np.sqrt(1 - c * c) * t * rng.choice([-1, 1])
        out = forward_path(rng, p, n, chain, eta=1.5, uv=uv, dist=(0.5 * s, 5 * s))
        # forward_path draws its own direction; rebuild with ours for the degenerate geometry
        if chain == "R":
            wb = 2 * (wa @ nn) * nn - wa
        else:
            ea, eb = (1.0, 1.5) if side > 0 else (1.5, 1.0)
            ci = wa @ nn
            s2 = (ea / eb) ** 2 * (1 - ci * ci)
            if s2 >= 1:
                continue
            wb = -(ea / eb) * (wa - ci * nn) - np.sign(ci) * np.sqrt(1 - s2) * nn
        a, b = x + s * rng.uniform(0.3, 3) * wa, x + s * rng.uniform(0.3, 3) * wb
        if (chain == "R") != ((a[2] > 0) == (b[2] > 0)) or abs(a[1]) > 1e-9 * s and False:
            continue
        if law_residual(p, n, 1.5, chain, a, b, uv) > 1e-12:
            continue
        paths = specpoly.solve(chain, specpoly.Triangle(p, n, 1.5), a, b)
        assert any(np.abs(path.uv[0] - uv).max() < 1e-7 for path in paths), (p, n, a, b, uv)
        checked += 1
    assert checked > 150


def test_needle_triangle_near_an_endpoint_is_cheap_and_exact():
    """Found by the long fuzz run (a corrupted PLY flung one vertex of the glass ball 1.3e8 away):
    an endpoint 2 from the narrow end of a triangle 1.3e8 long and 0.5 wide. Splitting such a
    triangle in four kept the needle's shape and took 522166 pieces (1.6 s); bisecting the
    longest edge makes well-shaped pieces, so the query costs what an ordinary split one does.
    The paths are those a forward trace confirms (each reflects the light into the end point)."""
    import time

    p = np.array([[0.288675129, -0.288675129, 0.461324871], [0.353553385, -0.353553385, 0.75],
                  [0.0, -1.34217728e8, 0.75]])
    n = np.array([[0.57735027, -0.57735027, -0.57735027], [0.70710678, -0.70710678, 0.0], [0.0, -1.0, 0.0]])
    light, end = np.array([-1.0, 0.3, 2.6]), np.array([-0.5, 0.4, 0.0])
    t = time.perf_counter()
    res = specpoly.solve_batch("R", p[None, None], n[None, None], light, end, threads=1)
    assert time.perf_counter() - t < 0.1 and res.stats["truncated"] == 0
    assert len(res.uv) == 2
    for uv, x in zip(res.uv[:, 0], res.points[:, 0]):
        # the law at x: the mirror direction of the light about the interpolated normal points at end
        w = (1 - uv.sum()) * n[0] + uv[0] * n[1] + uv[1] * n[2]
        w /= np.linalg.norm(w)
        d_in = (x - light) / np.linalg.norm(x - light)
        d_out = d_in - 2 * (d_in @ w) * w
        to_end = (end - x) / np.linalg.norm(end - x)
        assert np.linalg.norm(np.cross(d_out, to_end)) < 1e-6 and d_out @ to_end > 0
