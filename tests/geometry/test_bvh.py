"""The BVH (src/specpoly/geometry/bvh.hpp) against brute-force ray / triangle intersection."""

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.bvh import Bvh


def brute_force(P, F, o, d, t_min=0.0, t_max=np.inf):
    """Nearest hit per ray over every triangle (numpy Moller-Trumbore)."""
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    e1, e2 = b - a, c - a
    t_best = np.full(len(o), np.inf)
    f_best = np.full(len(o), -1)
    for i in range(len(o)):
        p = np.cross(d[i], e2)
        det = np.einsum("ij,ij->i", e1, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o[i] - a
            u = np.einsum("ij,ij->i", s, p) * inv
            q = np.cross(s, e1)
            v = (q @ d[i]) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
        ok = (det != 0) & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) & (t > t_min) & (t < t_max)
        if ok.any():
            j = np.flatnonzero(ok)[np.argmin(t[ok])]
            t_best[i], f_best[i] = t[j], j
    return t_best, f_best


def test_random_soup_matches_brute_force():
    rng = np.random.default_rng(5)
    centers = rng.uniform(-1, 1, (800, 3))
    P = (centers[:, None, :] + 0.08 * rng.normal(size=(800, 3, 3))).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    bvh = Bvh(P, F)
    o = rng.uniform(-1.5, 1.5, (1500, 3))
    d = rng.normal(size=(1500, 3))
    t, f, uv = bvh.intersect(o, d, 1e-9)
    tr, fr = brute_force(P, F, o, d, 1e-9)
    np.testing.assert_array_equal(np.isinf(t), np.isinf(tr))
    hit = np.isfinite(t)
    np.testing.assert_allclose(t[hit], tr[hit], rtol=1e-12)
    assert (f[hit] == fr[hit]).mean() > 0.999  # equal t from two faces may pick either
    assert hit.sum() > 200  # the test exercises hits, not only misses
    # the hit point is where the barycentrics say
    x = o[hit] + t[hit, None] * d[hit]
    tri = P[F[f[hit]]]
    y = (1 - uv[hit].sum(1))[:, None] * tri[:, 0] + uv[hit, :1] * tri[:, 1] + uv[hit, 1:] * tri[:, 2]
    np.testing.assert_allclose(x, y, atol=1e-12)
    # any-hit finds a hit exactly where one exists, within the interval
    ta, fa, _ = bvh.intersect(o, d, 1e-9, any_hit=True)
    np.testing.assert_array_equal(np.isfinite(ta), hit)
    assert np.all(ta[hit] >= t[hit] - 1e-12)
    # a bounded interval: hits beyond t_max are not reported
    tb, fb, _ = bvh.intersect(o, d, 1e-9, 0.5)
    tr2, _ = brute_force(P, F, o, d, 1e-9, 0.5)
    np.testing.assert_array_equal(np.isinf(tb), np.isinf(tr2))


@pytest.mark.parametrize("name", sorted(S.BUILTIN))
def test_camera_rays_into_builtin_scenes(name):
    sc = S.builtin(name, 4000)
    P = np.concatenate([m.positions for m in sc.meshes])
    offs = np.cumsum([0] + [len(m.positions) for m in sc.meshes])[:-1]
    F = np.concatenate([m.faces + k for m, k in zip(sc.meshes, offs)])
    bvh = Bvh(P, F)
    rng = np.random.default_rng(9)
    o = np.tile(sc.camera.origin, (300, 1))
    d = (sc.camera.target - sc.camera.origin) + rng.normal(scale=0.4, size=(300, 3))
    t, f, _ = bvh.intersect(o, d)
    tr, fr = brute_force(P, F, o, d)
    np.testing.assert_allclose(t, tr, rtol=1e-12)
    assert np.isfinite(t).mean() > 0.5


def test_bad_inputs():
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    with pytest.raises(ValueError, match="faces: indices"):
        Bvh(P, [[0, 1, 3]])
    with pytest.raises(ValueError, match="positions: values must be finite"):
        Bvh(np.where(np.eye(3, dtype=bool), np.nan, P), [[0, 1, 2]])
    with pytest.raises(ValueError, match="positions: expected shape"):
        Bvh(P[:, :2], [[0, 1, 2]])
    bvh = Bvh(P, [[0, 1, 2]])
    with pytest.raises(ValueError, match="origins, dirs"):
        bvh.intersect([[0, 0, 1]], [[0, 0, np.inf]])
    t, f, _ = bvh.intersect([[0.2, 0.2, 1]], [[0, 0, -1]])
    assert f[0] == 0 and t[0] == pytest.approx(1.0)
    t, f, _ = bvh.intersect([[2, 2, 1]], [[0, 0, -1]])
    assert f[0] == -1 and np.isinf(t[0])
