"""Property-based fuzzing (hypothesis) of the solver API on random and adversarial inputs:
coordinates from 1e-300 to 1e300 and denormals, NaN and inf anywhere, degenerate and duplicate
vertices, wrong shapes, dtypes and orders. Every call either returns paths that pass the
admissibility rule (inside their triangles, residual <= 1e-9) or raises ValueError (or
NotImplementedError for chains of three or more vertices) naming an argument; nothing else
escapes, nothing crashes. The example count is bounded for CI (SPECPOLY_FUZZ_EXAMPLES, default
150 per test)."""

import os

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import specpoly  # noqa: E402
from fuzz_cases import NAMES, check_paths  # noqa: E402

EXAMPLES = int(os.environ.get("SPECPOLY_FUZZ_EXAMPLES", "150"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# numbers a user (or a bug upstream) can feed in: ordinary, tiny, huge, denormal, signed zeros,
# non-finite
adversarial = st.one_of(
    st.floats(-10, 10),
    st.floats(-10, 10).map(lambda x: x * 1e-300),
    st.floats(-10, 10).map(lambda x: x * 1e300),
    st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 2.2e-308, 1.7e308, np.nan, np.inf, -np.inf]),
)
ordinary = st.floats(-3, 3, allow_nan=False)


def _vec(elements):
    return st.lists(elements, min_size=3, max_size=3)


def _mat(elements):
    return st.lists(_vec(elements), min_size=3, max_size=3)


def _triangle_or_error(p, n, eta=None):
    try:
        return specpoly.Triangle(p, n, eta)
    except ValueError as e:
        assert any(name in str(e) for name in NAMES), str(e)
        return None


REACHED = {"one": 0, "one_paths": 0, "two": 0, "two_paths": 0}


def _solve_and_check(chain, tris, a, b, key):
    """solve(): a ValueError naming an argument, or admissible paths (counted in REACHED[key])."""
    try:
        paths = specpoly.solve(chain, tris, a, b)
    except ValueError as e:
        assert any(name in str(e) for name in NAMES), str(e)
        return
    REACHED[key] += 1
    REACHED[key + "_paths"] += len(paths)
    check_paths(paths, len(chain))


@SETTINGS
@given(p=_mat(ordinary), n=_mat(ordinary), eta=st.one_of(st.none(), st.floats(1.05, 2.5), adversarial),
       a=_vec(ordinary), b=_vec(ordinary), chain=st.sampled_from(["R", "T"]),
       scale=st.sampled_from([1e-300, 1e-150, 1e-20, 1e-3, 1.0, 1e3, 1e20, 1e150, 1e300]),
       offset=_vec(st.sampled_from([0.0, 1.0, 1e8, -1e15])),
       poison=st.one_of(st.none(), st.tuples(st.integers(0, 23), adversarial)))
def test_one_vertex_adversarial(p, n, eta, a, b, chain, scale, offset, poison):
    """A whole case at one scale (1e-300 .. 1e300, far from the origin or not), and sometimes one
    coordinate replaced by an adversarial number."""
    with np.errstate(over="ignore"):  # 1e300 times an offset overflows to inf: a case too
        p = np.array(p) * scale + np.array(offset) * scale
        a = np.array(a) * scale + np.array(offset) * scale
        b = np.array(b) * scale + np.array(offset) * scale
    n = np.array(n)
    if poison is not None:
        flat = [p, n, a, b]
        i, x = poison
        arr = flat[0] if i < 9 else flat[1] if i < 18 else flat[2] if i < 21 else flat[3]
        arr.flat[i if i < 9 else i - 9 if i < 18 else i - 18 if i < 21 else i - 21] = x
    tri = _triangle_or_error(p, n, eta if chain == "T" else None)
    if tri is None:
        return
    _solve_and_check(chain, [tri], a, b, "one")


@SETTINGS
@given(p=st.lists(_mat(ordinary), min_size=2, max_size=2), n=st.lists(_mat(ordinary), min_size=2, max_size=2),
       a=_vec(ordinary), b=_vec(ordinary), chain=st.sampled_from(["RR", "RT", "TR", "TT"]),
       eta=st.floats(1.05, 2.5))
def test_two_vertex_random(p, n, a, b, chain, eta):
    tris = [_triangle_or_error(p[i], n[i], eta if chain[i] == "T" else None) for i in range(2)]
    if None in tris:
        return
    _solve_and_check(chain, tris, a, b, "two")


def test_fuzz_reached_the_solver():
    """The draws above got past validation often enough to test the solver (runs after them)."""
    if REACHED["one"] == 0:
        pytest.skip("run with the fuzz tests above")
    assert REACHED["one"] >= EXAMPLES // 10 and REACHED["two"] >= EXAMPLES // 10
    assert REACHED["one_paths"] > 0 and REACHED["two_paths"] > 0


@SETTINGS
@given(shape=st.sampled_from([(0, 1, 3, 3), (2, 1, 3, 3), (2, 3, 3), (2, 1, 3), (1, 1, 3, 4), (3, 1, 3, 3)]),
       dtype=st.sampled_from([np.float64, np.float32, np.int64, np.complex128, object]),
       fortran=st.booleans(), poison=st.sampled_from([None, np.nan, np.inf]), seed=st.integers(0, 2**32 - 1))
def test_batch_shapes_dtypes_orders(shape, dtype, fortran, poison, seed):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=shape)
    N = np.zeros(shape)
    if len(shape) >= 2 and shape[-1] == 3:
        N[..., 2] = 1.0
    if poison is not None and P.size:
        P.flat[rng.integers(P.size)] = poison
    with np.errstate(invalid="ignore"):  # NaN and inf cast to integers: garbage, which is the point
        P = np.asfortranarray(P.astype(dtype))
    if not fortran:
        P = np.ascontiguousarray(P)
    n = shape[0] if shape else 0
    a, b = rng.normal(size=(n, 3)) + [0, 0, 2], rng.normal(size=(n, 3)) + [0, 0, 2]
    try:
        res = specpoly.solve_batch("R", P, N, a, b)
    except ValueError as e:
        assert any(name in str(e) for name in NAMES), str(e)
        return
    assert res.uv.shape[1:] == (1, 2) and np.all(res.residual <= 1e-9)
