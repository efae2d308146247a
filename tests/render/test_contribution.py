"""Path contributions (python/specpoly/contribution.py): the light Jacobian |dA/domega| against
the mirrored point light (analytic) and against central differences of an independent numpy
trace, on solver paths through flat and curved triangles; Fresnel factors against closed forms."""

import numpy as np
import pytest

import specpoly
from specpoly import contribution as C
from specpoly.examples import _CONCAVE


def _trace(light, omega, tris, chain, receiver, nr, roots=None):
    """Independent numpy trace from the light along omega through tris (light side first).
    Indices by the geometric side the ray comes from (METHOD.md section 2); roots[i] = +1 takes
    a refraction across the shading plane, -1 the law's other root (back to the incoming side)."""
    o, d = np.array(light, float), omega / np.linalg.norm(omega)
    for i, (t, c) in enumerate(zip(tris, chain)):
        p, n = np.array(t.p), np.array(t.n)
        e1, e2 = p[1] - p[0], p[2] - p[0]
        A = np.stack([d, -e1, -e2], 1)
        tt, u, v = np.linalg.solve(A, p[0] - o)
        x = o + tt * d
        m = (1 - u - v) * n[0] + u * n[1] + v * n[2]
        m /= np.linalg.norm(m)
        cos = -d @ m
        if c == "R":
            d = d + 2 * cos * m
        else:
            g = np.cross(e1, e2)
            g = g if g @ n.sum(0) >= 0 else -g
            ei, et = (1.0, t.eta) if (o - p[0]) @ g > 0 else (t.eta, 1.0)
            if cos < 0:
                m, cos = -m, -cos
            r = ei / et
            root = 1.0 if roots is None else roots[i]
            d = r * d + (r * cos - root * np.sqrt(1 - r * r * (1 - cos * cos))) * m
        o = x
    s = ((receiver - o) @ nr) / (d @ nr)
    return o + s * d


def _fd_area(light, first, tris, chain, receiver, nr, h=1e-6, roots=None):
    w = (first - light) / np.linalg.norm(first - light)
    t1 = np.cross(w, [0.3, 0.5, 0.7])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(w, t1)

    def y(omega):
        return _trace(light, omega, tris, chain, receiver, nr, roots)
    ya = (y(w + h * t1) - y(w - h * t1)) / (2 * h)
    yb = (y(w + h * t2) - y(w - h * t2)) / (2 * h)
    return abs(np.cross(ya, yb) @ nr)


def test_flat_mirror_is_the_mirrored_light():
    rng = np.random.default_rng(11)
    mirror = specpoly.Triangle([[-5, -5, 1], [-5, 10, 1], [10, -5, 1]], [[0, 0, -1]] * 3)
    for _ in range(50):
        light = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.2, 0.9)]
        x0 = np.r_[rng.uniform(-1, 1, 2), 0.0]
        nr = np.array([0, 0, 1.0])
        (path,) = specpoly.solve("R", [mirror], x0, light)
        J = C.light_jacobian("R", [mirror], path, x0, light, nr)
        image = light * [1, 1, -1] + [0, 0, 2]  # the light mirrored in z = 1
        r = x0 - image
        cos = abs(r @ nr) / np.linalg.norm(r)
        assert J["valid"]
        np.testing.assert_allclose(J["landing"], x0, atol=1e-9)
        np.testing.assert_allclose(J["area"], (r @ r) / cos, rtol=1e-10)


def _case(chain, rng):
    if chain == "R":
        tri = specpoly.Triangle(*(np.array(v) for v in _CONCAVE.values()))
        return [tri], np.array([-0.48, 0.46, 0.57]) + rng.uniform(-0.02, 0.02, 3), np.array([0.46, -0.15, 0.32])
    if chain == "T":
        tri = specpoly.Triangle([[-3, -3, 0], [3, -3, 0], [0, 3, 0]], [[0.1, 0, 1], [-0.1, 0.05, 1], [0, -0.08, 1]], 1.33)
        return [tri], np.r_[rng.uniform(-0.5, 0.5, 2), -1.0], np.r_[rng.uniform(-0.5, 0.5, 2), 1.5]
    if chain == "TT":
        top = specpoly.Triangle([[-3, -3, 0], [3, -3, 0], [0, 3, 0]], [[0.05, 0, 1], [-0.05, 0.05, 1], [0, -0.05, 1]], 1.5)
        bot = specpoly.Triangle([[-3, -3, -0.5], [0, 3, -0.5], [3, -3, -0.5]], [[0.05, 0, -1], [0, -0.06, -1], [-0.04, 0, -1]], 1.5)
        return [bot, top], np.r_[rng.uniform(-0.5, 0.5, 2), -1.5], np.r_[rng.uniform(-0.5, 0.5, 2), 1.0]
    lo = specpoly.Triangle([[-2, -2, 0], [4, -2, 0], [-2, 4, 0]], [[0.1, 0, 1], [0, 0.1, 1], [-0.05, -0.05, 1]])
    hi = specpoly.Triangle([[-2, -2, 1], [-2, 4, 1], [4, -2, 1]], [[0, 0.08, -1], [0.06, 0, -1], [0, 0, -1]])
    return [lo, hi], np.r_[rng.uniform(-0.3, 0.3, 2), 0.3], np.r_[rng.uniform(-0.3, 0.3, 2) + [1.0, 0.3], 0.6]


