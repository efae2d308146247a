"""The splat (src/specpoly/render/splat.hpp: a chain's caustic integrated over each pixel by a
quadrature over the light's side, traced forward) against the analytic pixel average of a flat
mirror's caustic, and its fast paths against reference paths (threads, bands, pruning). The
focus of the glass ball is checked against Mitsuba in test_vs_mitsuba.py."""

import numpy as np
import pytest

from specpoly import contribution as C
from specpoly import scene as S
from specpoly.render import Renderer


def _mirror_scene(w, h):
    """A flat gold mirror (0.7 x 0.7, facing down at z = 1) over a floor, a point light
    between them: the caustic is the light mirrored in z = 1, seen through the mirror."""
    flat = (lambda x, y: np.zeros_like(x)), (lambda x, y: (np.zeros_like(x), np.zeros_like(x)))
    mirror = S.height_field(1, 0.7, *flat, z0=1.0, down=True, name="mirror", material=S.Conductor())
    mirror.positions[:, :2] += [0.1, 0.05]
    floor = S.height_field(1, 6.0, *flat, z0=0.0, name="floor", material=S.Diffuse((0.5, 0.6, 0.7)))
    light = S.PointLight(np.array([0.1, 0.2, 0.5]), (2.0, 3.0, 4.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.6]), np.array([0.0, 0.3, 0.0]), np.array([0, 0, 1.0]), 50.0, w, h)
    return S.Scene([mirror, floor], [light], cam, "mirror").validate()


def _mirror_caustic(sc, jx, jy):
    """The caustic's radiance (chain R alone) at the floor point seen through (jx, jy) of each
    pixel, and whether that point is lit through the mirror's inside (not within 1e-3 of its
    edge)."""
    cam, light = sc.camera, sc.lights[0]
    d = cam.pixel_rays(jx, jy)
    t = -cam.origin[2] / d[..., 2]
    x0 = cam.origin + t[..., None] * d
    image = light.position * [1, 1, -1] + [0, 0, 2]
    v = x0 - image
    dist2 = (v * v).sum(-1)
    c = np.abs(v[..., 2]) / np.sqrt(dist2)
    m = image + ((1.0 - image[2]) / v[..., 2])[..., None] * v  # where the mirrored ray crosses z = 1
    mx, my = np.abs(m[..., 0] - 0.1), np.abs(m[..., 1] - 0.05)
    inside = (mx < 0.35 - 1e-3) & (my < 0.35 - 1e-3) & (t > 0)
    gold = sc.meshes[0].material
    F = np.array([[C.fresnel_conductor(ci, gold.eta[k], gold.k[k]) for k in range(3)] for ci in c.ravel()])
    E = np.array(light.intensity) * F.reshape(c.shape + (3,)) * (c / dist2)[..., None]
    return np.array(sc.meshes[1].material.albedo) / np.pi * E, inside


def test_splat_is_the_pixel_average_of_a_flat_mirrors_caustic():
    """Every pixel wholly inside the caustic, all taking the splat (min_count 1), against the
    analytic caustic averaged over a 16 x 16 grid of points of the pixel (the same to 1e-6 with
    8 x 8 or 32 x 32). Measured on this scene, the mean relative error per pixel is 1.45e-3 and
    6.0e-4 at 2^20 and 2^22 samples (max 2.0% and 0.7%, at the caustic's edge, which each
    sample's footprint blurs by its own width), so the bounds are 3e-3 and 1.2e-3 on the mean,
    4% and 1.5% on the max, and the error must fall by at least 1.5x. Samples deposited in their
    landing pixel alone (no footprint) gave 6.6e-3 and 3.4e-3: the error of a lattice cut by the
    pixel's edges. The camera does not see the mirror from below,
    so every floor pixel is seen directly; the pixels left to point samples are the plain
    render's, bit for bit."""
    sc = _mirror_scene(48, 36)
    r = Renderer(sc)
    plain, _ = r.render(chains=["R"], max_delta=0)
    direct, _ = r.render(chains=[], max_delta=0)
    n = 16
    avg, whole = 0.0, np.ones((36, 48), bool)
    for a in range(n):
        for b in range(n):
            c, inside = _mirror_caustic(sc, (a + 0.5) / n, (b + 0.5) / n)
            avg, whole = avg + c / n ** 2, whole & inside
    means = []
    for samples, bound_mean, bound_max in ((1 << 20, 3e-3, 4e-2), (1 << 22, 1.2e-3, 1.5e-2)):
        img, st = r.render(chains=["R"], max_delta=0, splat_samples=samples, splat_min_count=1)
        took = (img != plain).any(-1)
        assert st["splat_pixels"] == took.sum() and (took & whole).sum() > 100
        np.testing.assert_array_equal(img[~took], plain[~took])
        rel = (np.abs((img - direct)[took & whole] - avg[took & whole]) / avg[took & whole]).mean(-1)
        print(f"\n{samples} samples, {(took & whole).sum()} pixels: relative error mean {rel.mean():.2e}, "
              f"max {rel.max():.2e}")
        assert rel.mean() < bound_mean and rel.max() < bound_max
        means.append(rel.mean())
    assert means[1] < means[0] / 1.5


