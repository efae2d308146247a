"""Every kind of bad input gets a clear error naming the argument (never a crash or a silent
wrong answer)."""

import numpy as np
import pytest

import specpoly

P = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
N = [[0, 0, 1]] * 3


def tri(p=P, n=N, eta=None):
    return specpoly.Triangle(p, n, eta)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"p": [[0, 0, 0], [1, 0, 0]]}, "p: expected shape"),
        ({"n": [[0, 0, 1]] * 4}, "n: expected shape"),
        ({"p": [[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]}, "p: values must be finite"),
        ({"n": [[0, 0, np.inf], [0, 0, 1], [0, 0, 1]]}, "n: values must be finite"),
        ({"p": [[0, 0, 0], [1, 0, 0], [2, 0, 0]]}, "p: triangle has zero area"),
        ({"p": [[0, 0, 0], [0, 0, 0], [0, 1, 0]]}, "p: triangle has zero area"),
        ({"n": [[0, 0, 0], [0, 0, 1], [0, 0, 1]]}, "n: vertex normal 0 is zero"),
        ({"n": [[0, 0, 1], [0, 0, -1], [0, 0, 0.0001]][:2] + [[0, 0, 0]]}, "n: vertex normal 2 is zero"),
        ({"n": [[0, 0, 1], [0, 0, -2], [0, 0, 1]]}, "n: n0 \\+ n1 \\+ n2 is zero"),
        ({"eta": 0.0}, "eta"),
        ({"eta": -1.5}, "eta"),
        ({"eta": 1.0}, "eta"),
        ({"eta": np.nan}, "eta"),
        ({"p": "abc"}, "p:"),
    ],
)
def test_triangle_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tri(**kwargs)


