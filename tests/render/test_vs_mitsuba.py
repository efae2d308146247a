"""The renderer against an independent renderer: Mitsuba 3's light tracer (`ptracer`, variant
scalar_rgb) on the exported built-in scenes `plane` (reflective caustics, chain R) and `pool`
(refractive caustics, chain T), `plane` lit by a small sphere light of the same power, and the
`slab` (chain TT, seen from below), rendered by the test; and, at max_depth 4 with two-vertex
chains, the `ring` (R, RR) and the `ball` (R, TT; seen by a camera framing its caustic).

Path space compared: Mitsuba with max_depth 3 renders light -> (one specular vertex) -> diffuse
-> camera and direct light; our renderer with chains [R] or [T] and no camera-side delta bounces
renders the same, on the pixels whose camera ray meets a diffuse surface first (the others are
masked: a light tracer cannot connect through a delta interface to a pinhole camera).

Bounds, from the noise: two independent references r1, r2 (seeds 1, 2) give the reference
ref = (r1 + r2) / 2 and an unbiased estimate of its per-pixel variance (r1 - r2)^2 / 4; with
noise = mean((r1 - r2)^2 / 4) / mean(ref^2), a correct renderer has E[relMSE] = noise + own, where
own is our own pixel-integration error (4 jittered samples against 16; with an area light it also
holds our light-sampling noise). We require
relMSE <= 2 (noise + own), and the total caustic-region energy within 3%. The ring and the ball
bound the caustic's own energy, that of (image - our direct light), within 2%.
"""

import os

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer
from mitsuba_compare import check_against as _check_against
from mitsuba_compare import eroded as _eroded
from mitsuba_compare import first_hit_diffuse as _first_hit_diffuse
from mitsuba_compare import pooled as _pooled

pytest.importorskip("mitsuba")
mi = S._mitsuba()  # with the scalar_rgb variant set


def _as_sphere_light(sc, radius):
    """The point light replaced by a sphere of the same power (intensity pi r^2 Le)."""
    p = sc.lights[0]
    sc.lights = [S.SphereLight(p.position, radius, tuple(np.asarray(p.intensity) / (np.pi * radius ** 2)))]
    return sc.validate()


def _references(sc, tmp_path, spp, max_depth):
    """Two independent ptracer renders of the exported scene (seeds 1 and 2)."""
    path = str(tmp_path / f"{sc.name}.xml")
    S.export_mitsuba(sc, path, spp=spp, max_depth=max_depth)
    scene = mi.load_file(path)
    return np.array(mi.render(scene, seed=1), float), np.array(mi.render(scene, seed=2), float)


@pytest.mark.parametrize("name,chain,light", [("plane", "R", "point"), ("pool", "T", "point"),
                                              pytest.param("plane", "R", "sphere", marks=pytest.mark.heavy)])
def test_caustics_match_mitsuba_light_tracer(tmp_path, name, chain, light):
    sc = S.builtin(name, 600, 48, 48)
    samples = 1
    if light == "sphere":  # an area light: sampled per pixel sample (16 points), soft caustics
        sc = _as_sphere_light(sc, 0.03)
        samples = 16
    r1, r2 = _references(sc, tmp_path, 768, 3)
    R = Renderer(sc)
    ours, st = R.render(chains=[chain], max_delta=0, spp=4, seed=1, light_samples=samples)
    fine, _ = R.render(chains=[chain], max_delta=0, spp=16, seed=2, light_samples=samples)
    direct, _ = R.render(chains=[], max_delta=0, spp=4, seed=1, light_samples=samples)
    region = _first_hit_diffuse(sc) & ((ours - direct).sum(-1) > 0)  # the caustic region
    assert region.sum() > 100 and st["paths"] > 1000
    _check_against(r1, r2, ours, fine, region, f"{name} ({light} light)")


def test_tt_caustic_under_the_slab_matches_mitsuba(tmp_path):
    """TT: light refracted by both wavy faces of the slab onto the floor, seen from below the
    slab (no interface between floor and camera, so the light tracer can connect), max_depth 4.
    The region is the floor under the slab's inner part: near its open sides, light also reaches
    the floor through one face only (a T path through the gap), which chain TT does not gather.
    Same bounds as above."""
    sc = S.builtin("slab", 80, 32, 24)
    sc.camera = S.PerspectiveCamera(np.array([0.0, -0.9, -0.05]), np.array([0.0, 0.1, -0.5]), np.array([0, 0, 1.0]),
                                    75.0, 32, 24)
    r1, r2 = _references(sc, tmp_path, 8192, 4)
    R = Renderer(sc)
    ours, st = R.render(chains=["TT"], max_delta=0, spp=2, seed=1)
    fine, _ = R.render(chains=["TT"], max_delta=0, spp=4, seed=2)
    d = sc.camera.pixel_rays()
    t = (-0.5 - sc.camera.origin[2]) / d[..., 2]
    x = sc.camera.origin + t[..., None] * d
    region = _first_hit_diffuse(sc) & (t > 0) & (np.abs(x[..., 0]) < 0.45) & (np.abs(x[..., 1]) < 0.45)
    assert region.sum() > 150 and st["paths"] > 500
    _check_against(r1, r2, ours, fine, region, "slab (TT)")


