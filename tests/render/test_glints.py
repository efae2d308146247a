"""Glints (src/specpoly/render/glints.hpp): every specular path from the camera's centre to a
point light through R or RR, and what it adds to the pixel its direction crosses.

Analytic answers: a flat mirror's glint is the mirrored light, its value the mirrored light's
irradiance at the camera, I F / D^2, over the pixel's solid angle per unit image-plane area
(a cos^3 theta); a corner of two perpendicular mirrors (RR) shows the twice-mirrored light,
I F1 F2 / D^2. Exactness of the search: the hierarchy against every face and ordered pair, one
thread against two, bit for bit; the Newton baseline finds a subset of ours."""

import numpy as np
import pytest

from specpoly import _core
from specpoly import scene as S
from specpoly.render import Renderer

W, H, FOV = 64, 48, 45.0


def _quad(corners, material, name):
    P = np.asarray(corners, float)
    n = np.cross(P[1] - P[0], P[2] - P[0])
    N = np.tile(n / np.linalg.norm(n), (4, 1))
    return S.Mesh(P, N, np.array([[0, 1, 2], [0, 2, 3]]), material, name)


def _camera(origin=(0.0, -1.5, 1.0), target=(0.0, 0.0, 0.0), mirror=False):
    return S.PerspectiveCamera(np.array(origin, float), np.array(target, float), np.array([0.0, 0.0, 1.0]), FOV, W, H,
                               mirror)


def _fresnel(cos_i, mat):
    """Unpolarized Fresnel reflectance of a conductor (complex index eta + i k), written here
    from the textbook amplitudes, per channel."""
    n = np.asarray(mat.eta) + 1j * np.asarray(mat.k)
    sin2 = 1 - cos_i ** 2
    cos_t = np.sqrt(1 - sin2 / n ** 2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)


