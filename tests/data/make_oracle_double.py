"""Generate tests/data/oracle_double.npz: two-vertex specular chains (RR, RT,
TR, TT) solved by the brute-force oracle (tests/oracle/brute_force_double.py).

Run from anywhere:  python3 tests/data/make_oracle_double.py [--workers 2]

Every category has its own seed (SEEDS below) and each (category, chain) job
draws from its own generator, so the output does not depend on the number of
worker processes. Forward-constructed ("planted") paths must be recovered by
the oracle; certified total-internal-reflection cases must have no solution.
Both are asserted at the end, after the summary table is printed.

Draws whose answer is ambiguous for a comparison between solvers are
rejected and redrawn (counted in the summary as reject_*):
  * a root (converged, side conditions ok, inside or outside) within 1e-7 of
    an edge of either triangle while the other vertex is inside (up to 1e-7):
    whether it counts depends on a solver's inside tolerance;
  * two roots closer than 1e-6 in (u1, v1, u2, v2) (a numerically double root);
  * outside the close_pair category, two roots closer than 1e-4 (a near-fold
    pair: those are only kept, and labelled, in close_pair).

Arrays (N cases, M solutions, P planted paths, Q TIR paths):
  chain (N,) 'RR'|'RT'|'TR'|'TT'; p, n (N, 2, 3, 3); eta (N, 2) (1.0 for R
  vertices); start, end (N, 3); category, subcategory (N,);
  sol_case (M,), sol_uv (M, 2, 2) [vertex, (u, v)], sol_point (M, 2, 3),
  sol_edge (M,) = min over both vertices of min(u, v, 1-u-v), sol_residual (M,);
  planted_case (P,), planted_uv (P, 2, 2): forward-constructed paths the
  oracle must find;
  tir_case (Q,), tir_uv (Q, 2, 2): forward-constructed paths stopped by total
  internal reflection at a T vertex; those cases are certified (dense grid,
  2% margin in eta*sin) to have no admissible path at all;
  pair_case (K,), pair_dv1 (K,), pair_dist (K,): the close pairs of the
  close_pair category (|dv1| < 1e-3, 4-coordinate distance > 1e-6).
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
from oracle.brute_force_double import admissible_double_batch, solve_double_batch  # noqa: E402

sys.path.insert(0, HERE)
from make_oracle_single import caustic_distances  # noqa: E402

OUT_PATH = os.path.join(HERE, "oracle_double.npz")
CHAINS = ("RR", "RT", "TR", "TT")
CATEGORIES = ["scale", "normals", "edge", "multi", "close_pair", "parallel", "tir", "random"]
SEEDS = {
    "scale": 2001, "normals": 2002, "edge": 2003, "multi": 2004,
    "close_pair": 2005, "parallel": 2006, "tir": 2007, "random": 2008,
    "shading_side": 2009, "fold": 2010,
}
BASE_TARGETS = {
    "scale": 40, "normals": 40, "edge": 36, "multi": 30, "close_pair": 24,
    "parallel": 30, "tir": 20, "random": 30, "shading_side": 200, "fold": 100,
}
# Written to oracle_double_audit.npz by --audit (the classes independent checks found missing;
# the default run's file keeps the categories above).
AUDIT_CATEGORIES = ["shading_side", "fold"]
AUDIT_PATH = os.path.join(HERE, "oracle_double_audit.npz")


def targets(cat, chain):
    if cat == "fold" and chain not in ("RR", "TT"):
        return 0
    if cat == "tir":
        return 0 if chain == "RR" else BASE_TARGETS[cat]
    if chain == "RR" and cat in ("scale", "normals"):
        return BASE_TARGETS[cat] + 10  # RR has no TIR cases
    return BASE_TARGETS[cat]


PLANT_MATCH_TOL = 1e-7
AMBIG_EDGE = 1e-7
AMBIG_DOUBLE = 1e-6
AMBIG_PAIR = 1e-4
PAIR_DV1 = 1e-3
DEG = np.pi / 180.0


# --------------------------------------------------------------------------
# geometry helpers (single vectors)
# --------------------------------------------------------------------------
def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def log_uniform(rng, lo, hi):
    return 10.0 ** rng.uniform(np.log10(lo), np.log10(hi))


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def frame(g):
    """Orthonormal (t1, t2, g) with g unit."""
    g = unit(g)
    a = np.array([1.0, 0, 0]) if abs(g[0]) < 0.8 else np.array([0, 1.0, 0])
    t1 = unit(np.cross(g, a))
    return t1, np.cross(g, t1), g


def random_tangent(rng, g):
    t = rng.normal(size=3)
    t -= g * (t @ g) / (g @ g)
    return unit(t)


def cone(rng, axis, max_angle, min_angle=0.0):
    """Random unit vector within [min_angle, max_angle] of axis."""
    axis = unit(axis)
    c = rng.uniform(np.cos(max_angle), np.cos(min_angle))
    return c * axis + np.sqrt(max(0.0, 1 - c * c)) * random_tangent(rng, axis)


def bary_point(p, uv):
    u, v = uv
    return (1 - u - v) * p[0] + u * p[1] + v * p[2]


def interp_normal(n, uv):
    u, v = uv
    return (1 - u - v) * n[0] + u * n[1] + v * n[2]


def geo_normal(p, n):
    g = np.cross(p[1] - p[0], p[2] - p[0])
    if g @ n.sum(axis=0) < 0:
        g = -g
    return unit(g)


def side_of(p, n, q):
    return np.sign((q - p[0]) @ geo_normal(p, n))


def local_triangle(rng, min_angle=20.0):
    """2D triangle of circumradius ~1 around the origin, angles >= min_angle."""
    while True:
        ang = np.sort(rng.uniform(0, 2 * np.pi, 3))
        rad = rng.uniform(0.6, 1.0, 3)
        q = np.stack((rad * np.cos(ang), rad * np.sin(ang)), axis=1)
        ok = True
        for i in range(3):
            e1 = q[(i + 1) % 3] - q[i]
            e2 = q[(i + 2) % 3] - q[i]
            c = e1 @ e2 / np.linalg.norm(e1) / np.linalg.norm(e2)
            if np.arccos(np.clip(c, -1, 1)) < min_angle * DEG:
                ok = False
        if ok:
            if rng.uniform() < 0.5:  # either vertex order (g then flips)
                q = q[::-1].copy()
            return q


def place_triangle(rng, size, g, at, uv=None):
    """Triangle of circumradius ~size in the plane through ``at`` with normal g.
    With uv, the point of barycentrics uv is exactly at ``at`` (else the
    local origin is). Returns p (3, 3)."""
    t1, t2, gg = frame(g)
    phi = rng.uniform(0, 2 * np.pi)
    c, s = np.cos(phi), np.sin(phi)
    a, b = c * t1 + s * t2, -s * t1 + c * t2
    q = local_triangle(rng)
    p = size * (q[:, :1] * a + q[:, 1:] * b)
    if uv is not None:
        p = p - bary_point(p, uv)
    return p + at


def tilted_normals(rng, g, tmax, tmin=0.0, lengths=(0.5, 2.0)):
    n = np.empty((3, 3))
    for i in range(3):
        t = rng.uniform(tmin, tmax)
        n[i] = (np.cos(t) * g + np.sin(t) * random_tangent(rng, g)) * rng.uniform(*lengths)
    return n


def curved_normals(rng, p, g, k, sign, center=None, aniso=0.3):
    """Paraboloid-like normal field n = g - sign * M (x - c)_tangent:
    sign=+1 concave (normals converge on the g side), -1 convex."""
    t1, t2, g = frame(g)
    c = p.mean(axis=0) if center is None else center
    k2 = k * rng.uniform(1 - aniso, 1 + aniso)
    th = rng.uniform(0, np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    M = R @ np.diag([k, k2]) @ R.T
    n = np.empty((3, 3))
    for i in range(3):
        d = p[i] - c
        xy = np.array([d @ t1, d @ t2])
        m = M @ xy
        n[i] = (g - sign * (m[0] * t1 + m[1] * t2)) * rng.uniform(0.8, 1.25)
    return n


def rand_uv(rng, margin=0.02):
    while True:
        lam = rng.dirichlet((1.0, 1.0, 1.0))
        if lam.min() >= margin:
            return np.array([lam[1], lam[2]])


def near_edge_uv(rng):
    lam = np.empty(3)
    i = rng.integers(3)
    if rng.uniform() < 0.75:
        d = log_uniform(rng, 1e-4, 1e-3)
        f = rng.uniform(0.05, 0.95)
        lam[i] = d
        lam[(i + 1) % 3] = (1 - d) * f
        lam[(i + 2) % 3] = (1 - d) * (1 - f)
    else:
        d1, d2 = log_uniform(rng, 1e-4, 1e-3), log_uniform(rng, 1e-4, 1e-3)
        lam[(i + 1) % 3] = d1
        lam[(i + 2) % 3] = d2
        lam[i] = 1 - d1 - d2
    return lam[1:]


def pick_eta(rng):
    r = rng.uniform()
    if r < 0.25:
        return 1.33
    if r < 0.5:
        return 1.5
    return float(rng.uniform(1.1, 2.0))


def scatter(w, nrm, e_from, e_to, is_t):
    """Direction leaving the vertex on the other side of the law, given unit w
    towards one neighbour in index e_from. R: mirror reflection; T: the
    physical refraction (None on total internal reflection)."""
    nn = unit(nrm)
    c = w @ nn
    if not is_t:
        return 2 * c * nn - w
    ns = nn if c >= 0 else -nn
    wt = w - (w @ ns) * ns
    tt = -(e_from / e_to) * wt
    s2 = tt @ tt
    if s2 >= 1.0:
        return None
    return tt - np.sqrt(1.0 - s2) * ns


def scatter_branch(w, nrm, e_from, e_to, is_t, mirrored):
    """scatter(), or for T with ``mirrored`` the law's other root: the direction on w's own side
    of the shading plane. METHOD.md section 2 decides sides by the geometric plane only, so this
    branch is admissible wherever it crosses the geometric plane (strongly tilted normals)."""
    if not (is_t and mirrored):
        return scatter(w, nrm, e_from, e_to, is_t)
    nn = unit(nrm)
    ns = nn if w @ nn >= 0 else -nn
    tt = -(e_from / e_to) * (w - (w @ ns) * ns)
    s2 = tt @ tt
    if s2 >= 1.0:
        return None
    return tt + np.sqrt(1.0 - s2) * ns


def sides_disagree(is_t, w_prev, w_next, nrm, g, margin=1e-3):
    """The vertex's shading sides disagree with its geometric ones (by ``margin`` in cosine):
    T, w_prev and w_next on one side of the shading plane (they are on opposite geometric sides);
    R, both on the shading plane's other side than the geometric plane's."""
    nn = unit(nrm)
    a, b = w_prev @ nn, w_next @ nn
    if is_t:
        return a * b > 0 and min(abs(a), abs(b)) > margin
    return (a * (w_prev @ g) < 0 and b * (w_next @ g) < 0 and min(abs(a), abs(b)) > margin)


def case(chain, p, n, eta, a, b, sub, planted=None, tir=None):
    eta = np.array([eta[k] if chain[k] == "T" else 1.0 for k in range(2)], float)
    return dict(chain=chain, p=np.array(p, float), n=np.array(n, float), eta=eta,
                a=np.array(a, float), b=np.array(b, float), sub=sub,
                planted=None if planted is None else np.array(planted, float).reshape(2, 2),
                tir=None if tir is None else np.array(tir, float).reshape(2, 2))


def plant_path(chain, p, n, eta, uv1, uv2, dA, dB, side_margin=1e-6, mirrored=(False, False)):
    """Forward construction: given both vertices, derive the start direction
    (law at vertex 1, inverted; the law is symmetric) and the end direction
    (law at vertex 2). Returns (start, end) or a string naming the failure
    ('tir1', 'tir2', 'side1', 'side2', 'plane'). ``mirrored``: per vertex, a T
    vertex takes the law's other root (scatter_branch)."""
    x1, x2 = bary_point(p[0], uv1), bary_point(p[1], uv2)
    g1, g2 = geo_normal(p[0], n[0]), geo_normal(p[1], n[1])
    n1, n2 = interp_normal(n[0], uv1), interp_normal(n[1], uv2)
    w12 = unit(x2 - x1)
    s12 = np.sign((x2 - p[0][0]) @ g1)
    s21 = np.sign((x1 - p[1][0]) @ g2)
    if abs(w12 @ g1) < side_margin or abs(w12 @ g2) < side_margin:
        return "plane"
    t1, t2 = chain[0] == "T", chain[1] == "T"
    sA = -s12 if t1 else s12
    sB = -s21 if t2 else s21
    e_next1 = eta[0] if (t1 and s12 < 0) else 1.0
    e_prev1 = eta[0] if (t1 and sA < 0) else 1.0
    e_prev2 = eta[1] if (t2 and s21 < 0) else 1.0
    e_next2 = eta[1] if (t2 and sB < 0) else 1.0
    wA = scatter_branch(w12, n1, e_next1, e_prev1, t1, mirrored[0])
    if wA is None:
        return "tir1"
    if (wA @ g1) * sA < side_margin:
        return "side1"
    wB = scatter_branch(-w12, n2, e_prev2, e_next2, t2, mirrored[1])
    if wB is None:
        return "tir2"
    if (wB @ g2) * sB < side_margin:
        return "side2"
    return x1 + dA * wA, x2 + dB * wB