def _check_caustic(sc, r1, r2, chains, spp, label):
    """Ours at `spp` and 16 samples per pixel (independent seeds) and our direct light alone at
    both, against the references over the floor pixels eroded by one: the caustic energy of the
    pooled renders within 2% and relMSE <= 2 (noise + own). Returns our stats and the region."""
    R = Renderer(sc)
    ours, st = R.render(chains=chains, max_delta=0, spp=spp, seed=1)
    fine, _ = R.render(chains=chains, max_delta=0, spp=16, seed=2)
    direct, _ = R.render(chains=[], max_delta=0, spp=spp, seed=1)
    direct_fine, _ = R.render(chains=[], max_delta=0, spp=16, seed=2)
    region = _eroded(_first_hit_diffuse(sc))
    print(f"\n{label} paths per chain: {st['chain_paths']}")
    _check_against(r1, r2, ours, fine, region, label, tolerance=0.02,
                   direct=_pooled(direct, spp, direct_fine, 16), energy_image=_pooled(ours, spp, fine, 16))
    return st, region


@pytest.mark.heavy
def test_ring_caustics_match_mitsuba(tmp_path):
    """The ring (chains R and RR) exported as built, against ptracer at max_depth 4, over the
    floor pixels (camera ray meets the floor first, eroded by one pixel at silhouettes).

    Path space: max_depth 4 renders light -> up to two specular vertices -> floor -> camera,
    ours with chains [R, RR]; it could also render light -> floor -> mirror -> floor -> camera
    (diffuse interreflection through the mirror), which ours does not. Here that term is zero:
    the ring's triangles are vertical and its normals horizontal, so a reflection keeps a ray's
    vertical component, and a ray leaving the floor (upwards) never comes back down to it.
    Measured: with the floor's albedo at 0.8 and 0.4 and the same seed, Mitsuba's image is
    rho A + rho^2 B exactly (the floor is the only diffuse surface, and a plane cannot see
    itself), and B came out 0 in every pixel.

    Sidedness: the ring's normals face inwards, so its front (where both renderers reflect) is
    the inside; the light, on the circle at the open side, sees only the inside.

    Caustic energy: `direct`, our direct light alone with the same samples, is the part of our
    image without a specular vertex (validated analytically in test_renderer.py); image - direct
    is then our caustic, and ref - direct Mitsuba's (the direct parts agree in expectation), so
    their sums over the region compare the caustic's energy, which the total (mostly direct
    light) would hide: within 2%, and relMSE <= 2 (noise + own). The energy compares ours and
    fine pooled (24 samples per pixel): the caustic's folds and cusps make the energy of one
    point-sampled render noisy (measured over eight seeds: 0.8% standard deviation at 128x96
    and 4 samples per pixel, 2% at 64x48)."""
    sc = S.builtin("ring", 570, 128, 96)
    r1, r2 = _references(sc, tmp_path, 1024, 4)
    st, region = _check_caustic(sc, r1, r2, ["R", "RR"], 8, "ring (R, RR)")
    assert region.sum() > 100 and st["chain_paths"]["R"] > 10000 and st["chain_paths"]["RR"] > 2000


@pytest.mark.heavy
def test_ball_caustics_match_mitsuba(tmp_path):
    """The ball (chains R and TT), exported as built, against ptracer at max_depth 4, seen by
    a camera that frames its TT caustic: 48x36 pixels over about 0.19 x 0.20 of the floor
    around the focus (where the line from the light through the ball's centre meets the
    floor), all floor, all in the ball's shadow. The built-in view resolves the caustic in
    about five pixels at 64x48, where the energy of our point-sampled pixels is far too noisy
    for a 2% bound (measured: 20% standard deviation per render at 4 samples per pixel).

    Path space: max_depth 4 renders light -> up to two specular vertices -> floor -> camera,
    ours with chains [R, TT]; it also renders light -> floor -> glass (R) -> floor -> camera
    (the same through the glass, TT, needs depth 5), which ours does not. Measured by rendering
    the reference at floor albedos 0.8 and 0.4 with the same seed (the image is rho A +
    rho^2 B exactly): B is under 0.01% of the caustic energy in this frame (0.55% over the
    built-in view's floor), so it is left in the reference.

    R: light reflected off the glass lands only on directly lit floor (a point in the ball's
    shadow sees no lit point of the ball), where it is at most 5% of the direct light (0.9% in
    all) and ptracer's direct-light noise (0.2% per seed at 64x48 and 8192 samples) hides its
    energy; here R finds no path, and its energy is not bounded by this test.

    Caustic energy: as for the ring (direct light is zero in the shadow; the total is the
    caustic), within 2%, and relMSE <= 2 (noise + own). The caustic's rim (a fold) and its
    focus make our point samples heavy-tailed (their second moment diverges logarithmically):
    one render's energy has a standard deviation of 1.7% (measured over ten seeds), so the
    energy compares ours and fine pooled (20 samples per pixel, about 0.75%). Mitsuba's light
    tracer multiplies each scattering by the adjoint shading-normal factor |cos_s(wi)
    cos_g(wo) / (cos_s(wo) cos_g(wi))|, which a flux-conserving renderer does not have; traced
    over this frame its flux-weighted mean is 1.0001 (0.998 with 768 triangles)."""
    sc = S.builtin("ball", 2028, 48, 36)
    light, centre = np.asarray(sc.lights[0].position), sc.meshes[0].positions.mean(0)
    focus = light + (centre - light) * light[2] / (light[2] - centre[2])
    sc.camera = S.PerspectiveCamera(focus + [0.0, -1.2, 1.1], focus, np.array([0, 0, 1.0]), 6.5, 48, 36)
    r1, r2 = _references(sc, tmp_path, 4096, 4)
    st, region = _check_caustic(sc, r1, r2, ["R", "TT"], 4, "ball (R, TT)")
    assert region.sum() > 1000 and st["chain_paths"]["TT"] > 5000


