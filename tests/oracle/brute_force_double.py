"""Brute-force oracle for two-vertex specular chains (RR, RT, TR, TT).

Independent reference implementation: pure numpy, shares no code with the
production solver. A chain x0 -> x1 -> x2 -> x3 (x0 = start, x3 = end) has
vertex 1 on triangle 1 and vertex 2 on triangle 2, each a reflection (R) or a
refraction (T). The unknowns are q = (u1, v1, u2, v2).

Method. A vectorized Levenberg-Marquardt iteration over many seeds of many
cases at once polishes the exact, unsquared constraints

    r_i = normalize(h_i) x normalize(n_i(u_i, v_i)),   i = 1, 2,
    h_i = eta_prev * w_prev + eta_next * w_next,

(two 3-vectors, 6 equations in 4 unknowns, rank 4 at a regular root; no
tangent basis is needed). The Jacobian is analytic (forward-mode directional
derivatives along the four coordinates).

Seeds (all per case):
  (a) forward traces: a dense barycentric grid on triangle 1 (with a small
      margin outside); each x1 is hit from the start, the exactly
      reflected/refracted ray is intersected with triangle 2's plane, giving
      (u2, v2). Vertex 1 then holds exactly, only vertex 2 is off.
  (b) backward traces: the same from the end through a grid on triangle 2
      into triangle 1's plane (the law is symmetric in its two directions).
      For T both branches of the direction (the physical one and the
      "mirrored" one) are used where they lie on the required geometric side.
  (c) a coarse product grid (points of triangle 1 x points of triangle 2), a
      safety net for roots the traced seeds might not reach.
  (d) refinement clouds: around every root found, traced seeds at radii
      3e-2 .. 3e-5 in (u1, v1) and in (u2, v2), repeated for newly found
      roots, so that the twin of a near-fold (caustic) pair is found too.

Side and index bookkeeping. The geometric sides of the start (w.r.t. plane 1)
and of the end (w.r.t. plane 2) are fixed; the chain then fixes on which side
of plane 1 x2 must lie and on which side of plane 2 x1 must lie, hence all
four indices. The iteration uses these fixed indices (a smooth residual); the
actual sides of x1 and x2 are checked afterwards.

Frame. Each triangle keeps its own origin (its vertex p0); only the constant
offset p2_0 - p1_0 couples them, and all lengths are divided by the larger
triangle's longest edge. Tiny triangles far from the endpoints (or from each
other) thus keep full relative precision in every direction vector.

Conventions (binding, see the project brief): x(u,v) = (1-u-v) p0 + u p1 + v p2,
n(u,v) likewise (unnormalized). Geometric normal g = (p1-p0) x (p2-p0) flipped so
g.(n0+n1+n2) > 0; q is outside if (q-p0).g > 0 (index 1), inside if < 0 (index
eta). R: neighbours on the same side; T: on opposite sides. Admissible: both
vertices inside their triangles, side conditions at both vertices, x1 != x2,
max_i |r_i| < 1e-9 (roots here converge to ~1e-14).
"""

from __future__ import annotations

import numpy as np

# A seed counts as converged below this residual (max over both vertices of
# |r_i|, the sine of the angle between h_i and n_i).
CONVERGED_TOL = 1e-11
# Converging seeds are pushed on towards this (the rounding floor).
FINISH_TOL = 1e-14
# Roots closer than this in the 4 coordinates (u1, v1, u2, v2) are one root.
DEDUP_TOL = 1e-8
# Inside-test tolerance (only rounding).
INSIDE_TOL = 1e-12
# Seeds further outside either triangle than this (barycentric) are dropped.
DOMAIN_MARGIN = 0.6
# Traced seeds landing further than this outside the other triangle are not used.
TRACE_MARGIN = 0.35
# Stall pruning: every STALL_EVERY iterations a seed above STALL_FLOOR must
# have cut its residual by STALL_FACTOR.
STALL_EVERY = 15
STALL_FACTOR = 0.5
STALL_FLOOR = 1e-6
# Longest LM step (Euclidean, in the 4 barycentric coordinates).
MAX_STEP = 0.25
# Radii of the refinement clouds around found roots (barycentric units).
REFINE_RADII = (3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5)
REFINE_DIRS = 8
# Seeds per LM call (memory bound).
CHUNK_SEEDS = 120_000


