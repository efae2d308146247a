"""Glossy receivers: Mitsuba 3's `roughconductor`, `plastic` and `roughplastic`
(receiver_bsdf.hpp) against Mitsuba's own bsdf.eval on random directions (relative error below
1e-4), and floors of each under a mirror, lit by a point light, against Mitsuba's light tracer
(bounds of tests/mitsuba_compare.py)."""

import numpy as np
import pytest

from specpoly import _core
from specpoly import scene as S
from mitsuba_compare import compare_with_file, header_xml

pytest.importorskip("mitsuba")
mi = S._mitsuba()


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _front_pairs(rng, count, lobe=None):
    """`count` (view, light) pairs of unit directions above the plane z = 0 (cosines > 0.02):
    the light anywhere on the front, or where `lobe` is a roughness, near the view's mirror
    direction (where a glossy lobe is)."""
    wo, wi = [], []
    while len(wo) < count:
        v = _unit(rng.normal(size=3) * [1, 1, 0.5] + [0, 0, 0.8])
        l = _unit(np.array([-v[0], -v[1], v[2]]) + rng.normal(size=3) * lobe) if lobe else \
            _unit(rng.normal(size=3) + [0, 0, 0.5])
        if v[2] > 0.02 and l[2] > 0.02:
            wo.append(v)
            wi.append(l)
    return np.array(wo), np.array(wi)


def _worst_against_mitsuba(theirs, ours, wo, wi):
    """The largest relative error of our f(wi, wo) cos(wi) (the Material `ours` on the plane of
    normal +z) against Mitsuba's bsdf.eval, and how many pairs were compared. Each channel's error
    is relative to the largest of Mitsuba's value, 1% of its largest channel there, and 0.1% of
    the largest value over all the pairs: below that, where a rough plastic's coating is less
    dense than outside and only the far tail of its microfacets transmits (values 1e-5 of the
    peak), ours and Mitsuba's single-precision sums differ by up to 2e-4 of the value (measured:
    Beckmann, alpha 0.3, index 0.8). Where Mitsuba's value is below 1e-6 (no light gets through),
    ours must be below 1e-5."""
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    ctx = mi.BSDFContext()
    f = np.asarray(ours.receiver_weight([0, 0, 1], wo, wi)) * wi[:, 2:3]
    refs = []
    for v, l in zip(wo, wi):
        si.wi = mi.Vector3f(*v)
        refs.append(np.asarray(theirs.eval(ctx, si, mi.Vector3f(*l)), float)[:3])
    refs = np.array(refs)
    worst, compared, peak = 0.0, 0, refs.max()
    for v, l, mine, ref in zip(wo, wi, f, refs):
        if ref.max() < 1e-6:
            assert mine.max() < 1e-5, (v, l, mine, ref)
            continue
        worst = max(worst, float(np.max(np.abs(mine - ref) / np.maximum(np.maximum(ref, 1e-2 * ref.max()), 1e-3 * peak))))
        compared += 1
    return worst, compared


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
    worst, compared = _worst_against_mitsuba(theirs, m, *_front_pairs(np.random.default_rng(5), 500, alpha))
    assert compared > 400 and worst < 1e-4, worst


def test_rough_conductor_back_and_below_are_black():
    m = _core.render.Material()
    m.type, m.alpha = _core.render.MaterialType.rough_conductor, 0.3
    assert m.receiver_weight([0, 0, 1], [[0.3, 0, -0.9]], [[0, 0, 1]]) == [[0, 0, 0]]  # viewed from behind
    assert m.receiver_weight([0, 0, 1], [[0.3, 0, 0.9]], [[0.2, 0, -1]]) == [[0, 0, 0]]  # lit from behind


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
    worst, compared = _worst_against_mitsuba(theirs, m, *_front_pairs(np.random.default_rng(6), 300))
    assert compared == 300 and worst < 1e-4, worst


