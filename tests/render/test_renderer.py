"""The renderer (src/specpoly/render/renderer.cpp) against analytic images, and its fast paths
against reference paths (threads, bands)."""

import numpy as np
import pytest

from specpoly import contribution as C
from specpoly import scene as S
from specpoly.render import Renderer


def _quad(z, half, down, material, name, cx=0.0, cy=0.0):
    h = lambda x, y: np.zeros_like(x)  # noqa: E731
    g = lambda x, y: (np.zeros_like(x), np.zeros_like(x))  # noqa: E731
    m = S.height_field(1, 2 * half, h, g, z0=z, down=down, name=name, material=material)
    m.positions[:, 0] += cx
    m.positions[:, 1] += cy
    return m


def _mirror_scene(w=40, h=32):
    gold = S.Conductor()
    mirror = _quad(1.0, 0.35, True, gold, "mirror", 0.1, 0.05)
    floor = _quad(0.0, 3.0, False, S.Diffuse((0.5, 0.6, 0.7)), "floor")
    light = S.PointLight(np.array([0.1, 0.2, 0.5]), (2.0, 3.0, 4.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.6]), np.array([0.0, 0.3, 0.0]), np.array([0, 0, 1.0]), 50.0, w, h)
    return S.Scene([mirror, floor], [light], cam, "mirror").validate()


def test_flat_mirror_caustic_is_the_mirrored_light():
    sc = _mirror_scene()
    img, st = Renderer(sc).render(chains=["R"], max_delta=0, threads=1)
    cam, light = sc.camera, sc.lights[0]
    d = cam.pixel_rays()
    t = -cam.origin[2] / d[..., 2]
    x0 = cam.origin + t[..., None] * d
    L = light.position
    I = np.array(light.intensity)
    rho = np.array(sc.meshes[1].material.albedo)
    # direct light
    l = L - x0
    r2 = (l * l).sum(-1)
    direct = I * (l[..., 2] / np.sqrt(r2))[..., None] / r2[..., None]
    # the caustic: the light mirrored in z = 1, seen through the mirror quad
    image = L * [1, 1, -1] + [0, 0, 2]
    v = x0 - image
    dist2 = (v * v).sum(-1)
    c = np.abs(v[..., 2]) / np.sqrt(dist2)
    s = (1.0 - image[2]) / v[..., 2]
    m = image + s[..., None] * v  # where the mirrored ray crosses the mirror plane
    mx, my = np.abs(m[..., 0] - 0.1), np.abs(m[..., 1] - 0.05)
    inside = (mx < 0.35 - 1e-6) & (my < 0.35 - 1e-6) & (t > 0)
    near_edge = (np.abs(mx - 0.35) < 1e-6) | (np.abs(my - 0.35) < 1e-6)
    gold = sc.meshes[0].material
    F = np.array([[C.fresnel_conductor(ci, gold.eta[k], gold.k[k]) for k in range(3)] for ci in c.ravel()])
    caustic = np.where(inside[..., None], I * F.reshape(c.shape + (3,)) * c[..., None] / dist2[..., None], 0.0)
    expect = rho / np.pi * (direct + caustic)
    # pixels that see the floor (not the sky, not the mirror: max_delta = 0 leaves those black)
    sm = (1.0 - cam.origin[2]) / d[..., 2]
    pm = cam.origin + sm[..., None] * d
    hits_mirror = (sm > 0) & (np.abs(pm[..., 0] - 0.1) <= 0.35) & (np.abs(pm[..., 1] - 0.05) <= 0.35)
    floor = (t > 0) & ~hits_mirror & (np.abs(x0[..., 0]) < 3.0) & (np.abs(x0[..., 1]) < 3.0)
    expect[~floor] = 0.0
    ok = ~near_edge
    np.testing.assert_allclose(img[ok], expect[ok], rtol=1e-9, atol=0)
    assert (inside & floor).sum() > 50 and st["paths"] == (inside & floor).sum()


