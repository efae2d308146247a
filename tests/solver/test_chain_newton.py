"""Two-vertex chains: analytic periscope and glass-slab paths for both methods; the Newton
baseline (the comparison the polynomial solver is measured against) on forward-built paths,
with an independent admissibility check of everything it returns."""

import numpy as np
import pytest

import specpoly
from helpers import chain_residual, forward_chain, random_triangle


def _patch(center, normal, rng, size=0.6):
    """A small flat triangle around `center` in the plane normal to `normal` (so that Newton's
    centroid seed starts near the answer: these tests check the law and the Jacobian, the basin is
    measured elsewhere), with vertex normals `normal`, wound to agree with them."""
    t = np.cross(normal, [0.3, 0.7, 0.1])
    t /= np.linalg.norm(t)
    s = np.cross(normal, t)
    ang = rng.uniform(0, 2 * np.pi) + np.array([0, 2.1, 4.2])
    p = center + size * (np.cos(ang)[:, None] * t + np.sin(ang)[:, None] * s)
    if np.cross(p[1] - p[0], p[2] - p[0]) @ normal < 0:
        p = p[[0, 2, 1]]
    return p, np.tile(normal, (3, 1))


@pytest.mark.parametrize("method", ["polynomial", "newton"])
def test_parallel_mirrors_unfold(method):
    # bottom mirror z = 0 facing up, top mirror z = 1 facing down
    rng = np.random.default_rng(4)
    for _ in range(50):
        a = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.1, 0.9)]
        b = np.r_[rng.uniform(-1, 1, 2) + [2, 0], rng.uniform(0.1, 0.9)]
        # unfold: image of b across the top plane, then across the bottom plane
        b1 = b * [1, 1, -1] + [0, 0, 2]
        b2 = b1 * [1, 1, -1]
        x1 = a + (a[2] / (a[2] - b2[2])) * (b2 - a)
        x2 = x1 + ((1 - x1[2]) / (b1[2] - x1[2])) * (b1 - x1)
        p1, n1 = _patch(x1 + [0.05, -0.03, 0], np.array([0, 0, 1.0]), rng)
        p2, n2 = _patch(x2 + [-0.04, 0.02, 0], np.array([0, 0, -1.0]), rng)
        paths = specpoly.solve("RR", [specpoly.Triangle(p1, n1), specpoly.Triangle(p2, n2)], a, b, method=method)
        assert len(paths) == 1
        np.testing.assert_allclose(paths[0].points, [x1, x2], atol=1e-10)


def _slab_exit(a, b, eta, top=0.0, bottom=-1.0):
    """Entry and exit points of the straight-through path a -> slab -> b (a above, b below), from
    an independent 1D solve: the horizontal travel h_a tan(t) + d tan(t_g) + h_b tan(t) must
    equal the horizontal distance, with sin t = eta sin t_g."""
    ha, hb, d = a[2] - top, bottom - b[2], top - bottom
    horiz = b[:2] - a[:2]
    dist = np.linalg.norm(horiz)
    lo, hi = 0.0, np.pi / 2 - 1e-12
    for _ in range(200):
        t = 0.5 * (lo + hi)
        tg = np.arcsin(np.sin(t) / eta)
        if (ha + hb) * np.tan(t) + d * np.tan(tg) > dist:
            hi = t
        else:
            lo = t
    t = 0.5 * (lo + hi)
    tg = np.arcsin(np.sin(t) / eta)
    u = horiz / dist
    x1 = np.r_[a[:2] + u * ha * np.tan(t), top]
    x2 = np.r_[x1[:2] + u * d * np.tan(tg), bottom]
    return x1, x2


@pytest.mark.parametrize("method", ["polynomial", "newton"])
def test_glass_slab(method):
    eta = 1.5
    rng = np.random.default_rng(6)
    for _ in range(50):
        a = np.r_[rng.uniform(-1, 1, 2), rng.uniform(0.2, 2)]
        b = np.r_[rng.uniform(-1, 1, 2) + [1, 0.5], -1 - rng.uniform(0.2, 2)]
        x1, x2 = _slab_exit(a, b, eta)
        # top face: outside up, inside (glass) below; bottom face: outside down, glass above
        p1, n1 = _patch(x1 + [0.03, 0.02, 0], np.array([0, 0, 1.0]), rng)
        p2, n2 = _patch(x2 + [-0.02, 0.04, 0], np.array([0, 0, -1.0]), rng)
        tris = [specpoly.Triangle(p1, n1, eta), specpoly.Triangle(p2, n2, eta)]
        paths = specpoly.solve("TT", tris, a, b, method=method)
        assert len(paths) == 1
        np.testing.assert_allclose(paths[0].points, [x1, x2], atol=1e-9)


@pytest.mark.parametrize("chain", ["RR", "RT", "TR", "TT"])
def test_forward_chains_and_independent_check(chain):
    rng = np.random.default_rng(sum(map(ord, chain)))
    eta = np.array([1.5, 1.33])
    rows = []
    while len(rows) < 200:
        p1, n1 = random_triangle(rng, size=1.0, tilt=0.05)
        p2, n2 = random_triangle(rng, size=1.0, tilt=0.05, center=rng.normal(size=3) * 2)
        P, N = np.array([p1, p2]), np.array([n1, n2])
        out = forward_chain(rng, P, N, chain, eta)
        if out is not None:
            rows.append((P, N, *out))
    P = np.array([r[0] for r in rows])
    N = np.array([r[1] for r in rows])
    A = np.array([r[2] for r in rows])
    B = np.array([r[3] for r in rows])
    UV = np.array([r[4] for r in rows])
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = 9
    cfg.newton_iterations = 20
    res = specpoly.solve_batch(chain, P, N, A, B, eta=np.tile(eta, (len(rows), 1)), method="newton", config=cfg)
    assert res.uv.shape[1:] == (2, 2) and res.points.shape[1:] == (2, 3)
    for q, uv, r in zip(res.query, res.uv, res.residual):
        assert r <= 1e-9
        assert chain_residual(P[q], N[q], eta, chain, A[q], B[q], uv) < 1e-9
    found = np.zeros(len(rows), bool)
    for q, uv in zip(res.query, res.uv):
        found[q] |= np.abs(uv - UV[q]).max() < 1e-7
    # smooth, nearly flat pairs: Newton from a 9 x 9 seed grid finds most planted paths (86-100%
    # measured); it has no completeness guarantee, which the polynomial solver has
    assert found.mean() > 0.75, found.mean()


def test_chain_errors():
    t = specpoly.Triangle([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, 1.5)
    with pytest.raises(NotImplementedError, match="up to two vertices"):
        specpoly.solve("TRT", [t, t, t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(NotImplementedError):
        specpoly.solve("RRR", [t, t, t], [0, 0, 1], [0, 0, 2], method="newton")
    with pytest.raises(ValueError, match="triangles: chain 'RT' needs 2"):
        specpoly.solve("RT", [t], [0, 0, 1], [0, 0, 2], method="newton")