def trace_forward(chain, p, n, eta, start, uv1):
    """Trace start -> x1(uv1) -> law -> plane 2 -> law. Returns (x2, uv2, d_out)
    or None (TIR, wrong side, no hit)."""
    x1 = bary_point(p[0], uv1)
    g1, g2 = geo_normal(p[0], n[0]), geo_normal(p[1], n[1])
    t1, t2 = chain[0] == "T", chain[1] == "T"
    sA = np.sign((start - p[0][0]) @ g1)
    s12 = -sA if t1 else sA
    e_prev1 = eta[0] if (t1 and sA < 0) else 1.0
    e_next1 = eta[0] if (t1 and s12 < 0) else 1.0
    d = scatter(unit(start - x1), interp_normal(n[0], uv1), e_prev1, e_next1, t1)
    if d is None or (d @ g1) * s12 <= 0:
        return None
    den = d @ g2
    if abs(den) < 1e-14:
        return None
    t = ((p[1][0] - x1) @ g2) / den
    if t <= 0:
        return None
    x2 = x1 + t * d
    M = np.stack((p[1][1] - p[1][0], p[1][2] - p[1][0]), axis=1)
    uv2 = np.linalg.lstsq(M, x2 - p[1][0], rcond=None)[0]
    s21 = np.sign((x1 - p[1][0]) @ g2)
    sB = -s21 if t2 else s21
    e_prev2 = eta[1] if (t2 and s21 < 0) else 1.0
    e_next2 = eta[1] if (t2 and sB < 0) else 1.0
    d2 = scatter(-d, interp_normal(n[1], uv2), e_prev2, e_next2, t2)
    if d2 is None or (d2 @ g2) * sB <= 0:
        return None
    return x2, uv2, d2


