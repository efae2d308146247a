"""Glossy receivers: Mitsuba 3's `roughconductor` (receiver_bsdf.hpp) against Mitsuba's own
bsdf.eval on random directions (relative error below 1e-4), and a rough metal floor under a
mirror, lit by a point light, against Mitsuba's light tracer (bounds of tests/mitsuba_compare.py)."""

import numpy as np
import pytest

from specpoly import _core
from specpoly import scene as S
from mitsuba_compare import compare_with_file, header_xml

pytest.importorskip("mitsuba")
mi = S._mitsuba()


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.8])
def test_rough_conductor_eval_matches_mitsuba(distribution, alpha):
    theirs = mi.load_dict({"type": "roughconductor", "distribution": distribution, "alpha": alpha, "material": "Au",
                           "specular_reflectance": {"type": "rgb", "value": [0.9, 0.8, 0.7]}})
    tp = mi.traverse(theirs)
    m = _core.render.Material()
    m.type, m.alpha, m.ggx = _core.render.MaterialType.rough_conductor, alpha, distribution == "ggx"
    m.eta3, m.k3 = np.ravel(tp["eta.value"])[:3], np.ravel(tp["k.value"])[:3]
    m.specular = [0.9, 0.8, 0.7]
    rng = np.random.default_rng(5)
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    ctx = mi.BSDFContext()
    worst, compared = 0.0, 0
    for _ in range(600):
        # view and light on the front, some near the reflection direction (where the lobe is)
        wo = _unit(rng.normal(size=3) * [1, 1, 0.5] + [0, 0, 0.8])
        wi = _unit(np.array([-wo[0], -wo[1], wo[2]]) + rng.normal(size=3) * alpha)
        if wo[2] <= 0.02 or wi[2] <= 0.02:
            continue
        si.wi = mi.Vector3f(*wo)
        ref = np.asarray(theirs.eval(ctx, si, mi.Vector3f(*wi)), float)[:3]  # f cos(light)
        ours = np.asarray(m.receiver_weight([0, 0, 1], wo, wi)) * wi[2]
        if ref.max() < 1e-6:
            assert ours.max() < 1e-5
            continue
        worst = max(worst, float(np.max(np.abs(ours - ref) / np.maximum(ref, 1e-2 * ref.max()))))
        compared += 1
    assert compared > 400 and worst < 1e-4, worst


def test_rough_conductor_back_and_below_are_black():
    m = _core.render.Material()
    m.type, m.alpha = _core.render.MaterialType.rough_conductor, 0.3
    assert m.receiver_weight([0, 0, 1], [0.3, 0, -0.9], [0, 0, 1]) == [0, 0, 0]  # viewed from behind
    assert m.receiver_weight([0, 0, 1], [0.3, 0, 0.9], [0.2, 0, -1]) == [0, 0, 0]  # lit from behind


_SCENE = header_xml(origin="0, -0.8, 2.2") + """
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="1.2"/></transform>
    <bsdf type="roughconductor"><string name="distribution" value="{distribution}"/><float name="alpha" value="0.35"/>
      <string name="material" value="Cu"/></bsdf></shape>
  <shape type="rectangle" id="mirror"><transform name="to_world"><scale x="0.3" y="0.15"/><rotate y="1" angle="-90"/>
    <translate x="0.5" z="0.17"/></transform><bsdf type="conductor"/></shape>
  <emitter type="point"><point name="position" value="0.1, 0.0, 0.5"/><rgb name="intensity" value="1"/></emitter>
</scene>
"""


@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
def test_rough_metal_floor_under_a_mirror_matches_mitsuba(tmp_path, distribution):
    """Direct light's glossy highlight and the mirror's caustic on a rough copper floor."""
    path = tmp_path / "rough.xml"
    path.write_text(_SCENE.format(distribution=distribution))
    sc, ours, direct, region, st = compare_with_file(mi, path, f"rough copper floor ({distribution})")
    floor = next(m for m in sc.meshes if m.name == "floor")
    assert isinstance(floor.material, S.RoughConductor) and floor.material.distribution == distribution
    assert region.sum() > 1500 and st["paths"] > 500
    assert (ours - direct)[region].sum() > 0.02 * ours[region].sum()