# --------------------------------------------------------------------------
# small vectorized helpers (last axis = 3-vector)
# --------------------------------------------------------------------------
def _dot(x, y):
    return np.sum(x * y, axis=-1)


def _cross(x, y):
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    return np.stack((x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0), axis=-1)


def _norm(x):
    return np.sqrt(_dot(x, x))


def _unit(x):
    L = _norm(x)[..., None]
    return x / np.where(L > 0, L, 1.0), L


# --------------------------------------------------------------------------
# case preparation
# --------------------------------------------------------------------------
class _Cases:
    """Per-case data in the local frame, as (C, ...) arrays; ``take`` gathers
    rows so the same object serves as the per-seed parameter table."""

    FIELDS = (
        "E1a", "E1b", "E2a", "E2b", "D12", "A1", "B2",
        "N10", "D1a", "D1b", "N20", "D2a", "D2b", "G1", "G2",
        "ea1", "eb1", "ea2", "eb2", "T1", "T2", "s12", "s21", "sA", "sB",
    )

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)

    def take(self, idx):
        return _Cases(**{k: getattr(self, k)[idx] for k in self.FIELDS})


def _as_batch(chain, p, n, eta, a, b):
    p = np.asarray(p, dtype=float).reshape(-1, 2, 3, 3)
    C = p.shape[0]
    n = np.asarray(n, dtype=float).reshape(C, 2, 3, 3)
    a = np.asarray(a, dtype=float).reshape(C, 3)
    b = np.asarray(b, dtype=float).reshape(C, 3)
    eta = np.asarray(eta, dtype=float)
    if eta.size == 2 * C:
        eta = eta.reshape(C, 2)
    eta = np.broadcast_to(eta, (C, 2))
    chain = np.broadcast_to(np.asarray(chain).astype(str), (C,))
    return chain, p, n, eta, a, b


def _prepare(chain, p, n, eta, a, b):
    """Move cases to the local frame and fix sides and indices.

    Returns (cases, valid): ``valid`` is False for degenerate triangles or an
    endpoint exactly on its triangle's plane (no admissible path then).
    """
    chain, p, n, eta, a, b = _as_batch(chain, p, n, eta, a, b)
    C = p.shape[0]
    t1 = np.array([c[0] == "T" for c in chain])
    t2 = np.array([c[1] == "T" for c in chain])
    bad_chain = np.array([len(c) != 2 or any(ch not in "RT" for ch in c) for c in chain])

    e = {}
    Ls = []
    for k in range(2):
        p0 = p[:, k, 0]
        ea_ = p[:, k, 1] - p0
        eb_ = p[:, k, 2] - p0
        ec_ = p[:, k, 2] - p[:, k, 1]
        Ls.append(np.maximum(np.maximum(_norm(ea_), _norm(eb_)), _norm(ec_)))
        e[k] = (ea_, eb_)
    L = np.maximum(Ls[0], Ls[1])
    Lsafe = np.where(L > 0, L, 1.0)[:, None]
    E1a, E1b = e[0][0] / Lsafe, e[0][1] / Lsafe
    E2a, E2b = e[1][0] / Lsafe, e[1][1] / Lsafe
    D12 = (p[:, 1, 0] - p[:, 0, 0]) / Lsafe
    A1 = (a - p[:, 0, 0]) / Lsafe
    B2 = (b - p[:, 1, 0]) / Lsafe

    nl = []
    orient = []
    G = []
    for k, (Ea, Eb) in enumerate(((E1a, E1b), (E2a, E2b))):
        nk = n[:, k]
        s = np.max(np.linalg.norm(nk, axis=2), axis=1)
        s = np.where(s > 0, s, 1.0)[:, None, None]
        nk = nk / s
        nl.append(nk)
        g = _cross(Ea, Eb)
        o = _dot(g, nk.sum(axis=1))
        orient.append(o)
        G.append(g * np.sign(o)[:, None])
    G1, G2 = G
    sA = np.sign(_dot(A1, G1))
    sB = np.sign(_dot(B2, G2))
    s12 = np.where(t1, -sA, sA)   # required side of x2 w.r.t. plane 1
    s21 = np.where(t2, -sB, sB)   # required side of x1 w.r.t. plane 2

    eta1, eta2 = eta[:, 0], eta[:, 1]
    ea1 = np.where(t1 & (sA < 0), eta1, 1.0)
    eb1 = np.where(t1 & (s12 < 0), eta1, 1.0)
    ea2 = np.where(t2 & (s21 < 0), eta2, 1.0)
    eb2 = np.where(t2 & (sB < 0), eta2, 1.0)

    valid = (
        (Ls[0] > 0) & (Ls[1] > 0) & (orient[0] != 0) & (orient[1] != 0)
        & (sA != 0) & (sB != 0) & ~bad_chain & np.all(np.isfinite(eta), axis=1)
    )
    P = _Cases(
        E1a=E1a, E1b=E1b, E2a=E2a, E2b=E2b, D12=D12, A1=A1, B2=B2,
        N10=nl[0][:, 0], D1a=nl[0][:, 1] - nl[0][:, 0], D1b=nl[0][:, 2] - nl[0][:, 0],
        N20=nl[1][:, 0], D2a=nl[1][:, 1] - nl[1][:, 0], D2b=nl[1][:, 2] - nl[1][:, 0],
        G1=G1, G2=G2, ea1=ea1, eb1=eb1, ea2=ea2, eb2=eb2, T1=t1, T2=t2,
        s12=s12, s21=s21, sA=sA, sB=sB,
    )
    P.L = L
    return P, valid