# --------------------------------------------------------------------------
# a generic random pair of triangles along a planted path
# --------------------------------------------------------------------------
def random_pair(rng, chain, size1, size2, dist, normals, uv1=None, uv2=None,
                x1_inside_prob=None, max_turn=70 * DEG, max_tilt2=60 * DEG):
    """Two triangles with a planted path x1 -> x2: triangle 1 anywhere, x2 at
    ``dist`` from x1 on a random side, triangle 2 facing back. ``normals`` is a
    function (rng, p, g) -> (3, 3) normals. Returns (p, n, uv1, uv2)."""
    t1, t2 = chain[0] == "T", chain[1] == "T"
    g1 = unit(rng.normal(size=3))
    uv1 = rand_uv(rng) if uv1 is None else uv1
    uv2 = rand_uv(rng) if uv2 is None else uv2
    x1 = rng.normal(size=3) * 2 * max(size1, size2)
    p1 = place_triangle(rng, size1, g1, x1, uv1)
    n1 = normals(rng, p1, g1)
    g1 = geo_normal(p1, n1)
    # side of x2 w.r.t. plane 1: outside mostly for R, either for T
    s12 = 1.0 if rng.uniform() < (0.8 if not t1 else 0.5) else -1.0
    w12 = cone(rng, s12 * g1, max_turn)
    x2 = x1 + dist * w12
    # side of x1 w.r.t. plane 2
    pin = x1_inside_prob if x1_inside_prob is not None else (0.2 if not t2 else 0.5)
    s21 = -1.0 if rng.uniform() < pin else 1.0
    g2 = s21 * cone(rng, -w12, max_tilt2)
    p2 = place_triangle(rng, size2, g2, x2, uv2)
    n2 = normals(rng, p2, g2)
    return np.stack((p1, p2)), np.stack((n1, n2)), uv1, uv2


def tilt_fn(tmax, tmin=0.0):
    return lambda rng, p, g: tilted_normals(rng, g, tmax, tmin)


# --------------------------------------------------------------------------
# categories: each returns a case dict, or None to skip the draw
# --------------------------------------------------------------------------
def gen_planted(rng, chain, size1, size2, dist, normals, dA, dB, sub, uv1=None, uv2=None):
    eta = (pick_eta(rng), pick_eta(rng))
    p, n, uv1, uv2 = random_pair(rng, chain, size1, size2, dist, normals, uv1, uv2)
    r = plant_path(chain, p, n, eta, uv1, uv2, dA, dB)
    if isinstance(r, str):
        return None
    return case(chain, p, n, eta, r[0], r[1], sub, planted=np.stack((uv1, uv2)))


def flipped_normals(rng, p, g):
    """Normals whose interpolation turns to the geometric back over part of the triangle: one
    along g (long), two tilted 100-150 degrees. An R vertex can see both directions behind its
    shading plane while they lie in front of its geometric plane only where n . g < 0 (for
    n . g > 0, w_next . g = 2 (w . n)(n . g) - w . g has the sign of w . n)."""
    n = tilted_normals(rng, g, 150 * DEG, 100 * DEG, lengths=(0.5, 1.0))
    n[rng.integers(3)] = (g + 0.3 * random_tangent(rng, g)) * rng.uniform(2.0, 4.0)
    return n


def gen_shading_side(rng, chain):
    """A planted path with a vertex (the first, the second or both, by draw) whose shading side
    disagrees with its geometric side (sides_disagree): strongly tilted normals; T vertices take
    the law's root on the incoming direction's side of the shading plane, R vertices see both
    directions behind the shading plane. The oracle adds every other path of the case."""
    eta = (pick_eta(rng), pick_eta(rng))
    which = int(rng.integers(3))
    want = (which in (0, 2), which in (1, 2))
    plain = tilt_fn(30 * DEG)
    normals = [(tilt_fn(88 * DEG, 40 * DEG) if chain[k] == "T" else flipped_normals) if want[k] else plain
               for k in range(2)]
    calls = iter(normals)
    size1, size2 = log_uniform(rng, 0.05, 1.0), log_uniform(rng, 0.05, 1.0)
    p, n, uv1, uv2 = random_pair(rng, chain, size1, size2, log_uniform(rng, 0.3, 3.0),
                                 lambda r, pp, g: next(calls)(r, pp, g), max_turn=88 * DEG)
    dA, dB = log_uniform(rng, 0.3, 10.0), log_uniform(rng, 0.3, 10.0)
    r = plant_path(chain, p, n, eta, uv1, uv2, dA, dB, side_margin=1e-3,
                   mirrored=(want[0] and chain[0] == "T", want[1] and chain[1] == "T"))
    if isinstance(r, str):
        return None
    a, b = r
    x1, x2 = bary_point(p[0], uv1), bary_point(p[1], uv2)
    dirs = ((unit(a - x1), unit(x2 - x1)), (unit(x1 - x2), unit(b - x2)))
    for k in range(2):
        if want[k] and not sides_disagree(chain[k] == "T", *dirs[k], interp_normal(n[k], (uv1, uv2)[k]),
                                          geo_normal(p[k], n[k])):
            return None
    return case(chain, p, n, eta, a, b, ("v1", "v2", "both")[which], planted=np.stack((uv1, uv2)))


