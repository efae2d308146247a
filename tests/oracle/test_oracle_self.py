"""Self-tests of the brute-force oracle against closed-form / independently
computed answers. Seeded and fast (a few seconds)."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from oracle.brute_force import (  # noqa: E402
    _prepare,
    _residual,
    admissible,
    solve_batch,
    solve_single_bruteforce,
)

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "oracle_single.npz")


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_plane_triangle(rng, size=4.0):
    """Large triangle (in a random plane) around the origin; returns p, ghat."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    ang = np.array([0.3, 2.4, 4.3]) + rng.uniform(-0.2, 0.2, 3)
    loc = np.stack((np.cos(ang), np.sin(ang), np.zeros(3)), axis=1) * size
    p = loc @ q.T + rng.normal(size=3)
    g = unit(np.cross(p[1] - p[0], p[2] - p[0]))
    return p, g


def bary(p, x):
    M = np.stack((p[1] - p[0], p[2] - p[0]), axis=1)
    return np.linalg.lstsq(M, x - p[0], rcond=None)[0]


def set_height(q, p0, g, h):
    """Move q along g to signed height h above the plane through p0."""
    return q + g * (h - (q - p0) @ g)


def inside(uv, tol=0.0):
    return uv[0] >= -tol and uv[1] >= -tol and 1 - uv.sum() >= -tol


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    for chain in "RT":
        p = rng.normal(size=(1, 3, 3))
        n = rng.normal(size=(1, 3, 3)) * 0.3 + unit(np.cross(p[0, 1] - p[0, 0], p[0, 2] - p[0, 0]))
        P, _, _, _ = _prepare(np.array([chain]), p, n, np.array([1.5]),
                              rng.normal(size=(1, 3)) * 3, rng.normal(size=(1, 3)) * 3)
        uv = np.array([[0.2, 0.3]])
        _, _, J = _residual(uv, P, jacobian=True)
        for k in range(2):
            d = np.zeros((1, 2))
            d[0, k] = 1e-6
            fd = (_residual(uv + d, P)[0] - _residual(uv - d, P)[0]) / 2e-6
            np.testing.assert_allclose(J[:, :, k], fd, atol=1e-8)


def test_flat_mirror_gives_mirror_image_point():
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(30):
        p, g = random_plane_triangle(rng)
        n = np.tile(g, (3, 1)) * rng.uniform(0.5, 2, (3, 1))  # flat, any lengths
        side = rng.choice([-1.0, 1.0])  # reflection on either side
        c = p.mean(axis=0)
        a = set_height(c + rng.normal(size=3) * 2, p[0], g, side * rng.uniform(0.1, 3))
        b = set_height(c + rng.normal(size=3) * 2, p[0], g, side * rng.uniform(0.1, 3))
        da, db = (a - p[0]) @ g, (b - p[0]) @ g
        b_img = b - 2 * db * g
        x = a + da / (da - (b_img - p[0]) @ g) * (b_img - a)
        uv_exp = bary(p, x)
        sols = solve_single_bruteforce("R", p, n, 1.0, a, b)
        if inside(uv_exp, 1e-9):
            hits += 1
            assert len(sols) == 1
            np.testing.assert_allclose(sols[0], uv_exp, atol=1e-11)
            ok, res = admissible("R", p, n, 1.0, a, b, *sols[0])
            assert ok and res < 1e-13
        else:
            assert sols == []
    assert hits >= 10


def _snell_point_1d(a, b, p0, g, eta_a, eta_b):
    """Independent Snell point on an infinite plane: it lies on the segment
    between the feet of a and b; bisect the monotonic sine mismatch."""
    ha, hb = abs((a - p0) @ g), abs((b - p0) @ g)
    fa, fb = a - ((a - p0) @ g) * g, b - ((b - p0) @ g) * g
    D = np.linalg.norm(fb - fa)
    lo, hi = 0.0, 1.0
    for _ in range(200):
        s = 0.5 * (lo + hi)
        f = eta_a * s * D / np.hypot(s * D, ha) - eta_b * (1 - s) * D / np.hypot((1 - s) * D, hb)
        lo, hi = (lo, s) if f > 0 else (s, hi)
    return fa + 0.5 * (lo + hi) * (fb - fa)


