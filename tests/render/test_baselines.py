"""The sampling baselines (src/specpoly/render/sampled_caustics.hpp) against independent values:
the manifold walk against the brute-force oracle's paths (tests/oracle, precomputed in
tests/data), and the unbiased baselines' images against the solver's on the built-in scenes,
within bounds taken from their own measured noise."""

import os

import numpy as np
import pytest

import specpoly
import specpoly.scene as S
from specpoly import _core
from specpoly.compare import with_sphere_lights
from specpoly.render import Renderer

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def _walk_params(kind):
    p = _core.render.WalkParams()
    cfg = _core.render.RenderConfig()
    ref = cfg.manifold.mnee if kind == "mnee" else cfg.manifold.sms
    p.constraint, p.iterations, p.threshold, p.step, p.min_step = ref.constraint, ref.iterations, ref.threshold, ref.step, ref.min_step
    return p, cfg


def _oracle_scene(p, n, letters, eta, start, end):
    """The case's triangles as meshes of the materials their letters need (R: a two-sided
    conductor, T: a dielectric of the case's index), a light at the end, a camera at the start."""
    meshes = []
    for i, c in enumerate(letters):
        mat = S.Conductor(twosided=True) if c == "R" else S.Dielectric(float(eta[i]))
        meshes.append(S.Mesh(np.asarray(p[i], float), np.asarray(n[i], float), np.array([[0, 1, 2]]), mat, name=f"t{i}"))
    cam = S.PerspectiveCamera(np.asarray(start, float) + 1e-3, np.asarray(end, float), np.array([0.3, 0.1, 1.0]), 40.0, 4, 4)
    return S.Scene(meshes, [S.PointLight(np.asarray(end, float), (1.0, 1.0, 1.0))], cam, "oracle", (letters,))


def _oracle_solutions(name, count, seed):
    d = dict(np.load(os.path.join(DATA, name)))
    two = d["p"].ndim == 4
    pick = np.flatnonzero(d["sol_edge"] > 2e-2)  # 0.01-barycentric seeds stay on the triangle
    rng = np.random.default_rng(seed)
    for j in rng.choice(pick, size=min(count, len(pick)), replace=False):
        c = int(d["sol_case"][j])
        letters = str(d["chain"][c])
        every = d["sol_point"][d["sol_case"] == c]  # every oracle path of the case
        if two:
            p, n, eta, uv = d["p"][c], d["n"][c], d["eta"][c], d["sol_uv"][j]
        else:
            p, n, eta = d["p"][c][None], d["n"][c][None], [d["eta"][c]]
            uv, every = d["sol_uv"][j][None], every[:, None]
        yield letters, p, n, eta, d["start"][c], d["end"][c], uv, every, rng


@pytest.mark.parametrize("kind", ["mnee", "sms"])
@pytest.mark.parametrize("data", ["oracle_single.npz", "oracle_double.npz"])
def test_the_walk_converges_to_the_oracles_paths(kind, data):
    """Seeded 0.01 (barycentric) from an oracle path, every walk that converges lands on one
    of the case's oracle paths (the seed's, or a neighbour at a fold) (to 1e-6 of its triangle's size: the oracle's own Levenberg-Marquardt stops ~1e-7 in
    barycentrics from the root), and nearly all do: the walk's Jacobian,
    steps and projections are right for every chain type, with either constraint."""
    params, cfg = _walk_params(kind)
    tried = converged = 0
    for letters, p, n, eta, start, end, uv, every, rng in _oracle_solutions(data, 60, 7):
        r = Renderer(_oracle_scene(p, n, letters, eta, start, end))._r
        seed = np.clip(uv + rng.uniform(-0.01, 0.01, uv.shape), 1e-3, None)
        seed = np.where(seed.sum(axis=1, keepdims=True) > 1 - 1e-3, uv, seed)
        ok, faces, xs, _ = r.walk(letters, start, end, list(range(len(letters))), [tuple(s) for s in seed], params, cfg)
        tried += 1
        if ok:
            converged += 1
            size = max(np.ptp(np.asarray(p[i]), axis=0).max() for i in range(len(letters)))
            assert faces == list(range(len(letters)))
            err = np.abs(np.array(xs)[None] - every).reshape(len(every), -1).max(axis=1).min()
            assert err < 1e-6 * size, (letters, xs, every)
    assert tried >= 40
    assert converged >= 0.9 * tried, f"{converged} of {tried} walks converged"


