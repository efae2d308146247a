"""Completeness against the independent brute-force oracle (tests/oracle, numpy: dense seeds and
damped Newton on the exact law; cases precomputed by tests/data/make_oracle_single.py).

The polynomial solver must find 100% of the oracle's solutions farther than 1e-5 (barycentric)
from an edge, return nothing that fails the oracle's own admissibility check, and keep every
residual below 1e-9."""

import os

import numpy as np
import pytest

import specpoly
from oracle.brute_force import admissible

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "oracle_single.npz")


@pytest.fixture(scope="module")
def cases():
    return dict(np.load(DATA))


def _solve(cases, chain, method="polynomial"):
    rows = np.flatnonzero(cases["chain"] == chain)
    res = specpoly.solve_batch(
        chain, cases["p"][rows, None], cases["n"][rows, None], cases["start"][rows], cases["end"][rows],
        eta=cases["eta"][rows, None], method=method, threads=2,
    )
    return rows, res


def _recall(cases, chain, rows, res, min_edge=1e-5):
    found = {}
    for q, uv in zip(res.query, res.uv[:, 0]):
        found.setdefault(int(rows[q]), []).append(uv)
    want = (cases["chain"][cases["sol_case"]] == chain) & (cases["sol_edge"] > min_edge)
    missed = []
    for case, uv in zip(cases["sol_case"][want], cases["sol_uv"][want]):
        mine = found.get(int(case), [])
        if not mine or np.min(np.abs(np.array(mine) - uv).max(axis=1)) > 1e-7:
            missed.append(int(case))
    return int(want.sum()), missed


@pytest.mark.parametrize("chain", ["R", "T"])
def test_polynomial_finds_every_oracle_solution(cases, chain):
    rows, res = _solve(cases, chain)
    total, missed = _recall(cases, chain, rows, res)
    assert total > 500
    assert not missed, f"{len(missed)}/{total} missed, cases {missed[:10]} ({cases['category'][missed[:10]]})"


@pytest.mark.parametrize("chain", ["R", "T"])
def test_polynomial_returns_only_admissible_paths(cases, chain):
    rows, res = _solve(cases, chain)
    assert np.all(res.residual <= 1e-9)
    for q, uv in zip(res.query, res.uv[:, 0]):
        c = rows[q]
        ok, residual = admissible(chain, cases["p"][c], cases["n"][c], cases["eta"][c], cases["start"][c],
                                  cases["end"][c], uv[0], uv[1])
        assert ok and residual < 1e-9, (c, uv, residual)


@pytest.mark.parametrize("chain", ["R", "T"])
def test_newton_baseline_recall_is_reported(cases, chain):
    """The baseline's recall on the same cases (printed; it must be below the polynomial's 100%
    on this set, which is what the comparison in the paper is about)."""
    rows, res = _solve(cases, chain, method="newton")
    total, missed = _recall(cases, chain, rows, res)
    recall = 1 - len(missed) / total
    print(f"newton recall {chain}: {recall:.4f} ({total - len(missed)}/{total})")
    assert recall < 1.0


@pytest.mark.parametrize("chain", ["R", "T"])
@pytest.mark.parametrize("method", ["polynomial", "newton"])
def test_exclusion_tests_change_nothing(cases, chain, method):
    """The certified exclusion tests (coplanarity sign, cone bound) are a fast path: with them
    off the solver must return exactly the same paths."""
    rows = np.flatnonzero(cases["chain"] == chain)
    out = []
    for excl in (True, False):
        cfg = specpoly.SolverConfig()
        cfg.exclusion_test = excl
        out.append(specpoly.solve_batch(chain, cases["p"][rows, None], cases["n"][rows, None], cases["start"][rows],
                                        cases["end"][rows], eta=cases["eta"][rows, None], method=method, config=cfg))
    on, off = out
    assert on.stats["excluded"] > 0 and off.stats["excluded"] == 0
    np.testing.assert_array_equal(on.query, off.query)
    # the same paths; near a double root they may come from another sub-triangle's candidate
    np.testing.assert_allclose(on.uv, off.uv, atol=1e-7, rtol=0)


def test_newton_seed_grid_raises_recall(cases):
    """The baseline's seed grid (config.newton_seeds) recovers more of the oracle's solutions
    than the centroid alone, and never returns an inadmissible path."""
    recalls = []
    for seeds in (1, 16):
        cfg = specpoly.SolverConfig()
        cfg.newton_seeds = seeds
        rows = np.flatnonzero(cases["chain"] == "R")
        res = specpoly.solve_batch("R", cases["p"][rows, None], cases["n"][rows, None], cases["start"][rows],
                                   cases["end"][rows], method="newton", config=cfg)
        assert np.all(res.residual <= 1e-9)
        total, missed = _recall(cases, "R", rows, res)
        recalls.append(1 - len(missed) / total)
    print(f"newton recall R: 1 seed {recalls[0]:.4f}, 16 seeds {recalls[1]:.4f}")
    assert recalls[1] > recalls[0]
