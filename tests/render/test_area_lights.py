"""Area lights (spheres, rectangles) against analytic irradiance: direct light from a sphere and
from a rectangle, and the caustic of a flat mirror lit by a sphere (the mirrored sphere's
irradiance). The renderer samples each light uniformly in area, so these are statistical
checks: two renders with different seeds give the estimate and its noise.

- Bias: the mean over the pixels must match the analytic mean within 4 standard errors, the
  standard error estimated from the two seeds' differences (independent pixels).
- Noise: the per-pixel squared error must be about the estimator's variance,
  relMSE <= 2 * noise, with noise = mean((a - b)^2 / 4) / mean(exact^2) for the average of two.
"""

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer
from render.test_renderer import _quad


def _floor_points(cam):
    d = cam.pixel_rays()
    t = -cam.origin[2] / d[..., 2]
    return cam.origin + t[..., None] * d, t > 0


def _check(a, b, exact, mask, what):
    est = 0.5 * (a + b)
    n = mask.sum()
    scale = (exact[mask] ** 2).mean()
    noise = ((a - b)[mask] ** 2 / 4).mean() / scale
    rel = ((est - exact)[mask] ** 2).mean() / scale
    se = np.sqrt(((a - b)[mask] ** 2 / 4).mean() / n)
    bias = abs(est[mask].mean() - exact[mask].mean())
    print(f"\n{what}: {n} pixels, relMSE {rel:.3g} (noise {noise:.3g}), mean {est[mask].mean():.5g} vs "
          f"{exact[mask].mean():.5g} (se {se:.2g})")
    assert n > 100
    assert bias < 4 * se + 1e-12 * abs(exact[mask].mean())
    assert rel <= 2 * noise + 1e-20


def _sphere_irradiance(x, center, radius, radiance):
    """E = pi Le (r / d)^2 cos(theta) on the floor (normal +z), the sphere wholly above the horizon."""
    v = center - x
    d2 = (v * v).sum(-1)
    return np.pi * np.asarray(radiance) * (radius ** 2 / d2 * v[..., 2] / np.sqrt(d2))[..., None]


def _direct_renders(light, albedo):
    """A floor lit by `light` alone, rendered with seeds 1 and 2 (16 light samples): the two
    images, the floor points of the pixel centres, which pixels meet the floor, the scene."""
    floor = _quad(0.0, 3.0, False, S.Diffuse(albedo), "floor")
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 1.2]), np.array([0.0, 0.2, 0.0]), np.array([0, 0, 1.0]), 40.0, 32, 24)
    sc = S.Scene([floor], [light], cam, "direct").validate()
    r = Renderer(sc)
    a, _ = r.render(chains=[], light_samples=16, seed=1)
    b, _ = r.render(chains=[], light_samples=16, seed=2)
    x, hit = _floor_points(cam)
    return a, b, x, hit, sc


def test_sphere_light_direct_irradiance():
    light = S.SphereLight(np.array([0.2, 0.1, 0.6]), 0.15, (3.0, 2.0, 1.0))
    a, b, x, hit, sc = _direct_renders(light, (0.5, 0.6, 0.7))
    cam = sc.camera
    rho = np.array(sc.meshes[0].material.albedo)
    exact = rho / np.pi * _sphere_irradiance(x, light.center, light.radius, light.radiance)
    # pixels that see the light hold its radiance
    d = cam.pixel_rays()
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    oc = cam.origin - light.center
    b_ = (d * oc).sum(-1)
    sees_light = b_ ** 2 - ((oc * oc).sum() - light.radius ** 2) >= 0
    assert sees_light.sum() > 5
    np.testing.assert_allclose(a[sees_light], np.broadcast_to(light.radiance, a[sees_light].shape))
    _check(a, b, exact, hit & ~sees_light & (np.abs(x[..., :2]).max(-1) < 3.0), "sphere, direct")