# --------------------------------------------------------------------------
# residual and analytic Jacobian
# --------------------------------------------------------------------------
def _d_unit(w, L, dd):
    """Directional derivative of normalize(d) (w = unit d, L = |d|) along dd."""
    return (dd - w * _dot(w, dd)[..., None]) / L


def _evaluate(q, P, jacobian=False):
    """Residual of both vertices at rows q (N, 4).

    Returns (r (N, 6), res (N,) = max(|r1|, |r2|), healthy (N,)) and, with
    jacobian, J (N, 6, 4).
    """
    u1, v1, u2, v2 = (q[:, k : k + 1] for k in range(4))
    off1 = u1 * P.E1a + v1 * P.E1b
    off2 = u2 * P.E2a + v2 * P.E2b
    dA = P.A1 - off1
    d12 = P.D12 + off2 - off1
    dB = P.B2 - off2
    n1 = P.N10 + u1 * P.D1a + v1 * P.D1b
    n2 = P.N20 + u2 * P.D2a + v2 * P.D2b
    wA, lA = _unit(dA)
    w12, l12 = _unit(d12)
    wB, lB = _unit(dB)
    ea1, eb1 = P.ea1[:, None], P.eb1[:, None]
    ea2, eb2 = P.ea2[:, None], P.eb2[:, None]
    h1 = ea1 * wA + eb1 * w12
    h2 = -ea2 * w12 + eb2 * wB
    hh1, lh1 = _unit(h1)
    hh2, lh2 = _unit(h2)
    nn1, ln1 = _unit(n1)
    nn2, ln2 = _unit(n2)
    r1 = _cross(hh1, nn1)
    r2 = _cross(hh2, nn2)
    r = np.concatenate((r1, r2), axis=1)
    res = np.maximum(_norm(r1), _norm(r2))
    healthy = (
        (lA[:, 0] > 0) & (l12[:, 0] > 1e-300) & (lB[:, 0] > 0)
        & (lh1[:, 0] > 1e-12) & (lh2[:, 0] > 1e-12)
        & (ln1[:, 0] > 1e-9) & (ln2[:, 0] > 1e-9)
        & np.isfinite(res)
    )
    if not jacobian:
        return r, res, healthy

    N = q.shape[0]
    z = np.zeros((N, 3))
    # tangents along (u1, v1, u2, v2), shape (N, 4, 3)
    ddA = np.stack((-P.E1a, -P.E1b, z, z), axis=1)
    dd12 = np.stack((-P.E1a, -P.E1b, P.E2a, P.E2b), axis=1)
    ddB = np.stack((z, z, -P.E2a, -P.E2b), axis=1)
    dn1 = np.stack((P.D1a, P.D1b, z, z), axis=1)
    dn2 = np.stack((z, z, P.D2a, P.D2b), axis=1)
    e3 = lambda x: x[:, None, :]  # noqa: E731
    l3 = lambda x: x[:, None, :]  # noqa: E731  (N,1) -> (N,1,1)
    dwA = _d_unit(e3(wA), l3(lA), ddA)
    dw12 = _d_unit(e3(w12), l3(l12), dd12)
    dwB = _d_unit(e3(wB), l3(lB), ddB)
    dh1 = ea1[:, :, None] * dwA + eb1[:, :, None] * dw12
    dh2 = -ea2[:, :, None] * dw12 + eb2[:, :, None] * dwB
    dhh1 = _d_unit(e3(hh1), l3(lh1), dh1)
    dhh2 = _d_unit(e3(hh2), l3(lh2), dh2)
    dnn1 = _d_unit(e3(nn1), l3(ln1), dn1)
    dnn2 = _d_unit(e3(nn2), l3(ln2), dn2)
    dr1 = _cross(dhh1, e3(nn1)) + _cross(e3(hh1), dnn1)
    dr2 = _cross(dhh2, e3(nn2)) + _cross(e3(hh2), dnn2)
    J = np.concatenate((dr1, dr2), axis=2).transpose(0, 2, 1)  # (N, 6, 4)
    return r, res, healthy, J