def gen_scale(rng, chain):
    if rng.uniform() < 0.5:
        s1, s2 = log_uniform(rng, 1e-3, 1e-2), log_uniform(rng, 1e-3, 1e-2)
        dist = log_uniform(rng, 1e-2, 1.0)
        dA, dB = log_uniform(rng, 0.1, 10), log_uniform(rng, 0.1, 10)
        sub = "tiny"
    else:
        s1, s2 = rng.uniform(1, 10), rng.uniform(1, 10)
        dist = max(s1, s2) * rng.uniform(0.5, 4)
        dA, dB = log_uniform(rng, 1, 50), log_uniform(rng, 1, 50)
        sub = "large"
    return gen_planted(rng, chain, s1, s2, dist, tilt_fn(20 * DEG), dA, dB, sub)


def gen_normals(rng, chain):
    s1, s2 = log_uniform(rng, 0.3, 3), log_uniform(rng, 0.3, 3)
    dist = max(s1, s2) * rng.uniform(1, 6)
    dA, dB = max(s1, s2) * log_uniform(rng, 0.5, 20), max(s1, s2) * log_uniform(rng, 0.5, 20)
    if rng.uniform() < 0.5:
        return gen_planted(rng, chain, s1, s2, dist, tilt_fn(40 * DEG, 20 * DEG), dA, dB, "strong")
    return gen_planted(rng, chain, s1, s2, dist, tilt_fn(5 * DEG, 1 * DEG), dA, dB, "weak")


def gen_edge(rng, chain):
    s1, s2 = log_uniform(rng, 0.1, 5), log_uniform(rng, 0.1, 5)
    dist = max(s1, s2) * rng.uniform(1, 6)
    dA, dB = max(s1, s2) * log_uniform(rng, 0.5, 30), max(s1, s2) * log_uniform(rng, 0.5, 30)
    r = rng.uniform()
    if r < 0.35:
        uv1, uv2, sub = near_edge_uv(rng), None, "edge1"
    elif r < 0.7:
        uv1, uv2, sub = None, near_edge_uv(rng), "edge2"
    else:
        uv1, uv2, sub = near_edge_uv(rng), near_edge_uv(rng), "edge12"
    return gen_planted(rng, chain, s1, s2, dist, tilt_fn(20 * DEG), dA, dB, sub, uv1, uv2)


def facing_pair(rng, chain, curved=True, kr=(0.3, 2.0), tilt_max=20 * DEG):
    """Triangle 1 in the plane z=0 (g1 = +z, circumradius 1), triangle 2 at
    height s12*H facing back. Sides follow the chain with random choices of
    the free ones. Returns (p, n, eta, sides (sA, s12, s21, sB), H)."""
    t1, t2 = chain[0] == "T", chain[1] == "T"
    sA = 1.0 if rng.uniform() < 0.75 else -1.0
    s12 = -sA if t1 else sA
    s21 = (-1.0 if rng.uniform() < 0.7 else 1.0) if t2 else 1.0
    sB = -s21 if t2 else s21
    H = rng.uniform(0.7, 3.0)
    z = np.array([0, 0, 1.0])
    g1 = z
    g2 = unit(cone(rng, -s12 * s21 * z, tilt_max))
    c2 = np.r_[rng.normal(size=2) * 0.3, s12 * H]
    s2 = rng.uniform(0.6, 1.5)
    p1 = place_triangle(rng, 1.0, g1, np.r_[rng.normal(size=2) * 0.1, 0.0])
    p2 = place_triangle(rng, s2, g2, c2)
    if curved:
        # mostly concave mirrors and convex interfaces (both focus)
        def sgn(is_t):
            return (-1 if is_t else 1) * (1 if rng.uniform() < 0.75 else -1)

        n1 = curved_normals(rng, p1, g1, rng.uniform(*kr), sgn(t1))
        n2 = curved_normals(rng, p2, g2, rng.uniform(*kr) / s2, sgn(t2))
    else:
        n1, n2 = tilted_normals(rng, g1, 5 * DEG), tilted_normals(rng, g2, 5 * DEG)
    eta = (pick_eta(rng), pick_eta(rng))
    return np.stack((p1, p2)), np.stack((n1, n2)), eta, (sA, s12, s21, sB), H


def gen_multi(rng, chain):
    if rng.uniform() < 0.75:
        for _ in range(100):
            g = gen_multi_caustic(rng, chain)
            if g:
                return g
        return None
    return gen_multi_facing(rng, chain)


def gen_multi_facing(rng, chain):
    """Curved triangles facing each other (concave/convex mirrors, lenses),
    with a planted path whose endpoints lie beyond the focal regions, or free
    endpoints around them; the job keeps draws with >= 2 solutions."""
    p, n, eta, (sA, s12, s21, sB), H = facing_pair(rng, chain, kr=(0.5, 3.0))
    if rng.uniform() < 0.8:
        uv1, uv2 = rand_uv(rng, 0.05), rand_uv(rng, 0.05)
        r = plant_path(chain, p, n, eta, uv1, uv2, H * log_uniform(rng, 0.3, 10), H * log_uniform(rng, 0.3, 10))
        if isinstance(r, str):
            return None
        return case(chain, p, n, eta, r[0], r[1], "facing_curved_planted", planted=np.stack((uv1, uv2)))
    g1 = geo_normal(p[0], n[0])
    g2 = geo_normal(p[1], n[1])
    c1, c2 = p[0].mean(0), p[1].mean(0)
    a = c1 + np.r_[rng.normal(size=2) * 0.6, 0] + sA * g1 * H * log_uniform(rng, 0.1, 3)
    b = c2 + random_tangent(rng, g2) * rng.uniform(0, 0.6) + sB * g2 * H * log_uniform(rng, 0.1, 3)
    if np.sign((a - p[0][0]) @ g1) != sA or np.sign((b - p[1][0]) @ g2) != sB:
        return None
    return case(chain, p, n, eta, a, b, "facing_curved_free")


