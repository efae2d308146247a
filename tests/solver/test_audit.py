"""Completeness on the classes independent checks found missing, against the brute-force oracles
(cases precomputed by `tests/data/make_oracle_single.py --audit` and `make_oracle_double.py
--audit`):

* shading_side: forward-built paths with a vertex whose shading side disagrees with its geometric
  side (METHOD.md section 2 decides sides by the geometric plane and the law by the interpolated
  normal). A T vertex keeps both directions on one side of its shading plane (its law's other
  root) while they lie on opposite geometric sides; an R vertex sees both directions behind its
  shading plane while they lie in front of its geometric plane (possible only where n . g < 0).
  200 cases per chain (R, T, RR, RT, TR, TT), at the first vertex, the second or both.

* fold: an endpoint moved just across a caustic (fold) of the light field from the start, where
  two solutions lie 1e-6 to 1e-3 apart in (u, v) (and the caustic's brightest paths are): 100
  cases per chain for R, T, RR and TT (for RR and TT, 81 and 83 of them that close in every
  coordinate, the rest up to ~7e-3). Cusps (three solutions within 1e-4) are left out of the
  two-vertex class (1 in 20 draws): the solver's fold-twin search finds the second of a pair,
  not always the third of a triple.

Every chain's polynomial solver must find 100% of the oracle's solutions farther than 1e-5 from
an edge (the planted ones and every other the oracle found), return only paths the oracle's own
test admits, with residuals below 1e-9."""

import os

import numpy as np
import pytest

import specpoly
from oracle.brute_force import admissible
from solver.test_oracle_double import _check_admissible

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
    want = np.isin(cases["sol_case"], rows) & (cases["sol_edge"] > min_edge)
    missed = []
    for case, uv in zip(cases["sol_case"][want], cases["sol_uv"][want]):
        mine = found.get(int(case), [])
        if not mine or np.min(np.abs(np.array(mine) - np.reshape(uv, -1)).max(axis=1)) > 1e-7:
            missed.append(int(case))
    return int(want.sum()), missed


def _pair_gap(uv):
    """The smallest distance between two of a case's solutions (max norm over coordinates)."""
    q = np.reshape(uv, (len(uv), -1))
    d = np.abs(q[:, None] - q[None]).max(axis=2)
    d[np.diag_indices(len(q))] = np.inf
    return d.min() if len(q) > 1 else np.inf


@pytest.mark.parametrize("chain,category,count", [("R", "shading_side", 200), ("T", "shading_side", 200),
                                                  ("R", "fold", 100), ("T", "fold", 100)])
def test_single_vertex_audit_classes(single, chain, category, count):
    rows = np.flatnonzero((single["chain"] == chain) & (single["category"] == category))
    assert len(rows) >= count
    if category == "fold":
        gaps = [_pair_gap(single["sol_uv"][single["sol_case"] == c]) for c in rows]
        assert np.all((np.array(gaps) > 1e-6 / 2) & (np.array(gaps) < 1e-3)), "each fold case holds a close pair"
    res = specpoly.solve_batch(chain, single["p"][rows, None], single["n"][rows, None], single["start"][rows],
                               single["end"][rows], eta=single["eta"][rows, None], threads=2)
    total, missed = _missed(single, chain, rows, res, 1)
    assert total >= count and not missed, f"{len(missed)}/{total} missed, cases {missed[:10]}"
    assert np.all(res.residual <= 1e-9)
    for q, uv in zip(res.query, res.uv[:, 0]):
        c = rows[q]
        ok, r = admissible(chain, single["p"][c], single["n"][c], single["eta"][c], single["start"][c],
                           single["end"][c], *uv)
        assert ok and r < 1e-9, (c, uv, r)


@pytest.mark.parametrize("chain,category,count", [(c, "shading_side", 200) for c in ("RR", "RT", "TR", "TT")]
                         + [(c, "fold", 100) for c in ("RR", "TT")])
def test_two_vertex_audit_classes(double, chain, category, count):
    rows = np.flatnonzero((double["chain"] == chain) & (double["category"] == category))
    assert len(rows) >= count
    if category == "fold":
        # each holds the generator's close pair (|dv1| < 1e-3, 4-coordinate distance > 1e-6),
        # most of them 1e-6 .. 1e-3 apart in every coordinate (the others up to ~7e-3)
        assert set(double["pair_case"]) >= set(rows) and np.all(double["pair_dist"][np.isin(double["pair_case"], rows)] > 1e-6)
        gaps = np.array([_pair_gap(double["sol_uv"][double["sol_case"] == c]) for c in rows])
        assert ((gaps > 1e-6) & (gaps < 1e-3)).sum() >= 80
    res = specpoly.solve_batch(chain, double["p"][rows], double["n"][rows], double["start"][rows], double["end"][rows],
                               eta=double["eta"][rows], threads=2)
    total, missed = _missed(double, chain, rows, res, 2)
    subs = double["subcategory"][missed[:10]] if missed else []
    assert total >= count and not missed, f"{len(missed)}/{total} missed, cases {missed[:10]} ({subs})"
    _check_admissible(double, rows, chain, res)