def test_threads_and_bands_change_nothing():
    sc = S.builtin("pool", 300, 24, 20)
    r = Renderer(sc)
    a, _ = r.render(chains=["T"], threads=1, band=20)
    b, _ = r.render(chains=["T"], threads=3, band=7)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all() and a.max() > 0
    c1, _ = r.render(chains=["T"], threads=2, spp=3, seed=5)
    c2, _ = r.render(chains=["T"], threads=1, spp=3, seed=5, band=5)
    np.testing.assert_array_equal(c1, c2)


def test_bad_render_arguments():
    r = Renderer(_mirror_scene(8, 8))
    with pytest.raises(ValueError, match="chains"):
        r.render(chains=["X"])
    with pytest.raises(ValueError, match="spp"):
        r.render(spp=0)
    sc = _mirror_scene(8, 8)
    sc.lights = [S.SphereLight(np.zeros(3), 0.0)]
    with pytest.raises(S.SceneError, match="radius"):
        Renderer(sc)
    sc.lights = [S.RectangleLight(np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0]))]
    with pytest.raises(S.SceneError, match="parallel"):
        Renderer(sc)
    sc.lights = [S.PointLight(np.array([0, 0, np.nan]))]
    with pytest.raises(S.SceneError, match="position"):
        Renderer(sc)
    with pytest.raises(ValueError, match="light_samples"):
        Renderer(_mirror_scene(8, 8)).render(light_samples=0)


def test_render_reports_what_the_solver_lost():
    """The solver's truncated and dropped counters reach the render's stats (nothing is lost on
    a smooth height field)."""
    from specpoly import scene as S
    from specpoly.render import Renderer

    _, st = Renderer(S.builtin("plane", 200, 12, 8)).render(chains=["R"], threads=1)
    assert st["paths"] > 0 and st["solver_dropped"] == 0 and st["solver_truncated"] == 0


def test_render_names_its_stages():
    """phase(name) says which stage starts, so that a progress bar can say what takes long before
    the first row: the glint search (only when not kept from an earlier render), the build of
    what the render needs (beams, splats), then the rows; the stages change no pixel."""
    from specpoly import scene as S
    from specpoly.render import Renderer

    r = Renderer(S.builtin("ring", 120, 12, 8))
    seen = []
    img, st = r.render(chains=["R", "RR"], phase=seen.append)
    assert seen == ["glints", "prepare", "rows"] and st["beams"] > 0 and st["beam_seconds"] > 0
    seen.clear()
    again, st2 = r.render(chains=["R", "RR"], phase=seen.append)
    assert seen == ["prepare", "rows"] and st2["beam_seconds"] < st["beam_seconds"]
    np.testing.assert_array_equal(img, again)
    np.testing.assert_array_equal(img, Renderer(S.builtin("ring", 120, 12, 8)).render(chains=["R", "RR"])[0])


def test_render_reports_each_querys_solve_time():
    """stats["solve_times"] counts every solver query once, by powers of two of nanoseconds, and
    its buckets bound the solving time: a query in bucket b took 2^b to 2^(b+1) ns, up to the
    factor of sqrt(2) each way of rebinning from the clock's ticks (render/timer.hpp)."""
    from specpoly import scene as S
    from specpoly.render import Renderer

    _, st = Renderer(S.builtin("ring", 300, 16, 12)).render(chains=["R", "RR"], threads=2, band=5)
    h = np.array(st["solve_times"])
    assert len(h) == 48 and h.sum() == st["candidates"] > 0
    edges = 2.0 ** np.arange(48) * 1e-9
    assert (h * edges).sum() / 2 <= st["solve_seconds"] <= (h * 2 * edges).sum() * 2


