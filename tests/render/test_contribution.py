"""Path contributions (python/specpoly/contribution.py): the light Jacobian |dA/domega| against
the mirrored point light (analytic) and against central differences of an independent numpy
trace, on solver paths through flat and curved triangles; Fresnel factors against closed forms."""

import numpy as np
import pytest

import specpoly
from specpoly import contribution as C
from specpoly.examples import _CONCAVE


def _trace(light, omega, tris, chain, receiver, nr):
    """Independent numpy trace from the light along omega through tris (light side first)."""
    o, d = np.array(light, float), omega / np.linalg.norm(omega)
    for t, c in zip(tris, chain):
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
            ei, et = (1.0, t.eta) if cos > 0 else (t.eta, 1.0)
            if cos < 0:
                m, cos = -m, -cos
            r = ei / et
            d = r * d + (r * cos - np.sqrt(1 - r * r * (1 - cos * cos))) * m
        o = x
    s = ((receiver - o) @ nr) / (d @ nr)
    return o + s * d


def _fd_area(light, first, tris, chain, receiver, nr, h=1e-6):
    w = (first - light) / np.linalg.norm(first - light)
    t1 = np.cross(w, [0.3, 0.5, 0.7])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(w, t1)
    ya = (_trace(light, w + h * t1, tris, chain, receiver, nr) - _trace(light, w - h * t1, tris, chain, receiver, nr)) / (2 * h)
    yb = (_trace(light, w + h * t2, tris, chain, receiver, nr) - _trace(light, w - h * t2, tris, chain, receiver, nr)) / (2 * h)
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