@pytest.mark.heavy
def test_ball_focus_with_splats_matches_mitsuba(tmp_path):
    """The ball (chains R and TT) in its built-in view, where the focus under the ball is a few
    pixels that hold most of the image's squared caustic and point samples cannot converge
    (their second moment diverges; 20% standard deviation of the caustic's energy per render,
    measured, see above): with splats (render/splat.hpp) at 2^19 light-side samples, one sample
    per pixel elsewhere, against ptracer at max_depth 4 over the floor pixels eroded by one.
    Without pooling: the caustic's energy within 2% and relMSE <= 2 (noise + own), own against
    our 4-sample render with 2^21 splat samples; and the focus pixels (those that took a TT
    splat) alone within 2 (noise + own) too."""
    sc = S.builtin("ball", 2028, 64, 48)
    r1, r2 = _references(sc, tmp_path, 4096, 4)
    R = Renderer(sc)
    ours, st = R.render(chains=["R", "TT"], max_delta=0, spp=1, seed=1, splat_samples=1 << 19)
    fine, _ = R.render(chains=["R", "TT"], max_delta=0, spp=4, seed=2, splat_samples=1 << 21)
    direct, _ = R.render(chains=[], max_delta=0, spp=1, seed=1)
    plain, _ = R.render(chains=["R", "TT"], max_delta=0, spp=1, seed=1)
    region = _eroded(_first_hit_diffuse(sc))
    focus = region & (ours != plain).any(-1)
    print(f"\nball with splats: {st['splat_pixels']} splat pixels ({focus.sum()} in the region), "
          f"{st['splat_samples']} samples in {st['splat_seconds']:.2f} s")
    assert focus.sum() >= 4
    _check_against(r1, r2, ours, fine, region, "ball with splats (R, TT)", tolerance=0.02, direct=direct)
    _check_against(r1, r2, ours, fine, focus, "ball's focus pixels", tolerance=0.02, direct=direct)


@pytest.mark.heavy
def test_real_mesh_caustics_match_mitsuba(tmp_path):
    """A UV sphere as a modelling tool writes it (tests/data/uv_sphere.obj: 960 faces, planar quads
    split in two, fans at the poles, exact normals), read by Mitsuba's OBJ loader in single
    precision, scaled to 0.9 and resting on the floor as ../shared/meshes/make_scenes.py sets it
    up, as glass under a point light, seen from beyond it so that the camera frames the TT
    caustic in its shadow: Mitsuba's ptracer at max_depth 4 against our R,TT, the caustic of two
    vertices through a real exporter's face layout (its coplanar neighbours carry no light in
    either renderer)."""
    material, chains = "glass", ("R", "TT")
    from mitsuba_compare import compare_with_file, header_xml
    bsdf = {"gold": '<bsdf type="conductor"><string name="material" value="Au"/></bsdf>',
            "glass": '<bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf>'}[material]
    mesh = os.path.join(os.path.dirname(__file__), "..", "data", "uv_sphere.obj")
    path = tmp_path / "uv_sphere.xml"
    path.write_text(header_xml(origin="1.1, 1.3, -1.9", target="0.2, 0.1, -0.2", spp=2048, width=32, height=32,
                                max_depth=4) + f"""
  <emitter type="point"><point name="position" value="-1.0, 2.6, 0.8"/><rgb name="intensity" value="12"/></emitter>
  <shape type="obj"><string name="filename" value="{os.path.abspath(mesh)}"/>
    <transform name="to_world"><scale value="0.45"/><translate y="0.452"/></transform>{bsdf}</shape>
  <shape type="rectangle"><transform name="to_world"><scale x="3" y="3"/><rotate x="1" angle="-90"/></transform>
    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></bsdf></shape>
</scene>
""")
    sc, ours, direct, region, st = compare_with_file(mi, path, f"uv sphere, {material}", chains=chains)
    assert st["chain_paths"][chains[1]] > 0 and st["solver_truncated"] == 0
    print(f"caustic share {(ours - direct)[region].sum() / ours[region].sum():.3f}")
    assert (ours - direct)[region].sum() > 0.02 * ours[region].sum()
