"""Mitsuba 3 scene files rendered as Mitsuba renders them: sidedness (one-sided conductors and
diffuse surfaces, `twosided`), `flip_normals`, `face_normals`, `serialized` meshes and a
mirroring camera transform.

Each case is one hand-written XML file (OBJ meshes, the way Mitsuba's documentation writes
scenes): a diffuse floor, a mirror standing on it, a point light between them, and a camera
above looking down (it sees the floor; the mirror is edge-on). Mitsuba's light tracer (`ptracer`,
max_depth 3: light -> at most one specular vertex -> floor -> camera) renders the file itself;
we load the same file and render chain R with direct light. The bounds are those of
tests/mitsuba_compare.py: relMSE <= 2 (noise + own) over the floor pixels, and the floor's
energy within 3%.

Each test's docstring says what a renderer that misreads the feature draws instead (the caustic
is about a tenth of the floor's light where it is there).
"""

import os

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer
from mitsuba_compare import check_against, compare_with_file, eroded, first_hit_diffuse, header_xml

pytest.importorskip("mitsuba")
mi = S._mitsuba()  # with the scalar_rgb variant set

SIZE = 48

FLOOR_UP = [(-1.2, -1.2, 0), (1.2, -1.2, 0), (1.2, 1.2, 0), (-1.2, 1.2, 0)]
# a vertical mirror at x = 0.5; wound so that its face normal is -x (towards the light)
MIRROR_FRONT = [(0.5, -0.3, 0.02), (0.5, -0.3, 0.3), (0.5, 0.3, 0.3), (0.5, 0.3, 0.02)]


def _obj(path, corners, normals=None):
    """A quad as two triangles (0 1 2, 0 2 3), with a vertex normal per corner if given."""
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in corners]
    if normals is not None:
        lines += [f"vn {x:.17g} {y:.17g} {z:.17g}" for x, y, z in normals]
        lines += ["f 1//1 2//2 3//3", "f 1//1 3//3 4//4"]
    else:
        lines += ["f 1 2 3", "f 1 3 4"]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def _strip_obj(path, corners_bottom, corners_top):
    """A strip of quads between two polylines (faces wound bottom i, top i, top i+1)."""
    n = len(corners_bottom)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in list(corners_bottom) + list(corners_top)]
    for i in range(n - 1):
        b0, b1, t0, t1 = i + 1, i + 2, n + i + 1, n + i + 2
        lines += [f"f {b0} {t0} {t1}", f"f {b0} {t1} {b1}"]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


POINT_LIGHT = '<emitter type="point"><point name="position" value="0.1, 0.0, 0.5"/><rgb name="intensity" value="1"/></emitter>'


def _scene_xml(tmp_path, mirror_shape, floor_bsdf='<bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>',
               floor="floor.obj", camera_extra="", spp=1024, light=POINT_LIGHT):
    """The XML of a case: `mirror_shape` is the mirror's <shape> element."""
    xml = header_xml(spp=spp, width=SIZE, height=SIZE, camera_extra=camera_extra) + f"""
  <shape type="obj" id="floor"><string name="filename" value="{floor}"/>{floor_bsdf}</shape>
  {mirror_shape}
  {light}
</scene>
"""
    path = tmp_path / "scene.xml"
    path.write_text(xml)
    if not (tmp_path / "floor.obj").exists():
        _obj(tmp_path / "floor.obj", FLOOR_UP)
    return str(path)


def _mirror(filename="mirror.obj", bsdf='<bsdf type="conductor"/>', extra=""):
    return f'<shape type="obj" id="mirror"><string name="filename" value="{filename}"/>{extra}{bsdf}</shape>'


def _compare(path, label, spp=4):
    """Our render of the file against two ptracer renders of it (seeds 1, 2), with point
    samples and with the splat (which traces the chain forward on its own, sidedness
    included); returns (ours, ours with the splat, our direct light alone, the region)."""
    scene = mi.load_file(path)
    r1, r2 = np.array(mi.render(scene, seed=1), float), np.array(mi.render(scene, seed=2), float)
    sc = S.load_mitsuba(path)
    R = Renderer(sc)
    ours, _ = R.render(chains=["R"], max_delta=0, spp=spp, seed=1)
    splat, _ = R.render(chains=["R"], max_delta=0, spp=spp, seed=1, splat_samples=1 << 18, splat_min_count=4)
    fine, _ = R.render(chains=["R"], max_delta=0, spp=16, seed=2)
    direct, _ = R.render(chains=[], max_delta=0, spp=spp, seed=1)
    region = eroded(first_hit_diffuse(sc))
    assert region.sum() > 0.8 * SIZE * SIZE
    check_against(r1, r2, ours, fine, region, label)
    check_against(r1, r2, splat, fine, region, label + " (splat)")
    return ours, splat, direct, region


