"""Self-tests of the two-vertex brute-force oracle (tests/oracle/brute_force_double.py)
against closed-form / independently computed answers. Seeded and fast."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from oracle.brute_force_double import (  # noqa: E402
    _evaluate,
    _prepare,
    admissible_double,
    admissible_double_batch,
    residual_double,
    solve_double_batch,
    solve_double_bruteforce,
)

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "oracle_double.npz")


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def tri_in_plane(rng, size, z, order=None):
    """Triangle (local frame) in the plane z = const around the z axis."""
    ang = np.array([0.3, 2.4, 4.3]) + rng.uniform(-0.2, 0.2, 3)
    p = np.stack((np.cos(ang), np.sin(ang), np.zeros(3)), axis=1) * size
    p[:, :2] += rng.normal(size=2) * 0.2 * size
    p[:, 2] = z
    if order is None:
        order = rng.permutation(3)
    return p[order]


def bary(p, x):
    M = np.stack((p[1] - p[0], p[2] - p[0]), axis=1)
    return np.linalg.lstsq(M, x - p[0], rcond=None)[0]


def point(p, uv):
    return (1 - uv[0] - uv[1]) * p[0] + uv[0] * p[1] + uv[1] * p[2]


def inside(uv, tol=0.0):
    return uv[0] >= -tol and uv[1] >= -tol and 1 - uv[0] - uv[1] >= -tol


def batch(cases):
    keys = ("chain", "p", "n", "eta", "a", "b")
    return solve_double_batch(*[np.array([c[k] for c in cases]) for k in keys])


# --------------------------------------------------------------------------
def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    for chain in ("RR", "RT", "TR", "TT"):
        p = rng.normal(size=(1, 2, 3, 3))
        p[0, 1] += np.array([0.3, 0.0, 2.5])
        n = rng.normal(size=(1, 2, 3, 3)) * 0.3 + np.array([0, 0, 1.0])
        P, _ = _prepare(np.array([chain]), p, n, np.array([[1.5, 1.33]]),
                        rng.normal(size=(1, 3)) * 3, rng.normal(size=(1, 3)) * 3)
        q = np.array([[0.2, 0.3, 0.4, 0.1]])
        _, _, _, J = _evaluate(q, P, jacobian=True)
        for k in range(4):
            d = np.zeros((1, 4))
            d[0, k] = 1e-6
            fd = (_evaluate(q + d, P)[0] - _evaluate(q - d, P)[0]) / 2e-6
            np.testing.assert_allclose(J[:, :, k], fd, atol=1e-8)


def _periscope(rng):
    """Mirror 1 in z=0 facing up, mirror 2 in z=H facing down (local frame),
    then a random rigid motion; endpoints between the mirrors."""
    H = rng.uniform(0.5, 3.0)
    p1 = tri_in_plane(rng, 4.0, 0.0)
    p2 = tri_in_plane(rng, 4.0, H)
    n1 = np.tile([0, 0, 1.0], (3, 1)) * rng.uniform(0.5, 2, (3, 1))
    n2 = np.tile([0, 0, -1.0], (3, 1)) * rng.uniform(0.5, 2, (3, 1))
    a = np.r_[rng.normal(size=2) * 1.5, rng.uniform(0.05, 0.95) * H]
    b = np.r_[rng.normal(size=2) * 1.5, rng.uniform(0.05, 0.95) * H]
    # unfolded images: a across plane 1, b across plane 2; a', x1, x2, b' collinear
    a_img = a * np.array([1, 1, -1.0])
    b_img = np.r_[b[:2], 2 * H - b[2]]
    x1 = a_img + (0 - a_img[2]) / (b_img[2] - a_img[2]) * (b_img - a_img)
    x2 = a_img + (H - a_img[2]) / (b_img[2] - a_img[2]) * (b_img - a_img)
    R, t = rotation(rng), rng.normal(size=3) * 3
    tr = lambda q: q @ R.T + t  # noqa: E731
    c = dict(chain="RR", p=np.stack((tr(p1), tr(p2))), n=np.stack((n1 @ R.T, n2 @ R.T)),
             eta=np.array([1.0, 1.0]), a=tr(a), b=tr(b))
    return c, np.stack((bary(c["p"][0], tr(x1)), bary(c["p"][1], tr(x2))))


def test_periscope_matches_unfolded_images():
    rng = np.random.default_rng(1)
    cases, expect = zip(*[_periscope(rng) for _ in range(12)])
    hits = 0
    for c, e, o in zip(cases, expect, batch(cases)):
        if inside(e[0], 1e-9) and inside(e[1], 1e-9):
            hits += 1
            assert len(o["uv"]) == 1
            np.testing.assert_allclose(o["uv"][0], e, atol=1e-11)
            ok, res = admissible_double(c["chain"], c["p"], c["n"], c["eta"], c["a"], c["b"], o["uv"][0])
            assert ok and res < 1e-13
        elif not (inside(e[0], 1e-6) and inside(e[1], 1e-6)):
            assert len(o["uv"]) == 0
    assert hits >= 4


def _slab_1d(ha, H, hb, D, e1, e2):
    """Independent slab solve in the plane of incidence: with t = sin of the
    angle inside the glass, sin_a = e1 t and sin_b = e2 t (Snell at both
    faces); the horizontal displacement ha tan_a + H tan_g + hb tan_b grows
    with t: bisect it against D. Returns the offsets of x1 and x2 along the
    horizontal direction from a to b."""
    def tan(s):
        return s / np.sqrt(1 - s * s)

    lo, hi = 0.0, min(1.0, 1.0 / e1, 1.0 / e2) * (1 - 1e-15)
    for _ in range(200):
        t = 0.5 * (lo + hi)
        f = ha * tan(e1 * t) + H * tan(t) + hb * tan(e2 * t) - D
        lo, hi = (t, hi) if f < 0 else (lo, t)
    t = 0.5 * (lo + hi)
    return ha * tan(e1 * t), ha * tan(e1 * t) + H * tan(t)


@pytest.mark.parametrize("etas", [(1.5, 1.5), (1.33, 1.33), (1.5, 1.7)])
def test_flat_slab_matches_1d_snell(etas):
    rng = np.random.default_rng(int(etas[1] * 100))
    cases, expect = [], []
    for _ in range(8):
        H = rng.uniform(0.2, 2.0)
        p1 = tri_in_plane(rng, 4.0, 0.0)
        p2 = tri_in_plane(rng, 4.0, -H)
        n1 = np.tile([0, 0, 1.0], (3, 1)) * rng.uniform(0.5, 2, (3, 1))   # outside up
        n2 = np.tile([0, 0, -1.0], (3, 1)) * rng.uniform(0.5, 2, (3, 1))  # outside down
        ha, hb = rng.uniform(0.2, 3), rng.uniform(0.2, 3)
        a = np.r_[rng.normal(size=2), ha]
        b = np.r_[rng.normal(size=2), -H - hb]
        d = b[:2] - a[:2]
        D = np.linalg.norm(d)
        s1, s2 = _slab_1d(ha, H, hb, D, *etas)
        x1 = np.r_[a[:2] + s1 * d / D, 0.0]
        x2 = np.r_[a[:2] + s2 * d / D, -H]
        R, t = rotation(rng), rng.normal(size=3)
        tr = lambda q: q @ R.T + t  # noqa: E731
        c = dict(chain="TT", p=np.stack((tr(p1), tr(p2))), n=np.stack((n1 @ R.T, n2 @ R.T)),
                 eta=np.array(etas, float), a=tr(a), b=tr(b))
        cases.append(c)
        expect.append(np.stack((bary(c["p"][0], tr(x1)), bary(c["p"][1], tr(x2)))))
    hits = 0
    for c, e, o in zip(cases, expect, batch(cases)):
        if inside(e[0], 1e-9) and inside(e[1], 1e-9):
            hits += 1
            assert len(o["uv"]) == 1
            np.testing.assert_allclose(o["uv"][0], e, atol=1e-9)
            # same-index slab: the exit ray is parallel to the incident ray
            if etas[0] == etas[1]:
                x1 = point(c["p"][0], o["uv"][0][0])
                x2 = point(c["p"][1], o["uv"][0][1])
                assert np.linalg.norm(np.cross(unit(x1 - c["a"]), unit(c["b"] - x2))) < 1e-11
        elif not (inside(e[0], 1e-6) and inside(e[1], 1e-6)):
            assert len(o["uv"]) == 0
    assert hits >= 3


# ---- planted forward constructions ---------------------------------------
def _scatter(w, n, e_from, e_to, is_t):
    n = unit(n)
    if not is_t:
        return 2 * (w @ n) * n - w
    ns = n if w @ n >= 0 else -n
    tt = -(e_from / e_to) * (w - (w @ ns) * ns)
    if tt @ tt >= 1:
        return None
    return tt - np.sqrt(1 - tt @ tt) * ns


def _geo(p, n):
    g = np.cross(p[1] - p[0], p[2] - p[0])
    return unit(g if g @ n.sum(0) > 0 else -g)


def _planted(rng, chain, size):
    """Two triangles, both vertices chosen, start and end derived from the
    laws (the law is symmetric, so the start direction comes from the law at
    vertex 1 applied to the direction towards x2)."""
    while True:
        eta = np.array([rng.uniform(1.2, 1.9) if chain[k] == "T" else 1.0 for k in range(2)])
        p1 = rng.normal(size=(3, 3)) * size
        g1 = unit(np.cross(p1[1] - p1[0], p1[2] - p1[0])) * rng.choice([-1, 1])
        n1 = (g1 + rng.normal(size=(3, 3)) * 0.25) * rng.uniform(0.5, 2, (3, 1))
        lam1, lam2 = rng.dirichlet((2, 2, 2)), rng.dirichlet((2, 2, 2))
        uv1, uv2 = lam1[1:], lam2[1:]
        x1 = point(p1, uv1)
        g1 = _geo(p1, n1)
        w12 = unit(g1 * rng.choice([-1, 1]) + rng.normal(size=3) * 0.5)
        x2 = x1 + w12 * size * rng.uniform(2, 6)
        q = rng.normal(size=(3, 3)) * size
        p2 = q - point(q, uv2) + x2
        g2 = unit(np.cross(p2[1] - p2[0], p2[2] - p2[0]))
        g2 = g2 if g2 @ (x1 - x2) > 0 else -g2
        g2 = g2 * (rng.choice([-1, 1]) if chain[1] == "T" else 1)
        n2 = (g2 + rng.normal(size=(3, 3)) * 0.25) * rng.uniform(0.5, 2, (3, 1))
        g2 = _geo(p2, n2)
        s12, s21 = np.sign((x2 - p1[0]) @ g1), np.sign((x1 - p2[0]) @ g2)
        t1, t2 = chain[0] == "T", chain[1] == "T"
        sA, sB = (-s12 if t1 else s12), (-s21 if t2 else s21)
        idx = lambda k, s: eta[k] if (chain[k] == "T" and s < 0) else 1.0  # noqa: E731
        wA = _scatter(w12, point(n1, uv1), idx(0, s12), idx(0, sA), t1)
        wB = _scatter(-w12, point(n2, uv2), idx(1, s21), idx(1, sB), t2)
        if wA is None or wB is None or (wA @ g1) * sA < 1e-3 or (wB @ g2) * sB < 1e-3:
            continue
        c = dict(chain=chain, p=np.stack((p1, p2)), n=np.stack((n1, n2)), eta=eta,
                 a=x1 + wA * size * rng.uniform(1, 10), b=x2 + wB * size * rng.uniform(1, 10))
        uv = np.stack((uv1, uv2))
        if admissible_double(chain, c["p"], c["n"], c["eta"], c["a"], c["b"], uv)[0]:
            return c, uv


@pytest.mark.parametrize("chain", ["RR", "RT", "TR", "TT"])
def test_planted_forward_cases_recovered(chain):
    rng = np.random.default_rng(["RR", "RT", "TR", "TT"].index(chain) + 20)
    cases, planted = zip(*[_planted(rng, chain, 10 ** rng.uniform(-2, 1)) for _ in range(6)])
    for c, uv, o in zip(cases, planted, batch(cases)):
        d = np.linalg.norm((o["uv"] - uv).reshape(-1, 4), axis=1)
        assert d.size and d.min() < 1e-9
        ok, res = admissible_double_batch(np.full(len(o["uv"]), chain), np.repeat(c["p"][None], len(o["uv"]), 0),
                                          np.repeat(c["n"][None], len(o["uv"]), 0),
                                          np.repeat(c["eta"][None], len(o["uv"]), 0),
                                          np.repeat(c["a"][None], len(o["uv"]), 0),
                                          np.repeat(c["b"][None], len(o["uv"]), 0), o["uv"])
        assert ok.all() and res.max() < 1e-12


def test_traced_seeds_alone_find_planted_paths():
    """The traced seed sets must work on their own (no product grid, no
    refinement), with either orientation of both triangles' vertex order."""
    rng = np.random.default_rng(31)
    cases, planted = [], []
    for chain in ("RR", "RT", "TR", "TT"):
        for k in range(4):
            c, uv = _planted(rng, chain, 1.0)
            if k % 2:  # reverse vertex order of both triangles: (u, v) -> (v, u)
                c["p"] = c["p"][:, [0, 2, 1]].copy()
                c["n"] = c["n"][:, [0, 2, 1]].copy()
                uv = uv[:, ::-1].copy()
            cases.append(c)
            planted.append(uv)
    keys = ("chain", "p", "n", "eta", "a", "b")
    out = solve_double_batch(*[np.array([c[k] for c in cases]) for k in keys], product_grid=0, refine_rounds=0)
    for uv, o in zip(planted, out):
        d = np.linalg.norm((o["uv"] - uv).reshape(-1, 4), axis=1)
        assert d.size and d.min() < 1e-9