# --------------------------------------------------------------------------
# vectorized Levenberg-Marquardt
# --------------------------------------------------------------------------
def _outside_amount(q):
    """Largest barycentric excursion outside either triangle (<= 0 inside)."""
    u1, v1, u2, v2 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.max(np.stack((-u1, -v1, u1 + v1 - 1, -u2, -v2, u2 + v2 - 1)), axis=0)


def _lm(q, P, max_iter=150, stall_check=True):
    """Polish seeds q (N, 4) with per-seed parameters P; returns (q, res, converged)."""
    q = q.copy()
    _, res, ok = _evaluate(q, P)
    res = np.where(ok, res, np.inf)
    alive = ok & (_outside_amount(q) < DOMAIN_MARGIN)
    act = np.flatnonzero(alive)
    Pa = P.take(act)
    lam = np.full(act.size, 1e-3)
    fails = np.zeros(act.size, dtype=int)
    checkpoint = res[act].copy()
    eye = np.eye(4)

    for it in range(1, max_iter + 1):
        if act.size == 0:
            break
        x = q[act]
        r, rn, ok, J = _evaluate(x, Pa, jacobian=True)
        ss = _dot(r, r)
        A = np.einsum("nki,nkj->nij", J, J)
        g = np.einsum("nki,nk->ni", J, r)
        tr = np.trace(A, axis1=1, axis2=2)
        mu = lam * 0.25 * tr + 1e-30
        M = A + mu[:, None, None] * eye
        good = np.isfinite(M).all(axis=(1, 2)) & np.isfinite(g).all(axis=1) & (tr > 0)
        M[~good] = eye
        g[~good] = 0.0
        step = -np.linalg.solve(M, g[:, :, None])[:, :, 0]
        sl = _norm(step)
        good &= np.isfinite(sl)
        scale = np.where(sl > MAX_STEP, MAX_STEP / np.where(sl > 0, sl, 1.0), 1.0)
        step = np.where(good[:, None], step * scale[:, None], 0.0)

        xt = x + step
        rt, rtn, okt = _evaluate(xt, Pa)
        sst = np.where(okt, _dot(rt, rt), np.inf)
        accept = good & (sst < ss)
        x = np.where(accept[:, None], xt, x)
        rn = np.where(accept, rtn, rn)
        lam = np.where(accept, np.maximum(lam * 0.2, 1e-15), lam * 5.0)
        fails = np.where(accept, 0, fails + 1)
        q[act] = x
        res[act] = rn

        finished = (rn < FINISH_TOL) | ((fails >= 8) & (rn < CONVERGED_TOL))
        dropped = (
            (_outside_amount(x) >= DOMAIN_MARGIN)
            | ~ok
            | ~np.isfinite(rn)
            | ((lam > 1e10) & (rn >= CONVERGED_TOL))
        )
        if stall_check and it % STALL_EVERY == 0:
            dropped |= (rn > STALL_FLOOR) & (rn > STALL_FACTOR * checkpoint)
            checkpoint = rn.copy()
        alive[act[dropped]] = False
        keep = ~(finished | dropped)
        act = act[keep]
        lam = lam[keep]
        fails = fails[keep]
        checkpoint = checkpoint[keep]
        Pa = Pa.take(keep)

    converged = alive & (res < CONVERGED_TOL)
    return q, res, converged