def test_a_walk_moves_across_triangles_to_the_path():
    """On the 2048-triangle wavy pool, a walk seeded on the triangle 0.15 beside the straight
    line from a floor point to the light crosses triangles to a path the solver finds on the face
    the walk ends on (the same vertex to 1e-9)."""
    sc = S.builtin("pool", triangles=2048)
    rr = Renderer(sc)
    light = np.asarray(sc.lights[0].position, float)
    x = np.array([0.1, -0.2, -0.6])
    water = sc.meshes[0]
    centroids = water.positions[water.faces].mean(axis=1)
    target = x[:2] + 0.15
    near = int(np.argmin(np.linalg.norm(centroids[:, :2] - target, axis=1)))
    for kind in ("mnee", "sms"):
        params, cfg = _walk_params(kind)
        ok, faces, xs, _ = rr._r.walk("T", tuple(x), tuple(light), [near], [(1 / 3, 1 / 3)], params, cfg)
        assert ok and faces[0] != near
        f = water.faces[faces[0]]
        paths = specpoly.solve("T", [specpoly.Triangle(water.positions[f], water.normals[f], eta=1.33)], x, light)
        assert any(np.abs(q.points[0] - xs[0]).max() < 1e-9 for q in paths), (kind, xs, paths)


def _passes(rr, sc, passes, **kw):
    """(passes, 4): the 2 x 2 block means of each pass's luminance (seeds 0.., 4 light samples,
    pixel centres: what camera rays see of the light through a mirror is then the same in every
    pass, and the passes differ only in the light's points and the estimate of the chains)."""
    out = []
    h, w = sc.camera.height, sc.camera.width
    for k in range(passes):
        img, _ = rr.render(spp=1, jitter=False, seed=k, light_samples=4, chains=sc.chains, threads=2, **kw)
        lum = img.mean(axis=2)
        out.append([lum[i * h // 2:(i + 1) * h // 2, j * w // 2:(j + 1) * w // 2].mean() for i in (0, 1) for j in (0, 1)])
    return np.array(out)


CONVERGENCE = [("plane", 2048, "beams", 16, 64, 32), ("pool", 2048, "beams", 16, 1024, 96)]
SLOW_CONVERGENCE = [("ring", 570, "hierarchy", 8, 1024, 64), ("ball", 432, "hierarchy", 8, 1024, 512)]


def _check_converges(name, triangles, pruning, solver_passes, pt_passes, sms_passes):
    """Path tracing and unbiased SMS against the solver with the same small sphere light (five
    times compare's default radius, so that path tracing meets it often), on a 16 x 12 image:
    every 2 x 2 block's mean within 4 standard errors (both estimates' noise, measured from their
    passes, seeds alike: direct light and light points are the same) and the test's power real
    (that error below 12% of the block's value)."""
    sc = S.builtin(name, triangles=triangles)
    sc.camera.width, sc.camera.height = 16, 12
    from specpoly.compare import default_light_radius
    sc = with_sphere_lights(sc, 5 * default_light_radius(sc))
    rr = Renderer(sc)
    ref = _passes(rr, sc, solver_passes, pruning=pruning)
    for method, passes in (("pt", pt_passes), ("sms", sms_passes)):
        got = _passes(rr, sc, passes, caustics=method)
        se = np.sqrt(got.var(0, ddof=1) / len(got) + ref.var(0, ddof=1) / len(ref))
        z = (got.mean(0) - ref.mean(0)) / se
        assert np.all(np.abs(z) < 4), (name, method, z, got.mean(0), ref.mean(0))
        assert np.all(se < 0.12 * ref.mean(0)), (name, method, se / ref.mean(0))


@pytest.mark.parametrize("case", CONVERGENCE, ids=[c[0] for c in CONVERGENCE])
def test_unbiased_baselines_converge_to_the_solver(case):
    _check_converges(*case)


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW_CONVERGENCE, ids=[c[0] for c in SLOW_CONVERGENCE])
def test_unbiased_baselines_converge_to_the_solver_on_two_vertex_scenes(case):
    """As above on ring (R, RR) and ball (R, TT): about three minutes each, the solver's area-light queries
    of two-vertex chains being the slow part (opt-in: -m slow)."""
    _check_converges(*case)


@pytest.mark.parametrize("bad, match", [({"mnee_iterations": 0}, "iterations"), ({"sms_threshold": -1.0}, "threshold"),
                                        ({"biased_seeds": 1000}, "biased_seeds"), ({"walk": 1}, "unknown option"),
                                        ({"max_trials": 1.5}, "max_trials")])
def test_bad_manifold_options_are_refused_naming_them(bad, match):
    sc = S.builtin("pool", triangles=32)
    sc.camera.width, sc.camera.height = 4, 3
    with pytest.raises(ValueError, match=match):
        Renderer(sc).render(caustics="mnee", manifold=bad)


def test_bad_caustics_and_solver_are_refused():
    sc = S.builtin("pool", triangles=32)
    sc.camera.width, sc.camera.height = 4, 3
    r = Renderer(sc)
    with pytest.raises(ValueError, match="caustics"):
        r.render(caustics="bdpt")
    with pytest.raises(ValueError, match="solver"):
        r.render(caustics="pt", solver="newton")
    with pytest.raises(ValueError, match="jitter"):
        r.render(jitter="yes")