def test_rectangle_light_direct_irradiance():
    # facing down (u x v along -z), 0.5 x 0.3, tilted a little
    u = np.array([0.25, 0.0, 0.03])
    v = np.array([0.0, -0.15, 0.0])
    light = S.RectangleLight(np.array([0.1, 0.2, 0.7]), u, v, (2.0, 2.0, 2.0))
    assert light.normal[2] < 0
    a, b, x, hit, sc = _direct_renders(light, (0.8, 0.8, 0.8))
    floor = sc.meshes[0]
    # Lambert's polygon formula: E = Le / 2 |sum_i angle(v_i, v_i+1) n . unit(v_i x v_i+1)|
    c = light.center
    corners = [c - u - v, c + u - v, c + u + v, c - u + v]
    total = np.zeros(x.shape[:-1])
    for i in range(4):
        p, q = corners[i] - x, corners[(i + 1) % 4] - x
        cr = np.cross(p, q)
        ang = np.arctan2(np.linalg.norm(cr, axis=-1), (p * q).sum(-1))
        total += ang * cr[..., 2] / np.linalg.norm(cr, axis=-1)
    E = 0.5 * np.abs(total)[..., None] * np.array(light.radiance)
    exact = np.array(floor.material.albedo) / np.pi * E
    _check(a, b, exact, hit & (np.abs(x[..., :2]).max(-1) < 3.0), "rectangle, direct")


def test_flat_mirror_caustic_of_a_sphere_is_the_mirrored_sphere():
    # an ideal mirror (k large: Fresnel reflectance 1 - 1e-8) at z = 1 facing down
    mirror_mat = S.Conductor((1e-3, 1e-3, 1e-3), (1e4, 1e4, 1e4))
    mirror = _quad(1.0, 0.4, True, mirror_mat, "mirror", 0.1, 0.05)
    floor = _quad(0.0, 3.0, False, S.Diffuse((0.5, 0.6, 0.7)), "floor")
    light = S.SphereLight(np.array([0.1, 0.2, 0.5]), 0.04, (40.0, 50.0, 60.0))
    cam = S.PerspectiveCamera(np.array([0.0, -2.5, 0.6]), np.array([0.0, 0.3, 0.0]), np.array([0, 0, 1.0]), 50.0, 40, 32)
    sc = S.Scene([mirror, floor], [light], cam, "mirror-sphere").validate()
    r = Renderer(sc)
    runs = []
    for seed in (1, 2):
        full, st = r.render(chains=["R"], max_delta=0, light_samples=8, seed=seed)
        direct, _ = r.render(chains=[], max_delta=0, light_samples=8, seed=seed)
        runs.append(full - direct)  # the caustic alone: the same light points in both renders
    x, hit = _floor_points(cam)
    image = light.center * [1, 1, -1] + [0, 0, 2]
    rho = np.array(floor.material.albedo)
    exact = rho / np.pi * _sphere_irradiance(x, image, light.radius, light.radiance)
    # pixels whose whole mirrored sphere is seen through the mirror (the cone from x to the image
    # has radius <= r at the mirror plane) and whose camera ray reaches the floor past the mirror
    d = cam.pixel_rays()
    s = (1.0 - image[2]) / (x[..., 2] - image[2])
    m = image + s[..., None] * (x - image)
    inside = (np.abs(m[..., 0] - 0.1) < 0.4 - 1.5 * light.radius) & (np.abs(m[..., 1] - 0.05) < 0.4 - 1.5 * light.radius)
    sm = (1.0 - cam.origin[2]) / d[..., 2]
    pm = cam.origin + sm[..., None] * d
    sees_mirror = (sm > 0) & (np.abs(pm[..., 0] - 0.1) <= 0.4) & (np.abs(pm[..., 1] - 0.05) <= 0.4)
    _check(runs[0], runs[1], exact, hit & inside & ~sees_mirror, "sphere through a flat mirror")
    assert st["paths"] > 0