# --------------------------------------------------------------------------
# seeds
# --------------------------------------------------------------------------
def _bary_grid(m, lo=0.0, hi=1.0):
    t = np.linspace(lo, hi, m)
    u, v = np.meshgrid(t, t, indexing="ij")
    u, v = u.ravel(), v.ravel()
    keep = (u + v <= hi + 1e-12)
    return np.stack((u[keep], v[keep]), axis=1)


def _scatter(w, nn, e_from, e_to, is_t):
    """Directions leaving the vertex on the far side of the law, given the unit
    direction w towards one neighbour (index e_from). Returns a list of
    candidate (direction, ok) pairs: reflection for R; for T the physical
    refraction and the mirrored branch (both satisfy h parallel to n; the
    geometric side test decides)."""
    c = _dot(w, nn)[:, None]
    refl = 2.0 * c * nn - w
    sgn = np.where(c >= 0, 1.0, -1.0)
    Ns = sgn * nn
    wt = w - (c * sgn) * Ns
    tt = -(e_from / e_to)[:, None] * wt
    s2 = _dot(tt, tt)
    okt = s2 < 1.0
    cc = np.sqrt(np.maximum(1.0 - s2, 0.0))[:, None]
    phys = tt - cc * Ns
    mirr = tt + cc * Ns
    is_t = is_t.astype(bool)
    d1 = np.where(is_t[:, None], phys, refl)
    ok1 = np.where(is_t, okt, True)
    return [(d1, ok1), (mirr, is_t & okt)]


def _trace(P, cidx, uv, forward):
    """Traced seeds: for each (case index, (u,v) on the source triangle) hit the
    source point from the fixed endpoint, apply the law, intersect the other
    triangle's plane. Returns (case index, q) of the usable seeds."""
    Q = P.take(cidx)
    u, v = uv[:, 0:1], uv[:, 1:2]
    if forward:
        off = u * Q.E1a + v * Q.E1b
        w, _ = _unit(Q.A1 - off)
        nn, _ = _unit(Q.N10 + u * Q.D1a + v * Q.D1b)
        e_from, e_to, is_t, side, Gs = Q.ea1, Q.eb1, Q.T1, Q.s12, Q.G1
        X0 = off - Q.D12            # source point relative to the target origin
        Ea, Eb, Gt = Q.E2a, Q.E2b, Q.G2
    else:
        off = u * Q.E2a + v * Q.E2b
        w, _ = _unit(Q.B2 - off)
        nn, _ = _unit(Q.N20 + u * Q.D2a + v * Q.D2b)
        e_from, e_to, is_t, side, Gs = Q.eb2, Q.ea2, Q.T2, Q.s21, Q.G2
        X0 = off + Q.D12
        Ea, Eb, Gt = Q.E1a, Q.E1b, Q.G1
    out_c, out_q = [], []
    for d, ok in _scatter(w, nn, e_from, e_to, is_t):
        ok = ok & (_dot(d, Gs) * side > 0)
        den = _dot(d, Gt)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -_dot(X0, Gt) / den
        ok &= np.isfinite(t) & (t > 0)
        X = X0 + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        Gr = _cross(Ea, Eb)          # unoriented: the barycentric formulas need Ea x Eb
        gg = _dot(Gr, Gr)
        ut = _dot(_cross(X, Eb), Gr) / gg
        vt = _dot(_cross(Ea, X), Gr) / gg
        ok &= (ut > -TRACE_MARGIN) & (vt > -TRACE_MARGIN) & (ut + vt < 1 + TRACE_MARGIN)
        if forward:
            qq = np.stack((uv[:, 0], uv[:, 1], ut, vt), axis=1)
        else:
            qq = np.stack((ut, vt, uv[:, 0], uv[:, 1]), axis=1)
        out_c.append(cidx[ok])
        out_q.append(qq[ok])
    return np.concatenate(out_c), np.concatenate(out_q)


