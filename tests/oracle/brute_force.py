"""Brute-force oracle for one specular vertex (reflection "R" / refraction "T")
on a triangle with interpolated (unnormalized) vertex normals.

Independent reference implementation: pure numpy, shares no code with the
production solver. It trades speed for coverage: a dense barycentric seed grid
(reaching a little outside the triangle, so roots near an edge are approached
from both sides) is polished by a vectorized Levenberg-Marquardt iteration on
the exact, unsquared constraint

    r(u, v) = normalize(h) x normalize(n(u, v)),   h = eta_prev*w_prev + eta_next*w_next,

a 3-vector that vanishes exactly when h is parallel (either sign) to n. Using
all three components avoids choosing a tangent basis (which could degenerate
where the interpolated normal tilts far from the plane); the Jacobian has rank
2 at a regular root, so Gauss-Newton still converges quadratically there.

Conventions (binding, see the project brief):
  x(u,v) = (1-u-v) p0 + u p1 + v p2,  n(u,v) = (1-u-v) n0 + u n1 + v n2.
  Geometric normal g = (p1-p0) x (p2-p0), flipped so g.(n0+n1+n2) > 0.
  A point q is outside if (q-p0).g > 0 (index 1), inside if < 0 (index eta).
  R: a and b on the same side; T: on opposite sides.

Everything is evaluated in a local frame (origin p0, lengths divided by the
longest edge) so tiny triangles far from the endpoints keep full precision.
"""

from __future__ import annotations

import numpy as np

# A seed counts as converged below this residual (|r| = sin of the angle
# between h and n). Converging seeds are pushed on towards FINISH_TOL, well
# below it, so the reported roots sit at the floating-point floor.
CONVERGED_TOL = 1e-11
FINISH_TOL = 1e-14
# Roots closer than this in (u, v) are the same root.
DEDUP_TOL = 1e-8
# Inside test tolerance (the brief asks for "tolerance 0", i.e. only rounding).
INSIDE_TOL = 1e-12
# Seeds wandering further than this outside the triangle are dropped: a root
# there cannot be admissible and following it only costs time.
DOMAIN_MARGIN = 0.6
# Every STALL_EVERY iterations a seed must have cut its residual by STALL_FACTOR
# (unless already below STALL_FLOOR), else it is dropped. This removes seeds
# creeping along a ridge of |r| (h nearly perpendicular to n, where the
# Gauss-Newton gradient vanishes); a seed heading for a root -- even a double
# root, where convergence is only linear -- shrinks the residual far faster.
STALL_EVERY = 15
STALL_FACTOR = 0.5
STALL_FLOOR = 1e-6
# Longest allowed LM step in barycentric units; keeps seeds from jumping
# between basins when the Jacobian is nearly singular (near folds).
MAX_STEP = 0.25


# --------------------------------------------------------------------------
# small vectorized helpers (rows are 3-vectors)
# --------------------------------------------------------------------------
def _dot(x, y):
    return np.einsum("ij,ij->i", x, y)


def _cross(x, y):
    return np.stack(
        (
            x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1],
            x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2],
            x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0],
        ),
        axis=1,
    )


def _norm(x):
    return np.sqrt(_dot(x, x))


# --------------------------------------------------------------------------
# case preparation
# --------------------------------------------------------------------------
class _Cases:
    """Per-case data in the local frame, as (C, ...) arrays.

    Rows can be gathered (``take``) so that the same object serves as the
    per-seed parameter table inside the vectorized iteration.
    """

    FIELDS = ("E1", "E2", "A", "B", "N0", "D1", "D2", "ea", "eb")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)

    def take(self, idx):
        return _Cases(**{k: getattr(self, k)[idx] for k in self.FIELDS})