@pytest.mark.parametrize("chain", ["R", "T", "RR", "TT"])
def test_jacobian_against_finite_differences(chain):
    rng = np.random.default_rng(len(chain) * 7 + ord(chain[0]))
    checked = 0
    for _ in range(20):
        tris, x0, light = _case(chain, rng)
        nr = np.array([0.1, -0.2, 1.0]) if x0[2] <= 0 else np.array([0.0, 0.1, 1.0])
        for path in specpoly.solve(chain, tris, x0, light):
            J = C.light_jacobian(chain, tris, path, x0, light, nr)
            assert J["valid"]
            np.testing.assert_allclose(J["landing"], x0, atol=1e-8)
            ref = _fd_area(light, path.points[-1], tris[::-1], chain[::-1], x0, nr / np.linalg.norm(nr))
            np.testing.assert_allclose(J["area"], ref, rtol=1e-5)
            checked += 1
    assert checked >= 15


def test_fresnel_closed_forms():
    for eta in (1.33, 1.5, 2.4):
        assert C.fresnel_dielectric(1.0, 1.0, eta) == pytest.approx(((eta - 1) / (eta + 1)) ** 2, rel=1e-14)
        assert C.fresnel_dielectric(1.0, eta, 1.0) == pytest.approx(((eta - 1) / (eta + 1)) ** 2, rel=1e-14)
        assert C.fresnel_dielectric(0.1, eta, 1.0) == 1.0  # beyond the critical angle
        assert C.fresnel_dielectric(1e-9, 1.0, eta) == pytest.approx(1.0, abs=1e-8)  # grazing
        for cos in (0.2, 0.6, 0.95):  # a conductor with k = 0 is a dielectric seen from outside
            assert C.fresnel_conductor(cos, eta, 0.0) == pytest.approx(C.fresnel_dielectric(cos, 1.0, eta), rel=1e-12)
    n, k = 0.143, 3.983
    assert C.fresnel_conductor(1.0, n, k) == pytest.approx(((n - 1) ** 2 + k * k) / ((n + 1) ** 2 + k * k), rel=1e-14)


def _roots_of(path_points, light, receiver, tris, chain):
    """Which root of its law each refraction of a solved path takes (trace order, light first):
    the traced direction at each vertex must point at the path's next point; both roots are
    tried by the numpy trace itself."""
    pts = [np.asarray(light, float)] + [np.asarray(q, float) for q in path_points[::-1]] + [np.asarray(receiver, float)]
    roots = []
    for i, (t, c) in enumerate(zip(tris, chain)):
        if c == "R":
            roots.append(1.0)
            continue
        best = None
        for root in (1.0, -1.0):
            rr = roots + [root] + [1.0] * (len(chain) - i - 1)
            # trace to the plane through the next point, perpendicular to the step towards it
            step = pts[i + 2] - pts[i + 1]
            end = _trace(pts[0], pts[1] - pts[0], tris[:i + 1], chain[:i + 1], pts[i + 2], step / np.linalg.norm(step), rr)
            err = np.linalg.norm(end - pts[i + 2])
            if best is None or err < best[0]:
                best = (err, root)
        roots.append(best[1])
    return roots


def _audit_cases(name, chains, count):
    """The oracle's shading-side cases (tests/data/make_oracle_*.py --audit) of `chains`: the
    planted paths, in which some vertex's shading side disagrees with its geometric side."""
    import os
    data = np.load(os.path.join(os.path.dirname(__file__), "..", "data", name))
    out = []
    for ci, uv in zip(data["planted_case"], data["planted_uv"]):
        if str(data["chain"][ci]) in chains and len(out) < count:
            out.append(int(ci))
    return data, out


@pytest.mark.parametrize("name,chain", [("oracle_single_audit.npz", "T"), ("oracle_double_audit.npz", "TT"),
                                        ("oracle_double_audit.npz", "RT"), ("oracle_double_audit.npz", "TR")])
def test_jacobian_on_either_root_of_a_refraction(name, chain):
    """Paths whose T vertex keeps both directions on one side of its shading plane (admissible by
    the geometric sides) are traced on the root they take: the Jacobian lands on the receiver and
    matches central differences of the numpy trace on the same roots."""
    data, rows = _audit_cases(name, {chain}, 40)
    mirrored = checked = 0
    for ci in rows:
        k = len(chain)
        P = data["p"][ci].reshape(k, 3, 3)
        Nn = data["n"][ci].reshape(k, 3, 3)
        eta = np.atleast_1d(data["eta"][ci])
        tris = [specpoly.Triangle(P[i], Nn[i], float(eta[i]) if chain[i] == "T" else None) for i in range(k)]
        x0, light = data["start"][ci], data["end"][ci]
        nr = np.cross(*np.random.default_rng(ci).normal(size=(2, 3)))  # any receiver plane
        for path in specpoly.solve(chain, tris, x0, light):
            J = C.light_jacobian(chain, tris, path, x0, light, nr)
            assert J["valid"]
            np.testing.assert_allclose(J["landing"], x0, atol=1e-8 * (1 + np.abs(x0).max()))
            roots = _roots_of(path.points, light, x0, tris[::-1], chain[::-1])
            mirrored += roots.count(-1.0)
            args = (light, path.points[-1], tris[::-1], chain[::-1], x0, nr / np.linalg.norm(nr))
            ref, half = _fd_area(*args, roots=roots), _fd_area(*args, h=5e-7, roots=roots)
            # the differences' own error, from two step sizes (paths near a caustic have large,
            # fast-changing Jacobians)
            assert abs(J["area"] - half) <= 1e-5 * half + 10 * abs(ref - half), (ci, J["area"], ref, half)
            checked += 1
    assert checked >= 30 and mirrored >= 20