def gen_parallel(rng, chain):
    """Two roughly parallel triangles with wavy (0-5 deg) normals: TT slab
    (light enters glass at triangle 1 and leaves at triangle 2), RR periscope,
    RT mirror under a water surface, TR water surface over a mirror."""
    z = np.array([0, 0, 1.0])
    H = log_uniform(rng, 0.05, 2.0)
    S = rng.uniform(1.0, 3.0)
    wav = 0.0 if rng.uniform() < 0.2 else rng.uniform(1, 5) * DEG
    sub = {"TT": "slab", "RR": "periscope", "RT": "mirror_under_surface",
           "TR": "surface_over_mirror"}[chain]
    tilt = rng.uniform(0, 3) * DEG  # "roughly" parallel
    if chain == "TT":
        g1, g2, z2 = z, -cone(rng, z, tilt, tilt), -H     # tri 2 below, inside up
    elif chain == "RR":
        g1, g2, z2 = z, -cone(rng, z, tilt, tilt), H      # mirrors facing each other
    elif chain == "RT":
        g1, g2, z2 = z, cone(rng, z, tilt, tilt), H       # mirror at 0, surface above
    else:
        g1, g2, z2 = z, cone(rng, z, tilt, tilt), -H      # surface at 0, mirror below
    p1 = place_triangle(rng, S, g1, np.zeros(3))
    p2 = place_triangle(rng, S * rng.uniform(0.8, 1.25), g2, np.r_[rng.normal(size=2) * 0.2 * S, z2])
    n1 = tilted_normals(rng, g1, wav) if wav > 0 else np.tile(g1, (3, 1)) * rng.uniform(0.5, 2, (3, 1))
    n2 = tilted_normals(rng, g2, wav) if wav > 0 else np.tile(g2, (3, 1)) * rng.uniform(0.5, 2, (3, 1))
    p, n = np.stack((p1, p2)), np.stack((n1, n2))
    e = pick_eta(rng)
    eta = (e, e) if rng.uniform() < 0.7 else (e, pick_eta(rng))
    R = random_rotation(rng)
    t = rng.normal(size=3) * 3
    if rng.uniform() < 0.7:
        # x1 anywhere, x2 where a segment at angle th to the vertical lands:
        # inside the glass / water below the critical angle, so the planted
        # path exists (mirrors: up to 70 deg)
        crit = np.arcsin(1.0 / max(eta)) if "T" in chain else 70 * DEG
        for _ in range(20):
            uv1 = rand_uv(rng)
            x1 = bary_point(p1, uv1)
            th = rng.uniform(0, 0.9 * crit)
            d = np.cos(th) * np.sign(z2) * z + np.sin(th) * random_tangent(rng, z)
            g2p = unit(np.cross(p2[1] - p2[0], p2[2] - p2[0]))
            x2 = x1 + d * ((p2[0] - x1) @ g2p) / (d @ g2p)
            M = np.stack((p2[1] - p2[0], p2[2] - p2[0]), axis=1)
            uv2 = np.linalg.lstsq(M, x2 - p2[0], rcond=None)[0]
            if min(uv2.min(), 1 - uv2.sum()) > 0.02:
                break
        else:
            return None
        r = plant_path(chain, p, n, eta, uv1, uv2, rng.uniform(0.3, 3) * S, rng.uniform(0.3, 3) * S)
        if isinstance(r, str):
            return None
        a, b = r
        planted = np.stack((uv1, uv2))
        sub += "_planted"
    else:
        # free endpoints on the sides the chain needs
        gA = geo_normal(p1, n1)
        gB = geo_normal(p2, n2)
        x2c = p2.mean(0)
        if chain == "TT":
            a = np.r_[rng.normal(size=2) * S, rng.uniform(0.3, 3) * S]
            b = x2c + np.r_[rng.normal(size=2) * S, 0] + gB * rng.uniform(0.3, 3) * S
        elif chain == "RR":
            a = np.r_[rng.normal(size=2) * S, rng.uniform(0.1, 0.9) * H]
            b = x2c + np.r_[rng.normal(size=2) * S, 0] + gB * rng.uniform(0.1, 0.9) * H
        elif chain == "RT":
            a = np.r_[rng.normal(size=2) * S, rng.uniform(0.1, 0.9) * H]
            b = x2c + np.r_[rng.normal(size=2) * S, 0] + gB * rng.uniform(0.3, 3) * S
        else:
            a = np.r_[rng.normal(size=2) * S, rng.uniform(0.3, 3) * S]
            b = x2c + np.r_[rng.normal(size=2) * S, 0] + gB * rng.uniform(0.1, 0.9) * H
        del gA
        planted = None
        sub += "_free"
    tr = lambda q: q @ R.T + t  # noqa: E731
    return case(chain, tr(p.reshape(-1, 3)).reshape(2, 3, 3), (n.reshape(-1, 3) @ R.T).reshape(2, 3, 3),
                eta, tr(a), tr(b), sub, planted=planted)


def _grid_points(p, n, m=31):
    t = np.linspace(0, 1, m)
    u, v = np.meshgrid(t, t)
    k = u + v <= 1 + 1e-12
    u, v = u[k], v[k]
    X = (1 - u - v)[:, None] * p[0] + u[:, None] * p[1] + v[:, None] * p[2]
    N = unit((1 - u - v)[:, None] * n[0] + u[:, None] * n[1] + v[:, None] * n[2])
    return X, N