def _named(sc, name):
    return next(m for m in sc.meshes if m.name == name)


def _caustic_share(ours, direct, region):
    return (ours - direct)[region].sum() / ours[region].sum()


def test_front_of_a_conductor_reflects(tmp_path):
    """The mirror's normals face the light: a caustic on the floor, as Mitsuba draws it (the
    case a renderer without sidedness gets right too)."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    ours, splat, direct, region = _compare(_scene_xml(tmp_path, _mirror()), "conductor, front to the light")
    assert _caustic_share(ours, direct, region) > 0.08


def test_back_of_a_conductor_is_black(tmp_path):
    """The mirror's back faces the light: Mitsuba's one-sided conductor reflects nothing, so the
    floor has direct light only. A conductor that reflects on both sides draws the
    caustic (a tenth of the floor's light) that Mitsuba does not have."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT[::-1])
    ours, splat, direct, region = _compare(_scene_xml(tmp_path, _mirror()), "conductor, back to the light")
    assert np.array_equal(ours, direct) and np.array_equal(splat, direct)


def test_twosided_conductor_reflects_on_its_back(tmp_path):
    """The back faces the light, inside `twosided`: the caustic is there."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT[::-1])
    path = _scene_xml(tmp_path, _mirror(bsdf='<bsdf type="twosided"><bsdf type="conductor"/></bsdf>'))
    assert _named(S.load_mitsuba(path), "mirror").material.twosided
    ours, splat, direct, region = _compare(path, "twosided conductor, back to the light")
    assert _caustic_share(ours, direct, region) > 0.08


def test_flip_normals_turns_the_front_away(tmp_path):
    """Normals facing the light, flipped by flip_normals: the back faces the light, and Mitsuba
    draws no caustic, where a loader that ignores the flag draws one."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(extra='<boolean name="flip_normals" value="true"/>'))
    ours, splat, direct, region = _compare(path, "flip_normals, back to the light")
    assert np.array_equal(ours, direct) and np.array_equal(splat, direct)


def test_flip_normals_turns_the_front_back(tmp_path):
    """Normals facing away, flipped by flip_normals: the front faces the light."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT[::-1])
    path = _scene_xml(tmp_path, _mirror(extra='<boolean name="flip_normals" value="true"/>'))
    ours, splat, direct, region = _compare(path, "flip_normals, front to the light")
    assert _caustic_share(ours, direct, region) > 0.08


def _concave_mirror(tmp_path, segments=3):
    """A vertical strip of a cylinder of radius 0.5 around the z axis, from -40 to 40 degrees
    about +x, wound so that its face normals point inwards (to the light)."""
    a = np.radians(np.linspace(-40, 40, segments + 1))
    bottom = [(0.5 * np.cos(t), 0.5 * np.sin(t), 0.02) for t in a]
    top = [(0.5 * np.cos(t), 0.5 * np.sin(t), 0.3) for t in a]
    _strip_obj(tmp_path / "mirror.obj", bottom, top)


@pytest.mark.parametrize("face_normals", [True, False])
def test_face_normals_shade_flat(tmp_path, face_normals):
    """A concave mirror of three flat facets, with no normals in the file. face_normals="true":
    Mitsuba shades each facet flat, so the caustic is three images of the light side by side.
    "false": Mitsuba computes smooth vertex normals. A loader that smooths both (with
    area-weighted vertex normals) fails the flat-shaded case (relMSE 3.6 times its bound)."""
    _concave_mirror(tmp_path)
    flag = f'<boolean name="face_normals" value="{str(face_normals).lower()}"/>'
    path = _scene_xml(tmp_path, _mirror(extra=flag))
    mesh = _named(S.load_mitsuba(path), "mirror")
    P, F = mesh.positions, mesh.faces
    g = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    flat = all(np.allclose(mesh.normals[F[:, k]], g) for k in range(3))
    assert flat == face_normals
    ours, splat, direct, region = _compare(path, f"concave mirror, face_normals {face_normals}")
    assert _caustic_share(ours, direct, region) > 0.08


def _serialized(path, meshes):
    """Mitsuba's `serialized` format (its plugin documentation): per mesh, the header 0x041C,
    version 4, then a zlib stream of flags (vertex normals, double precision), the name, the
    vertex and triangle counts, positions, normals and uint32 indices; at the end, each mesh's
    offset and their count."""
    import struct
    import zlib

    out, offsets = b"", []
    for name, P, N, F in meshes:
        offsets.append(len(out))
        body = struct.pack("<I", 0x0001 | 0x2000) + name.encode() + b"\0" + struct.pack("<QQ", len(P), len(F))
        body += np.asarray(P, "<f8").tobytes() + np.asarray(N, "<f8").tobytes() + np.asarray(F, "<u4").tobytes()
        out += struct.pack("<HH", 0x041C, 4) + zlib.compress(body)
    with open(path, "wb") as fh:
        fh.write(out + struct.pack(f"<{len(offsets)}Q", *offsets) + struct.pack("<I", len(offsets)))


def test_serialized_meshes_match_mitsuba(tmp_path):
    """The floor and a concave mirror (the strip of test_face_normals_shade_flat, with its smooth
    inward normals in the file) as meshes 0 and 1 of one `serialized` file, picked by
    shape_index: loaded from Mitsuba's buffers with the file's normals, and rendered as Mitsuba
    renders them."""
    a = np.radians(np.linspace(-40, 40, 4))
    ring = np.stack([0.5 * np.cos(a), 0.5 * np.sin(a)], 1)
    P = np.concatenate([np.c_[ring, np.full(4, 0.02)], np.c_[ring, np.full(4, 0.3)]])
    N = np.concatenate([np.c_[-ring / 0.5, np.zeros(4)]] * 2)
    F = np.array([[i, 4 + i, 5 + i] for i in range(3)] + [[i, 5 + i, i + 1] for i in range(3)])
    floor = np.array(FLOOR_UP, float)
    _serialized(tmp_path / "meshes.serialized", [
        ("floor", floor, np.tile([0.0, 0.0, 1.0], (4, 1)), np.array([[0, 1, 2], [0, 2, 3]])), ("mirror", P, N, F)])
    def shape(ident, index, bsdf):
        return (f'<shape type="serialized" id="{ident}"><string name="filename" value="meshes.serialized"/>'
                f'<integer name="shape_index" value="{index}"/>{bsdf}</shape>')
    path = _scene_xml(tmp_path, shape("mirror", 1, '<bsdf type="conductor"/>'))
    xml = open(path).read()
    xml = xml.replace('<shape type="obj" id="floor"><string name="filename" value="floor.obj"/>'
                      '<bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>',
                      shape("floor", 0, '<bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>'))
    assert 'type="obj"' not in xml
    open(path, "w").write(xml)
    sc = S.load_mitsuba(path)
    mirror = _named(sc, "mirror")
    assert len(mirror.faces) == 6 and np.allclose(mirror.positions, P) and np.allclose(mirror.normals, N)
    ours, splat, direct, region = _compare(path, "serialized floor and concave mirror")
    assert _caustic_share(ours, direct, region) > 0.08


def test_mirroring_camera(tmp_path):
    """The camera transform `<scale x="-1"/>` then the lookat: Mitsuba's image is mirrored left
    to right, the caustic (on one side of the light) with it. A camera that ignores the
    reflection draws the caustic on the other side."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(), camera_extra='<scale x="-1"/>')
    assert S.load_mitsuba(path).camera.mirror
    ours, splat, direct, region = _compare(path, "mirroring camera")
    assert _caustic_share(ours, direct, region) > 0.08


def test_back_of_a_diffuse_floor_is_black(tmp_path):
    """The floor's normals face down, away from the camera and the light: Mitsuba's diffuse is
    one-sided and the image is black, exactly; ours too, where a two-sided floor would be lit."""
    _obj(tmp_path / "floor.obj", FLOOR_UP[::-1])
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(), spp=64)
    ref = np.array(mi.render(mi.load_file(path), seed=1), float)
    R = Renderer(S.load_mitsuba(path))
    ours, _ = R.render(chains=["R"], max_delta=0, spp=2, seed=1)
    splat, _ = R.render(chains=["R"], max_delta=0, spp=2, seed=1, splat_samples=1 << 16, splat_min_count=4)
    assert not ref.any() and not ours.any() and not splat.any()


