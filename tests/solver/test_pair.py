"""The polynomial solver for two-vertex chains (src/specpoly/solver/pair.cpp) against the
independent two-vertex oracle (tests/oracle/brute_force_double.py, 1000 precomputed cases), on
forward-built round trips, and its fast paths against their reference paths (threads, batches,
the pair exclusion test)."""

import os

import numpy as np
import pytest

import specpoly
from helpers import chain_residual, forward_chain, neighbour_chain, random_triangle
from solver.test_oracle_double import _check_admissible, _recall

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "oracle_double.npz")
CHAINS = ["RR", "RT", "TR", "TT"]


@pytest.fixture(scope="module")
def cases():
    return dict(np.load(DATA))


def _solve(cases, chain, method="polynomial", config=None, threads=1):
    rows = np.flatnonzero(cases["chain"] == chain)
    res = specpoly.solve_batch(chain, cases["p"][rows], cases["n"][rows], cases["start"][rows], cases["end"][rows],
                               eta=cases["eta"][rows], method=method, config=config, threads=threads)
    return rows, res


@pytest.mark.parametrize("chain", CHAINS)
def test_polynomial_recall_on_the_two_vertex_oracle(cases, chain):
    rows, res = _solve(cases, chain)
    _check_admissible(cases, rows, chain, res)
    hit, total = _recall(cases, chain, rows, res)
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = 4
    _, newton = _solve(cases, chain, "newton", cfg)
    nhit, _ = _recall(cases, chain, rows, newton)
    st = res.stats
    print(f"\n{chain}: polynomial recall {hit}/{total} = {hit / total:.4f}; candidates {st['candidates']}, "
          f"accepted {st['accepted']}, pieces {st['pieces']}, pair-excluded {st['excluded']}, "
          f"unresolved {st['truncated']} of {st['queries']} queries; newton (4 seeds) recall {nhit / total:.3f}")
    assert total > 200
    assert hit >= 0.995 * total


@pytest.mark.parametrize("chain", CHAINS)
def test_round_trips(chain):
    """Paths built forward through random triangles (sizes 1e-3 to 10, tilted normals, endpoints
    near and far) are all recovered."""
    rng = np.random.default_rng(100 + sum(map(ord, chain)))
    eta = np.array([1.5, 1.33])
    rows = []
    while len(rows) < 240:
        size = 10.0 ** rng.uniform(-3, 1)
        tilt = rng.choice([0.0, 0.05, 0.3])
        p1, n1 = random_triangle(rng, size=size, tilt=tilt)
        p2, n2 = random_triangle(rng, size=size, tilt=tilt, center=rng.normal(size=3) * size * rng.uniform(0.5, 4))
        P, N = np.array([p1, p2]), np.array([n1, n2])
        out = forward_chain(rng, P, N, chain, eta, dist=(0.3 * size, 30 * size))
        if out is not None:
            rows.append((P, N, *out))
    P, N = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    A, B, UV = np.array([r[2] for r in rows]), np.array([r[3] for r in rows]), np.array([r[4] for r in rows])
    res = specpoly.solve_batch(chain, P, N, A, B, eta=np.tile(eta, (len(rows), 1)))
    for q, uv in zip(res.query, res.uv):
        assert chain_residual(P[q], N[q], eta, chain, A[q], B[q], uv) < 1e-9
    found = np.zeros(len(rows), bool)
    for q, uv in zip(res.query, res.uv):
        found[q] |= np.abs(uv - UV[q]).max() < 1e-7
    assert found.all(), np.flatnonzero(~found)


@pytest.mark.parametrize("chain", CHAINS)
def test_threads_batches_and_exclusion_change_nothing(cases, chain):
    rows = np.flatnonzero(cases["chain"] == chain)[::5]
    sub = {k: v[rows] for k, v in cases.items() if len(v) == len(cases["chain"])}
    ref = specpoly.solve_batch(chain, sub["p"], sub["n"], sub["start"], sub["end"], eta=sub["eta"], threads=1)
    par = specpoly.solve_batch(chain, sub["p"], sub["n"], sub["start"], sub["end"], eta=sub["eta"], threads=3)
    np.testing.assert_array_equal(ref.query, par.query)
    np.testing.assert_array_equal(ref.uv, par.uv)
    cfg = specpoly.SolverConfig()
    cfg.exclusion_test = False
    off = specpoly.solve_batch(chain, sub["p"], sub["n"], sub["start"], sub["end"], eta=sub["eta"], threads=1,
                               config=cfg)
    assert off.stats["excluded"] == 0
    np.testing.assert_array_equal(ref.query, off.query)
    np.testing.assert_allclose(ref.uv, off.uv, atol=1e-12)
    for i in range(0, len(rows), 7):
        tris = [specpoly.Triangle(sub["p"][i, j], sub["n"][i, j], float(sub["eta"][i, j]) if c == "T" else None)
                for j, c in enumerate(chain)]
        single = specpoly.solve(chain, tris, sub["start"][i], sub["end"][i])
        mine = ref.uv[ref.query == i]
        assert len(single) == len(mine)
        for path, uv in zip(single, mine):
            np.testing.assert_array_equal(path.uv, uv)