@pytest.mark.parametrize("eta", [1.33, 1.5, 1.9])
def test_flat_interface_gives_snell_point(eta):
    rng = np.random.default_rng(int(eta * 100))
    hits = 0
    for i in range(16):
        p, g = random_plane_triangle(rng)
        n = np.tile(g, (3, 1))
        c = p.mean(axis=0)
        sa = 1.0 if i % 2 == 0 else -1.0  # both directions through the interface
        a = set_height(c + rng.normal(size=3) * 1.5, p[0], g, sa * rng.uniform(0.2, 3))
        b = set_height(c + rng.normal(size=3) * 1.5, p[0], g, -sa * rng.uniform(0.2, 3))
        ea, eb = (1.0, eta) if sa > 0 else (eta, 1.0)
        x_exp = _snell_point_1d(a, b, p[0], g, ea, eb)
        uv_exp = bary(p, x_exp)
        sols = solve_single_bruteforce("T", p, n, eta, a, b)
        if not inside(uv_exp, 1e-9):
            assert sols == []
            continue
        hits += 1
        assert len(sols) == 1
        np.testing.assert_allclose(sols[0], uv_exp, atol=1e-9)
        u, v = sols[0]
        x = (1 - u - v) * p[0] + u * p[1] + v * p[2]
        wa, wb = unit(a - x), unit(b - x)
        sin_a = np.linalg.norm(np.cross(wa, g))
        sin_b = np.linalg.norm(np.cross(wb, g))
        assert abs(ea * sin_a - eb * sin_b) < 1e-12
        # a real refraction: tangential parts opposite, plane of incidence kept
        assert (wa - (wa @ g) * g) @ (wb - (wb @ g) * g) <= 0
        assert abs(np.cross(wa, wb) @ g) < 1e-12
    assert hits >= 6


def _plant(rng, chain, p, n, eta, uv, a_side, theta):
    x = (1 - uv.sum()) * p[0] + uv[0] * p[1] + uv[1] * p[2]
    nh = unit((1 - uv.sum()) * n[0] + uv[0] * n[1] + uv[1] * n[2])
    t = rng.normal(size=3)
    t = unit(t - nh * (t @ nh))
    ns = a_side * nh
    wa = np.cos(theta) * ns + np.sin(theta) * t
    if chain == "R":
        wb = 2 * (wa @ nh) * nh - wa
    else:
        ea, eb = (1.0, eta) if a_side > 0 else (eta, 1.0)
        s2 = ea / eb * np.sin(theta)
        wb = -s2 * t - np.sqrt(1 - s2 * s2) * ns
    return x + rng.uniform(0.5, 5) * wa, x + rng.uniform(0.5, 5) * wb


@pytest.mark.parametrize("chain", ["R", "T"])
def test_planted_forward_cases_recovered(chain):
    rng = np.random.default_rng(11 if chain == "R" else 12)
    cases = []
    while len(cases) < 40:
        size = 10 ** rng.uniform(-3, 1)
        p, g = random_plane_triangle(rng, size)
        n = np.empty((3, 3))
        for i in range(3):
            t = rng.normal(size=3)
            t = unit(t - g * (t @ g))
            ang = rng.uniform(0, 30) * np.pi / 180
            n[i] = (np.cos(ang) * g + np.sin(ang) * t) * rng.uniform(0.5, 2)
        lam = rng.dirichlet((1, 1, 1))
        if lam.min() < 1e-3:
            continue
        uv = lam[1:]
        a_side = rng.choice([-1, 1])
        cap = np.arcsin(1 / 1.5) - 0.05 if (chain == "T" and a_side < 0) else 1.3
        a, b = _plant(rng, chain, p, n, 1.5, uv, a_side, rng.uniform(0, cap))
        ok, _ = admissible(chain, p, n, 1.5, a, b, *uv)
        if ok:  # skip draws whose exit direction crossed the geometric plane
            cases.append((p, n, a, b, uv))
    out = solve_batch(np.array([chain] * len(cases)), np.array([c[0] for c in cases]),
                      np.array([c[1] for c in cases]), np.full(len(cases), 1.5),
                      np.array([c[2] for c in cases]), np.array([c[3] for c in cases]))
    for (p, n, a, b, uv), o in zip(cases, out):
        d = np.linalg.norm(o["uv"] - uv, axis=1)
        assert d.size and d.min() < 1e-9
        for s in o["uv"]:
            ok, res = admissible(chain, p, n, 1.5, a, b, *s)
            assert ok and res < 1e-12


def test_tiny_triangle_far_endpoints_full_precision():
    rng = np.random.default_rng(3)
    p, g = random_plane_triangle(rng, 1e-4)
    p += 50.0  # away from the origin too
    n = np.tile(g, (3, 1)) + rng.normal(size=(3, 3)) * 0.3
    uv = np.array([0.3, 0.25])
    a, b = _plant(rng, "R", p, n, 1.0, uv, 1, 0.6)
    x = (1 - uv.sum()) * p[0] + uv[0] * p[1] + uv[1] * p[2]
    a = x + unit(a - x) * 1e3
    b = x + unit(b - x) * 7e2
    sols = solve_single_bruteforce("R", p, n, 1.0, a, b)
    assert len(sols) == 1
    np.testing.assert_allclose(sols[0], uv, atol=1e-9)
    assert admissible("R", p, n, 1.0, a, b, *sols[0])[1] < 1e-13