def test_twosided_diffuse_floor_is_lit_from_behind(tmp_path):
    """The same floor inside `twosided`: lit and seen, the caustic included."""
    _obj(tmp_path / "floor.obj", FLOOR_UP[::-1])
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(),
                      floor_bsdf='<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/>'
                                 '</bsdf></bsdf>')
    ours, splat, direct, region = _compare(path, "twosided floor seen from behind")
    assert _caustic_share(ours, direct, region) > 0.08


def test_export_round_trip_keeps_sidedness_and_the_mirror(tmp_path):
    """A loaded case written back by export_mitsuba and loaded again: the same materials (two
    sides included), normals and camera."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT[::-1])
    path = _scene_xml(tmp_path, _mirror(bsdf='<bsdf type="twosided"><bsdf type="conductor"/></bsdf>',
                                        extra='<boolean name="flip_normals" value="true"/>'),
                      camera_extra='<scale x="-1"/>')
    a = S.load_mitsuba(path)
    out = str(tmp_path / "again" / "scene.xml")
    os.makedirs(os.path.dirname(out))
    b = S.load_mitsuba(S.export_mitsuba(a, out))
    assert b.camera.mirror and _named(b, "mirror").material == _named(a, "mirror").material
    for name in ("floor", "mirror"):
        np.testing.assert_allclose(_named(b, name).normals, _named(a, name).normals, atol=1e-6)
    np.testing.assert_allclose(b.camera.pixel_rays(), a.camera.pixel_rays(), atol=1e-12)


def test_twosided_with_two_bsdfs_is_refused(tmp_path):
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(bsdf='<bsdf type="twosided"><bsdf type="conductor"/><bsdf type="diffuse"/>'
                                             '</bsdf>'))
    with pytest.raises(S.SceneError, match="different BSDF on each side"):
        S.load_mitsuba(path)


def test_scaled_camera_is_refused_in_one_line(tmp_path):
    """Mitsuba refuses scale factors in a camera transform (a reflection is allowed): one line."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(), camera_extra='<scale x="2"/>')
    with pytest.raises(S.SceneError, match="Scale factors") as e:
        S.load_mitsuba(path)
    assert "\n" not in str(e.value)