@pytest.mark.parametrize("nonlinear", [False, True])
@pytest.mark.parametrize("ior", [1.3, 1.49, 1.9])
def test_plastic_eval_matches_mitsuba(nonlinear, ior):
    """The diffuse part of Mitsuba's smooth plastic (its coating's reflection is a delta, which
    eval does not hold)."""
    theirs = mi.load_dict({"type": "plastic", "int_ior": ior, "ext_ior": 1.0, "nonlinear": nonlinear,
                           "diffuse_reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.05]}})
    m = _core.render.Material()
    m.type, m.eta, m.nonlinear, m.albedo = _core.render.MaterialType.plastic, ior, nonlinear, [0.7, 0.3, 0.05]
    rng = np.random.default_rng(6)
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    ctx = mi.BSDFContext()
    worst = 0.0
    for _ in range(300):
        wo, wi = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        wo[2], wi[2] = abs(wo[2]) + 0.01, abs(wi[2]) + 0.01
        wo, wi = _unit(wo), _unit(wi)
        si.wi = mi.Vector3f(*wo)
        ref = np.asarray(theirs.eval(ctx, si, mi.Vector3f(*wi)), float)[:3]
        ours = np.asarray(m.receiver_weight([0, 0, 1], wo, wi)) * wi[2]
        worst = max(worst, float(np.max(np.abs(ours - ref) / ref)))
    assert worst < 1e-4, worst


def test_plastic_floor_under_a_mirror_matches_mitsuba(tmp_path):
    """A checkered plastic floor (its base textured) under the mirror: direct light and the
    caustic through the coating. A pinhole light tracer cannot see the coating's mirror
    reflection, and ours renders without camera-side delta bounces here."""
    path = tmp_path / "plastic.xml"
    path.write_text(_SCENE.format(distribution="ggx").replace(
        '<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.35"/>\n'
        '      <string name="material" value="Cu"/></bsdf>',
        '<bsdf type="plastic"><float name="int_ior" value="1.6"/><texture type="checkerboard" name="diffuse_reflectance">'
        '<rgb name="color0" value="0.8, 0.5, 0.2"/><rgb name="color1" value="0.2, 0.4, 0.7"/>'
        '<transform name="to_uv"><scale x="5" y="5"/></transform></texture></bsdf>'))
    sc, ours, direct, region, st = compare_with_file(mi, path, "checkered plastic floor")
    floor = next(m for m in sc.meshes if m.name == "floor")
    assert isinstance(floor.material, S.Plastic) and isinstance(floor.material.texture, S.Checkerboard)
    assert (ours - direct)[region].sum() > 0.02 * ours[region].sum()


def test_rough_as_smooth_reads_the_smooth_limit(tmp_path):
    """With rough_as_smooth a nearly smooth roughconductor mirror (alpha 0.002) is a smooth
    conductor, a caster: its caustic against Mitsuba's light tracer on the rough file. Without
    it the mirror is a glossy receiver, and a roughdielectric is refused."""
    path = tmp_path / "rough_mirror.xml"
    path.write_text(_SCENE.format(distribution="ggx").replace(
        '<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.35"/>\n'
        '      <string name="material" value="Cu"/></bsdf>', '<bsdf type="diffuse"/>').replace(
        '<bsdf type="conductor"/>', '<bsdf type="roughconductor"><float name="alpha" value="0.002"/></bsdf>'))
    assert isinstance(next(m for m in S.load_mitsuba(str(path)).meshes if m.name == "mirror").material,
                      S.RoughConductor)
    scene = mi.load_file(str(path))
    r1, r2 = np.array(mi.render(scene, seed=1), float), np.array(mi.render(scene, seed=2), float)
    sc = S.load_mitsuba(str(path), rough_as_smooth=True)
    assert isinstance(next(m for m in sc.meshes if m.name == "mirror").material, S.Conductor)
    from specpoly.render import Renderer
    from mitsuba_compare import check_against, eroded, first_hit_diffuse

    R = Renderer(sc)
    ours, st = R.render(chains=["R"], max_delta=0, spp=4, seed=1)
    fine, _ = R.render(chains=["R"], max_delta=0, spp=16, seed=2)
    direct, _ = R.render(chains=[], max_delta=0, spp=4, seed=1)
    region = eroded(first_hit_diffuse(sc))
    check_against(r1, r2, ours, fine, region, "roughconductor alpha 0.002 as smooth")
    assert (ours - direct)[region].sum() > 0.05 * ours[region].sum()
    glass = tmp_path / "rough_glass.xml"
    glass.write_text(path.read_text().replace('<bsdf type="roughconductor"><float name="alpha" value="0.002"/></bsdf>',
                                              '<bsdf type="roughdielectric"/>'))
    with pytest.raises(S.SceneError, match="--rough-as-smooth reads it as smooth"):
        S.load_mitsuba(str(glass))
    assert isinstance(next(m for m in S.load_mitsuba(str(glass), rough_as_smooth=True).meshes
                           if m.name == "mirror").material, S.Dielectric)