def test_total_internal_reflection_has_no_solution():
    rng = np.random.default_rng(4)
    p, g = random_plane_triangle(rng, 1.0)
    n = np.tile(g, (3, 1))
    c = p.mean(axis=0)
    e = unit(np.cross(g, rng.normal(size=3)))
    # dense-side point 5 units sideways, 1 unit deep: > 78 deg incidence
    # everywhere on the triangle, far past the critical 41.8 deg of eta 1.5
    dense = c + 5 * e - 1.0 * g
    other = c + 2.0 * g
    assert solve_single_bruteforce("T", p, n, 1.5, dense, other) == []
    assert solve_single_bruteforce("T", p, n, 1.5, other, dense) == []


def test_colocated_endpoints_and_side_rules():
    rng = np.random.default_rng(6)
    p, g = random_plane_triangle(rng, 2.0)
    n = np.tile(g, (3, 1)) + rng.normal(size=(3, 3)) * 0.2
    uv = np.array([0.2, 0.5])
    x = (1 - uv.sum()) * p[0] + uv[0] * p[1] + uv[1] * p[2]
    nh = unit((1 - uv.sum()) * n[0] + uv[0] * n[1] + uv[1] * n[2])
    a = x + 3.0 * nh
    sols = solve_single_bruteforce("R", p, n, 1.0, a, a.copy())
    assert any(np.linalg.norm(np.array(s) - uv) < 1e-10 for s in sols)
    # same-side endpoints never give T; opposite sides never give R
    assert solve_single_bruteforce("T", p, n, 1.5, a, a.copy()) == []
    below = x - 3.0 * nh
    assert solve_single_bruteforce("R", p, n, 1.0, a, below) == []
    ok, _ = admissible("R", p, n, 1.0, a, below, *uv)
    assert not ok
    # admissible rejects points outside the triangle and perturbed roots
    assert not admissible("R", p, n, 1.0, a, a, -1e-6, 0.5)[0]
    assert not admissible("R", p, n, 1.0, a, a, uv[0] + 1e-4, uv[1])[0]


@pytest.mark.skipif(not os.path.exists(DATA), reason="oracle_single.npz not generated")
def test_stored_dataset_is_consistent():
    with np.load(DATA) as f:
        d = {k: f[k] for k in f.files}  # NpzFile re-reads on every access
    N = d["chain"].shape[0]
    assert N >= 2400
    assert np.all(d["sol_case"] >= 0) and np.all(d["sol_case"] < N)
    rng = np.random.default_rng(0)
    for j in rng.choice(d["sol_case"].shape[0], 200, replace=False):
        i = d["sol_case"][j]
        ok, res = admissible(d["chain"][i], d["p"][i], d["n"][i], d["eta"][i],
                             d["start"][i], d["end"][i], *d["sol_uv"][j])
        assert ok and res < 1e-12
        u, v = d["sol_uv"][j]
        np.testing.assert_allclose(d["sol_point"][j], (1 - u - v) * d["p"][i][0] + u * d["p"][i][1] + v * d["p"][i][2])
    # every planted root is among the stored solutions of its case
    for i, uv in zip(d["planted_case"], d["planted_uv"]):
        s = d["sol_uv"][d["sol_case"] == i]
        assert np.linalg.norm(s - uv, axis=1).min() < 1e-6


@pytest.mark.slow
def test_seed_grid_refinement_finds_nothing_new():
    """Completeness check of the default seed grid: a much finer grid with no
    stall pruning and more iterations must find the same roots (opt-in: -m slow)."""
    sys.path.insert(0, os.path.join(os.path.dirname(DATA)))
    import make_oracle_single as gen

    for cat, chain in [("multi", "R"), ("multi", "T"), ("random", "R"), ("refract_out", "T")]:
        rng = np.random.default_rng([7, ord(chain)])
        cs = []
        while len(cs) < 60:
            c = gen.GENERATORS[cat](rng, chain)
            if c is not None:
                cs.append(c)
        args = [np.array([c[k] for c in cs]) for k in ("chain", "p", "n", "eta", "a", "b")]
        coarse = solve_batch(*args)
        fine = solve_batch(*args, grid=100, max_iter=250, stall_check=False)
        for x, y in zip(coarse, fine):
            assert len(x["uv"]) == len(y["uv"])
            for s in y["uv"]:
                assert np.linalg.norm(x["uv"] - s, axis=1).min() < 1e-8
