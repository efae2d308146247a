"""Generate tests/data/oracle_single.npz: single-vertex specular cases solved by
the brute-force oracle (tests/oracle/brute_force.py).

Run from anywhere:  python3 tests/data/make_oracle_single.py [--workers 2]

Every category has its own seed (SEEDS below) and each (category, chain) job
draws from its own generator, so the output does not depend on the number of
worker processes. Forward-constructed ("planted") cases must be recovered by
the oracle; total-internal-reflection cases must have no solution. Both are
asserted at the end, after the summary table is printed.

Draws whose answer is ambiguous for a comparison between solvers are
rejected and redrawn (counted in the summary):
  * a root (converged, side condition ok, inside or outside) within 1e-7 of a
    triangle edge in barycentric distance -- whether it counts depends on a
    solver's inside tolerance;
  * two roots closer than 1e-4 in (u, v) near the triangle -- a near-fold
    (caustic) pair, where solvers legitimately disagree on the count.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import Counter
from multiprocessing import Pool

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))  # tests/, as conftest.py does
from oracle.brute_force import admissible, solve_batch  # noqa: E402

OUT_PATH = os.path.join(HERE, "oracle_single.npz")

CATEGORIES = [
    "glint", "caustic", "multi", "edge", "grazing",
    "refract_in", "refract_out", "scale", "degenerate", "random",
]
SEEDS = {
    "glint": 1001, "caustic": 1002, "multi": 1003, "edge": 1004, "grazing": 1005,
    "refract_in": 1006, "refract_out": 1007, "scale": 1008, "degenerate": 1009,
    "random": 1010, "shading_side": 1011, "fold": 1012,
}
# Written to oracle_single_audit.npz by --audit (the classes independent checks found missing;
# the default run's file keeps the categories above).
AUDIT_TARGETS = {"shading_side": {"R": 200, "T": 200}, "fold": {"R": 100, "T": 100}}
FOLD_PAIR = (1e-6, 1e-3)  # a fold case keeps a pair of solutions this far apart in (u, v)
AUDIT_PATH = os.path.join(HERE, "oracle_single_audit.npz")
# cases per (category, chain); refraction categories are T only.
TARGETS = {
    "glint": {"R": 130, "T": 130},
    "caustic": {"R": 130, "T": 130},
    "multi": {"R": 160, "T": 110},
    "edge": {"R": 130, "T": 130},
    "grazing": {"R": 130, "T": 130},
    "refract_in": {"T": 260},
    "refract_out": {"T": 260},
    "scale": {"R": 130, "T": 130},
    "degenerate": {"R": 140, "T": 120},
    "random": {"R": 130, "T": 130},
}

PLANT_MATCH_TOL = 1e-6   # planted root must be found this close in (u, v)
AMBIG_EDGE = 1e-7
AMBIG_PAIR = 1e-4
DEG = np.pi / 180.0


# --------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------
def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_unit(rng):
    return unit(rng.normal(size=3))


def random_tangent(rng, nrm):
    """Random unit vector perpendicular to nrm."""
    t = rng.normal(size=3)
    t -= nrm * (t @ nrm) / (nrm @ nrm)
    return unit(t)


def log_uniform(rng, lo, hi):
    return 10.0 ** rng.uniform(np.log10(lo), np.log10(hi))


def bary_point(p, uv):
    u, v = uv
    return (1 - u - v) * p[0] + u * p[1] + v * p[2]


def interp_normal(n, uv):
    u, v = uv
    return (1 - u - v) * n[0] + u * n[1] + v * n[2]


def geo_normal(p, n):
    """Unit geometric normal, oriented by the vertex normals (the convention)."""
    g = np.cross(p[1] - p[0], p[2] - p[0])
    if g @ n.sum(axis=0) < 0:
        g = -g
    return unit(g)


def rand_triangle(rng, size, center=None, min_angle=20.0):
    """Random non-sliver triangle of circumradius ~size in a random plane.

    Returns (p, ghat) with ghat = unit((p1-p0) x (p2-p0)).
    """
    while True:
        ang = np.sort(rng.uniform(0, 2 * np.pi, 3))
        rad = rng.uniform(0.6, 1.0, 3)
        q = np.stack((rad * np.cos(ang), rad * np.sin(ang), np.zeros(3)), axis=1)
        ok = True
        for i in range(3):
            e1 = q[(i + 1) % 3] - q[i]
            e2 = q[(i + 2) % 3] - q[i]
            c = e1 @ e2 / np.linalg.norm(e1) / np.linalg.norm(e2)
            if np.arccos(np.clip(c, -1, 1)) < min_angle * DEG:
                ok = False
        if ok:
            break
    R = random_rotation(rng)
    c = rng.normal(size=3) if center is None else center
    p = c + size * q @ R.T
    return p, unit(np.cross(p[1] - p[0], p[2] - p[0]))


def tilted_normals(rng, g, tmax, tmin=0.0, lengths=(0.5, 2.0)):
    """Vertex normals tilted from g by angles in [tmin, tmax] (radians) in
    random directions, with random lengths (the interpolation is unnormalized,
    so lengths matter)."""
    n = np.empty((3, 3))
    for i in range(3):
        t = rng.uniform(tmin, tmax)
        n[i] = np.cos(t) * g + np.sin(t) * random_tangent(rng, g)
        n[i] *= rng.uniform(*lengths)
    return n


def rand_uv(rng, margin=0.02):
    while True:
        lam = rng.dirichlet((1.0, 1.0, 1.0))
        if lam.min() >= margin:
            return np.array([lam[1], lam[2]])


def barycentric_of(p, x):
    M = np.stack((p[1] - p[0], p[2] - p[0]), axis=1)
    uv, *_ = np.linalg.lstsq(M, x - p[0], rcond=None)
    return uv


def pick_eta(rng):
    r = rng.uniform()
    if r < 0.25:
        return 1.33
    if r < 0.5:
        return 1.5
    return float(rng.uniform(1.1, 2.0))


def plant_dirs(rng, chain, eta, nh, g, theta, a_side):
    """Directions (w_prev, w_next) leaving x that satisfy the law exactly.

    nh: unit shading normal, g: unit geometric normal (oriented), theta: angle
    of w_prev from the shading normal on a's side, a_side: +1 (outside) or -1.
    Returns None on total internal reflection or when a direction lands on
    the wrong geometric side (possible when nh and g differ).
    """
    if nh @ g <= 0:
        return None
    ns = a_side * nh
    t = random_tangent(rng, nh)
    wa = np.cos(theta) * ns + np.sin(theta) * t
    if chain == "R":
        wb = 2.0 * (wa @ nh) * nh - wa
        want_b = a_side
    else:
        ea, eb = (1.0, eta) if a_side > 0 else (eta, 1.0)
        s2 = ea / eb * np.sin(theta)
        if s2 >= 1.0:
            return None
        wb = -s2 * t - np.sqrt(1.0 - s2 * s2) * ns
        want_b = -a_side
    if (wa @ g) * a_side <= 1e-9 or (wb @ g) * want_b <= 1e-9:
        return None
    return wa, wb


def case(chain, p, n, eta, a, b, planted=None, sub="", expect_none=False):
    return dict(
        chain=chain, p=np.array(p, float), n=np.array(n, float),
        eta=float(eta) if chain == "T" else 1.0, a=np.array(a, float),
        b=np.array(b, float), planted=None if planted is None else np.array(planted, float),
        sub=sub, expect_none=expect_none,
    )


def forward(rng, chain, p, n, eta, uv, theta, a_side, d_a, d_b, sub):
    """Forward-constructed case with planted solution uv (None if not possible)."""
    x = bary_point(p, uv)
    g = geo_normal(p, n)
    nh = unit(interp_normal(n, uv))
    dirs = plant_dirs(rng, chain, eta, nh, g, theta, a_side)
    if dirs is None:
        return None
    wa, wb = dirs
    return case(chain, p, n, eta, x + d_a * wa, x + d_b * wb, planted=uv, sub=sub)


def random_side(rng, p_out=0.75):
    return 1 if rng.uniform() < p_out else -1


def max_theta(chain, eta, a_side, cap):
    """Largest incidence angle that does not give total internal reflection."""
    if chain == "T" and a_side < 0:
        return min(cap, np.arcsin(1.0 / eta) - 1e-3)
    return cap


# --------------------------------------------------------------------------
# categories: each returns a case dict, or None to skip the draw
# --------------------------------------------------------------------------
def gen_glint(rng, chain):
    size = log_uniform(rng, 1e-4, 1e-2)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 38 * DEG, tmin=10 * DEG)
    eta = pick_eta(rng)
    a_side = random_side(rng)
    theta = rng.uniform(0, max_theta(chain, eta, a_side, 80 * DEG))
    return forward(rng, chain, p, n, eta, rand_uv(rng), theta, a_side,
                   log_uniform(rng, 0.1, 1e3), log_uniform(rng, 0.1, 1e3), "glint")


def gen_caustic(rng, chain):
    size = rng.uniform(1, 10)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 5 * DEG)
    eta = pick_eta(rng)
    g = geo_normal(p, n)
    if rng.uniform() < 0.5:
        a_side = random_side(rng)
        theta = rng.uniform(0, max_theta(chain, eta, a_side, 75 * DEG))
        return forward(rng, chain, p, n, eta, rand_uv(rng), theta, a_side,
                       rng.uniform(1, 20), rng.uniform(1, 20), "planted")
    # free endpoints above / below the triangle: usually one solution near the
    # (distorted) mirror / Snell point, sometimes none.
    c = p.mean(axis=0)
    sa = random_side(rng)
    sb = sa if chain == "R" else -sa

    def endpoint(side):
        off = random_tangent(rng, g) * rng.uniform(0, 1.2 * size)
        return c + off + side * g * rng.uniform(1, 20)

    return case(chain, p, n, eta, endpoint(sa), endpoint(sb), sub="free")


def _curved_field(rng, p_local, sign, kr, aniso=0.3):
    """Affine normal field n = (M x, 1) (paraboloid-like) in the local frame
    where the triangle lies in z=0. sign=-1: concave (normals converge above)."""
    k1 = rng.uniform(*kr)
    k2 = k1 * rng.uniform(1 - aniso, 1 + aniso)
    th = rng.uniform(0, np.pi)
    Rm = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    M = sign * Rm @ np.diag([k1, k2]) @ Rm.T
    n = np.zeros((3, 3))
    n[:, 2] = 1.0
    n[:, :2] = p_local[:, :2] @ M.T
    return n * rng.uniform(0.8, 1.25, (3, 1)), k1


def gen_multi(rng, chain):
    """Strongly curved triangles with endpoints in their focal regions; the
    caller keeps only draws with >= 2 solutions. Parameters come from a scan
    of which placements give 2-3 solutions most often."""
    ang = np.array([0, 2 * np.pi / 3, 4 * np.pi / 3]) + rng.uniform(-0.4, 0.4, 3)
    pl = np.stack((np.cos(ang), np.sin(ang), np.zeros(3)), axis=1)
    eta = pick_eta(rng)
    if chain == "R":
        if rng.uniform() < 0.5:
            # both endpoints near the centre of curvature of a concave mirror
            n, k = _curved_field(rng, pl, -1, (1.5, 2.2))
            H = rng.uniform(0.95, 1.05) / k
            c = np.array([0, 0, H])
            a = c + rng.normal(size=3) * 0.05 * H
            b = c + rng.normal(size=3) * 0.05 * H
            sub = "concave_centre"
        else:
            # endpoints either side of the axis, close to the mirror: the
            # axial root plus a symmetric pair (3 solutions) is common here
            n, k = _curved_field(rng, pl, -1, (0.5, 1.0), aniso=0.2)
            s = rng.uniform(0.1, 0.4) / k
            disc = 1 - 4 * k * k * s * s
            if disc <= 0:
                return None
            H = (1 - np.sqrt(disc)) / (2 * k) * (1 + rng.uniform(-0.3, 0.0))
            phi = rng.uniform(0, 2 * np.pi)
            d = np.array([np.cos(phi), np.sin(phi), 0])
            c = np.r_[rng.normal(size=2) * 0.1, H]
            a = c + s * d + rng.normal(size=3) * 0.02 * H
            b = c - s * d + rng.normal(size=3) * 0.02 * H
            sub = "concave_near"
        if a[2] <= 0 or b[2] <= 0:
            return None
    else:
        # convex interface focusing light from a (above) to beyond the focus
        # inside, where several refracted paths reach b
        n, k = _curved_field(rng, pl, +1, (1.5, 2.2))
        a = np.r_[rng.normal(size=2) * 0.1, rng.uniform(0.5, 1.5)]
        b = np.r_[rng.normal(size=2) * 0.1, -rng.uniform(3, 30) / k]
        sub = "convex_lens"
    if chain == "R" and rng.uniform() < 0.3:
        # same geometry as an inside reflection: flip the normals (and so the
        # orientation of g), both endpoints are then on the inside
        n = -n
        sub += "_inside"
    if chain == "T" and rng.uniform() < 0.5:
        a, b = b, a
        sub += "_out"
    # random rigid motion and scale (applied to world coordinates)
    R = random_rotation(rng)
    s = log_uniform(rng, 0.3, 3)
    t = rng.normal(size=3) * 2
    tr = lambda q: s * q @ R.T + t  # noqa: E731
    return case(chain, tr(pl), n @ R.T, eta, tr(a), tr(b), sub=sub)


def gen_edge(rng, chain):
    size = log_uniform(rng, 0.1, 10)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 20 * DEG)
    eta = pick_eta(rng)
    lam = np.empty(3)
    if rng.uniform() < 0.7:
        i = rng.integers(3)
        d = log_uniform(rng, 1e-4, 1e-3)
        f = rng.uniform(0.05, 0.95)
        lam[i] = d
        lam[(i + 1) % 3] = (1 - d) * f
        lam[(i + 2) % 3] = (1 - d) * (1 - f)
        sub = "near_edge"
    else:
        i = rng.integers(3)
        d1, d2 = log_uniform(rng, 1e-4, 1e-3), log_uniform(rng, 1e-4, 1e-3)
        lam[(i + 1) % 3] = d1
        lam[(i + 2) % 3] = d2
        lam[i] = 1 - d1 - d2
        sub = "near_vertex"
    uv = lam[1:]
    a_side = random_side(rng)
    theta = rng.uniform(0, max_theta(chain, eta, a_side, 80 * DEG))
    return forward(rng, chain, p, n, eta, uv, theta, a_side,
                   size * log_uniform(rng, 0.5, 50), size * log_uniform(rng, 0.5, 50), sub)


def gen_grazing(rng, chain):
    size = log_uniform(rng, 0.1, 10)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 8 * DEG)
    eta = pick_eta(rng)
    theta = rng.uniform(75 * DEG, 89 * DEG)
    d_a, d_b = size * log_uniform(rng, 0.5, 20), size * log_uniform(rng, 0.5, 20)
    if chain == "R":
        return forward(rng, chain, p, n, eta, rand_uv(rng), theta, random_side(rng),
                       d_a, d_b, "grazing_R")
    # grazing incidence from the outside; the law is symmetric in a and b, so
    # swapping gives a grazing exit (leaving the dense side near critical)
    c = forward(rng, chain, p, n, eta, rand_uv(rng), theta, +1, d_a, d_b, "graze_in")
    if c is not None and rng.uniform() < 0.5:
        c["a"], c["b"] = c["b"], c["a"]
        c["sub"] = "graze_out"
    return c


def _tir_case(rng, chain, eta, dense_is_a):
    """Dense-side endpoint placed so that every point of the (almost flat)
    triangle is seen beyond the critical angle: no T solution may exist,
    since eta*sin(theta_dense) = sin(theta_other) <= 1 is necessary."""
    size = log_uniform(rng, 0.3, 3)
    p, g0 = rand_triangle(rng, size)
    tilt = 1 * DEG
    n = tilted_normals(rng, g0, tilt)
    g = geo_normal(p, n)
    c = p.mean(axis=0)
    R = np.max(np.linalg.norm(p - c, axis=1))
    theta = np.arcsin(1.0 / eta) + tilt + rng.uniform(2, 15) * DEG
    e = random_tangent(rng, g)
    D = R + size * rng.uniform(0.2, 2.0)
    depth = (D - R) / np.tan(theta)
    dense = c + D * e - depth * g
    other = c + random_tangent(rng, g) * rng.uniform(0, size) + g * size * rng.uniform(0.5, 5)
    # numerical confirmation of the margin on a dense grid
    t = np.linspace(0, 1, 41)
    uu, vv = np.meshgrid(t, t)
    m = uu + vv <= 1
    uu, vv = uu[m], vv[m]
    X = (1 - uu - vv)[:, None] * p[0] + uu[:, None] * p[1] + vv[:, None] * p[2]
    N = unit((1 - uu - vv)[:, None] * n[0] + uu[:, None] * n[1] + vv[:, None] * n[2])
    W = unit(dense - X)
    sin_t = np.linalg.norm(np.cross(W, N), axis=1)
    if np.min(eta * sin_t) < 1.02:
        return None
    a, b = (dense, other) if dense_is_a else (other, dense)
    return case(chain, p, n, eta, a, b, sub="tir", expect_none=True)


def _free_refract(rng, chain, eta, a_side):
    size = log_uniform(rng, 0.3, 3)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 25 * DEG)
    g = geo_normal(p, n)
    c = p.mean(axis=0)

    def endpoint(side):
        return c + random_tangent(rng, g) * rng.uniform(0, 2 * size) + side * g * size * rng.uniform(0.3, 5)

    return case(chain, p, n, eta, endpoint(a_side), endpoint(-a_side), sub="free")


def gen_refract_in(rng, chain):
    eta = pick_eta(rng)
    r = rng.uniform()
    if r < 0.15:
        return _tir_case(rng, chain, eta, dense_is_a=False)
    if r < 0.3:
        return _free_refract(rng, chain, eta, +1)
    size = log_uniform(rng, 0.3, 3)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 25 * DEG)
    theta = rng.uniform(0, 85 * DEG)
    return forward(rng, chain, p, n, eta, rand_uv(rng), theta, +1,
                   size * log_uniform(rng, 0.3, 30), size * log_uniform(rng, 0.3, 30), "planted")


def gen_refract_out(rng, chain):
    eta = pick_eta(rng)
    r = rng.uniform()
    if r < 0.25:
        return _tir_case(rng, chain, eta, dense_is_a=True)
    if r < 0.35:
        return _free_refract(rng, chain, eta, -1)
    size = log_uniform(rng, 0.3, 3)
    p, g = rand_triangle(rng, size)
    crit = np.arcsin(1.0 / eta)
    if r < 0.65:
        # just below the critical angle: the exit ray is nearly grazing, so
        # the normals must be nearly flat for b to stay on the outside
        tilt = 0.0 if rng.uniform() < 0.3 else 0.3 * DEG
        n = tilted_normals(rng, g, tilt)
        theta = crit - log_uniform(rng, 1e-4, 1e-1)
        sub = "near_critical"
    else:
        n = tilted_normals(rng, g, 25 * DEG)
        theta = rng.uniform(0, crit - 1e-2)
        sub = "planted"
    return forward(rng, chain, p, n, eta, rand_uv(rng), theta, -1,
                   size * log_uniform(rng, 0.3, 30), size * log_uniform(rng, 0.3, 30), sub)


def gen_scale(rng, chain):
    eta = pick_eta(rng)
    a_side = random_side(rng)
    theta = rng.uniform(0, max_theta(chain, eta, a_side, 80 * DEG))
    if rng.uniform() < 0.5:
        # unit configuration, then the whole scene scaled by s and moved
        p, g = rand_triangle(rng, 1.0, center=np.zeros(3))
        n = tilted_normals(rng, g, 20 * DEG)
        uv = rand_uv(rng)
        x = bary_point(p, uv)
        dirs = plant_dirs(rng, chain, eta, unit(interp_normal(n, uv)), geo_normal(p, n), theta, a_side)
        if dirs is None:
            return None
        a = x + rng.uniform(0.5, 10) * dirs[0]
        b = x + rng.uniform(0.5, 10) * dirs[1]
        s = log_uniform(rng, 1e-4, 1e3)
        t = rng.normal(size=3) * 5 * s
        return case(chain, s * p + t, n, eta, s * a + t, s * b + t, planted=uv, sub="scaled")
    # tiny triangle, far endpoints
    p, g = rand_triangle(rng, 1e-4 * rng.uniform(0.5, 2))
    n = tilted_normals(rng, g, 20 * DEG)
    return forward(rng, chain, p, n, eta, rand_uv(rng), theta, a_side,
                   log_uniform(rng, 5e2, 2e3), log_uniform(rng, 5e2, 2e3), "tiny_far")


def gen_degenerate(rng, chain):
    subs = ["same_coord", "axis_aligned", "edge_parallel", "normal_line", "near_parallel"]
    if chain == "R":
        subs.append("colocated")
    sub = subs[rng.integers(len(subs))]
    eta = pick_eta(rng)
    size = log_uniform(rng, 0.3, 3)

    if sub == "same_coord":
        # a and b share one world coordinate exactly
        p, g = rand_triangle(rng, size)
        n = tilted_normals(rng, g, 15 * DEG)
        uv = rand_uv(rng)
        x = bary_point(p, uv)
        a_side = random_side(rng)
        for _ in range(50):
            theta = rng.uniform(0, max_theta(chain, eta, a_side, 75 * DEG))
            dirs = plant_dirs(rng, chain, eta, unit(interp_normal(n, uv)), geo_normal(p, n), theta, a_side)
            if dirs is None:
                continue
            wa, wb = dirs
            k = rng.integers(3)
            d_a = size * rng.uniform(0.5, 10)
            if abs(wb[k]) < 1e-3:
                continue
            d_b = d_a * wa[k] / wb[k]
            if not (0.2 * size < d_b < 50 * size):
                continue
            a = x + d_a * wa
            b = x + d_b * wb
            b[k] = a[k]
            return case(chain, p, n, eta, a, b, planted=uv, sub=sub)
        return None

    if sub == "axis_aligned":
        # triangle in z = 0 with exactly representable coordinates and flat
        # normals (0,0,1); a, b share z (R) or x (both chains)
        while True:
            q = rng.integers(-8, 9, size=(3, 2)) * 0.25
            e1, e2 = q[1] - q[0], q[2] - q[0]
            if abs(e1[0] * e2[1] - e1[1] * e2[0]) > 1.0:
                break
        p = np.c_[q, np.zeros(3)]
        n = np.tile([0.0, 0.0, 1.0], (3, 1)) * rng.uniform(0.5, 2, (3, 1))
        uv = rand_uv(rng, margin=0.05)
        x = bary_point(p, uv)
        if chain == "R" and rng.uniform() < 0.5:
            dx, dy, h = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.3, 4)
            sgn = random_side(rng)
            a = x + np.array([dx, dy, sgn * h])
            b = x + np.array([-dx, -dy, sgn * h])
            return case(chain, p, n, eta, a, b, planted=uv, sub="axis_same_z")
        a_side = random_side(rng)
        theta = rng.uniform(0, max_theta(chain, eta, a_side, 75 * DEG))
        zn = np.array([0.0, 0.0, 1.0])
        ns = a_side * zn
        wa = np.array([0.0, np.sin(theta), 0.0]) + np.cos(theta) * ns
        if chain == "R":
            wb = np.array([0.0, -np.sin(theta), 0.0]) + np.cos(theta) * ns
        else:
            ea, eb = (1.0, eta) if a_side > 0 else (eta, 1.0)
            s2 = ea / eb * np.sin(theta)
            wb = np.array([0.0, -s2, 0.0]) - np.sqrt(1 - s2 * s2) * ns
        a = x + rng.uniform(0.5, 5) * wa
        b = x + rng.uniform(0.5, 5) * wb
        a[0] = b[0] = x[0]
        return case(chain, p, n, eta, a, b, planted=uv, sub="axis_same_x")

    if sub == "edge_parallel":
        # constant (possibly tilted) shading normal; one triangle edge is
        # parallel to the projection of b - a onto the plane
        R = random_rotation(rng)
        g = R[:, 2]
        tilt = rng.uniform(0, 20 * DEG)
        nt = np.cos(tilt) * g + np.sin(tilt) * random_tangent(rng, g)
        x = rng.normal(size=3)
        a_side = random_side(rng)
        theta = rng.uniform(5 * DEG, max_theta(chain, eta, a_side, 75 * DEG))
        dirs = plant_dirs(rng, chain, eta, nt, g, theta, a_side)
        if dirs is None:
            return None
        a = x + size * rng.uniform(0.5, 10) * dirs[0]
        b = x + size * rng.uniform(0.5, 10) * dirs[1]
        d = (b - a) - g * ((b - a) @ g)
        if np.linalg.norm(d) < 1e-3 * size:
            return None
        d = unit(d)
        z = np.cross(g, d)
        ell = size
        al, be = rng.uniform(0.2, 0.8) * ell, rng.uniform(0.1, 0.5) * ell
        de, ga = rng.uniform(0.3, 1.0) * ell, rng.uniform(-0.5, 0.5) * ell
        v0 = x - al * d - be * z
        v1 = x + (ell - al) * d - be * z
        v2 = x + ga * d + de * z
        k = rng.integers(3)  # which edge (k, k+1) carries the direction d
        p = np.roll(np.stack((v0, v1, v2)), k, axis=0)
        n = np.tile(nt, (3, 1)) * rng.uniform(0.5, 2, (3, 1))
        uv = barycentric_of(p, x)
        lam = np.r_[1 - uv.sum(), uv]
        if lam.min() < 0.02:
            return None
        return case(chain, p, n, eta, a, b, planted=uv, sub=sub)

    if sub == "normal_line":
        # flat shading (all normals parallel) and a, b on the normal line
        p, g = rand_triangle(rng, size)
        if rng.uniform() < 0.3:
            nt = g
        else:
            tilt = rng.uniform(0, 20 * DEG)
            nt = np.cos(tilt) * g + np.sin(tilt) * random_tangent(rng, g)
        n = np.tile(nt, (3, 1)) * rng.uniform(0.5, 2, (3, 1))
        uv = rand_uv(rng)
        x = bary_point(p, uv)
        s1 = size * rng.uniform(0.3, 10)
        s2 = size * rng.uniform(0.3, 10)
        side = random_side(rng, 0.5)
        a = x + side * s1 * nt
        b = x + side * s2 * nt if chain == "R" else x - side * s2 * nt
        return case(chain, p, n, eta, a, b, planted=uv, sub=sub)

    if sub == "colocated":
        # R with a == b exactly (camera at the light): normal incidence
        p, g = rand_triangle(rng, size)
        n = tilted_normals(rng, g, 30 * DEG)
        uv = rand_uv(rng)
        nh = unit(interp_normal(n, uv))
        a = bary_point(p, uv) + random_side(rng) * size * rng.uniform(0.3, 10) * nh
        return case(chain, p, n, eta, a, a.copy(), planted=uv, sub=sub)

    # near_parallel: vertex normals within ~1e-6 rad of each other
    p, g = rand_triangle(rng, size)
    tl = log_uniform(rng, 3e-7, 3e-6)
    n = tilted_normals(rng, g, tl, tmin=0.5 * tl, lengths=(1.0, 1.0))
    a_side = random_side(rng)
    theta = rng.uniform(0, max_theta(chain, eta, a_side, 80 * DEG))
    return forward(rng, chain, p, n, eta, rand_uv(rng), theta, a_side,
                   size * rng.uniform(0.5, 10), size * rng.uniform(0.5, 10), sub)


def gen_random(rng, chain):
    size = log_uniform(rng, 0.1, 10)
    p, g = rand_triangle(rng, size)
    n = tilted_normals(rng, g, 45 * DEG)
    c = p.mean(axis=0)
    a = c + rng.uniform(-3, 3, 3) * size
    b = c + rng.uniform(-3, 3, 3) * size
    return case(chain, p, n, pick_eta(rng), a, b, sub="random")


def gen_shading_side(rng, chain):
    """A planted path whose shading side disagrees with its geometric side: for T, both
    directions on one side of the shading plane (the law's other root) while on opposite
    geometric sides; for R, both behind the shading plane while in front of the geometric one,
    which needs n . g < 0 at the vertex (for n . g > 0, w_b . g = 2 (w_a . n)(n . g) - w_a . g
    has the sign of w_a . n): one normal along g, two tilted 100-150 degrees."""
    size = log_uniform(rng, 1e-2, 1.0)
    p, g = rand_triangle(rng, size)
    if chain == "T":
        n = tilted_normals(rng, g, 88 * DEG, 40 * DEG)
    else:
        n = tilted_normals(rng, g, 150 * DEG, 100 * DEG, lengths=(0.5, 1.0))
        n[rng.integers(3)] = (g + 0.3 * random_tangent(rng, g)) * rng.uniform(2.0, 4.0)
    g = geo_normal(p, n)
    eta = pick_eta(rng)
    uv = rand_uv(rng)
    x = bary_point(p, uv)
    nh = unit(interp_normal(n, uv))
    a_side = random_side(rng, 0.5)
    ns = nh if rng.uniform() < 0.5 else -nh
    t = random_tangent(rng, nh)
    theta = rng.uniform(0, 89 * DEG)
    wa = np.cos(theta) * ns + np.sin(theta) * t
    if chain == "T":
        ea, eb = (1.0, eta) if a_side > 0 else (eta, 1.0)
        s2 = ea / eb * np.sin(theta)
        if s2 >= 1.0:
            return None
        wb = -s2 * t + np.sqrt(1.0 - s2 * s2) * ns  # on wa's side of the shading plane
        want_b = -a_side
    else:
        wb = 2.0 * (wa @ nh) * nh - wa
        want_b = a_side
        if (wa @ nh) * (wa @ g) * a_side >= 0:  # wa must lie behind the shading plane
            return None
    margin = 1e-3
    if (wa @ g) * a_side <= margin or (wb @ g) * want_b <= margin or min(abs(wa @ nh), abs(wb @ nh)) <= margin:
        return None
    return case(chain, p, n, eta, x + log_uniform(rng, 0.1, 10) * wa, x + log_uniform(rng, 0.1, 10) * wb,
                planted=uv, sub="shading_side")


def _scatter_from(chain, p, n, eta, a, uv):
    """The vertex x(uv) and the unit direction leaving it for light from a (the physical root)."""
    x = bary_point(p, uv)
    g = geo_normal(p, n)
    nh = unit(interp_normal(n, uv))
    w = unit(a - x)
    if chain == "R":
        return x, 2.0 * (w @ nh) * nh - w
    ea, eb = (1.0, eta) if (a - p[0]) @ g > 0 else (eta, 1.0)
    ns = nh if w @ nh >= 0 else -nh
    tt = -(ea / eb) * (w - (w @ ns) * ns)
    s2 = tt @ tt
    if s2 >= 1.0:
        return None
    return x, tt - np.sqrt(1.0 - s2) * ns


def caustic_distances(cx, cd, d, lo, hi):
    """The distances t in (lo, hi), ascending, at which the ray field x(u, v) + t d(u, v) (x_u,
    x_v = cx, d_u, d_v = cd at the ray d) is singular: det(x_u + t d_u, x_v + t d_v, d) = 0, a
    quadratic in t, from its values at t = -1, 0, 1."""
    def det(t):
        return np.linalg.det(np.stack((cx[0] + t * cd[0], cx[1] + t * cd[1], d)))

    f0, f1, fm1 = det(0.0), det(1.0), det(-1.0)
    c2, c1, c0 = 0.5 * (f1 + fm1) - f0, 0.5 * (f1 - fm1), f0
    roots = np.roots([c2, c1, c0]) if abs(c2) > 1e-300 else np.array([-c0 / c1])
    return np.sort([r.real for r in roots if abs(r.imag) < 1e-12 and lo < r.real < hi])


def gen_fold(rng, chain):
    """An endpoint just across a caustic (fold) of the light field from the start through a
    curved triangle: the map from (u, v, t) to x(u, v) + t d(u, v) is singular where
    det(x_u + t d_u, x_v + t d_v, d) = 0 (quadratic in t), and an endpoint moved off that surface
    by 10^-11 .. 10^-6 (relative), to its side with two paths, has two solutions about the square
    root of that apart in (u, v): 1e-6 .. 1e-3."""
    ang = np.array([0, 2 * np.pi / 3, 4 * np.pi / 3]) + rng.uniform(-0.4, 0.4, 3)
    pl = np.stack((np.cos(ang), np.sin(ang), np.zeros(3)), axis=1)
    n, k = _curved_field(rng, pl, -1 if rng.uniform() < 0.5 else 1, (0.3, 2.0))
    eta = pick_eta(rng)
    a = np.r_[rng.normal(size=2) * 0.3, rng.uniform(0.3, 3.0) * (1 if rng.uniform() < 0.7 else -1)]
    uv = rand_uv(rng, 0.1)
    base = _scatter_from(chain, pl, n, eta, a, uv)
    if base is None:
        return None
    x, d = base
    h = 1e-6
    cx, cd = [], []
    for e in (np.array([h, 0.0]), np.array([0.0, h])):
        fp, fm = _scatter_from(chain, pl, n, eta, a, uv + e), _scatter_from(chain, pl, n, eta, a, uv - e)
        if fp is None or fm is None:
            return None
        cx.append((fp[0] - fm[0]) / (2 * h))
        cd.append((fp[1] - fm[1]) / (2 * h))

    roots = caustic_distances(cx, cd, d, 0.05, 50.0)
    if len(roots) == 0:
        return None
    t = roots[0] if rng.uniform() < 0.7 else roots[-1]
    m = unit(np.cross(cx[0] + t * cd[0], d))
    if not np.all(np.isfinite(m)):
        return None
    m = unit(m - d * (m @ d))
    b = x + t * d + (1 if rng.uniform() < 0.5 else -1) * max(1.0, t) * 10.0 ** rng.uniform(-11, -6) * m
    R = random_rotation(rng)
    sc = log_uniform(rng, 0.3, 3)
    tr_ = rng.normal(size=3) * 2

    def tr(q):
        return sc * q @ R.T + tr_
    return case(chain, tr(pl), n @ R.T, eta, tr(a), tr(b), sub="fold")


GENERATORS = {
    "fold": gen_fold,
    "shading_side": gen_shading_side,
    "glint": gen_glint, "caustic": gen_caustic, "multi": gen_multi, "edge": gen_edge,
    "grazing": gen_grazing, "refract_in": gen_refract_in, "refract_out": gen_refract_out,
    "scale": gen_scale, "degenerate": gen_degenerate, "random": gen_random,
}


# --------------------------------------------------------------------------
# job: draw, solve, check, accept
# --------------------------------------------------------------------------
def _ambiguous(roots, allow_pairs=False):
    """allow_pairs: near-fold pairs are kept unless closer than FOLD_PAIR[0] (a numerically
    double root)."""
    if len(roots) == 0:
        return None
    edge = np.min(np.c_[roots, 1 - roots.sum(axis=1)], axis=1)
    if np.any(np.abs(edge) < AMBIG_EDGE):
        return "reject_edge"
    near = roots[edge > -1e-2]
    if len(near) > 1:
        d = np.linalg.norm(near[:, None] - near[None], axis=2)
        d[np.diag_indices(len(near))] = np.inf
        if d.min() < (FOLD_PAIR[0] if allow_pairs else AMBIG_PAIR):
            return "reject_double" if allow_pairs else "reject_fold"
    return None


def _has_fold_pair(sols):
    if len(sols) < 2:
        return False
    d = np.linalg.norm(sols[:, None] - sols[None], axis=2)
    d[np.diag_indices(len(sols))] = np.inf
    return FOLD_PAIR[0] < d.min() < FOLD_PAIR[1]


def run_job(job):
    cat, chain, target = job
    rng = np.random.default_rng([SEEDS[cat], 0 if chain == "R" else 1])
    gen = GENERATORS[cat]
    stats = Counter()
    failures = []
    accepted = []
    plant_dist = 0.0
    while len(accepted) < target:
        need = target - len(accepted)
        nbatch = min(256, max(32, (4 if cat == "multi" else 1) * need + 8))
        batch = []
        while len(batch) < nbatch:
            stats["draws"] += 1
            c = gen(rng, chain)
            if c is None:
                stats["skipped"] += 1
                continue
            if c["planted"] is not None:
                ok, res = admissible(chain, c["p"], c["n"], c["eta"], c["a"], c["b"], *c["planted"])
                if not ok or res > 1e-10:
                    stats["skip_planted_check"] += 1
                    continue
            batch.append(c)
        out = solve_batch(
            np.array([c["chain"] for c in batch]), np.array([c["p"] for c in batch]),
            np.array([c["n"] for c in batch]), np.array([c["eta"] for c in batch]),
            np.array([c["a"] for c in batch]), np.array([c["b"] for c in batch]),
        )
        for c, o in zip(batch, out):
            sols = o["uv"]
            stats["solved"] += 1
            # correctness checks apply to every solved draw, kept or not
            if c["planted"] is not None and min(c["planted"].min(), 1 - c["planted"].sum()) > 1e-6:
                stats["planted"] += 1
                d = np.linalg.norm(sols - c["planted"], axis=1) if len(sols) else np.array([np.inf])
                if d.min() <= PLANT_MATCH_TOL:
                    stats["planted_found"] += 1
                    plant_dist = max(plant_dist, float(d.min()))
                else:
                    failures.append(f"{cat}/{chain}/{c['sub']}: planted {c['planted']} not found (got {sols})")
            if c["expect_none"]:
                stats["tir"] += 1
                if len(sols):
                    failures.append(f"{cat}/{chain}/tir: solutions {sols} under total internal reflection")
            why = _ambiguous(o["roots"], allow_pairs=cat == "fold")
            if not why and cat == "fold" and not _has_fold_pair(sols):
                why = "reject_no_pair"
            if why:
                stats[why] += 1
                continue
            if cat == "multi" and len(sols) < 2:
                stats["reject_lt2"] += 1
                continue
            if len(accepted) < target:
                accepted.append((c, sols))
    stats["plant_dist"] = plant_dist
    return cat, chain, accepted, stats, failures


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=OUT_PATH)
    ap.add_argument("--audit", action="store_true", help=f"the audit categories into {AUDIT_PATH}")
    args = ap.parse_args()
    t0 = time.time()
    targets = AUDIT_TARGETS if args.audit else TARGETS
    if args.audit and args.out == OUT_PATH:
        args.out = AUDIT_PATH
    jobs = [(cat, ch, targets[cat][ch]) for cat in targets for ch in targets[cat]]
    # longest jobs first so the pool stays busy
    order = sorted(range(len(jobs)), key=lambda i: jobs[i][0] != "multi")
    if args.workers > 1:
        with Pool(args.workers) as pool:
            res = pool.map(run_job, [jobs[i] for i in order], chunksize=1)
    else:
        res = [run_job(jobs[i]) for i in order]
    res = {(r[0], r[1]): r for r in res}

    arrays = {k: [] for k in ("chain", "p", "n", "eta", "start", "end", "category", "subcategory")}
    sol_case, sol_uv, sol_point, sol_edge = [], [], [], []
    planted_case, planted_uv = [], []
    failures = []
    rows = []
    max_res = 0.0
    nonphysical = Counter()
    for cat, ch, _ in jobs:
        _, _, accepted, stats, fails = res[(cat, ch)]
        failures += fails
        counts = Counter()
        nsol = 0
        for c, sols in accepted:
            ci = len(arrays["chain"])
            arrays["chain"].append(ch)
            arrays["p"].append(c["p"])
            arrays["n"].append(c["n"])
            arrays["eta"].append(c["eta"])
            arrays["start"].append(c["a"])
            arrays["end"].append(c["b"])
            arrays["category"].append(cat)
            arrays["subcategory"].append(c["sub"])
            if c["planted"] is not None:
                planted_case.append(ci)
                planted_uv.append(c["planted"])
            counts[min(len(sols), 3)] += 1
            nsol += len(sols)
            for u, v in sols:
                # independent recheck of every stored root
                ok, r = admissible(ch, c["p"], c["n"], c["eta"], c["a"], c["b"], u, v)
                if not ok:
                    failures.append(f"{cat}/{ch}: stored root {(u, v)} not admissible (res {r})")
                max_res = max(max_res, r)
                x = (1 - u - v) * c["p"][0] + u * c["p"][1] + v * c["p"][2]
                sol_case.append(ci)
                sol_uv.append((u, v))
                sol_point.append(x)
                sol_edge.append(min(u, v, 1 - u - v))
                # physical = the two directions on the same (R) / opposite (T)
                # sides of the shading plane; the law alone admits both
                nn = interp_normal(c["n"], (u, v))
                sa = np.sign((c["a"] - x) @ nn)
                sb = np.sign((c["b"] - x) @ nn)
                if (ch == "R") != (sa == sb):
                    nonphysical[(cat, ch)] += 1
        rows.append((cat, ch, len(accepted), nsol, counts, stats))

    np.savez_compressed(
        args.out,
        chain=np.array(arrays["chain"], dtype="<U1"),
        p=np.array(arrays["p"]), n=np.array(arrays["n"]),
        eta=np.array(arrays["eta"]),
        start=np.array(arrays["start"]), end=np.array(arrays["end"]),
        category=np.array(arrays["category"]),
        subcategory=np.array(arrays["subcategory"]),
        sol_case=np.array(sol_case, dtype=np.int64).reshape(-1),
        sol_uv=np.array(sol_uv, dtype=float).reshape(-1, 2),
        sol_point=np.array(sol_point, dtype=float).reshape(-1, 3),
        sol_edge=np.array(sol_edge, dtype=float).reshape(-1),
        planted_case=np.array(planted_case, dtype=np.int64).reshape(-1),
        planted_uv=np.array(planted_uv, dtype=float).reshape(-1, 2),
    )

    hdr = (f"{'category':<12}{'ch':<3}{'cases':>6}{'sols':>6}{'=0':>5}{'=1':>5}{'=2':>5}{'>=3':>5}"
           f"{'plant':>7}{'found':>7}{'tir':>5}{'rejE':>6}{'rejF':>6}{'rej<2':>7}{'draws':>7}{'nonph':>6}")
    print(hdr)
    print("-" * len(hdr))
    tot = Counter()
    for cat, ch, nc, ns, counts, st in rows:
        print(f"{cat:<12}{ch:<3}{nc:>6}{ns:>6}{counts[0]:>5}{counts[1]:>5}{counts[2]:>5}{counts[3]:>5}"
              f"{st['planted']:>7}{st['planted_found']:>7}{st['tir']:>5}{st['reject_edge']:>6}"
              f"{st['reject_fold']:>6}{st['reject_lt2']:>7}{st['draws']:>7}{nonphysical[(cat, ch)]:>6}")
        tot["cases"] += nc
        tot["sols"] += ns
        for k in range(4):
            tot[k] += counts[k]
        for k in ("planted", "planted_found", "tir"):
            tot[k] += st[k]
    print("-" * len(hdr))
    print(f"{'total':<15}{tot['cases']:>6}{tot['sols']:>6}{tot[0]:>5}{tot[1]:>5}{tot[2]:>5}{tot[3]:>5}"
          f"{tot['planted']:>7}{tot['planted_found']:>7}{tot['tir']:>5}")
    n3 = sum(1 for i in range(len(arrays["chain"])) if np.sum(np.array(sol_case) == i) == 3)
    n3p = sum(1 for i in range(len(arrays["chain"])) if np.sum(np.array(sol_case) == i) > 3)
    print(f"cases with exactly 3 solutions: {n3}; with more than 3: {n3p}")
    print(f"planted (edge > 1e-6) checked on all solved draws: {tot['planted']}, recovered: "
          f"{tot['planted_found']}; max planted/found (u,v) distance: "
          f"{max(r[5]['plant_dist'] for r in rows):.2e}")
    print(f"TIR draws (must have no solution): {tot['tir']}")
    print(f"max residual of stored roots: {max_res:.3e}")
    print(f"min |sol_edge|: {np.min(np.abs(sol_edge)) if sol_edge else float('nan'):.3e}")
    print(f"file: {args.out} ({os.path.getsize(args.out) / 1024:.0f} KiB), {time.time() - t0:.1f} s")
    if failures:
        print(f"{len(failures)} FAILURES:")
        for f in failures[:50]:
            print("  " + f)
    assert not failures, "oracle checks failed"
    assert tot["planted_found"] == tot["planted"]


if __name__ == "__main__":
    main()