def gen_tir(rng, chain):
    """A forward path stopped by total internal reflection at a T vertex; the
    case is certified to have no admissible path at all: every possible
    incidence at that vertex from the dense side is beyond the critical angle
    (dense grids, 2% margin in eta*sin)."""
    t1, t2 = chain[0] == "T", chain[1] == "T"
    at2 = t2 and (not t1 or rng.uniform() < 0.5)
    eta = (pick_eta(rng), pick_eta(rng))
    weak = tilt_fn(3 * DEG)
    if at2:
        # vertex 2 refracts from the inside; triangle 1 lies deep inside and
        # far to the side, so x1 -> x2 always arrives beyond critical
        e2 = eta[1]
        crit = np.arcsin(1 / e2)
        s2 = log_uniform(rng, 0.3, 3)
        g2 = unit(rng.normal(size=3))
        uv2 = rand_uv(rng)
        x2 = rng.normal(size=3)
        p2 = place_triangle(rng, s2, g2, x2, uv2)
        n2 = weak(rng, p2, g2)
        g2 = geo_normal(p2, n2)
        th = rng.uniform(crit + 8 * DEG, 85 * DEG)
        tang = random_tangent(rng, g2)
        w = np.cos(th) * (-g2) + np.sin(th) * tang      # from x2 towards x1 (inside)
        D = s2 * rng.uniform(4, 15)
        x1 = x2 + D * w
        s1 = D * rng.uniform(0.03, 0.15)
        uv1 = rand_uv(rng)
        s12 = 1.0 if rng.uniform() < 0.7 or t1 else -1.0
        g1 = s12 * cone(rng, -w, 50 * DEG)
        p1 = place_triangle(rng, s1, g1, x1, uv1)
        n1 = tilt_fn(15 * DEG)(rng, p1, g1)
        p, n = np.stack((p1, p2)), np.stack((n1, n2))
        # start from the law at vertex 1 (inverted) towards x2
        g1 = geo_normal(p1, n1)
        s12 = np.sign((x2 - p1[0]) @ g1)
        sA = -s12 if t1 else s12
        w12 = unit(x2 - x1)
        e_n = eta[0] if (t1 and s12 < 0) else 1.0
        e_p = eta[0] if (t1 and sA < 0) else 1.0
        wA = scatter(w12, interp_normal(n1, uv1), e_n, e_p, t1)
        if wA is None or (wA @ g1) * sA <= 1e-6:
            return None
        a = x1 + wA * s2 * rng.uniform(1, 10)
        # end outside triangle 2 along a would-be (nearly grazing) exit
        if scatter(-w12, interp_normal(n2, uv2), e2, 1.0, True) is not None:
            return None
        wt = -unit(w - (w @ g2) * g2)
        de = rng.uniform(1, 20) * DEG
        b = x2 + (np.cos(de) * wt + np.sin(de) * g2) * s2 * rng.uniform(1, 10)
        # certificate
        if np.any(((p1 - p2[0]) @ g2) >= 0):
            return None
        X1, _ = _grid_points(p1, n1, 21)
        X2, N2 = _grid_points(p2, n2, 31)
        W = unit(X1[:, None, :] - X2[None, :, :])
        sin_t = np.linalg.norm(np.cross(W, N2[None, :, :]), axis=2)
        if np.min(e2 * sin_t) < 1.02:
            return None
        sub = "tir2"
    else:
        # vertex 1 refracts from the inside (start in the dense medium)
        e1 = eta[0]
        crit = np.arcsin(1 / e1)
        s1 = log_uniform(rng, 0.3, 3)
        g1 = unit(rng.normal(size=3))
        uv1 = rand_uv(rng)
        x1 = rng.normal(size=3)
        p1 = place_triangle(rng, s1, g1, x1, uv1)
        n1 = weak(rng, p1, g1)
        g1 = geo_normal(p1, n1)
        th = rng.uniform(crit + 8 * DEG, 85 * DEG)
        tang = random_tangent(rng, g1)
        w = np.cos(th) * (-g1) + np.sin(th) * tang      # from x1 towards start
        dA = s1 * rng.uniform(4, 20)
        a = x1 + dA * w
        if scatter(w, interp_normal(n1, uv1), e1, 1.0, True) is not None:
            return None
        # would-be exit direction (nearly grazing, outside) to x2
        wt = -unit(w - (w @ g1) * g1)
        de = rng.uniform(3, 30) * DEG
        wx = np.cos(de) * wt + np.sin(de) * g1
        D = s1 * rng.uniform(1, 6)
        x2 = x1 + D * wx
        s2 = s1 * rng.uniform(0.3, 1.5)
        uv2 = rand_uv(rng)
        s21 = (-1.0 if rng.uniform() < 0.5 else 1.0) if t2 else 1.0
        g2 = s21 * cone(rng, -wx, 50 * DEG)
        p2 = place_triangle(rng, s2, g2, x2, uv2)
        n2 = tilt_fn(15 * DEG)(rng, p2, g2)
        p, n = np.stack((p1, p2)), np.stack((n1, n2))
        g2 = geo_normal(p2, n2)
        s21 = np.sign((x1 - p2[0]) @ g2)
        sB = -s21 if t2 else s21
        e_p = eta[1] if (t2 and s21 < 0) else 1.0
        e_n = eta[1] if (t2 and sB < 0) else 1.0
        wB = scatter(unit(x1 - x2), interp_normal(n2, uv2), e_p, e_n, t2)
        if wB is None or (wB @ g2) * sB <= 1e-6:
            b = x2 + sB * g2 * s2 * rng.uniform(1, 10) + random_tangent(rng, g2) * s2
        else:
            b = x2 + wB * s2 * rng.uniform(1, 10)
        X1, N1 = _grid_points(p1, n1, 41)
        W = unit(a - X1)
        sin_t = np.linalg.norm(np.cross(W, N1), axis=1)
        if np.min(e1 * sin_t) < 1.02:
            return None
        sub = "tir1"
    return case(chain, p, n, eta, a, b, sub, tir=np.stack((uv1, uv2)))


def gen_random(rng, chain):
    s1, s2 = log_uniform(rng, 0.1, 10), log_uniform(rng, 0.1, 10)
    S = max(s1, s2)
    p1 = place_triangle(rng, s1, unit(rng.normal(size=3)), rng.normal(size=3) * S)
    p2 = place_triangle(rng, s2, unit(rng.normal(size=3)), p1.mean(0) + rng.normal(size=3) * 2 * S)
    g1 = unit(np.cross(p1[1] - p1[0], p1[2] - p1[0])) * rng.choice([-1, 1])
    n1 = tilted_normals(rng, g1, 45 * DEG)
    g2 = unit(np.cross(p2[1] - p2[0], p2[2] - p2[0])) * rng.choice([-1, 1])
    n2 = tilted_normals(rng, g2, 45 * DEG)
    c = 0.5 * (p1.mean(0) + p2.mean(0))
    a = c + rng.uniform(-3, 3, 3) * S
    b = c + rng.uniform(-3, 3, 3) * S
    return case(chain, np.stack((p1, p2)), np.stack((n1, n2)), (pick_eta(rng), pick_eta(rng)), a, b, "random")


# ---- close pairs: endpoints near a caustic of the chain -------------------
def _caustic_candidates(rng, chain, exponents, sub_prefix="caustic"):
    """A curved pair, a start, and a point on the caustic of the traced ray
    field start -> x1(u1, v1) -> x2 -> out (or of the field traced back from
    the end). Returns a list of cases (several offsets across the caustic)."""
    p, n, eta, (sA, s12, s21, sB), H = facing_pair(rng, chain, kr=(0.5, 2.5))
    g1 = geo_normal(p[0], n[0])
    backward = rng.uniform() < 0.5
    if backward:
        # trace from the end: reverse the chain (triangle 2 first)
        pr, nr, er, chr_ = p[::-1], n[::-1], eta[::-1], chain[::-1]
        g2 = geo_normal(p[1], n[1])
        src = p[1].mean(0) + random_tangent(rng, g2) * rng.uniform(0, 0.6) + sB * g2 * H * log_uniform(rng, 0.2, 3)
        if np.sign((src - p[1][0]) @ g2) != sB:
            return []
    else:
        pr, nr, er, chr_ = p, n, eta, chain
        src = p[0].mean(0) + np.r_[rng.normal(size=2) * 0.6, 0] + sA * g1 * H * log_uniform(rng, 0.2, 3)
        if np.sign((src - p[0][0]) @ g1) != sA:
            return []
    uv = rand_uv(rng, 0.1)
    base = trace_forward(chr_, pr, nr, er, src, uv)
    if base is None:
        return []
    x2, uv2, d = base
    lam2 = np.r_[1 - uv2.sum(), uv2]
    if lam2.min() < 0.05:
        return []
    h = 1e-6
    cols_x, cols_d = [], []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fp = trace_forward(chr_, pr, nr, er, src, uv + e)
        fm = trace_forward(chr_, pr, nr, er, src, uv - e)
        if fp is None or fm is None:
            return []
        cols_x.append((fp[0] - fm[0]) / (2 * h))
        cols_d.append((fp[2] - fm[2]) / (2 * h))

    roots = caustic_distances(cols_x, cols_d, d, 0.1 * H, 30 * H)
    if len(roots) == 0:
        return []
    t = roots[0] if rng.uniform() < 0.7 else roots[-1]
    C = x2 + t * d
    m = unit(np.cross(cols_x[0] + t * cols_d[0], d))
    if not np.all(np.isfinite(m)):
        return []
    m = m - d * (m @ d)
    m = unit(m)
    out = []
    scale = max(1.0, t)
    for k in exponents:
        for sgn in (-1, 1):
            q = C + sgn * scale * 10.0 ** k * m
            if backward:
                out.append(case(chain, p, n, eta, q, src, sub_prefix + "_start"))
            else:
                out.append(case(chain, p, n, eta, src, q, sub_prefix + "_end"))
    return out