def _prepare(chain, p, n, eta, a, b):
    """Move a batch of cases to the local frame and decide the sides.

    Returns (cases, valid, side_a, side_b): ``valid`` is False where the side
    condition fails or the triangle is degenerate (no admissible root then).
    """
    p = np.asarray(p, dtype=float).reshape(-1, 3, 3)
    n = np.asarray(n, dtype=float).reshape(-1, 3, 3)
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    eta = np.broadcast_to(np.asarray(eta, dtype=float), (p.shape[0],))
    chain = np.broadcast_to(np.asarray(chain), (p.shape[0],))

    p0 = p[:, 0]
    e1 = p[:, 1] - p0
    e2 = p[:, 2] - p0
    e3 = p[:, 2] - p[:, 1]
    L = np.maximum(np.maximum(_norm(e1), _norm(e2)), _norm(e3))
    Ls = np.where(L > 0, L, 1.0)[:, None]
    E1, E2 = e1 / Ls, e2 / Ls
    A, B = (a - p0) / Ls, (b - p0) / Ls

    # Only directions of n(u,v) matter, so one common scale per case is free;
    # it keeps |n| ~ 1 for the degeneracy guard below.
    nscale = np.max(np.linalg.norm(n, axis=2), axis=1)
    nscale = np.where(nscale > 0, nscale, 1.0)[:, None, None]
    nl = n / nscale
    N0 = nl[:, 0]
    D1 = nl[:, 1] - N0
    D2 = nl[:, 2] - N0

    G = _cross(E1, E2)
    orient = _dot(G, nl.sum(axis=1))
    G = G * np.sign(orient)[:, None]
    side_a = np.sign(_dot(A, G))
    side_b = np.sign(_dot(B, G))

    is_r = chain == "R"
    is_t = chain == "T"
    valid = (L > 0) & (orient != 0) & (side_a != 0) & (side_b != 0)
    valid &= (is_r & (side_a == side_b)) | (is_t & (side_a == -side_b))

    # Index of the medium each endpoint sits in. For R both are equal, and a
    # common factor does not change the direction of h, so use 1.
    ea = np.where(is_t & (side_a < 0), eta, 1.0)
    eb = np.where(is_t & (side_b < 0), eta, 1.0)

    cases = _Cases(E1=E1, E2=E2, A=A, B=B, N0=N0, D1=D1, D2=D2, ea=ea, eb=eb)
    return cases, valid, side_a, side_b


# --------------------------------------------------------------------------
# residual and analytic Jacobian
# --------------------------------------------------------------------------
def _residual(uv, P, jacobian=False):
    """r = normalize(h) x normalize(n) at rows of uv; optionally dr/d(u,v).

    Also returns a "healthy" mask: False where h or n (nearly) vanishes, so the
    direction -- and hence r -- is meaningless.
    """
    u = uv[:, 0:1]
    v = uv[:, 1:2]
    x = u * P.E1 + v * P.E2
    da = P.A - x
    db = P.B - x
    ra = _norm(da)[:, None]
    rb = _norm(db)[:, None]
    wa = da / ra
    wb = db / rb
    ea = P.ea[:, None]
    eb = P.eb[:, None]
    h = ea * wa + eb * wb
    hl = _norm(h)[:, None]
    nv = P.N0 + u * P.D1 + v * P.D2
    nl = _norm(nv)[:, None]
    healthy = (hl[:, 0] > 1e-12) & (nl[:, 0] > 1e-9) & (ra[:, 0] > 0) & (rb[:, 0] > 0)
    hl = np.where(hl > 0, hl, 1.0)
    nl = np.where(nl > 0, nl, 1.0)
    hh = h / hl
    nn = nv / nl
    r = _cross(hh, nn)
    if not jacobian:
        return r, healthy

    J = np.empty(r.shape + (2,))
    for k, (E, D) in enumerate(((P.E1, P.D1), (P.E2, P.D2))):
        # d normalize(q - x) = -(I - w w^T) dx / |q - x|,  dx = E
        dwa = -(E - wa * _dot(wa, E)[:, None]) / ra
        dwb = -(E - wb * _dot(wb, E)[:, None]) / rb
        dh = ea * dwa + eb * dwb
        dhh = (dh - hh * _dot(hh, dh)[:, None]) / hl
        dnn = (D - nn * _dot(nn, D)[:, None]) / nl
        J[:, :, k] = _cross(dhh, nn) + _cross(hh, dnn)
    return r, healthy, J


