"""Comparing our renders with Mitsuba 3's, pixel by pixel, within bounds taken from the noise.

Bounds: two independent references r1, r2 (seeds 1, 2) give the reference ref = (r1 + r2) / 2
and an unbiased estimate of its per-pixel variance (r1 - r2)^2 / 4; with
noise = mean((r1 - r2)^2 / 4) / mean(ref^2), a correct renderer has E[relMSE] = noise + own,
where own is our own pixel-integration error (measured against a finer render of ours). We
require relMSE <= 2 (noise + own), and the total energy of the region within a tolerance.
Regions are the pixels whose camera ray meets a diffuse surface first (a light tracer cannot
connect through a delta interface to a pinhole camera), eroded by one pixel at silhouettes
(METHOD.md section 7).
"""

import numpy as np

# one implementation of the regions, the package's (specpoly compare scores light tracers on them)
from specpoly.compare import eroded, first_hit_diffuse  # noqa: F401


def pooled(a, na, b, nb):
    """Two renders of na and nb samples per pixel (independent seeds) as one of na + nb."""
    return (na * a + nb * b) / (na + nb)


def check_against(r1, r2, ours, fine, region, label, tolerance=0.03, direct=None, energy_image=None):
    """The bounds of the module docstring on `region`: relMSE <= 2 (noise + own), energy within
    `tolerance`. The energy is that of `energy_image` (default `ours`). With `direct` (our
    direct light alone, rendered with the same samples as `energy_image`), the caustic energy,
    that of (image - direct) on both sides, is bounded too."""
    ref = 0.5 * (r1 + r2)
    scale = (ref[region] ** 2).mean()
    noise = ((r1 - r2)[region] ** 2 / 4).mean() / scale
    own = ((ours - fine)[region] ** 2).mean() / scale
    rel = ((ours - ref)[region] ** 2).mean() / scale
    image = ours if energy_image is None else energy_image
    energy = image[region].sum() / ref[region].sum()
    line = (f"\n{label}: relMSE {rel:.4g} (noise {noise:.4g}, own {own:.4g}), total energy ratio {energy:.4f}, "
            f"{region.sum()} pixels")
    if direct is not None:
        caustic = (image - direct)[region].sum() / (ref - direct)[region].sum()
        per_seed = [(image - direct)[region].sum() / (r - direct)[region].sum() for r in (r1, r2)]
        line += (f"\n  caustic energy ratio {caustic:.4f} (against each reference: {per_seed[0]:.4f}, "
                 f"{per_seed[1]:.4f}; the caustic is {(ref - direct)[region].sum() / ref[region].sum():.3f} "
                 f"of the reference's energy)")
    print(line)
    assert rel <= 2.0 * (noise + own)
    assert abs(energy - 1.0) < tolerance
    if direct is not None:
        assert abs(caustic - 1.0) < tolerance


def header_xml(origin="0, 0, 2.2", target="0, 0, 0", spp=1024, width=48, height=48, max_depth=3, integrator="ptracer",
               camera_extra=""):
    """The start of a test scene file: `<scene>`, the integrator and a perspective sensor (fov 50,
    up +y, independent sampler, box filter; `camera_extra`, transform elements applied before its
    lookat); shapes and emitters follow, then `</scene>`."""
    return f"""<scene version="3.0.0">
  <integrator type="{integrator}"><integer name="max_depth" value="{max_depth}"/></integrator>
  <sensor type="perspective"><float name="fov" value="50"/>
    <transform name="to_world">{camera_extra}<lookat origin="{origin}" target="{target}" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{width}"/><integer name="height" value="{height}"/>
      <rfilter type="box"/></film></sensor>
"""


def compare_with_file(mi, path, label, chains=("R",), light_samples=1, segments=None, tolerance=0.03):
    """Loads the scene file `path`, renders it with Mitsuba (its own integrator, seeds 1 and 2)
    and with ours (4 jittered samples per pixel, and 16 for `own`), and requires the bounds of
    `check_against` over the receiver pixels eroded by one. Returns (scene, ours, our direct
    light alone, the region, our stats)."""
    from specpoly import scene as S
    from specpoly.render import Renderer

    scene = mi.load_file(str(path))
    r1, r2 = np.array(mi.render(scene, seed=1), float), np.array(mi.render(scene, seed=2), float)
    sc = S.load_mitsuba(str(path)) if segments is None else S.load_mitsuba(str(path), segments=segments)
    R = Renderer(sc)
    kw = dict(max_delta=0, light_samples=light_samples)
    ours, st = R.render(chains=list(chains), spp=4, seed=1, **kw)
    fine, _ = R.render(chains=list(chains), spp=16, seed=2, **kw)
    direct, _ = R.render(chains=[], spp=4, seed=1, **kw)
    region = eroded(first_hit_diffuse(sc))
    check_against(r1, r2, ours, fine, region, label, tolerance=tolerance)
    return sc, ours, direct, region, st
