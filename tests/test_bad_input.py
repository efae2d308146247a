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
