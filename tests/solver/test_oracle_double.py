"""Two-vertex chains against the independent brute-force oracle (tests/oracle/brute_force_double.py:
numpy, dense traced seeds and Levenberg-Marquardt on the exact law of both vertices; 1000 cases
precomputed by tests/data/make_oracle_double.py). For now the Newton baseline is checked here:
everything it returns is admissible by the oracle's own test, and its recall is reported. The
polynomial two-vertex solver is held to 99.5% of these solutions in test_pair.py."""

import os

import numpy as np
import pytest

import specpoly
from oracle.brute_force_double import admissible_double

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "oracle_double.npz")


@pytest.fixture(scope="module")
def cases():
    return dict(np.load(DATA))


def _recall(cases, chain, rows, res, min_edge=1e-5):
    found = {}
    for q, uv in zip(res.query, res.uv):
        found.setdefault(int(rows[q]), []).append(uv)
    want = (cases["chain"][cases["sol_case"]] == chain) & (cases["sol_edge"] > min_edge)
    hit = 0
    for case, uv in zip(cases["sol_case"][want], cases["sol_uv"][want]):
        mine = found.get(int(case), [])
        if mine and np.min(np.abs(np.array(mine) - uv).reshape(len(mine), -1).max(axis=1)) < 1e-7:
            hit += 1
    return hit, int(want.sum())


def _check_admissible(cases, rows, chain, res):
    """Every returned path passes the oracle's own admissibility test, residual below 1e-9."""
    assert np.all(res.residual <= 1e-9)
    for q, uv in zip(res.query, res.uv):
        c = rows[q]
        ok, residual = admissible_double(chain, cases["p"][c], cases["n"][c], cases["eta"][c], cases["start"][c],
                                         cases["end"][c], uv)
        assert ok and residual < 1e-9, (c, uv, residual)


@pytest.mark.parametrize("chain", ["RR", "RT", "TR", "TT"])
def test_newton_baseline_on_the_two_vertex_oracle(cases, chain):
    rows = np.flatnonzero(cases["chain"] == chain)
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = 4
    res = specpoly.solve_batch(chain, cases["p"][rows], cases["n"][rows], cases["start"][rows], cases["end"][rows],
                               eta=cases["eta"][rows], method="newton", config=cfg)
    _check_admissible(cases, rows, chain, res)
    hit, total = _recall(cases, chain, rows, res)
    print(f"newton (4 seeds per triangle) recall {chain}: {hit}/{total} = {hit / total:.3f}")
    assert total > 200 and 0 < hit < total


@pytest.mark.parametrize("chain", ["RR", "RT", "TR", "TT"])
def test_pair_exclusion_changes_nothing(cases, chain):
    """The certified pair cone test only skips work: with it off the baseline returns the same."""
    rows = np.flatnonzero(cases["chain"] == chain)
    out = []
    for excl in (True, False):
        cfg = specpoly.SolverConfig()
        cfg.exclusion_test = excl
        cfg.newton_seeds = 4
        out.append(specpoly.solve_batch(chain, cases["p"][rows], cases["n"][rows], cases["start"][rows],
                                        cases["end"][rows], eta=cases["eta"][rows], method="newton", config=cfg))
    on, off = out
    assert off.stats["excluded"] == 0
    np.testing.assert_array_equal(on.query, off.query)
    np.testing.assert_array_equal(on.uv, off.uv)
    print(f"{chain}: pair test excluded {on.stats['excluded']} of {on.stats['queries']} queries")