def gen_close_pair(rng, chain):
    """Endpoint 10^-9 .. 10^-6 (relative) across a caustic, on both sides."""
    return _caustic_candidates(rng, chain, exponents=(rng.uniform(-9.0, -6.0),))


def gen_fold(rng, chain):
    """Endpoint 10^-12 .. 10^-6 (relative) across a caustic: pairs 1e-6 .. 1e-3 apart."""
    return _caustic_candidates(rng, chain, exponents=(rng.uniform(-12.0, -6.0),), sub_prefix="fold")


def gen_multi_caustic(rng, chain):
    """Endpoint moved well across a caustic of the chain: two separated roots."""
    return _caustic_candidates(rng, chain, exponents=(-3.0, -2.3, -1.6), sub_prefix="beyond_caustic")


# --------------------------------------------------------------------------
# job: draw, solve, check, accept
# --------------------------------------------------------------------------
def _pairs(roots):
    if len(roots) < 2:
        return np.zeros((0, 2), int), np.zeros(0)
    d = np.linalg.norm(roots[:, None] - roots[None], axis=2)
    i, j = np.triu_indices(len(roots), 1)
    return np.stack((i, j), 1), d[i, j]


def _edge_dist(q):
    """Min barycentric coordinate of each vertex: (k, 2)."""
    return np.stack((np.min(np.c_[q[:, 0], q[:, 1], 1 - q[:, 0] - q[:, 1]], axis=1),
                     np.min(np.c_[q[:, 2], q[:, 3], 1 - q[:, 2] - q[:, 3]], axis=1)), axis=1)


def _ambiguous(roots, allow_pairs):
    if len(roots) == 0:
        return None
    ed = _edge_dist(roots)
    for k in range(2):
        other = ed[:, 1 - k]
        if np.any((np.abs(ed[:, k]) < AMBIG_EDGE) & (other > -AMBIG_EDGE)):
            return "reject_edge"
    near = roots[np.min(ed, axis=1) > -1e-2]
    _, d = _pairs(near)
    if d.size and d.min() < AMBIG_DOUBLE:
        return "reject_double"
    if not allow_pairs and d.size and d.min() < AMBIG_PAIR:
        return "reject_fold"
    return None


def _cusp(sols):
    """Three solutions within AMBIG_PAIR of one another (a cusp of the caustic, where three roots
    merge): kept out of the fold class, which holds pairs."""
    q = sols.reshape(-1, 4)
    if len(q) < 3:
        return False
    d = np.linalg.norm(q[:, None] - q[None], axis=2)
    return bool(np.any((d < AMBIG_PAIR).sum(axis=1) >= 3))


def _close_pair(sols):
    """Best close pair among admissible solutions: (dv1, dist) or None."""
    q = sols.reshape(-1, 4)
    ij, d = _pairs(q)
    best = None
    for (i, j), dd in zip(ij, d):
        dv1 = abs(q[i, 1] - q[j, 1])
        if dv1 < PAIR_DV1 and dd > AMBIG_DOUBLE:
            if best is None or dd > best[1]:
                best = (dv1, dd)
    return best


GENERATORS = {
    "scale": gen_scale, "normals": gen_normals, "edge": gen_edge, "multi": gen_multi,
    "parallel": gen_parallel, "tir": gen_tir, "random": gen_random, "close_pair": gen_close_pair,
    "shading_side": gen_shading_side, "fold": gen_fold,
}


def _solve(batch):
    return solve_double_batch(
        np.array([c["chain"] for c in batch]), np.array([c["p"] for c in batch]),
        np.array([c["n"] for c in batch]), np.array([c["eta"] for c in batch]),
        np.array([c["a"] for c in batch]), np.array([c["b"] for c in batch]))


def _check(cat, c, o, stats, failures):
    """Correctness checks on every solved draw (kept or not)."""
    sols = o["uv"]
    stats["solved"] += 1
    if c["planted"] is not None and _edge_dist(c["planted"].reshape(1, 4)).min() > 1e-6:
        stats["planted"] += 1
        d = np.linalg.norm(sols.reshape(-1, 4) - c["planted"].reshape(4), axis=1) if len(sols) else np.array([np.inf])
        if d.min() <= PLANT_MATCH_TOL:
            stats["planted_found"] += 1
        else:
            failures.append(f"{cat}/{c['chain']}/{c['sub']}: planted {c['planted'].ravel()} not found "
                            f"(got {sols.reshape(-1, 4)})")
    if c["tir"] is not None:
        stats["tir"] += 1
        if len(sols):
            failures.append(f"{cat}/{c['chain']}/{c['sub']}: {len(sols)} solutions in a certified TIR case")


def _verdict(cat, o):
    """None if the solved draw is acceptable for the category, else a reason."""
    why = _ambiguous(o["roots"], allow_pairs=(cat in ("close_pair", "fold")))
    if why:
        return why
    if cat == "multi" and len(o["uv"]) < 2:
        return "reject_lt2"
    if cat == "fold" and _cusp(o["uv"]):
        return "reject_cusp"
    if cat in ("close_pair", "fold") and _close_pair(o["uv"]) is None:
        return "reject_no_pair"
    return None