def test_tiny_triangles_far_endpoints_full_precision():
    rng = np.random.default_rng(3)
    c, uv = _planted(rng, "TR", 1e-4)
    for k in range(2):
        c["p"][k] += 50.0
    x1, x2 = point(c["p"][0], uv[0]), point(c["p"][1], uv[1])
    c["a"] = x1 + unit(c["a"] - (x1 - 50.0)) * 1e3
    c["b"] = x2 + unit(c["b"] - (x2 - 50.0)) * 7e2
    sols = solve_double_bruteforce(c["chain"], c["p"], c["n"], c["eta"], c["a"], c["b"])
    assert len(sols) == 1
    np.testing.assert_allclose(np.reshape(sols[0], (2, 2)), uv, atol=1e-9)
    assert admissible_double(c["chain"], c["p"], c["n"], c["eta"], c["a"], c["b"], sols[0])[1] < 1e-13


def test_reversed_chain_gives_the_same_paths():
    """The law is symmetric in its two directions: swapping start and end and
    the order of the triangles must give the same paths, reversed."""
    rng = np.random.default_rng(8)
    fwd, rev = [], []
    for chain in ("RT", "TR", "TT", "RR"):
        for _ in range(2):
            c, _ = _planted(rng, chain, 1.0)
            fwd.append(c)
            rev.append(dict(chain=chain[::-1], p=c["p"][::-1].copy(), n=c["n"][::-1].copy(),
                            eta=c["eta"][::-1].copy(), a=c["b"], b=c["a"]))
    for x, y in zip(batch(fwd), batch(rev)):
        assert len(x["uv"]) == len(y["uv"]) >= 1
        for s in x["uv"]:
            assert np.linalg.norm((y["uv"][:, ::-1] - s).reshape(-1, 4), axis=1).min() < 1e-9


