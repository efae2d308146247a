"""The public solver API: Triangle, solve, solve_batch."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

from . import _core

SolverConfig = _core.solver.SolverConfig
_METHODS = {"polynomial": _core.solver.Method.polynomial, "newton": _core.solver.Method.newton}
_IMPLEMENTED_LENGTHS = {"polynomial": 2, "newton": 2}  # longest chain per method


def _real_array(x, name):
    """x as a float64 array; complex input is refused (a cast would drop the imaginary part)."""
    try:
        raw = np.asarray(x)
        if raw.dtype.kind == "c":
            raise ValueError(f"{name}: expected real numbers, got complex values")
        if raw.dtype.kind not in "biuf":
            raw = np.asarray(x, dtype=np.float64)  # lists of Python numbers, objects: converted or refused
        return np.asarray(raw, dtype=np.float64)
    except ValueError as exc:
        if str(exc).startswith(f"{name}: "):
            raise
        raise ValueError(f"{name}: expected an array of numbers ({exc})") from None
    except TypeError as exc:
        raise ValueError(f"{name}: expected an array of numbers ({exc})") from None


def _finite_array(x, name, shape=None):
    arr = _real_array(x, name)
    if arr.ndim:
        arr = np.ascontiguousarray(arr)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: values must be finite (found NaN or inf)")
    return arr


def scaled_norms(v):
    """Lengths of the vectors along the last axis without under- or overflow of their squares
    (np.linalg.norm loses vectors below 1e-154 and above 1e154)."""
    v = np.asarray(v, float)
    m = np.abs(v).max(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = m[..., 0] * np.linalg.norm(np.where(m > 0, v / np.where(m > 0, m, 1.0), 0.0), axis=-1)
    return np.where(m[..., 0] > 0, out, 0.0)


def degenerate_triangles(T):
    """Which triangles (..., 3, 3) (corners, coordinates) have no usable plane: the sine of the
    smallest angle below about 1e-12, or coincident corners (the core's check_triangle). The
    edges are divided by their largest component first, so that the test does not depend on the
    triangle's size (a 1e-100 or 1e160 triangle is judged like a unit one)."""
    T = np.asarray(T, float)
    E = np.stack([T[..., 1, :] - T[..., 0, :], T[..., 2, :] - T[..., 0, :], T[..., 2, :] - T[..., 1, :]], -2)
    s = np.abs(E).max(axis=(-2, -1))
    ok = s > 0
    E = E / np.where(ok, s, 1.0)[..., None, None]
    l2 = np.einsum("...ij,...ij->...i", E, E).max(axis=-1)
    g = np.linalg.norm(np.cross(E[..., 0, :], E[..., 1, :]), axis=-1)
    return ~(ok & (g > 1e-12 * l2))


def _check_chain(chain, method="polynomial") -> str:
    if not isinstance(chain, str):
        raise ValueError(f"chain: expected a string over 'R', 'T', got {type(chain).__name__}")
    if not chain:
        raise ValueError("chain: must contain at least one of 'R', 'T'")
    bad = sorted(set(chain) - {"R", "T"})
    if bad:
        raise ValueError(f"chain: unknown letter(s) {', '.join(map(repr, bad))} (expected 'R' or 'T')")
    if len(chain) > _IMPLEMENTED_LENGTHS.get(method, 1):
        raise NotImplementedError(
            f"chain: {chain!r} has {len(chain)} vertices; both solvers handle chains of up to two "
            "vertices so far"
        )
    return chain


def check_chains(chains, arg="chains") -> list:
    """The chains a render gathers, as a list: each a chain of one or two letters 'R', 'T', none
    twice. ValueError naming `arg` otherwise (the one check the Python renderer and the CLI share;
    the core checks the same in check_render_config)."""
    if isinstance(chains, str):
        raise ValueError(f"{arg}: expected a list of chains such as ['R', 'TT'], got the string {chains!r}")
    chains = list(chains)
    for i, c in enumerate(chains):
        if not isinstance(c, str) or not c or len(c) > 2 or set(c) - {"R", "T"}:
            raise ValueError(f"{arg}: {c!r} is not a chain of one or two letters R, T (e.g. R,T,TT)")
        if c in chains[:i]:
            raise ValueError(f"{arg}: {c!r} is given twice")
    return chains


def _config(method, config) -> SolverConfig:
    if method not in _METHODS:
        raise ValueError(f"method: expected one of {sorted(_METHODS)}, got {method!r}")
    cfg = SolverConfig()
    if config is not None:
        if not isinstance(config, SolverConfig):
            raise ValueError("config: expected a specpoly.SolverConfig")
        for name in ("newton_iterations", "newton_seeds", "polish_iterations", "residual_tolerance",
                     "inside_tolerance", "domain_margin", "duplicate_distance", "exclusion_test", "stop_after_stage",
                     "pair_reference", "pair_choose_start"):
            setattr(cfg, name, getattr(config, name))
    cfg.method = _METHODS[method]
    # every field's range is checked by the core (check_config), which names the field
    return cfg


class Triangle:
    """A specular triangle.

    ``p``: (3, 3) array-like, row i is vertex i (world units). ``n``: (3, 3), row i is the normal of
    vertex i (any nonzero length; pointing to the outside, whose index of refraction is 1).
    ``eta``: index of refraction of the inside, required for a refractive (T) vertex.
    Raises ValueError for non-finite values, wrong shapes, zero area, zero normals, normals that sum
    to zero (no outside), or an eta that is not finite, positive and different from 1.
    """

    __slots__ = ("p", "n", "eta")

    def __init__(self, p, n, eta=None):
        p = _finite_array(p, "p", (3, 3))
        n = _finite_array(n, "n", (3, 3))
        with np.errstate(over="ignore", invalid="ignore"):
            if not np.all(np.isfinite(p[[1, 2, 2]] - p[[0, 0, 1]])):
                raise ValueError("p: the triangle's edges overflow (coordinates too far apart)")
        if degenerate_triangles(p[None])[0]:
            raise ValueError("p: triangle has zero area (collinear or coincident vertices)")
        lengths = scaled_norms(n)
        if not np.all(lengths > 0):
            raise ValueError(f"n: vertex normal {int(np.argmin(lengths))} is zero")
        if not scaled_norms(n.sum(axis=0)) > 1e-12 * lengths.max():
            raise ValueError("n: n0 + n1 + n2 is zero, so the outside of the triangle is undefined")
        if eta is not None:
            if not isinstance(eta, numbers.Real) or not np.isfinite(eta) or eta <= 0 or eta == 1:
                raise ValueError(f"eta: must be a finite number > 0 and != 1, got {eta!r}")
            eta = float(eta)
        p.flags.writeable = False
        n.flags.writeable = False
        self.p, self.n, self.eta = p, n, eta

    def __repr__(self):
        return f"Triangle(p={self.p.tolist()}, n={self.n.tolist()}, eta={self.eta})"


@dataclass(frozen=True)
class Path:
    """One admissible specular path. ``uv``: (k, 2) barycentrics per vertex, counted from start;
    ``points``: (k, 3) world positions; ``residual``: largest |normalize(h) x normalize(n)|."""

    chain: str
    uv: np.ndarray
    points: np.ndarray
    residual: float

    def __repr__(self):
        return f"Path(chain={self.chain!r}, uv={self.uv.tolist()}, points={self.points.tolist()}, residual={self.residual:.3g})"


@dataclass
class BatchResult:
    """Paths of a batch solve, in input-row order. ``query`` (M,) is the input row of each path,
    ``uv`` (M, k, 2), ``points`` (M, k, 3), ``residual`` (M,). ``skipped`` counts rows whose
    triangles were degenerate (zero area, zero or unorientable normals, bad eta): they yield no path.
    ``stats``: solver counters (queries, side_rejected, excluded, candidates,
    accepted, degenerate, truncated: queries whose root isolation left pieces unsettled (at its depth
    limit or budget) that the search from the other end did not settle either, dropped:
    admissible solutions beyond the output buffer, pieces)."""

    query: np.ndarray
    uv: np.ndarray
    points: np.ndarray
    residual: np.ndarray
    skipped: int
    stats: dict = field(default_factory=dict)

    def __len__(self):
        return int(self.query.shape[0])


def solve(chain, triangles, start, end, method="polynomial", config=None) -> list[Path]:
    """Every admissible path from ``start`` through ``triangles`` (one per letter of ``chain``,
    counted from start) to ``end``. ``start``, ``end``: (3,) world positions. ``method``:
    "polynomial" (complete, deterministic) or "newton" (the Path Cuts baseline: Newton from the
    centroid, or from ``config.newton_seeds`` seeds, ``config.newton_iterations`` steps each).
    Returns paths sorted by the first vertex's (v, u)."""
    chain = _check_chain(chain, method)
    if isinstance(triangles, Triangle):
        triangles = [triangles]
    triangles = list(triangles)
    if len(triangles) != len(chain):
        raise ValueError(f"triangles: chain {chain!r} needs {len(chain)} triangle(s), got {len(triangles)}")
    for i, (c, t) in enumerate(zip(chain, triangles)):
        if not isinstance(t, Triangle):
            raise ValueError(f"triangles[{i}]: expected a specpoly.Triangle, got {type(t).__name__}")
        if c == "T" and t.eta is None:
            raise ValueError(f"triangles[{i}]: a refractive (T) vertex needs eta")
    a = _finite_array(start, "start", (3,))
    b = _finite_array(end, "end", (3,))
    positions = np.stack([t.p for t in triangles])[None]
    normals = np.stack([t.n for t in triangles])[None]
    eta = np.array([[t.eta if t.eta is not None else 1.0 for t in triangles]], dtype=np.float64)
    q, uv, pts, res, _skipped, _stats = _core.solver.solve_batch(
        chain, positions, normals, eta, a, b, _config(method, config), 1
    )
    return [Path(chain, uv[i], pts[i], float(res[i])) for i in range(len(q))]


def solve_batch(chain, positions, normals, start, end, eta=None, method="polynomial", threads=0,
                config=None) -> BatchResult:
    """Solve N independent queries. ``positions``, ``normals``: (N, k, 3, 3) (row r, vertex i,
    triangle corner j, coordinate); ``start``, ``end``: (N, 3) or (3,); ``eta``: None (only for
    chains without T), a scalar, or (N, k). ``threads``: 0 = all hardware threads; the result does
    not depend on it. Non-finite values, wrong shapes and an eta <= 0 at a T vertex raise
    ValueError naming the argument; degenerate triangles (and an eta of 1: no interface) are
    skipped and counted in ``skipped``. The GIL is released while solving."""
    chain = _check_chain(chain, method)
    k = len(chain)
    positions = _finite_array(positions, "positions")
    if positions.ndim != 4 or positions.shape[1:] != (k, 3, 3):
        raise ValueError(f"positions: expected shape (N, {k}, 3, 3), got {positions.shape}")
    n_rows = positions.shape[0]
    normals = _finite_array(normals, "normals", positions.shape)
    ends = []
    for name, x in (("start", start), ("end", end)):
        arr = _finite_array(x, name)
        if arr.shape not in ((3,), (n_rows, 3)):
            raise ValueError(f"{name}: expected shape (3,) or ({n_rows}, 3), got {arr.shape}")
        ends.append(arr)
    if eta is None:
        if "T" in chain:
            raise ValueError("eta: required when the chain has a refractive (T) vertex")
        eta_arr = np.ones((n_rows, k))
    else:
        eta_arr = _finite_array(eta, "eta")
        if eta_arr.ndim == 0:
            eta_arr = np.full((n_rows, k), float(eta_arr))
        elif eta_arr.shape != (n_rows, k):
            raise ValueError(f"eta: expected a scalar or shape ({n_rows}, {k}), got {eta_arr.shape}")
        # as Triangle: an index that is not positive is an error (an index of 1, no interface,
        # only makes that row degenerate: skipped and counted)
        for i in (i for i, c in enumerate(chain) if c == "T"):
            bad = np.flatnonzero(~(eta_arr[:, i] > 0))
            if len(bad):
                r = int(bad[0])
                raise ValueError(f"eta: must be > 0 at a refractive (T) vertex, got {eta_arr[r, i]!r} at row {r}, vertex {i}")
        eta_arr = np.ascontiguousarray(eta_arr)
    if not isinstance(threads, numbers.Integral) or threads < 0:
        raise ValueError(f"threads: expected an integer >= 0, got {threads!r}")
    q, uv, pts, res, skipped, stats = _core.solver.solve_batch(
        chain, positions, normals, eta_arr, ends[0], ends[1], _config(method, config), int(threads)
    )
    return BatchResult(q, uv, pts, res, int(skipped), dict(stats))