def run_job(job):
    """Draw groups of candidate cases (most generators give one; the caustic
    ones give several offsets across a caustic), solve them in batches and
    accept at most one case per group: the first acceptable one."""
    cat, chain, target = job
    rng = np.random.default_rng([SEEDS[cat], CHAINS.index(chain)])
    gen = GENERATORS[cat]
    stats = Counter()
    failures = []
    accepted = []
    t0 = time.time()
    while len(accepted) < target:
        need = target - len(accepted)
        ngroups = min(64, (4 if cat in ("multi", "close_pair", "fold") else 1) * need + 4)
        groups = []
        while len(groups) < ngroups:
            stats["draws"] += 1
            g = gen(rng, chain)
            g = [] if g is None else (g if isinstance(g, list) else [g])
            keep = []
            for c in g:
                if c["planted"] is not None:
                    ok, res = admissible_double_batch(c["chain"], c["p"][None], c["n"][None], c["eta"][None],
                                                      c["a"][None], c["b"][None], c["planted"][None])
                    if not ok[0] or res[0] > 1e-11:
                        stats["skip_planted_check"] += 1
                        continue
                keep.append(c)
            if keep:
                groups.append(keep)
            else:
                stats["skipped"] += 1
        out = _solve([c for g in groups for c in g])
        k = 0
        for g in groups:
            chosen = None
            reasons = []
            for c in g:
                o = out[k]
                k += 1
                _check(cat, c, o, stats, failures)
                if chosen is None:
                    why = _verdict(cat, o)
                    if why is None:
                        chosen = (c, o, _close_pair(o["uv"]) if cat in ("close_pair", "fold") else None)
                    else:
                        reasons.append(why)
            if chosen is None:
                stats[reasons[-1]] += 1
            elif len(accepted) < target:
                accepted.append(chosen)
    stats["seconds"] = time.time() - t0
    return cat, chain, accepted, stats, failures


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=OUT_PATH)
    ap.add_argument("--only", default=None, help="comma-separated categories (testing)")
    ap.add_argument("--audit", action="store_true", help=f"the audit categories {AUDIT_CATEGORIES} into {AUDIT_PATH}")
    ap.add_argument("--scale-targets", type=float, default=1.0, help="testing: shrink targets")
    args = ap.parse_args()
    t0 = time.time()
    cats = CATEGORIES if args.only is None else args.only.split(",")
    if args.audit:
        cats = AUDIT_CATEGORIES
        if args.out == OUT_PATH:
            args.out = AUDIT_PATH
    jobs = [(cat, ch, int(np.ceil(targets(cat, ch) * args.scale_targets))) for cat in cats for ch in CHAINS]
    jobs = [j for j in jobs if j[2] > 0]
    heavy = {"close_pair": 0, "fold": 0, "multi": 1, "tir": 2}
    order = sorted(range(len(jobs)), key=lambda i: heavy.get(jobs[i][0], 9))
    if args.workers > 1:
        with Pool(args.workers) as pool:
            res = pool.map(run_job, [jobs[i] for i in order], chunksize=1)
    else:
        res = [run_job(jobs[i]) for i in order]
    res = {(r[0], r[1]): r for r in res}

    A = {k: [] for k in ("chain", "p", "n", "eta", "start", "end", "category", "subcategory")}
    S = {k: [] for k in ("sol_case", "sol_uv", "sol_point", "sol_edge", "sol_residual")}
    planted_case, planted_uv, tir_case, tir_uv = [], [], [], []
    pair_case, pair_dv1, pair_dist = [], [], []
    failures = []
    rows = []
    for cat, ch, _ in jobs:
        _, _, accepted, stats, fails = res[(cat, ch)]
        failures += fails
        counts = Counter()
        nsol = 0
        max_res = 0.0
        npairs = 0
        for c, o, cp in accepted:
            ci = len(A["chain"])
            A["chain"].append(ch)
            A["p"].append(c["p"])
            A["n"].append(c["n"])
            A["eta"].append(c["eta"])
            A["start"].append(c["a"])
            A["end"].append(c["b"])
            A["category"].append(cat)
            A["subcategory"].append(c["sub"])
            if c["planted"] is not None:
                planted_case.append(ci)
                planted_uv.append(c["planted"])
            if c["tir"] is not None:
                tir_case.append(ci)
                tir_uv.append(c["tir"])
            sols = o["uv"]
            counts[min(len(sols), 3)] += 1
            nsol += len(sols)
            if len(sols):
                ok, r = admissible_double_batch(np.full(len(sols), ch), np.repeat(c["p"][None], len(sols), 0),
                                                np.repeat(c["n"][None], len(sols), 0),
                                                np.repeat(c["eta"][None], len(sols), 0),
                                                np.repeat(c["a"][None], len(sols), 0),
                                                np.repeat(c["b"][None], len(sols), 0), sols)
                if not ok.all():
                    failures.append(f"{cat}/{ch}: stored root not admissible (res {r})")
                max_res = max(max_res, float(r.max()))
            cpair = _close_pair(sols)
            if cpair is not None:
                npairs += 1
            if cat in ("close_pair", "fold"):
                pair_case.append(ci)
                pair_dv1.append(cp[0])
                pair_dist.append(cp[1])
            for s, r in zip(sols, o["uv_residual"]):
                S["sol_case"].append(ci)
                S["sol_uv"].append(s)
                S["sol_point"].append(np.stack((bary_point(c["p"][0], s[0]), bary_point(c["p"][1], s[1]))))
                S["sol_edge"].append(_edge_dist(s.reshape(1, 4)).min())
                S["sol_residual"].append(r)
        rows.append((cat, ch, len(accepted), nsol, counts, npairs, stats, max_res))

    def arr(x, shape, dt=float):
        return np.array(x, dtype=dt).reshape(shape)

    np.savez_compressed(
        args.out,
        chain=np.array(A["chain"], dtype="<U2"),
        p=arr(A["p"], (-1, 2, 3, 3)), n=arr(A["n"], (-1, 2, 3, 3)), eta=arr(A["eta"], (-1, 2)),
        start=arr(A["start"], (-1, 3)), end=arr(A["end"], (-1, 3)),
        category=np.array(A["category"]), subcategory=np.array(A["subcategory"]),
        sol_case=arr(S["sol_case"], (-1,), np.int64), sol_uv=arr(S["sol_uv"], (-1, 2, 2)),
        sol_point=arr(S["sol_point"], (-1, 2, 3)), sol_edge=arr(S["sol_edge"], (-1,)),
        sol_residual=arr(S["sol_residual"], (-1,)),
        planted_case=arr(planted_case, (-1,), np.int64), planted_uv=arr(planted_uv, (-1, 2, 2)),
        tir_case=arr(tir_case, (-1,), np.int64), tir_uv=arr(tir_uv, (-1, 2, 2)),
        pair_case=arr(pair_case, (-1,), np.int64), pair_dv1=arr(pair_dv1, (-1,)),
        pair_dist=arr(pair_dist, (-1,)),
    )

    hdr = (f"{'category':<11}{'chain':<6}{'cases':>6}{'sols':>6}{'0':>5}{'1':>5}{'2':>5}{'3+':>5}"
           f"{'pairs':>6}{'plant':>11}{'tir':>5}{'max_res':>10}{'draws':>7}{'sec':>6}  rejects")
    print(hdr)
    print("-" * len(hdr))
    tot = Counter()
    for cat, ch, nc, ns, cnt, npairs, st, mr in rows:
        rej = ", ".join(f"{k[7:]}={v}" for k, v in sorted(st.items()) if k.startswith("reject_"))
        print(f"{cat:<11}{ch:<6}{nc:>6}{ns:>6}{cnt[0]:>5}{cnt[1]:>5}{cnt[2]:>5}{cnt[3]:>5}{npairs:>6}"
              f"{st['planted_found']:>6}/{st['planted']:<4}{st['tir']:>5}{mr:>10.1e}{st['draws']:>7}"
              f"{st['seconds']:>6.0f}  {rej}")
        tot["cases"] += nc
        tot["sols"] += ns
        tot[ch] += nc
    print("-" * len(hdr))
    print(f"total cases {tot['cases']} (" + ", ".join(f"{c} {tot[c]}" for c in CHAINS) + f"), solutions {tot['sols']}, "
          f"planted stored {len(planted_case)}, tir stored {len(tir_case)}, close pairs stored {len(pair_case)}")
    print(f"wrote {args.out} ({os.path.getsize(args.out) / 1e6:.2f} MB) in {time.time() - t0:.0f} s")
    if failures:
        print(f"{len(failures)} FAILURES:")
        for f in failures[:50]:
            print("  " + f)
        raise SystemExit(1)


if __name__ == "__main__":
    main()