_ANALYTIC = header_xml() + """
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="1.2"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>
  <shape type="sphere" id="ball"><point name="center" value="0.45, 0, 0.25"/><float name="radius" value="0.12"/>
    <bsdf type="conductor"/></shape>
  <shape type="disk" id="disk"><boolean name="flip_normals" value="true"/>
    <transform name="to_world"><scale value="0.15"/><rotate y="1" angle="-30"/><translate x="-0.35" z="0.35"/>
    </transform><bsdf type="conductor"/></shape>
  <shape type="cylinder" id="post"><float name="radius" value="0.06"/><point name="p0" value="0, 0.45, 0.02"/>
    <point name="p1" value="0, 0.45, 0.3"/><bsdf type="conductor"/></shape>
  <emitter type="point"><point name="position" value="0.1, 0.0, 0.5"/><rgb name="intensity" value="1"/></emitter>
</scene>
"""


def test_analytic_shapes_tessellated_match_mitsuba(tmp_path):
    """Mitsuba's analytic sphere, disk (flipped, so its front faces down to the floor and the
    light) and cylinder as conductors, tessellated at 128 segments: their caustics against
    Mitsuba's, which intersects the true shapes. The floor is a `rectangle` (a mesh in Mitsuba).
    At 128 segments a chord lies within 3e-4 of the radius from the true surface, far below what
    the noise bound can see."""
    path = tmp_path / "analytic.xml"
    path.write_text(_ANALYTIC)
    sc, ours, direct, region, st = compare_with_file(mi, path, "analytic sphere, disk and cylinder", segments=128)
    assert sorted(m.name for m in sc.meshes) == ["ball", "disk", "floor", "post"]
    assert _named(sc, "disk").normals[:, 2].max() < -0.8  # flipped: facing down
    assert _caustic_share(ours, direct, region) > 0.05