def _expected(cam, image_of_light, factor):
    """(px, py, value) of a glint seen along the direction to `image_of_light` (a mirrored light
    position): its film position, and factor / D^2 over a cos^3 theta."""
    f = cam.target - cam.origin
    f = f / np.linalg.norm(f)
    right = np.cross(f, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    if cam.mirror:  # the film's x runs the other way; its y does not
        right = -right
    d = image_of_light - cam.origin
    D = np.linalg.norm(d)
    d = d / D
    tx = np.tan(np.radians(cam.fov) / 2)
    ty = tx * cam.height / cam.width
    cz = d @ f
    px = 0.5 * (d @ right / (cz * tx) + 1) * cam.width
    py = 0.5 * (1 - d @ up / (cz * ty)) * cam.height
    a = (2 * tx / cam.width) * (2 * ty / cam.height)
    return px, py, np.asarray(factor, float) / D ** 2 / (a * cz ** 3)


@pytest.mark.parametrize("mirror_camera", [False, True])
def test_flat_mirror_glint_is_the_mirrored_light(mirror_camera):
    mat = S.Conductor()
    floor = _quad([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], mat, "mirror")
    L, I = np.array([0.3, 0.2, 0.5]), np.array([1.0, 2.0, 3.0])
    cam = _camera(mirror=mirror_camera)
    sc = S.Scene([floor], [S.PointLight(L, tuple(I))], cam).validate()
    img, g, st = Renderer(sc).glints(chains=["R"])
    Lm = L * [1, 1, -1]
    cos_i = abs((Lm - cam.origin)[2]) / np.linalg.norm(Lm - cam.origin)
    px, py, value = _expected(cam, Lm, I * _fresnel(cos_i, mat))
    assert len(g["value"]) == 1 and st["paths"] == 1 and st["outside"] == 0
    np.testing.assert_allclose(g["value"][0], value, rtol=1e-9)
    np.testing.assert_allclose(g["position"][0], [px, py], rtol=0, atol=1e-9)
    # the image holds it in the pixel its direction crosses, and nothing else
    expect = np.zeros((H, W, 3))
    expect[int(py), int(px)] = value
    np.testing.assert_allclose(img, expect, rtol=1e-9, atol=0)
    # the pixel's ray through the glint's position points at the mirrored light
    ray = cam.pixel_rays(px - int(px), py - int(py))[int(py), int(px)]
    d = (Lm - cam.origin) / np.linalg.norm(Lm - cam.origin)
    np.testing.assert_allclose(ray / np.linalg.norm(ray), d, atol=1e-12)


def test_mirror_facing_away_has_no_glint_unless_twosided():
    """Mitsuba's conductor reflects on its front only: a mirror whose normal faces down shows
    the camera above its black back; twosided, the glint is back."""
    L = np.array([0.3, 0.2, 0.5])
    down = [(-2, -2, 0), (-2, 2, 0), (2, 2, 0), (2, -2, 0)]
    for twosided, count in ((False, 0), (True, 1)):
        sc = S.Scene([_quad(down, S.Conductor(twosided=twosided), "m")], [S.PointLight(L, (1, 1, 1))], _camera()).validate()
        assert len(Renderer(sc).glints(chains=["R"])[1]["value"]) == count


def test_occluded_glint_is_dropped():
    """A small blocker between the mirror point and the light removes the glint (every segment
    is a shadow ray)."""
    L = np.array([0.3, 0.2, 0.5])
    floor = _quad([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], S.Conductor(), "mirror")
    sc = S.Scene([floor], [S.PointLight(L, (1, 1, 1))], _camera()).validate()
    x = Renderer(sc).glints(chains=["R"])[1]["vertices"][0, 0]
    mid = 0.5 * (x + L)
    u, v = np.array([0.05, 0, 0]), np.array([0, 0.05, 0])
    blocker = _quad([mid - u - v, mid + u - v, mid + u + v, mid - u + v], S.Diffuse(), "blocker")
    sc2 = S.Scene([floor, blocker], [S.PointLight(L, (1, 1, 1))], _camera()).validate()
    img, g, st = Renderer(sc2).glints(chains=["R"])
    assert len(g["value"]) == 0 and img.max() == 0 and st["shadow_rays"] >= 1


def test_corner_of_two_mirrors_shows_the_twice_mirrored_light():
    """Two perpendicular mirrors (z = 0 facing up, x = 0 facing +x): light -> the wall -> the
    floor -> camera and light -> the floor -> the wall -> camera both reach the camera as the
    light mirrored in both planes (one image, two paths, each through the two mirrors in the
    other order), each I F1 F2 / D^2; and the single reflections (R), each the light mirrored in
    its plane."""
    mat = S.Conductor()
    floor = _quad([(0, -2, 0), (2, -2, 0), (2, 2, 0), (0, 2, 0)], mat, "floor")
    wall = _quad([(0, -2, 0), (0, 2, 0), (0, 2, 2), (0, -2, 2)], mat, "wall")
    L, I = np.array([0.4, 0.3, 0.6]), np.array([1.0, 1.0, 1.0])
    cam = _camera(origin=(1.6, -1.2, 0.9), target=(0.0, 0.3, 0.1))
    sc = S.Scene([floor, wall], [S.PointLight(L, tuple(I))], cam).validate()
    img, g, st = Renderer(sc).glints(chains=["R", "RR"])
    rr = g["chain"] == 1
    Lmm = L * [-1, 1, -1]
    assert rr.sum() >= 1
    for x, val, pos in zip(g["vertices"][rr], g["value"][rr], g["position"][rr]):
        # the path: camera -> x0 -> x1 -> light, each bounce on a different plane
        w0 = (x[0] - cam.origin) / np.linalg.norm(x[0] - cam.origin)
        c0 = abs(w0[2]) if abs(x[0][2]) < 1e-9 else abs(w0[0])
        w1 = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
        c1 = abs(w1[2]) if abs(x[1][2]) < 1e-9 else abs(w1[0])
        px, py, value = _expected(cam, Lmm, I * _fresnel(c0, mat) * _fresnel(c1, mat))
        np.testing.assert_allclose(val, value, rtol=1e-9)
        np.testing.assert_allclose(pos, [px, py], atol=1e-9)
    for x, val in zip(g["vertices"][~rr], g["value"][~rr]):
        on_floor = abs(x[0][2]) < 1e-9
        image = L * ([1, 1, -1] if on_floor else [-1, 1, 1])
        w = (image - cam.origin) / np.linalg.norm(image - cam.origin)
        _, _, value = _expected(cam, image, I * _fresnel(abs(w[2] if on_floor else w[0]), mat))
        np.testing.assert_allclose(val, value, rtol=1e-9)
    assert (~rr).sum() >= 1


def _soup(seed, count=60):
    """A soup of random curved mirror triangles (roughly facing the camera, vertex normals tilted
    at random from the face's) in front of the camera, the light beside the camera: glints of
    one and of two reflections all over."""
    rng = np.random.default_rng(seed)
    centers = np.c_[rng.uniform(-1.0, 1.0, count), rng.uniform(-0.4, 0.4, count), rng.uniform(-0.7, 0.7, count)]
    P = (centers[:, None, :] + 0.2 * rng.normal(size=(count, 3, 3)) * [1.0, 0.3, 1.0]).reshape(-1, 3)
    F = np.arange(len(P)).reshape(-1, 3)
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    flip = g[:, 1] > 0  # face -y, towards the camera
    F[flip] = F[flip][:, [0, 2, 1]]
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    N = np.repeat(g, 3, axis=0) + 0.8 * rng.normal(size=(len(P), 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    N[np.einsum("ij,ij->i", N, np.repeat(g, 3, axis=0)) < 0.2] = np.repeat(g, 3, axis=0)[
        np.einsum("ij,ij->i", N, np.repeat(g, 3, axis=0)) < 0.2]
    soup = S.Mesh(P, N, F, S.Conductor(twosided=True), "soup")
    cam = _camera(origin=(0.0, -2.5, 0.0), target=(0.0, 0.0, 0.0))
    return S.Scene([soup], [S.PointLight(np.array([0.7, -2.2, 0.5]), (1, 1, 1))], cam).validate()


def _small_scenes():
    """Small enough to enumerate every ordered pair: two soups of random curved mirror
    triangles, a crumpled foil of ~300 triangles and a bumpy object on a mirror (~300)."""
    return [("soup 1", _soup(1), ["R", "RR"]), ("soup 2", _soup(2), ["R", "RR"]),
            ("foil", S.builtin("foil", 300, W, H), ["R"]),
            ("mirror-pair", S.builtin("mirror-pair", 300, W, H), ["R", "RR"])]


@pytest.mark.parametrize("index", [0, 1, 2, 3])
def test_hierarchy_finds_every_glint_that_exhaustive_enumeration_finds(index):
    name, sc, chains = _small_scenes()[index]
    r = Renderer(sc)
    full_img, full, sf = r.glints(chains=chains, pruning="exhaustive", threads=1)
    img, g, st = r.glints(chains=chains, pruning="hierarchy", threads=1)
    assert len(full["value"]) >= 2 and set(full["chain"]) == set(range(len(chains))), name
    for k in full:
        np.testing.assert_array_equal(g[k], full[k], err_msg=f"{name}: {k}")
    np.testing.assert_array_equal(img, full_img)
    assert st["candidates"] < sf["candidates"]
    # two threads: the same table, in the same order
    # two threads (the pair search's top shared out between them): the same table, in the same
    # order, from the same candidates and node pairs
    img2, g2, st2 = r.glints(chains=chains, pruning="hierarchy", threads=2)
    for k in g:
        np.testing.assert_array_equal(g2[k], g[k])
    np.testing.assert_array_equal(img2, img)
    assert (st2["candidates"], st2["nodes"]) == (st["candidates"], st["nodes"])
    print(f"\n{name}: {len(g['value'])} glints ({np.bincount(g['chain'], minlength=2).tolist()} per chain), "
          f"candidates {st['candidates']} against {sf['candidates']}")


def test_glints_without_the_pairs_bounds_are_those_with_them():
    """The glint search skips the pair hierarchy's precomputed bounds (prepare_pairs), which a
    render with the hierarchy builds: after such a render the same Renderer finds the same table,
    from at most as many candidates (the bounds only exclude), on a foil of 3,000 triangles whose
    RR pair search two threads share, as one thread finds it."""
    sc = S.builtin("foil", 3000, W, H)
    fresh, bounded = Renderer(sc), Renderer(sc)
    bounded.render(chains=["RR"], pruning="hierarchy", glints=False, threads=2)
    _, g, st = fresh.glints(chains=["R", "RR"], threads=2)
    _, gb, sb = bounded.glints(chains=["R", "RR"], threads=2)
    _, g1, s1 = fresh.glints(chains=["R", "RR"], threads=1)
    assert np.sum(g["chain"] == 1) >= 5
    for k in g:
        np.testing.assert_array_equal(gb[k], g[k])
        np.testing.assert_array_equal(g1[k], g[k])
    assert sb["candidates"] <= st["candidates"] and sb["nodes"] == st["nodes"]
    assert (s1["candidates"], s1["nodes"]) == (st["candidates"], st["nodes"])
    print(f"\nfoil 3k R,RR: {len(g['value'])} glints, candidates {st['candidates']} without the bounds, {sb['candidates']} with")


def test_newton_baseline_finds_a_subset():
    """Path Cuts' solver (Newton from each candidate's centroid) on the same candidates: every
    glint it finds is one of ours."""
    sc = S.builtin("foil", 3000, W, H)
    r = Renderer(sc)
    _, ours, _ = r.glints(chains=["R"])
    _, newton, st = r.glints(chains=["R"], method="newton")
    key = {(int(f), tuple(np.round(x, 7))) for f, x in zip(ours["faces"][:, 0], ours["vertices"][:, 0])}
    found = {(int(f), tuple(np.round(x, 7))) for f, x in zip(newton["faces"][:, 0], newton["vertices"][:, 0])}
    assert found <= key and len(found) > 0.5 * len(key)
    print(f"\nfoil 3k: polynomial {len(key)} glints, Newton {len(found)} ({len(key) - len(found)} missed)")


def test_render_adds_glints_to_the_camera_image():
    """render() with chains R, T adds the R glints (the reflection-only chains among them) to
    what camera rays see; glints=False leaves them out."""
    sc = S.builtin("foil", 2000, W, H)
    r = Renderer(sc)
    both, st = r.render(chains=["R", "T"])
    alone, _ = r.render(chains=["R", "T"], glints=False)
    gimg, g, _ = r.glints(chains=["R"], pruning="hierarchy")
    assert len(g["value"]) >= 1 and st["glints"]["paths"] == len(g["value"])
    np.testing.assert_allclose(both, alone + gimg, rtol=1e-12, atol=0)
    assert (both - alone).max() > 0


def test_a_second_render_reuses_the_glint_search():
    """Progressive passes (other seeds, jittered) keep the first pass's glints: the same glint
    image is added (the difference of two renders is the camera rays' alone), the search is
    not run again (cached, 0 s), and another solver searches anew (Newton finds a subset)."""
    sc = S.builtin("foil", 2000, W, H)
    r = Renderer(sc)
    a, sa = r.render(chains=["R"], seed=1, jitter=True)
    b, sb = r.render(chains=["R"], seed=2, jitter=True)
    a0, _ = r.render(chains=["R"], seed=1, jitter=True, glints=False)
    b0, _ = r.render(chains=["R"], seed=2, jitter=True, glints=False)
    np.testing.assert_allclose(a - a0, b - b0, rtol=0, atol=1e-12)
    assert not sa["glints"]["cached"] and sb["glints"]["cached"] and sb["glints"]["seconds"] == 0.0
    assert sb["glints"]["paths"] == sa["glints"]["paths"] > 0
    _, sn = r.render(chains=["R"], solver="newton", pruning="hierarchy")
    assert not sn["glints"]["cached"] and 0 < sn["glints"]["paths"] <= sa["glints"]["paths"]


def test_spot_falloff_and_area_lights():
    """A spot pointing away from the mirror point casts no glint; an area light casts none
    either (camera rays see it through the mirror)."""
    L = np.array([0.3, 0.2, 0.5])
    floor = _quad([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], S.Conductor(), "mirror")
    away = S.SpotLight(L, (1, 1, 1), np.array([0.0, 0.0, 1.0]), 20.0, 10.0)
    sc = S.Scene([floor], [away], _camera()).validate()
    assert len(Renderer(sc).glints(chains=["R"])[1]["value"]) == 0
    sphere = S.SphereLight(L, 0.01, (1, 1, 1))
    sc = S.Scene([floor], [sphere], _camera()).validate()
    assert len(Renderer(sc).glints(chains=["R"])[1]["value"]) == 0


@pytest.mark.parametrize("kwargs,match", [
    ({"chains": ["T"]}, "not a glint chain"),
    ({"chains": ["RT"]}, "not a glint chain"),
    ({"chains": "R"}, "expected a list of chains"),
    ({"pruning": "beams"}, "pruning: expected 'hierarchy' or 'exhaustive'"),
    ({"method": "sms"}, "method: expected 'polynomial' or 'newton'"),
    ({"threads": -1}, "threads: expected an integer"),
])
def test_bad_glint_arguments_are_refused(kwargs, match):
    sc = S.builtin("foil", 50, 8, 8)
    with pytest.raises(ValueError, match=match):
        Renderer(sc).glints(**kwargs)


def test_core_checks_glint_chains():
    sc = S.builtin("foil", 50, 8, 8)
    cfg = _core.render.RenderConfig()
    cfg.glint_chains = ["T"]
    with pytest.raises(ValueError, match="glint_chains: 'T'"):
        Renderer(sc)._r.find_glints(cfg, 1)


def test_glints_match_mitsubas_path_tracer_with_a_small_sphere_light(tmp_path):
    """The foil (16,928 triangles, 64 x 64) exported to Mitsuba with its point light replaced by a
    sphere light of radius 0.02 and the same intensity, rendered by Mitsuba's path tracer
    (max_depth 2, 4 seeds x 1024 spp): its total glint energy within 5% of ours and within three
    standard errors (over the seeds) plus 1% (the finite light's bias, measured at 0.8% with
    16 x 2048 spp by benchmarks/glints_vs_mitsuba.py, which also shows it shrinking with the
    radius: 2.8% at 0.04); and per pixel, against our glints of the sphere light itself."""
    pytest.importorskip("mitsuba")
    import subprocess
    import sys

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[2] / "benchmarks"))
    from glints_vs_mitsuba import _MITSUBA, blur, relmse, sphere_light_glints, with_sphere_light

    sc = S.builtin("foil", 16928, 64, 64)
    ours, g, _ = Renderer(sc).glints(chains=["R"])
    xml = open(S.export_mitsuba(sc, str(tmp_path / "foil.xml"), spp=1024, max_depth=2, integrator="path")).read()
    path = tmp_path / "sphere.xml"
    path.write_text(with_sphere_light(xml, sc.lights[0], 0.02))
    npy = tmp_path / "ref.npy"
    subprocess.run([sys.executable, "-c", _MITSUBA, str(path), "4", "1024", str(npy)], check=True)
    refs = np.load(npy)
    ratios = refs.sum(axis=(1, 2, 3)) / ours.sum()
    mean, err = ratios.mean(), ratios.std(ddof=1) / 2
    print(f"\nfoil, sphere light r 0.02: Mitsuba / ours = {mean:.4f} +- {err:.4f} ({len(g['value'])} glints)")
    assert abs(mean - 1) < 0.05 and abs(mean - 1) < 3 * err + 0.01
    # Per pixel, against our glints of the sphere light itself (its surface as 2 x 512 point
    # lights, each glint weighted by its patch's emission: no finite-light bias left), after a
    # 2.5 px blur: within Mitsuba's noise plus our quadrature's, both measured here (from the
    # halves of the seeds and the two point sets), with half of it again to spare for the noise
    # of those estimates (4 seeds). Measured: 0.0325 against 0.0291 + 0.0026 (at 16 x 2048 spp,
    # benchmarks/glints_vs_mitsuba.py: 0.0075 against 0.0044 + 0.0027); the point light's
    # glints score 0.095 here (its bias: 0.084 at 16 x 2048 spp).
    fa, fb = (sphere_light_glints(sc, 0.02, 512, seed=s) for s in (1, 2))
    ref = blur(refs.mean(0), 2.5)
    mask = ref.sum(-1) > 0.01 * ref.sum(-1).max()
    got = relmse(blur(0.5 * (fa + fb), 2.5), ref, ref, mask)
    noise = relmse(blur(refs[:2].mean(0), 2.5), blur(refs[2:].mean(0), 2.5), ref, mask) / 4
    quadrature = relmse(blur(fa, 2.5), blur(fb, 2.5), ref, mask) / 4
    point = relmse(blur(ours, 2.5), ref, ref, mask)
    print(f"per pixel (2.5 px blur, {mask.sum()} pixels): relMSE {got:.4f}, Mitsuba's noise {noise:.4f}, "
          f"our quadrature {quadrature:.4f}; the point light's glints {point:.4f}")
    assert got < 1.5 * (noise + quadrature)


def test_a_mitsuba_file_renders_its_glints(tmp_path):
    """A Mitsuba 3 file with a conductor mesh and a point light (the foil, exported): its default
    chains (R and RR: a conductor, max_depth 8) hold the glint chains, and rendering R brings
    the same glints as the built-in scene, to float32 rounding of the file's vertices."""
    pytest.importorskip("mitsuba")
    sc = S.builtin("foil", 2000, W, H)
    back = S.load_mitsuba(S.export_mitsuba(sc, str(tmp_path / "foil.xml")))
    assert {"R", "RR"} <= set(back.chains)
    img, st = Renderer(back).render(chains=["R"])
    ref, g, _ = Renderer(sc).glints(chains=["R"])
    assert st["glints"]["chain_paths"]["R"] == len(g["value"]) > 20
    np.testing.assert_allclose(img.sum(axis=(0, 1)), ref.sum(axis=(0, 1)), rtol=1e-4)