def test_admissibility_rejections():
    rng = np.random.default_rng(6)
    c, uv = _planted(rng, "RT", 1.0)
    args = (c["chain"], c["p"], c["n"], c["eta"], c["a"], c["b"])
    ok, res = admissible_double(*args, uv)
    assert ok and res < 1e-12
    # outside either triangle
    for k, j in ((0, 0), (1, 1)):
        bad = uv.copy()
        bad[k, j] = -1e-6
        assert not admissible_double(*args, bad)[0]
    bad = uv.copy()
    bad[1] = [0.6, 0.4 + 1e-6]
    assert not admissible_double(*args, bad)[0]
    # perturbed (law violated)
    bad = uv.copy()
    bad[0, 0] += 1e-5
    ok, res = admissible_double(*args, bad)
    assert not ok and res > 1e-9
    # wrong side at vertex 1: start mirrored through plane 1 (R needs the same side)
    g1 = _geo(c["p"][0], c["n"][0])
    a_bad = c["a"] - 2 * ((c["a"] - c["p"][0][0]) @ g1) * g1
    assert not admissible_double(c["chain"], c["p"], c["n"], c["eta"], a_bad, c["b"], uv)[0]
    # wrong side at vertex 2: end mirrored through plane 2 (T needs opposite sides)
    g2 = _geo(c["p"][1], c["n"][1])
    b_bad = c["b"] - 2 * ((c["b"] - c["p"][1][0]) @ g2) * g2
    assert not admissible_double(c["chain"], c["p"], c["n"], c["eta"], c["a"], b_bad, uv)[0]
    # the same geometry read as another chain is not admissible at that path
    for other in ("RR", "TR", "TT"):
        assert not admissible_double(other, c["p"], c["n"], c["eta"] * 0 + 1.5, c["a"], c["b"], uv)[0]
    # an endpoint exactly on a triangle's plane has no side: nothing admissible
    p = np.array([[[0.0, 0, 0], [2, 0, 0], [0, 2, 0]], [[0, 0, 3.0], [0, 2, 3], [2, 0, 3]]])
    n = np.array([np.tile([0, 0, 1.0], (3, 1)), np.tile([0, 0, -1.0], (3, 1))])
    a, b = np.array([0.5, 0.5, 0.0]), np.array([0.6, 0.4, 1.0])
    assert solve_double_bruteforce("RR", p, n, [1, 1], a, b) == []
    assert not admissible_double("RR", p, n, [1, 1], a, b, [[0.25, 0.25], [0.25, 0.25]])[0]