SPOT = ('<emitter type="spot"><transform name="to_world"><lookat origin="0.1, 0, 0.5" target="0.45, 0.1, 0.2" '
        'up="0, 0, 1"/></transform><float name="cutoff_angle" value="40"/><float name="beam_width" value="25"/>'
        '<rgb name="intensity" value="2"/></emitter>')


def test_spot_light_falloff_is_mitsubas():
    """Our spot's intensity towards random points against Mitsuba's (sample_direction: its
    intensity over the squared distance), inside, across and beyond the falloff band."""
    path_free = mi.load_string(f'<scene version="3.0.0">{SPOT}</scene>')
    em = path_free.emitters()[0]
    sc_light = S.SpotLight(np.array([0.1, 0, 0.5]), (2.0, 2.0, 2.0), np.array([0.35, 0.1, -0.3]), 40.0, 25.0)
    from specpoly.render import _core
    cl = _core.render.PointLight()
    cl.spot, cl.axis = True, sc_light.direction / np.linalg.norm(sc_light.direction)
    cl.cutoff, cl.beam_width = np.radians(40.0), np.radians(25.0)
    rng = np.random.default_rng(4)
    it = mi.Interaction3f()
    worst = 0.0
    for x in rng.uniform([-1, -1, -0.5], [1.5, 1, 0.4], (400, 3)):
        it.p = mi.Point3f(*x)
        _, spec = em.sample_direction(it, mi.Point2f(0.5, 0.5))
        d = x - sc_light.position
        theirs = float(np.asarray(spec)[0]) * (d @ d) / 2.0
        ours = cl.falloff(d)
        worst = max(worst, abs(ours - theirs))
    assert worst < 1e-5


def test_spot_light_matches_mitsuba(tmp_path):
    """A spot aimed past the mirror: its cone cuts the floor's direct light and the caustic."""
    _obj(tmp_path / "mirror.obj", MIRROR_FRONT)
    path = _scene_xml(tmp_path, _mirror(), light=SPOT)
    sc = S.load_mitsuba(path)
    assert isinstance(sc.lights[0], S.SpotLight)
    ours, splat, direct, region = _compare(path, "spot light")
    assert _caustic_share(ours, direct, region) > 0.05
    assert (direct[region] == 0).any() and (direct[region] > 0).any()  # the cone's edge is in view


def test_spot_light_export_round_trip_and_checks(tmp_path):
    sc = S.builtin("plane", 50, 8, 8)
    p = sc.lights[0]
    sc.lights = [S.SpotLight(p.position, p.intensity, np.array([0.2, -0.1, -1.0]), 35.0, 12.0)]
    back = S.load_mitsuba(S.export_mitsuba(sc, str(tmp_path / "spot.xml")))
    (b,) = back.lights
    assert isinstance(b, S.SpotLight) and abs(b.cutoff_angle - 35) < 1e-5 and abs(b.beam - 12) < 1e-5
    np.testing.assert_allclose(b.direction, sc.lights[0].direction / np.linalg.norm(sc.lights[0].direction), atol=1e-6)
    np.testing.assert_allclose(b.position, p.position, atol=1e-6)
    for bad in ((35.0, 40.0), (0.0, None), (190.0, 10.0), (np.nan, 1.0)):
        sc.lights = [S.SpotLight(p.position, p.intensity, np.array([0, 0, -1.0]), *bad)]
        with pytest.raises(S.SceneError, match="spot angles"):
            sc.validate()


def test_constant_environment_matches_mitsuba(tmp_path):
    """A constant environment over the floor, shadowed by a cube standing on it (direct light
    only: max_depth 2, so that neither renders the light the cube and floor exchange), with 16
    cosine-weighted directions per pixel sample of ours."""
    path = tmp_path / "env.xml"
    path.write_text(header_xml(origin="0, -0.9, 2.2", spp=2048, width=SIZE, height=SIZE, max_depth=2) + """
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="1.2"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.6, 0.5"/></bsdf></shape>
  <shape type="cube" id="box"><transform name="to_world"><scale value="0.2"/><translate x="0.1" z="0.2"/></transform>
    <bsdf type="diffuse"/></shape>
  <emitter type="constant"><rgb name="radiance" value="0.8, 0.9, 1.0"/></emitter>
</scene>
""")
    sc, ours, direct, region, st = compare_with_file(mi, path, "constant environment", chains=(), light_samples=16)
    assert any(isinstance(light, S.ConstantLight) for light in sc.lights) and region.sum() > 1500
    # where camera rays leave the scene they see the environment (as Mitsuba's path tracer shows it)
    sky = eroded(~first_hit_diffuse(sc))
    if sky.any():
        env = next(light for light in sc.lights if isinstance(light, S.ConstantLight)).radiance
        np.testing.assert_allclose(ours[sky], np.broadcast_to(env, ours[sky].shape), rtol=1e-12)