def test_splat_changes_nothing_but_its_pixels_and_does_not_depend_on_threads_bands_or_pruning():
    sc = S.builtin("ball", 432, 32, 24)
    r = Renderer(sc)
    kw = dict(chains=["R", "TT"], max_delta=0, splat_samples=1 << 15, splat_min_count=64)
    a, st = r.render(threads=1, band=24, **kw)
    b, _ = r.render(threads=3, band=5, **kw)
    c, _ = Renderer(sc).render(threads=2, pruning="hierarchy", **kw)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert st["splat_pixels"] > 0 and st["splat_samples"] >= 1 << 15
    # a threshold no pixel reaches: the image without splats, bit for bit
    none, st0 = r.render(chains=["R", "TT"], max_delta=0, splat_samples=1 << 15, splat_min_count=1 << 40)
    plain, _ = r.render(chains=["R", "TT"], max_delta=0)
    np.testing.assert_array_equal(none, plain)
    assert st0["splat_pixels"] == 0


@pytest.mark.parametrize("kw,name", [(dict(splat_samples=-1), "splat_samples"),
                                     (dict(splat_samples=(1 << 30) + 1), "splat_samples"),
                                     (dict(splat_samples=1.5), "splat_samples"),
                                     (dict(splat_min_count=0), "splat_min_count")])
def test_splat_options_are_validated(kw, name):
    r = Renderer(S.builtin("plane", 50, 8, 8))
    with pytest.raises(ValueError, match=name):
        r.render(chains=["R"], **kw)


def test_area_light_splat_carries_the_caustics_energy():
    """plane under a small rectangle light (the light samples' estimator is checked against
    Mitsuba in test_area_lights.py): with every pixel taking the splat (min_count 1, 64 points of
    the light), the caustic's energy, image - direct, is that of 4 spp x 64 light samples within
    1% (measured 1.0015)."""
    sc = S.builtin("plane", 2048, 48, 48)
    p = sc.lights[0]  # the point light becomes a 0.1 x 0.1 rectangle facing up, of the same power along its normal
    sc.lights = [S.RectangleLight(np.asarray(p.position, float), np.array([0.05, 0.0, 0.0]), np.array([0.0, 0.05, 0.0]),
                                  tuple(np.asarray(p.intensity, float) / 0.01))]
    sc.validate()
    r = Renderer(sc)
    kw = dict(max_delta=0, spp=4, light_samples=64, seed=3)
    direct, _ = r.render(chains=[], **kw)
    points, _ = r.render(chains=["R"], **kw)
    splat, st = r.render(chains=["R"], splat_samples=1 << 20, splat_light_points=64, splat_min_count=1, **kw)
    ratio = (splat - direct).sum() / (points - direct).sum()
    print(f"\n{st['splat_pixels']} splat pixels, caustic energy ratio {ratio:.4f}")
    assert st["splat_pixels"] > 1000 and abs(ratio - 1) < 1e-2