def _initial_seeds(P, cases, grid, product_grid, margin):
    cidx_all, q_all = [], []
    g = _bary_grid(grid, -margin, 1.0 + margin)
    # the grid reaches |margin| outside along every edge
    g = g[(g[:, 0] >= -margin - 1e-12) & (g[:, 1] >= -margin - 1e-12) & (g.sum(1) <= 1 + margin + 1e-12)]
    for forward in (True, False):
        cidx = np.repeat(cases, g.shape[0])
        uv = np.tile(g, (cases.size, 1))
        c, q = _trace(P, cidx, uv, forward)
        cidx_all.append(c)
        q_all.append(q)
    if product_grid:
        h = _bary_grid(product_grid)
        # shrink slightly so product seeds avoid exact vertices / edges
        h = (h - 1.0 / 3.0) * 0.98 + 1.0 / 3.0
        a = np.repeat(h, h.shape[0], axis=0)
        b = np.tile(h, (h.shape[0], 1))
        prod = np.concatenate((a, b), axis=1)
        cidx_all.append(np.repeat(cases, prod.shape[0]))
        q_all.append(np.tile(prod, (cases.size, 1)))
    return np.concatenate(cidx_all), np.concatenate(q_all)


_PERTURB = 1e-3 * np.array([[1, 1, 1, 1], [1, -1, -1, 1], [-1, 1, -1, 1], [-1, -1, 1, 1],
                            [1, 1, -1, -1], [1, -1, 1, -1], [-1, 1, 1, -1], [-1, -1, -1, -1]]) / 2.0


def _refine_seeds(P, cidx, roots):
    """Traced seeds on small circles around each root, in (u1,v1) and (u2,v2)."""
    ang = np.arange(REFINE_DIRS) * (2 * np.pi / REFINE_DIRS) + 0.1
    ring = np.concatenate([r * np.stack((np.cos(ang), np.sin(ang)), axis=1) for r in REFINE_RADII])
    k = ring.shape[0]
    c_all, q_all = [], []
    for forward in (True, False):
        base = roots[:, 0:2] if forward else roots[:, 2:4]
        uv = np.repeat(base, k, axis=0) + np.tile(ring, (roots.shape[0], 1))
        c, q = _trace(P, np.repeat(cidx, k), uv, forward)
        c_all.append(c)
        q_all.append(q)
    # plus plain 4D perturbations of each root (both vertices moved), along
    # fixed directions so a case's result does not depend on its batch
    c_all.append(np.repeat(cidx, _PERTURB.shape[0]))
    q_all.append(np.repeat(roots, _PERTURB.shape[0], axis=0) + np.tile(_PERTURB, (roots.shape[0], 1)))
    return np.concatenate(c_all), np.concatenate(q_all)


def _run_lm_chunked(P, cidx, q, max_iter, stall_check):
    out_q, out_r, out_c = [], [], []
    for s in range(0, cidx.size, CHUNK_SEEDS):
        cc = cidx[s : s + CHUNK_SEEDS]
        qq, rr, conv = _lm(q[s : s + CHUNK_SEEDS], P.take(cc), max_iter=max_iter, stall_check=stall_check)
        out_q.append(qq[conv])
        out_r.append(rr[conv])
        out_c.append(cc[conv])
    if not out_q:
        return np.zeros(0, int), np.zeros((0, 4)), np.zeros(0)
    return np.concatenate(out_c), np.concatenate(out_q), np.concatenate(out_r)