def test_mirrored_refraction_branch_is_rejected_by_the_side_rule():
    """h = w_prev + eta w_next is also parallel to n on the mirrored branch
    (the 'refracted' ray kept on the start's side). The residual vanishes
    there, but T needs opposite sides: not admissible, and not returned."""
    p1 = np.array([[-1.0, -1, 0], [2, -1, 0], [-1, 2, 0]])
    n1 = np.tile([0, 0, 1.0], (3, 1))
    a = np.array([-1.0, 0.0, 1.0])            # 45 deg incidence at x1 = 0
    wt = -(1 / 1.5) * np.array([-np.sqrt(0.5), 0, 0])
    w_mirr = wt + np.sqrt(1 - wt @ wt) * np.array([0, 0, 1.0])
    x2 = 2.0 * w_mirr
    e1 = unit(np.cross(w_mirr, [0, 1.0, 0]))
    e2 = np.cross(w_mirr, e1)
    p2 = x2 + np.stack((e1, -0.5 * e1 + 0.8 * e2, -0.5 * e1 - 0.8 * e2))
    n2 = np.tile(-w_mirr, (3, 1))               # mirror facing x1
    b = x2 - 1.0 * w_mirr                       # normal incidence back towards x1
    p, n = np.stack((p1, p2)), np.stack((n1, n2))
    uv = np.stack((bary(p1, np.zeros(3)), bary(p2, x2)))
    assert residual_double("TR", p, n, [1.5, 1.0], a, b, uv) < 1e-14
    assert not admissible_double("TR", p, n, [1.5, 1.0], a, b, uv)[0]
    assert solve_double_bruteforce("TR", p, n, [1.5, 1.0], a, b) == []