@pytest.mark.parametrize("chain", ["RR", "TT"])
def test_the_chosen_start_finds_the_paths_of_the_first_vertex_start(cases, chain):
    """RR and TT searches begin from the end whose triangle lies farther from it, up to twice as
    far as the start from its own (pair.cpp, begin_reversed), where that search maps into the
    other triangle more tightly: beginning
    always from the first vertex (pair_choose_start False, the reference) finds the same paths on
    the oracle cases, of which a fair share begin from the end (counted here by the rule's own
    measure, the distances to the triangles' centroids). The one difference allowed: at a
    caustic fold (TT, 2 oracle cases) the first-vertex start reports one root twice, 2e-7 apart
    (past duplicate_distance), where the oracle and the chosen start have it once."""
    rows, fast = _solve(cases, chain)
    cfg = specpoly.SolverConfig()
    cfg.pair_choose_start = False
    _, ref = _solve(cases, chain, config=cfg)
    assert fast.stats["truncated"] <= ref.stats["truncated"]
    twice = 0
    for q in range(len(rows)):
        mine, theirs = fast.uv[fast.query == q], ref.uv[ref.query == q]
        for uv in mine:  # every path of the chosen start is one of the reference's
            assert np.abs(theirs - uv).max(axis=(1, 2)).min() < 1e-9, q
        for uv in theirs:  # and the reference's others lie next to one of them
            gap = np.abs(mine - uv).max(axis=(1, 2)).min()
            assert gap < 1e-6, q
            twice += gap >= 1e-9
    assert twice <= 2
    assert _recall(cases, chain, rows, fast) == _recall(cases, chain, rows, ref)
    p = cases["p"][rows]
    da = np.linalg.norm(cases["start"][rows] - p[:, 0].mean(axis=1), axis=1)
    db = np.linalg.norm(cases["end"][rows] - p[:, 1].mean(axis=1), axis=1)
    reversed_start = (db > da) & (db < 2.0 * da)
    assert 0.1 < reversed_start.mean() < 0.9
    print(f"\n{chain}: {reversed_start.sum()} of {len(rows)} queries begin from the end; pieces "
          f"{fast.stats['pieces']} (chosen start) against {ref.stats['pieces']} (first vertex)")


@pytest.mark.parametrize("chain", ["RR", "RT", "TR"])
def test_net_subdivision_matches_the_rebuild_reference(cases, chain):
    """The fast path (subdividing the root piece's Bernstein nets) against the reference path
    (rebuilding every piece's polynomials from the geometry): the same paths on the oracle cases."""
    _, fast = _solve(cases, chain)
    cfg = specpoly.SolverConfig()
    cfg.pair_reference = True
    _, ref = _solve(cases, chain, config=cfg)
    np.testing.assert_array_equal(fast.query, ref.query)
    np.testing.assert_allclose(fast.uv, ref.uv, atol=1e-9)
    print(f"\n{chain}: pieces {fast.stats['pieces']} (nets) vs {ref.stats['pieces']} (rebuilt)")


def _touching_slab_pairs():
    """Ordered pairs of triangles of one face of the built-in slab that share a vertex, with
    shading points on the floor below: the configuration where the refracted ray runs nearly in
    the neighbour's plane (kappa, the image numerators and both laws vanish together)."""
    from specpoly.scene import builtin

    sc = builtin("slab", 36, 8, 8)
    pos, nrm = [], []
    for m in sc.meshes[:2]:
        for f in m.faces:
            pos.append(m.positions[f])
            nrm.append(m.normals[f])
    rows = []
    for mi, m in enumerate(sc.meshes[:2]):
        off = 18 * mi
        for i, fi in enumerate(m.faces):
            for j, fj in enumerate(m.faces):
                if i != j and set(fi.tolist()) & set(fj.tolist()):
                    rows.append((off + i, off + j))
    P = np.array([[pos[i], pos[j]] for i, j in rows])
    N = np.array([[nrm[i], nrm[j]] for i, j in rows])
    return P, N, sc.lights[0].position


@pytest.mark.parametrize("x", [(0.05, 0.1, -0.5), (-0.4, 0.3, -0.5), (0.5, -0.5, -0.5)])
def test_touching_refractive_neighbours_are_resolved(x):
    """Every touching TT pair is resolved without reaching the piece budget (before the
    direction and critical-angle exclusions, such pairs ran to 4096 pieces: 0.1 s each), and the
    polynomial solver returns every path Newton finds from 16 seeds."""
    P, N, light = _touching_slab_pairs()
    poly = specpoly.solve_batch("TT", P, N, np.array(x), light, eta=1.5, threads=1)
    assert poly.stats["truncated"] == 0
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = 16
    newton = specpoly.solve_batch("TT", P, N, np.array(x), light, eta=1.5, method="newton", config=cfg, threads=1)
    for r in range(len(newton)):
        row = newton.query[r]
        mine = poly.uv[poly.query == row]
        assert len(mine) and np.min(np.abs(mine - newton.uv[r]).max(axis=(1, 2))) < 1e-7