def _dedup(q, res):
    order = np.argsort(res, kind="stable")
    q, res = q[order], res[order]
    keep_q, keep_r = [], []
    remaining = np.ones(len(q), dtype=bool)
    while remaining.any():
        i = np.flatnonzero(remaining)[0]
        d = np.linalg.norm(q - q[i], axis=1)
        remaining &= d >= DEDUP_TOL
        keep_q.append(q[i])
        keep_r.append(res[i])
    if not keep_q:
        return np.zeros((0, 4)), np.zeros(0)
    return np.array(keep_q), np.array(keep_r)


def _side_info(q, P):
    """Actual sides of x2 w.r.t. plane 1 and of x1 w.r.t. plane 2, and |x2-x1|."""
    u1, v1, u2, v2 = (q[:, k : k + 1] for k in range(4))
    off1 = u1 * P.E1a + v1 * P.E1b
    off2 = u2 * P.E2a + v2 * P.E2b
    s12 = np.sign(_dot(P.D12 + off2, P.G1))
    s21 = np.sign(_dot(off1 - P.D12, P.G2))
    sep = _norm(P.D12 + off2 - off1)
    return s12, s21, sep


def _sides_ok(q, P):
    s12, s21, sep = _side_info(q, P)
    return (s12 == P.s12) & (s21 == P.s21) & (sep > 0)