def test_side_rules_exclude_same_geometry_as_wrong_chain():
    """A periscope path is RR; read as RT / TR / TT (any index) the same
    endpoints admit no path (each T needs its neighbours on opposite sides)."""
    rng = np.random.default_rng(9)
    c, e = _periscope(rng)
    for chain in ("RT", "TR", "TT"):
        assert solve_double_bruteforce(chain, c["p"], c["n"], [1.5, 1.5], c["a"], c["b"]) == []


@pytest.mark.parametrize("chain", ["TT", "RT"])
def test_total_internal_reflection_has_no_solution(chain):
    """Triangle 2 lies deep in the dense medium below triangle 1 with its
    normal tilted 70 deg from the vertical: every segment x1 -> x2 (within
    ~11 deg of the vertical) meets it beyond the critical angle. With an
    untilted triangle 2 the same endpoints have a path (control)."""
    rng = np.random.default_rng(4)
    p1 = tri_in_plane(rng, 0.3, 0.0)
    n1 = np.tile([0, 0, 1.0], (3, 1))
    c2 = np.array([0.0, 0.0, -3.0])
    for tilt, expect in ((70.0, 0), (0.0, 1)):
        t = np.radians(tilt)
        n2v = np.array([np.sin(t), 0.0, -np.cos(t)])       # outside of triangle 2
        e1 = unit(np.cross(n2v, [0, 1.0, 0]))
        e2 = np.cross(n2v, e1)
        ang = np.array([0.3, 2.4, 4.3])
        p2 = c2 + 0.3 * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        n2 = np.tile(n2v, (3, 1))
        # TT: start above the glass; RT: start below the mirror (inside the glass)
        a = np.array([0.0, 0.0, 2.0]) if chain == "TT" else np.array([0.0, 0.0, -1.0])
        b = c2 + 2.0 * n2v
        p, n = np.stack((p1, p2)), np.stack((n1, n2))
        # certificate on a grid: eta * sin(incidence) > 1 everywhere
        if expect == 0:
            g = np.array([[u, v] for u in np.linspace(0, 1, 11) for v in np.linspace(0, 1, 11) if u + v <= 1])
            X1 = np.array([point(p1, x) for x in g])
            X2 = np.array([point(p2, x) for x in g])
            W = unit(X1[:, None] - X2[None])
            assert (1.5 * np.linalg.norm(np.cross(W, n2v), axis=2)).min() > 1.2
        sols = solve_double_bruteforce(chain, p, n, [1.5, 1.5], a, b)
        assert len(sols) == expect, (tilt, sols)