# --------------------------------------------------------------------------
# vectorized Levenberg-Marquardt over all seeds of all cases
# --------------------------------------------------------------------------
def _seed_grid(grid, lo=-0.1, hi=1.1):
    """Regular (u, v) grid over the triangle grown by |lo| (and hi-1) outside."""
    t = np.linspace(lo, hi, grid)
    u, v = np.meshgrid(t, t, indexing="ij")
    u, v = u.ravel(), v.ravel()
    keep = (u >= lo - 1e-12) & (v >= lo - 1e-12) & (u + v <= hi + 1e-12)
    return np.stack((u[keep], v[keep]), axis=1)


def _lm(uv, P, max_iter=120, stall_check=True):
    """Polish seeds; returns (uv, residual, converged) per seed.

    Each seed carries its own damping. Seeds finish when the residual reaches
    FINISH_TOL, when no step is accepted for many tries below CONVERGED_TOL
    (the rounding floor), or when max_iter runs out. Seeds that leave the
    domain, hit a degenerate h/n, or stall far from any root are dropped.
    """
    uv = uv.copy()
    r0, ok = _residual(uv, P)
    res = np.where(ok, _norm(r0), np.inf)
    alive = ok.copy()

    act = np.flatnonzero(alive)
    Pa = P.take(act)
    lam = np.full(act.size, 1e-3)
    fails = np.zeros(act.size, dtype=int)
    checkpoint = res[act].copy()

    for it in range(1, max_iter + 1):
        if act.size == 0:
            break
        x = uv[act]
        r, ok, J = _residual(x, Pa, jacobian=True)
        rn = _norm(r)
        a11 = _dot(J[:, :, 0], J[:, :, 0])
        a12 = _dot(J[:, :, 0], J[:, :, 1])
        a22 = _dot(J[:, :, 1], J[:, :, 1])
        g1 = _dot(J[:, :, 0], r)
        g2 = _dot(J[:, :, 1], r)
        mu = lam * 0.5 * (a11 + a22) + 1e-300
        b11, b22 = a11 + mu, a22 + mu
        det = b11 * b22 - a12 * a12
        with np.errstate(divide="ignore", invalid="ignore"):
            du = -(b22 * g1 - a12 * g2) / det
            dv = -(b11 * g2 - a12 * g1) / det
        step = np.stack((du, dv), axis=1)
        sl = np.sqrt(du * du + dv * dv)
        scale = np.where(sl > MAX_STEP, MAX_STEP / np.where(sl > 0, sl, 1.0), 1.0)
        step *= scale[:, None]
        good_step = np.isfinite(sl) & (det > 0)
        step[~good_step] = 0.0

        xt = x + step
        rt, okt = _residual(xt, Pa)
        rtn = np.where(okt, _norm(rt), np.inf)
        accept = good_step & (rtn < rn)

        x = np.where(accept[:, None], xt, x)
        rn = np.where(accept, rtn, rn)
        lam = np.where(accept, np.maximum(lam * 0.2, 1e-15), lam * 5.0)
        fails = np.where(accept, 0, fails + 1)
        uv[act] = x
        res[act] = rn

        u, v = x[:, 0], x[:, 1]
        inside_domain = (
            (u > -DOMAIN_MARGIN) & (v > -DOMAIN_MARGIN) & (u + v < 1 + DOMAIN_MARGIN)
        )
        finished = (rn < FINISH_TOL) | ((fails >= 8) & (rn < CONVERGED_TOL))
        # Hopeless: stuck at a nonzero local minimum of |r|, or degenerate.
        dropped = (
            ~inside_domain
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
    return uv, res, converged


def _dedup(uv, res):
    """Cluster roots closer than DEDUP_TOL; keep the best-residual member."""
    order = np.argsort(res, kind="stable")
    uv, res = uv[order], res[order]
    out_uv, out_res = [], []
    remaining = np.ones(len(uv), dtype=bool)
    while remaining.any():
        i = np.flatnonzero(remaining)[0]
        d = np.linalg.norm(uv - uv[i], axis=1)
        remaining &= d >= DEDUP_TOL
        out_uv.append(uv[i])
        out_res.append(res[i])
    if not out_uv:
        return np.zeros((0, 2)), np.zeros(0)
    return np.array(out_uv), np.array(out_res)


def solve_batch(chain, p, n, eta, a, b, grid=50, max_iter=120, stall_check=True):
    """Solve many cases at once.

    Returns one dict per case with
      ``roots``/``residual``: every converged, de-duplicated root found
          (inside or not), only for cases whose side condition holds;
      ``uv``: the admissible subset (inside the triangle with INSIDE_TOL).
    The full root list lets callers detect ambiguous draws (roots hugging an
    edge, near-coincident roots at a fold).
    """
    P, valid, _, _ = _prepare(chain, p, n, eta, a, b)
    C = valid.shape[0]
    seeds = _seed_grid(grid)
    vidx = np.flatnonzero(valid)
    out = [
        {"roots": np.zeros((0, 2)), "residual": np.zeros(0), "uv": np.zeros((0, 2))}
        for _ in range(C)
    ]
    if vidx.size == 0:
        return out
    case_of_seed = np.repeat(vidx, seeds.shape[0])
    uv0 = np.tile(seeds, (vidx.size, 1))
    uv, res, conv = _lm(uv0, P.take(case_of_seed), max_iter=max_iter, stall_check=stall_check)

    case_of_seed, uv, res = case_of_seed[conv], uv[conv], res[conv]
    order = np.argsort(case_of_seed, kind="stable")
    case_of_seed, uv, res = case_of_seed[order], uv[order], res[order]
    bounds = np.searchsorted(case_of_seed, vidx, side="left")
    ends = np.searchsorted(case_of_seed, vidx, side="right")
    for c, s, e in zip(vidx, bounds, ends):
        if e == s:
            continue
        roots, rres = _dedup(uv[s:e], res[s:e])
        w = 1.0 - roots[:, 0] - roots[:, 1]
        inside = (roots[:, 0] >= -INSIDE_TOL) & (roots[:, 1] >= -INSIDE_TOL) & (w >= -INSIDE_TOL)
        out[c] = {"roots": roots, "residual": rres, "uv": roots[inside]}
    return out


def solve_single_bruteforce(chain_letter, p, n, eta, a, b, grid=50):
    """All admissible solutions (u, v) of one case, as a list of tuples.

    ``grid`` is the number of seeds per axis over u, v in [-0.1, 1.1]
    (about grid*0.8 seeds along each triangle edge; the default gives ~1350
    seeds, ~40 per edge inside the triangle).
    """
    res = solve_batch(
        np.array([chain_letter]),
        np.asarray(p, dtype=float)[None],
        np.asarray(n, dtype=float)[None],
        np.array([float(eta)]),
        np.asarray(a, dtype=float)[None],
        np.asarray(b, dtype=float)[None],
        grid=grid,
    )[0]
    return [(float(u), float(v)) for u, v in res["uv"]]


def _prepare_one(chain_letter, p, n, eta, a, b):
    return _prepare(
        np.array([str(chain_letter)]),
        np.asarray(p, dtype=float)[None],
        np.asarray(n, dtype=float)[None],
        np.array([float(eta)]),
        np.asarray(a, dtype=float)[None],
        np.asarray(b, dtype=float)[None],
    )


def _residual_one(P, u, v):
    r, ok = _residual(np.array([[float(u), float(v)]]), P)
    return float(_norm(r)[0]) if ok[0] else float("inf")


def residual_at(chain_letter, p, n, eta, a, b, u, v):
    """|normalize(h) x normalize(n)| at (u, v) (inf if h or n vanish)."""
    P, _, _, _ = _prepare_one(chain_letter, p, n, eta, a, b)
    return _residual_one(P, u, v)


def admissible(chain_letter, p, n, eta, a, b, u, v, tol=1e-9, inside_tol=INSIDE_TOL):
    """Check a candidate (u, v) from any solver.

    Returns (ok, residual): ok requires inside the triangle (up to inside_tol),
    the side condition of the chain, and residual < tol, where residual is
    |normalize(h) x normalize(n(u,v))| (the sine of the angle between them).
    """
    P, valid, _, _ = _prepare_one(chain_letter, p, n, eta, a, b)
    res = _residual_one(P, u, v)
    u, v = float(u), float(v)
    inside = u >= -inside_tol and v >= -inside_tol and (1.0 - u - v) >= -inside_tol
    ok = bool(valid[0]) and inside and res < tol
    return ok, res