def _inside(q, tol=INSIDE_TOL):
    return _outside_amount(q) <= tol


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def solve_double_batch(chain, p, n, eta, a, b, grid=40, product_grid=10, margin=0.05,
                       refine_rounds=3, max_iter=150, stall_check=True):
    """Solve many two-vertex cases at once.

    chain (C,) strings like 'RT'; p, n (C, 2, 3, 3); eta (C, 2) (ignored for R
    vertices); a = start, b = end (C, 3).

    Returns one dict per case:
      ``roots`` (k, 4) / ``residual`` (k,): every converged, de-duplicated root
          with the right sides (inside the triangles or not), for callers that
          want to detect ambiguous draws (roots hugging an edge, close pairs);
      ``uv`` (m, 2, 2) / ``uv_residual`` (m,): the admissible subset, as
          [vertex, (u, v)].
    grid: points per axis of the traced seed grids (over [-margin, 1+margin]);
    product_grid: points per axis of the per-triangle grids whose product is
    the safety-net seed set (0 disables it).
    """
    P, valid = _prepare(chain, p, n, eta, a, b)
    C = valid.shape[0]
    empty = {"roots": np.zeros((0, 4)), "residual": np.zeros(0),
             "uv": np.zeros((0, 2, 2)), "uv_residual": np.zeros(0)}
    out = [dict(empty) for _ in range(C)]
    vidx = np.flatnonzero(valid)
    if vidx.size == 0:
        return out

    found = {int(c): (np.zeros((0, 4)), np.zeros(0)) for c in vidx}

    def merge(cidx, q, r):
        """Add converged seeds to the root sets; return (case, root) of the new ones."""
        new_c, new_q = [], []
        if cidx.size == 0:
            return np.zeros(0, int), np.zeros((0, 4))
        order = np.argsort(cidx, kind="stable")
        cidx, q, r = cidx[order], q[order], r[order]
        cuts = np.flatnonzero(np.diff(cidx)) + 1
        for cc, qq, rr in zip(np.split(cidx, cuts), np.split(q, cuts), np.split(r, cuts)):
            c = int(cc[0])
            uq, ur = _dedup(qq, rr)
            old_q, old_r = found[c]
            if old_q.shape[0]:
                d = np.linalg.norm(uq[:, None, :] - old_q[None, :, :], axis=2).min(axis=1)
                fresh = d >= DEDUP_TOL
            else:
                fresh = np.ones(uq.shape[0], bool)
            found[c] = _dedup(np.concatenate((old_q, uq)), np.concatenate((old_r, ur)))
            if fresh.any():
                new_c.append(np.full(int(fresh.sum()), c))
                new_q.append(uq[fresh])
        if not new_c:
            return np.zeros(0, int), np.zeros((0, 4))
        return np.concatenate(new_c), np.concatenate(new_q)

    # cases in groups so that the seed arrays stay bounded
    per_case = max(1, 2 * grid * grid + product_grid ** 4 // 4)
    group = max(1, CHUNK_SEEDS // per_case)
    for s in range(0, vidx.size, group):
        cases = vidx[s : s + group]
        cidx, q0 = _initial_seeds(P, cases, grid, product_grid, margin)
        cc, qq, rr = _run_lm_chunked(P, cidx, q0, max_iter, stall_check)
        new_c, new_q = merge(cc, qq, rr)
        for _ in range(refine_rounds):
            # refine only around roots near the triangles
            near = _outside_amount(new_q) < 0.2
            new_c, new_q = new_c[near], new_q[near]
            if new_c.size == 0:
                break
            ci, qi = _refine_seeds(P, new_c, new_q)
            cc, qq, rr = _run_lm_chunked(P, ci, qi, max_iter, stall_check)
            new_c, new_q = merge(cc, qq, rr)

    for c in vidx:
        q, r = found[int(c)]
        if q.shape[0] == 0:
            continue
        Pc = P.take(np.full(q.shape[0], c))
        sides = _sides_ok(q, Pc)
        q, r = q[sides], r[sides]
        ins = _inside(q)
        out[c] = {"roots": q, "residual": r,
                  "uv": q[ins].reshape(-1, 2, 2), "uv_residual": r[ins]}
    return out


def solve_double_bruteforce(chain, p, n, eta, a, b, **kw):
    """All admissible solutions of one case, as a list of (u1, v1, u2, v2)."""
    o = solve_double_batch(np.array([str(chain)]), np.asarray(p, float)[None],
                           np.asarray(n, float)[None], np.broadcast_to(np.asarray(eta, float), (2,))[None],
                           np.asarray(a, float)[None], np.asarray(b, float)[None], **kw)[0]
    return [tuple(float(x) for x in s.ravel()) for s in o["uv"]]


def residual_double(chain, p, n, eta, a, b, uv):
    """max over both vertices of |normalize(h) x normalize(n)| at uv (2, 2)
    (indices from the sides the chain requires; inf where h or n vanish)."""
    P, _ = _prepare(np.array([str(chain)]), np.asarray(p, float)[None], np.asarray(n, float)[None],
                    np.broadcast_to(np.asarray(eta, float), (2,))[None], np.asarray(a, float)[None],
                    np.asarray(b, float)[None])
    q = np.asarray(uv, float).reshape(1, 4)
    _, res, ok = _evaluate(q, P)
    return float(res[0]) if ok[0] else float("inf")


def admissible_double(chain, p, n, eta, a, b, uv, tol=1e-9, inside_tol=INSIDE_TOL):
    """Check a candidate path from any solver: uv (2, 2) = [[u1, v1], [u2, v2]].

    Returns (ok, residual): ok requires both vertices inside their triangles
    (up to inside_tol), the side condition at both vertices (start and x2 on
    the right sides of plane 1, x1 and end on the right sides of plane 2),
    x1 != x2, and residual < tol, where residual = max_i |normalize(h_i) x
    normalize(n_i)| with the indices of the sides the points lie on.
    """
    P, valid = _prepare(np.array([str(chain)]), np.asarray(p, float)[None], np.asarray(n, float)[None],
                        np.broadcast_to(np.asarray(eta, float), (2,))[None], np.asarray(a, float)[None],
                        np.asarray(b, float)[None])
    q = np.asarray(uv, float).reshape(1, 4)
    _, res, healthy = _evaluate(q, P)
    residual = float(res[0]) if healthy[0] else float("inf")
    ok = bool(valid[0]) and bool(_sides_ok(q, P)[0]) and bool(_inside(q, inside_tol)[0])
    ok = ok and residual < tol
    return ok, residual


def admissible_double_batch(chain, p, n, eta, a, b, uv, tol=1e-9, inside_tol=INSIDE_TOL):
    """Vectorized admissible_double over rows: uv (M, 2, 2), the others per row."""
    P, valid = _prepare(chain, p, n, eta, a, b)
    q = np.asarray(uv, float).reshape(-1, 4)
    _, res, healthy = _evaluate(q, P)
    res = np.where(healthy, res, np.inf)
    ok = valid & _sides_ok(q, P) & _inside(q, inside_tol) & (res < tol)
    return ok, res