@pytest.mark.skipif(not os.path.exists(DATA), reason="oracle_double.npz not generated")
def test_stored_dataset_is_consistent():
    with np.load(DATA) as f:
        d = {k: f[k] for k in f.files}
    N = d["chain"].shape[0]
    for ch in ("RR", "RT", "TR", "TT"):
        assert np.sum(d["chain"] == ch) >= 220
        assert np.sum(d["chain"][d["pair_case"]] == ch) >= 20
    assert np.all(d["sol_case"] >= 0) and np.all(d["sol_case"] < N)
    rng = np.random.default_rng(0)
    j = rng.choice(d["sol_case"].shape[0], min(400, d["sol_case"].shape[0]), replace=False)
    i = d["sol_case"][j]
    ok, res = admissible_double_batch(d["chain"][i], d["p"][i], d["n"][i], d["eta"][i],
                                      d["start"][i], d["end"][i], d["sol_uv"][j])
    assert ok.all() and res.max() < 1e-12
    for jj, ii in zip(j, i):
        for k in range(2):
            np.testing.assert_allclose(d["sol_point"][jj][k], point(d["p"][ii][k], d["sol_uv"][jj][k]))
    for ii, uv in zip(d["planted_case"], d["planted_uv"]):
        s = d["sol_uv"][d["sol_case"] == ii].reshape(-1, 4)
        assert np.linalg.norm(s - uv.reshape(4), axis=1).min() < 1e-6
    assert not np.isin(d["tir_case"], d["sol_case"]).any()
    for ii in d["pair_case"]:
        s = d["sol_uv"][d["sol_case"] == ii].reshape(-1, 4)
        dd = np.linalg.norm(s[:, None] - s[None], axis=2) + np.eye(len(s))
        dv = np.abs(s[:, None, 1] - s[None, :, 1]) + np.eye(len(s))
        assert np.any((dv < 1e-3) & (dd > 1e-6))


@pytest.mark.slow
def test_denser_seeds_find_nothing_new():
    """Completeness check of the default seeds on stored cases: much denser
    traced grids and product grid, no stall pruning, more iterations must
    find the same admissible roots (opt-in: -m slow)."""
    with np.load(DATA) as f:
        d = {k: f[k] for k in f.files}
    rng = np.random.default_rng(1)
    for cat in ("multi", "close_pair", "random", "normals"):
        rows = np.flatnonzero(d["category"] == cat)
        rows = rng.choice(rows, min(24, rows.size), replace=False)
        args = (d["chain"][rows], d["p"][rows], d["n"][rows], d["eta"][rows], d["start"][rows], d["end"][rows])
        fine = solve_double_batch(*args, grid=80, product_grid=16, max_iter=300, stall_check=False)
        for r, y in zip(rows, fine):
            s = d["sol_uv"][d["sol_case"] == r].reshape(-1, 4)
            assert len(s) == len(y["uv"]), (cat, r)
            for t in y["uv"].reshape(-1, 4):
                assert np.linalg.norm(s - t, axis=1).min() < 1e-8
