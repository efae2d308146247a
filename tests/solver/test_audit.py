"""Completeness on the classes independent checks found missing, against the brute-force oracles
(cases precomputed by `tests/data/make_oracle_single.py --audit` and `make_oracle_double.py
--audit`):

* shading_side: forward-built paths with a vertex whose shading side disagrees with its geometric
  side (METHOD.md section 2 decides sides by the geometric plane and the law by the interpolated
  normal). A T vertex keeps both directions on one side of its shading plane (its law's other
  root) while they lie on opposite geometric sides; an R vertex sees both directions behind its
  shading plane while they lie in front of its geometric plane (possible only where n . g < 0).
  200 cases per chain (R, T, RR, RT, TR, TT), at the first vertex, the second or both.

Every chain's polynomial solver must find 100% of the oracle's solutions farther than 1e-5 from
an edge (the planted ones and every other the oracle found), return only paths the oracle's own
test admits, with residuals below 1e-9."""

import os

import numpy as np
import pytest

import specpoly
from oracle.brute_force import admissible
from oracle.brute_force_double import admissible_double

HERE = os.path.join(os.path.dirname(__file__), "..", "data")


@pytest.fixture(scope="module")
def single():
    return dict(np.load(os.path.join(HERE, "oracle_single_audit.npz")))


@pytest.fixture(scope="module")
def double():
    return dict(np.load(os.path.join(HERE, "oracle_double_audit.npz")))


def _missed(cases, chain, rows, res, k, min_edge=1e-5):
    found = {}
    for q, uv in zip(res.query, res.uv):
        found.setdefault(int(rows[q]), []).append(np.asarray(uv).reshape(-1))
    want = (cases["chain"][cases["sol_case"]] == chain) & (cases["sol_edge"] > min_edge)
    missed = []
    for case, uv in zip(cases["sol_case"][want], cases["sol_uv"][want]):
        mine = found.get(int(case), [])
        if not mine or np.min(np.abs(np.array(mine) - np.reshape(uv, -1)).max(axis=1)) > 1e-7:
            missed.append(int(case))
    return int(want.sum()), missed


@pytest.mark.parametrize("chain", ["R", "T"])
def test_single_vertex_shading_side_class(single, chain):
    rows = np.flatnonzero((single["chain"] == chain) & (single["category"] == "shading_side"))
    assert len(rows) >= 200
    res = specpoly.solve_batch(chain, single["p"][rows, None], single["n"][rows, None], single["start"][rows],
                               single["end"][rows], eta=single["eta"][rows, None], threads=2)
    total, missed = _missed(single, chain, rows, res, 1)
    assert total >= 200 and not missed, f"{len(missed)}/{total} missed, cases {missed[:10]}"
    assert np.all(res.residual <= 1e-9)
    for q, uv in zip(res.query, res.uv[:, 0]):
        c = rows[q]
        ok, r = admissible(chain, single["p"][c], single["n"][c], single["eta"][c], single["start"][c],
                           single["end"][c], *uv)
        assert ok and r < 1e-9, (c, uv, r)


@pytest.mark.parametrize("chain", ["RR", "RT", "TR", "TT"])
def test_two_vertex_shading_side_class(double, chain):
    rows = np.flatnonzero((double["chain"] == chain) & (double["category"] == "shading_side"))
    assert len(rows) >= 200
    res = specpoly.solve_batch(chain, double["p"][rows], double["n"][rows], double["start"][rows], double["end"][rows],
                               eta=double["eta"][rows], threads=2)
    total, missed = _missed(double, chain, rows, res, 2)
    subs = double["subcategory"][missed[:10]] if missed else []
    assert total >= 200 and not missed, f"{len(missed)}/{total} missed, cases {missed[:10]} ({subs})"
    assert np.all(res.residual <= 1e-9)
    for q, uv in zip(res.query, res.uv):
        c = rows[q]
        ok, r = admissible_double(chain, double["p"][c], double["n"][c], double["eta"][c], double["start"][c],
                                  double["end"][c], uv)
        assert ok and r < 1e-9, (c, uv, r)