@pytest.mark.parametrize("nonlinear", [False, True])
@pytest.mark.parametrize("ior", [1.5, 1.1, 0.8])
@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.8])
@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
def test_rough_plastic_eval_matches_mitsuba(distribution, alpha, ior, nonlinear):
    """Both parts of Mitsuba's rough plastic: the coating's glossy reflection and the base's light
    through the coating's tabulated rough transmittance (microfacet.hpp computes the tables with
    Mitsuba's quadrature over the visible normals: a converged integral of the same transmittance,
    400 x 400 nodes, differs from Mitsuba's 32 x 32 sums by up to 5e-4 for GGX). An index below 1 (a coating less dense than outside)
    gives the internal reflectance the 32-node rule and the transmittance the 128-node one."""
    spec = [0.9, 0.8, 0.6]
    theirs = mi.load_dict({"type": "roughplastic", "distribution": distribution, "alpha": alpha, "int_ior": ior,
                           "ext_ior": 1.0, "nonlinear": nonlinear, "specular_reflectance": {"type": "rgb", "value": spec},
                           "diffuse_reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.05]}})
    m = _core.render.Material()
    m.type, m.alpha, m.ggx = _core.render.MaterialType.rough_plastic, alpha, distribution == "ggx"
    m.eta, m.nonlinear, m.albedo, m.specular = ior, nonlinear, [0.7, 0.3, 0.05], spec
    rng = np.random.default_rng(7)
    anywhere, lobe = _front_pairs(rng, 30), _front_pairs(rng, 30, alpha)
    worst, compared = _worst_against_mitsuba(theirs, m, np.vstack([anywhere[0], lobe[0]]), np.vstack([anywhere[1], lobe[1]]))
    assert compared > (20 if ior < 1 else 55) and worst < 1e-4, worst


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


@pytest.mark.parametrize("distribution", ["beckmann", "ggx"])
def test_rough_plastic_floor_under_a_mirror_matches_mitsuba(tmp_path, distribution):
    """A textured rough plastic floor under the mirror: the coating's glossy highlight of the
    light and of its caustic, and the base's light through the rough coating."""
    path = tmp_path / "roughplastic.xml"
    path.write_text(_SCENE.format(distribution=distribution).replace(
        '<bsdf type="roughconductor">', '<bsdf type="roughplastic"><float name="int_ior" value="1.6"/>'
        '<texture type="checkerboard" name="diffuse_reflectance"><rgb name="color0" value="0.8, 0.5, 0.2"/>'
        '<rgb name="color1" value="0.2, 0.4, 0.7"/><transform name="to_uv"><scale x="5" y="5"/></transform></texture>', 1)
        .replace('<string name="material" value="Cu"/>', '', 1).replace('value="0.35"', 'value="0.2"', 1))
    sc, ours, direct, region, st = compare_with_file(mi, path, f"checkered rough plastic floor ({distribution})")
    floor = next(m for m in sc.meshes if m.name == "floor")
    assert isinstance(floor.material, S.RoughPlastic) and isinstance(floor.material.texture, S.Checkerboard)
    assert floor.material.distribution == distribution and floor.material.alpha == pytest.approx(0.2)
    assert (ours - direct)[region].sum() > 0.02 * ours[region].sum()


def test_rough_plastic_export_round_trip(tmp_path):
    """A built-in plane whose floor is a rough plastic (GGX, nonlinear, a coloured coating
    factor), exported and loaded back: the same material, and renders that agree to the float32
    rounding of the files."""
    sc = S.builtin("plane", 200, 24, 24)
    floor = next(m for m in sc.meshes if not m.specular)
    floor.material = S.RoughPlastic((0.6, 0.4, 0.2), (0.9, 1.0, 0.8), 1.7, 0.15, "ggx", True)
    back = S.load_mitsuba(S.export_mitsuba(sc, str(tmp_path / "rp.xml")))
    mat = next(m for m in back.meshes if not m.specular).material
    assert isinstance(mat, S.RoughPlastic) and (mat.distribution, mat.nonlinear, mat.twosided) == ("ggx", True, False)
    np.testing.assert_allclose([mat.eta, mat.alpha, *mat.diffuse_reflectance, *mat.specular_reflectance],
                               [1.7, 0.15, 0.6, 0.4, 0.2, 0.9, 1.0, 0.8], rtol=1e-6)
    from specpoly.render import render

    a, _ = render(sc, chains=["R"])
    b, _ = render(back, chains=["R"])
    assert a.max() > 0
    np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6 * a.max())


@pytest.mark.parametrize("field,value,match", [
    ("alpha", 0.0, "roughplastic alpha must be finite and > 0"),
    ("alpha", float("nan"), "roughplastic alpha must be finite and > 0"),
    ("distribution", "phong", "roughplastic distribution must be 'beckmann' or 'ggx'"),
    ("eta", 1.0, r"roughplastic eta must be in \[1e-4, 1e4\] and != 1"),
    ("eta", 1e-300, r"roughplastic eta must be in \[1e-4, 1e4\] and != 1"),
    ("diffuse_reflectance", (1, float("inf"), 0), "roughplastic diffuse_reflectance must be 3 finite numbers"),
])
def test_bad_rough_plastic_is_refused(field, value, match):
    sc = S.builtin("plane", 50, 8, 8)
    floor = next(m for m in sc.meshes if not m.specular)
    floor.material = S.RoughPlastic(**{field: value})
    with pytest.raises(S.SceneError, match=match):
        sc.validate()


def test_plastic_outside_mitsubas_fit_is_refused():
    """Mitsuba's smooth plastic takes its internal reflectance from a fit that exceeds 1 above an
    index of about 3.9, where its own eval turns negative; ours refuses such a plastic, in the
    scene and in the renderer's material, rather than render negative light."""
    theirs = mi.load_dict({"type": "plastic", "int_ior": 5.0, "ext_ior": 1.0})
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.wi = mi.Vector3f(0, 0, 1)
    assert np.asarray(theirs.eval(mi.BSDFContext(), si, mi.Vector3f(0, 0, 1)), float).max() < 0
    sc = S.builtin("plane", 50, 8, 8)
    floor = next(m for m in sc.meshes if not m.specular)
    floor.material = S.Plastic(eta=5.0)
    with pytest.raises(S.SceneError, match="plastic eta 5 is outside the range of Mitsuba's fit"):
        sc.validate()
    floor.material = S.Plastic(eta=3.8)
    sc.validate()
    m = _core.render.Material()
    m.type, m.eta = _core.render.MaterialType.plastic, 5.0
    with pytest.raises(ValueError, match="outside the range of Mitsuba's fit"):
        m.receiver_weight([0, 0, 1], [[0, 0, 1]], [[0, 0, 1]])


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