@pytest.mark.parametrize("chains,kw,match", [
    (["X"], {}, "chains: unknown letter 'X'"),
    (["RRT"], {}, "chains: 'RRT' has 3 vertices"),
    (["R", "R"], {}, "chains: 'R' given twice"),
    (["R"], {"beam_target": float("nan")}, "beam_target"),
    (["R"], {"beam_light_grid": 65}, "beam_light_grid"),
    (["R"], {"beam_max_memory_mb": 0.5}, "beam_max_memory_mb"),
    (["R"], {"beam_max_memory_mb": float("inf")}, "beam_max_memory_mb"),
])
def test_core_checks_the_render_config(chains, kw, match):
    """The core validates what reaches it directly (the Python wrapper checks first: check_chains)."""
    from specpoly import _core
    r = Renderer(S.builtin("plane", 8, 4, 4))._r
    cfg = _core.render.RenderConfig()
    cfg.chains = chains
    for key, value in kw.items():
        setattr(cfg.beams, {"beam_target": "target_half", "beam_light_grid": "light_grid",
                             "beam_max_memory_mb": "max_memory_mb"}[key], value)
    with pytest.raises(ValueError, match=match):
        r.render_region(0, 0, 4, 4, cfg, 1)


def test_python_chain_check_is_the_clis():
    with pytest.raises(ValueError, match="chains: 'RR' is given twice"):
        Renderer(S.builtin("plane", 8, 4, 4)).render(chains=["RR", "RR"])
    with pytest.raises(ValueError, match="got the string 'RT'"):
        Renderer(S.builtin("plane", 8, 4, 4)).render(chains="RT")


def test_core_scene_structs_hold_their_fields():
    """The scene reaches the core as bound structs: what is set is what the core holds."""
    from specpoly import _core
    R = _core.render
    m = R.Material()
    m.type, m.eta3, m.k3, m.specular, m.eta = R.MaterialType.conductor, (0.2, 0.9, 1.1), [3.9, 2.4, 1.6], (1, 0.5, 0.25), 1.7
    assert (m.type, m.eta3, m.k3, m.specular, m.eta) == (R.MaterialType.conductor, [0.2, 0.9, 1.1], [3.9, 2.4, 1.6],
                                                        [1.0, 0.5, 0.25], 1.7)
    a = R.AreaLight()
    a.shape, a.center, a.u, a.v, a.radiance = R.AreaShape.parallelogram, np.array([0, 1, 2.5]), (1, 0, 0), (0, 2, 0), (4, 5, 6)
    assert (a.center, a.u, a.v, a.radiance) == ([0.0, 1.0, 2.5], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [4.0, 5.0, 6.0])
    c = R.Camera()
    c.origin, c.forward, c.up, c.fov, c.width, c.height = (1, 2, 3), (0, 1, 0), (0, 0, 1), 35.0, 7, 5
    assert (c.origin, c.forward, c.up, c.fov, c.width, c.height) == ([1.0, 2.0, 3.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                                                                     35.0, 7, 5)
    with pytest.raises(TypeError):
        c.origin = (1, 2)  # three values or none
    with pytest.raises(TypeError):
        m.type = 7  # an enum, not a number


@pytest.mark.parametrize("poison,match", [
    (lambda a: setattr(a[4][0], "albedo", (float("nan"), 0, 0)), r"materials\[0\]: values must be finite"),
    (lambda a: setattr(a[4][2], "eta", -1.0), r"materials\[2\]: eta must be positive"),
    (lambda a: setattr(a[5][0], "position", (0, float("inf"), 0)), "point lights: values must be finite"),
    (lambda a: setattr(a[7], "fov", 180.0), "camera: fov"),
    (lambda a: setattr(a[7], "up", a[7].forward), "camera: .*not parallel"),
    (lambda a: setattr(a[7], "width", 0), "camera: width and height"),
])
def test_core_renderer_checks_the_scene_values(poison, match):
    """The core's Renderer checks the structs it is given (Python's Scene.validate checks first)."""
    from specpoly import _core
    from specpoly.render import _core_scene
    args = list(_core_scene(_mirror_scene(8, 8)))
    args[4].append(_core.render.Material())
    args[4][2].type = _core.render.MaterialType.dielectric
    _core.render.Renderer(*args)  # valid as built
    poison(args)
    with pytest.raises(ValueError, match=match):
        _core.render.Renderer(*args)