_ENVMAP = ('<emitter type="envmap"><string name="filename" value="env.exr"/><float name="scale" value="1.7"/>'
           '<transform name="to_world"><rotate x="0.9578262852" y="0.2873478856" angle="40"/></transform></emitter>')


def _env_exr(tmp_path):
    from specpoly.imageio import write_exr

    write_exr(str(tmp_path / "env.exr"), np.random.default_rng(7).random((6, 12, 3)) * [1.0, 0.8, 0.6])


def test_envmap_eval_is_mitsubas(tmp_path):
    """Our envmap's radiance from random directions against Mitsuba's emitter eval (its texel
    layout, latitude-longitude mapping, rotation and scale): relative error below 1e-4."""
    _env_exr(tmp_path)
    path = tmp_path / "env.xml"
    path.write_text(header_xml() + '<shape type="rectangle"/>' + _ENVMAP + "</scene>")
    sc = S.load_mitsuba(str(path))
    (env,) = [light for light in sc.lights if isinstance(light, S.EnvironmentMap)]
    from specpoly.render import _core_scene

    ours = _core_scene(sc)[10]
    em = mi.load_file(str(path)).emitters()[0]
    d = np.random.default_rng(8).normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mine = ours.eval(np.ascontiguousarray(d))
    si = mi.SurfaceInteraction3f()
    theirs = np.empty_like(mine)
    for i, x in enumerate(d):
        si.wi = mi.Vector3f(*(-x))
        theirs[i] = np.asarray(em.eval(si), float)[:3]
    assert np.max(np.abs(mine - theirs) / np.maximum(theirs, 1e-2)) < 1e-4
    # written back by export_mitsuba and read again: the same map, scale and rotation
    os.makedirs(tmp_path / "again")
    back = S.load_mitsuba(S.export_mitsuba(sc, str(tmp_path / "again" / "env.xml")))
    (b,) = [light for light in back.lights if isinstance(light, S.EnvironmentMap)]
    np.testing.assert_allclose(b.texels, env.texels, rtol=1e-6)
    np.testing.assert_allclose(b.to_world, env.to_world, atol=1e-6)
    assert abs(b.scale - env.scale) < 1e-6


def test_envmap_matches_mitsuba(tmp_path):
    """The envmap's direct light on the floor and the cube (max_depth 2), 16 directions per
    pixel sample of ours, against Mitsuba's path tracer: its light tracer gives this rotated map
    18% less light than its own path tracer does (measured: 0.825 of ours over the floor, where
    the path tracer gives 0.9997 of ours), so the path tracer is the reference here."""
    _env_exr(tmp_path)
    path = tmp_path / "envmap.xml"
    path.write_text(header_xml(origin="0, -0.9, 2.2", spp=1024, width=SIZE, height=SIZE, max_depth=2,
                               integrator="path") + """
  <shape type="rectangle" id="floor"><transform name="to_world"><scale value="1.2"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.6, 0.5"/></bsdf></shape>
  <shape type="cube" id="box"><transform name="to_world"><scale value="0.2"/><translate x="0.1" z="0.2"/></transform>
    <bsdf type="diffuse"/></shape>
""" + _ENVMAP + "</scene>")
    sc, ours, direct, region, st = compare_with_file(mi, path, "envmap", chains=(), light_samples=16)
    assert region.sum() > 1500


def test_envmap_rotation_must_be_a_rotation(tmp_path):
    _env_exr(tmp_path)
    path = tmp_path / "env.xml"
    path.write_text(header_xml() + '<shape type="rectangle"/>' + _ENVMAP.replace('x="0.9578262852" y="0.2873478856"',
                                                                                'x="1" y="0.3"') + "</scene>")
    with pytest.raises(S.SceneError, match="to_world must be a rotation"):
        S.load_mitsuba(str(path))