@pytest.mark.parametrize("chain", CHAINS)
def test_chains_grazing_a_neighbour_are_recovered(chain):
    """Paths built forward between neighbouring triangles, the first vertex 1e-9 to 1e-3 from the
    shared edge or vertex and the middle segment grazing triangle 2 (helpers.neighbour_chain):
    the class where the mapping has a base point a hair from the root, every polynomial of the
    system vanishing there, so the search around it cannot settle and the reversed search must
    find the root in its own coordinates. All are recovered, and RR is certified complete on
    every query. Before the grazing exclusion and the reversed search (measured on these draws):
    RR 118 of 120 recovered, 104 queries truncated; RT 120, 109; TR 120, 14; TT 118, 123 (each
    crossing sign's search counted); now RT 3, TR 1 and TT 8 truncated, printed."""
    rng = np.random.default_rng(7 + ord(chain[0]) + 3 * ord(chain[1]))
    rows = []
    while len(rows) < 120:
        out = neighbour_chain(rng, chain, 1.5, 10.0 ** rng.uniform(-9, -3), rng.choice([1, 2]))
        if out is not None and chain_residual(out[0], out[1], [1.5, 1.5], chain, *out[2:]) < 1e-9:
            rows.append(out)
    P, N, A, B, UV = (np.array(x) for x in zip(*rows))
    res = specpoly.solve_batch(chain, P, N, A, B, eta=1.5, threads=2)
    found = np.zeros(len(rows), bool)
    for q, uv in zip(res.query, res.uv):
        found[q] |= np.abs(uv - UV[q]).max() < 1e-7
    print(f"\n{chain}: {found.sum()} of {len(rows)} recovered, {res.stats['truncated']} truncated, "
          f"{res.stats['pieces']} pieces")
    assert found.all(), np.flatnonzero(~found)
    if chain == "RR":
        assert res.stats["truncated"] == 0


def _foil_neighbours(triangles=300):
    """Ordered pairs of triangles of the built-in foil that share a vertex or an edge, with its
    camera centre and light (the glint search's RR queries between neighbours)."""
    from specpoly.scene import make_foil

    sc = make_foil(triangles, 8, 8)
    m = sc.meshes[0]
    F = m.faces
    around = {}
    for f, tri in enumerate(F):
        for v in tri:
            around.setdefault(int(v), set()).add(f)
    pairs = [(f, g) for f, tri in enumerate(F) for g in sorted(set().union(*(around[int(v)] for v in tri)) - {f})]
    pairs = np.array(pairs)
    P = np.stack([m.positions[F[pairs[:, 0]]], m.positions[F[pairs[:, 1]]]], axis=1)
    N = np.stack([m.normals[F[pairs[:, 0]]], m.normals[F[pairs[:, 1]]]], axis=1)
    return P, N, sc.camera.origin, sc.lights[0].position


@pytest.mark.parametrize("reverse", [False, True])
def test_neighbouring_foil_pairs_are_resolved(reverse):
    """Every RR query between touching triangles of a 300-triangle foil, camera to light and light
    to camera, is settled without reaching the depth limit or the piece budget (before the
    grazing exclusion and the reversed search: 199 of the 3,082 camera-to-light pairs ran to the
    depth limit, 76% of their solve time). The rebuild reference returns the same paths, and
    every path Newton's method finds from 16 seeds."""
    P, N, a, b = _foil_neighbours()
    if reverse:
        a, b = b, a
    poly = specpoly.solve_batch("RR", P, N, a, b, threads=2)
    assert poly.stats["truncated"] == 0
    cfg = specpoly.SolverConfig()
    cfg.pair_reference = True
    ref = specpoly.solve_batch("RR", P, N, a, b, threads=2, config=cfg)
    assert ref.stats["truncated"] == 0
    np.testing.assert_array_equal(poly.query, ref.query)
    np.testing.assert_allclose(poly.uv, ref.uv, atol=1e-9)
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = 16
    newton = specpoly.solve_batch("RR", P, N, a, b, method="newton", config=cfg, threads=2)
    for r in range(len(newton)):
        mine = poly.uv[poly.query == newton.query[r]]
        assert len(mine) and np.min(np.abs(mine - newton.uv[r]).max(axis=(1, 2))) < 1e-7
    print(f"\n{len(P)} pairs: {len(poly)} paths, {poly.stats['pieces']} pieces (reference {ref.stats['pieces']}); "
          f"newton (16 seeds) {len(newton)}")