def test_solve_rejects():
    t = tri()
    with pytest.raises(ValueError, match="chain: unknown letter"):
        specpoly.solve("X", [t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="chain: unknown letter"):
        specpoly.solve("r", [t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="chain: must contain"):
        specpoly.solve("", [], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="chain: expected a string"):
        specpoly.solve(["R"], [t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(NotImplementedError, match="chain: 'RRR'"):
        specpoly.solve("RRR", [t, t, t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="triangles: chain 'R' needs 1"):
        specpoly.solve("R", [t, t], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="triangles\\[0\\]: a refractive"):
        specpoly.solve("T", [t], [0, 0, 1], [0, 0, -2])
    with pytest.raises(ValueError, match="triangles\\[0\\]: expected a specpoly.Triangle"):
        specpoly.solve("R", [np.zeros((3, 3))], [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="start: values must be finite"):
        specpoly.solve("R", [t], [0, 0, np.nan], [0, 0, 2])
    with pytest.raises(ValueError, match="end: expected shape"):
        specpoly.solve("R", [t], [0, 0, 1], [0, 2])
    with pytest.raises(ValueError, match="method"):
        specpoly.solve("R", [t], [0, 0, 1], [0, 0, 2], method="magic")
    with pytest.raises(ValueError, match="config"):
        specpoly.solve("R", [t], [0, 0, 1], [0, 0, 2], config={"newton_iterations": 3})


def _batch(n=4):
    pos = np.tile(np.array(P, float), (n, 1, 1, 1))
    nor = np.tile(np.array(N, float), (n, 1, 1, 1))
    return pos, nor


def test_solve_batch_rejects():
    pos, nor = _batch()
    with pytest.raises(ValueError, match="positions: expected shape \\(N, 1, 3, 3\\)"):
        specpoly.solve_batch("R", pos[:, 0], nor, [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="normals: expected shape"):
        specpoly.solve_batch("R", pos, nor[:2], [0, 0, 1], [0, 0, 2])
    bad = pos.copy()
    bad[1, 0, 2, 1] = np.nan
    with pytest.raises(ValueError, match="positions: values must be finite"):
        specpoly.solve_batch("R", bad, nor, [0, 0, 1], [0, 0, 2])
    with pytest.raises(ValueError, match="start: expected shape \\(3,\\) or \\(4, 3\\)"):
        specpoly.solve_batch("R", pos, nor, np.zeros((3, 3)), [0, 0, 2])
    with pytest.raises(ValueError, match="end: values must be finite"):
        specpoly.solve_batch("R", pos, nor, [0, 0, 1], [np.inf, 0, 2])
    with pytest.raises(ValueError, match="eta: required"):
        specpoly.solve_batch("T", pos, nor, [0, 0, 1], [0, 0, -2])
    with pytest.raises(ValueError, match="eta: expected a scalar or shape"):
        specpoly.solve_batch("T", pos, nor, [0, 0, 1], [0, 0, -2], eta=np.ones(3))
    with pytest.raises(ValueError, match="threads"):
        specpoly.solve_batch("R", pos, nor, [0, 0, 1], [0, 0, 2], threads=-1)
    with pytest.raises(ValueError, match="chain: unknown letter"):
        specpoly.solve_batch("Q", pos, nor, [0, 0, 1], [0, 0, 2])


@pytest.mark.parametrize("bad", [-1.5, 0.0])
def test_solve_batch_refuses_a_non_positive_eta_as_triangle_does(bad):
    pos, nor = _batch(3)
    eta = np.full((3, 1), 1.5)
    eta[2, 0] = bad
    with pytest.raises(ValueError, match=r"eta: must be > 0 at a refractive \(T\) vertex, got .* at row 2, vertex 0"):
        specpoly.solve_batch("T", pos, nor, [0.2, 0.2, 1], [0.3, 0.2, -1], eta=eta)
    with pytest.raises(ValueError, match="eta"):
        specpoly.Triangle(P, N, bad)
    # an R vertex ignores its eta
    res = specpoly.solve_batch("R", pos, nor, [0.2, 0.2, 1], [0.3, 0.2, 1], eta=np.full((3, 1), bad))
    assert res.skipped == 0


def test_solver_config_repr_names_every_field():
    cfg = specpoly.SolverConfig()
    cfg.residual_tolerance, cfg.newton_seeds, cfg.exclusion_test = 2.5e-10, 7, False
    text = repr(cfg)
    assert text.startswith("SolverConfig(method=polynomial, ")
    for part in ("newton_seeds=7", "residual_tolerance=2.5e-10", "exclusion_test=False", "inside_tolerance=1e-12",
                 "domain_margin=1e-05", "duplicate_distance=1e-07", "stop_after_stage=4", "pair_reference=False",
                 "polish_iterations=8", "newton_iterations=5"):
        assert part in text, (part, text)


def test_solve_batch_skips_degenerate_rows():
    pos, nor = _batch(6)
    pos[1, 0, 2] = pos[1, 0, 1] * 2  # collinear: zero area
    nor[3, 0, 0] = 0.0  # zero normal
    nor[4, 0] = [[0, 0, 1], [0, 0, -2], [0, 0, 1]]  # normals sum to zero
    eta = np.full((6, 1), 1.5)
    eta[5, 0] = 1.0  # no interface
    res = specpoly.solve_batch("T", pos, nor, [0.2, 0.2, 1], [0.3, 0.2, -1], eta=eta)
    assert res.skipped == 4
    assert sorted(set(res.query.tolist())) == [0, 2]
    # the good rows are solved exactly as alone
    alone = specpoly.solve("T", [specpoly.Triangle(P, N, 1.5)], [0.2, 0.2, 1], [0.3, 0.2, -1])
    np.testing.assert_array_equal(res.uv[res.query == 2], alone[0].uv[None])


def test_empty_batch():
    pos, nor = _batch(0)
    res = specpoly.solve_batch("R", pos, nor, [0, 0, 1], [0, 0, 2])
    assert len(res) == 0 and res.uv.shape == (0, 1, 2) and res.points.shape == (0, 1, 3)


@pytest.mark.parametrize("field,value", [
    ("residual_tolerance", np.nan), ("residual_tolerance", -1e-9), ("residual_tolerance", 0.0),
    ("residual_tolerance", np.inf), ("inside_tolerance", np.nan), ("inside_tolerance", -1e-12),
    ("domain_margin", -1e-5), ("domain_margin", np.inf), ("duplicate_distance", np.nan),
    ("duplicate_distance", -1.0), ("stop_after_stage", -7), ("stop_after_stage", 0), ("stop_after_stage", 5),
    ("newton_iterations", -1), ("newton_iterations", 2**31 - 1), ("polish_iterations", -2),
    ("newton_seeds", 0), ("newton_seeds", 2**31 - 1),
])
@pytest.mark.parametrize("method", ["polynomial", "newton"])
def test_config_fields_are_validated(field, value, method):
    """A bad field is refused by name (it silently gave no paths, or never returned)."""
    cfg = specpoly.SolverConfig()
    setattr(cfg, field, value)
    with pytest.raises(ValueError, match=f"config.{field}: expected"):
        specpoly.solve("R", [tri()], [0.2, 0.2, 1], [0.3, 0.2, 2], method=method, config=cfg)
    pos, nor = _batch()
    with pytest.raises(ValueError, match=f"config.{field}: expected"):
        specpoly.solve_batch("R", pos, nor, [0.2, 0.2, 1], [0.3, 0.2, 2], method=method, config=cfg)


def test_config_at_its_bounds_still_solves():
    """The bounds are inclusive where documented: the mirror's one path is found."""
    cfg = specpoly.SolverConfig()
    cfg.inside_tolerance = 0.0
    cfg.domain_margin = 0.0
    (path,) = specpoly.solve("R", [tri()], [0.2, 0.2, 1], [0.4, 0.2, 1], config=cfg)
    np.testing.assert_allclose(path.points[0], [0.3, 0.2, 0.0], atol=1e-14)


@pytest.mark.parametrize("where", ["p", "n", "start", "end", "eta", "positions"])
def test_complex_input_is_refused(where):
    """Complex numbers were cast to real with a warning, losing the imaginary part."""
    import warnings

    c = lambda x: np.asarray(x, complex) + 1e-3j  # noqa: E731
    pos, nor = _batch(2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either
        with pytest.raises(ValueError, match=f"{where}: expected real numbers, got complex"):
            if where in ("p", "n"):
                tri(**{where: c(P if where == "p" else N)})
            elif where in ("start", "end"):
                ends = {"start": [0.2, 0.2, 1], "end": [0.3, 0.2, 2]}
                ends[where] = c(ends[where])
                specpoly.solve("R", [tri()], ends["start"], ends["end"])
            elif where == "eta":
                specpoly.solve_batch("T", pos, nor, [0.2, 0.2, 1], [0.3, 0.2, -1], eta=c(np.full((2, 1), 1.5)))
            else:
                specpoly.solve_batch("R", c(pos), nor, [0.2, 0.2, 1], [0.3, 0.2, 2])


def test_complex_polynomial_coefficients_are_refused():
    from specpoly.polynomial import real_roots

    with pytest.raises(ValueError, match="coefficients: expected real numbers"):
        real_roots(np.array([1, 0, -1], complex))
    with pytest.raises(ValueError, match="lo, hi"):
        real_roots([1, 0, -1], 1j, 2.0)


@pytest.mark.parametrize("scale", [1e-100, 1e-160, 1e160, 1e200])
@pytest.mark.parametrize("normal_scale", [1.0, 1e-170, 1e170])
def test_tiny_and_huge_triangles_solve_like_unit_ones(scale, normal_scale):
    """The zero-area test squared the edges (and the query frame their lengths), which under-
    or overflowed: such triangles were called degenerate. The mirror's one path scales along."""
    p = np.array(P, float) * scale
    n = np.array(N, float) * normal_scale
    a, b = np.array([0.2, 0.2, 1.0]) * scale, np.array([0.4, 0.2, 1.0]) * scale
    (path,) = specpoly.solve("R", [specpoly.Triangle(p, n)], a, b)
    np.testing.assert_allclose(path.uv, [[0.3, 0.2]], atol=1e-14)
    np.testing.assert_allclose(path.points / scale, [[0.3, 0.2, 0.0]], atol=1e-14)
    res = specpoly.solve_batch("R", p[None, None], n[None, None], a, b)
    assert res.skipped == 0 and len(res) == 1
    np.testing.assert_array_equal(res.uv[0], path.uv)
    # still a sliver test, not a size test: collinear corners stay degenerate at every scale
    flat = p.copy()
    flat[2] = 0.5 * (flat[0] + flat[1])
    with pytest.raises(ValueError, match="p: triangle has zero area"):
        specpoly.Triangle(flat, n)
    assert specpoly.solve_batch("R", flat[None, None], n[None, None], a, b).skipped == 1
