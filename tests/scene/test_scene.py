"""Scenes (python/specpoly/scene.py): the procedural scenes, their export to Mitsuba 3 and the
Mitsuba loader (a round trip through the independent parser), and one-line errors for bad
scene files."""

import os

import numpy as np
import pytest

from specpoly import scene as S

mi = pytest.importorskip("mitsuba")


@pytest.mark.parametrize("name", sorted(S.BUILTIN))
@pytest.mark.parametrize("triangles", [1000, 10000, 100000])
def test_builtin_sizes_and_normals(name, triangles):
    sc = S.builtin(name, triangles)
    spec = sum(len(m.faces) for m in sc.meshes if m.specular)
    assert 0.9 * triangles <= spec <= 1.1 * triangles, spec
    for m in sc.meshes:
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-12)
        # normals agree with the faces' orientation (winding)
        p, f = m.positions, m.faces
        fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        assert np.all(np.einsum("ij,ij->i", fn, m.normals[f].mean(axis=1)) > 0)


def test_foil_crumple():
    """make_foil's crumple sets the waves' rms slope: the default sheet's facets tilt 22 degrees
    on average, the crushed one's (FOIL_CRUSHED) 47, as the Specular Polynomials authors' tin
    foil; a crumple that is not a positive finite number is refused."""
    def tilt(sc):
        p, f = sc.meshes[0].positions, sc.meshes[0].faces
        n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        return np.degrees(np.arccos(np.abs(n[:, 2]) / np.linalg.norm(n, axis=1))).mean()

    assert 20 < tilt(S.make_foil(16928, 8, 8)) < 25
    assert 45 < tilt(S.make_foil(16928, 8, 8, crumple=S.FOIL_CRUSHED)) < 50
    for bad in (0.0, -1.0, float("nan"), "1", True):
        with pytest.raises(ValueError, match="crumple"):
            S.make_foil(1000, 8, 8, crumple=bad)


def test_height_field_normals_are_exact():
    h, g = S._waves(0.05, 3.0, 2.0, 0.4)
    m = S.height_field(16, 2.0, h, g)
    x, y = m.positions[:, 0], m.positions[:, 1]
    eps = 1e-6
    dzdx = (h(x + eps, y) - h(x - eps, y)) / (2 * eps)
    dzdy = (h(x, y + eps) - h(x, y - eps)) / (2 * eps)
    n = np.stack([-dzdx, -dzdy, np.ones_like(x)], 1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(m.normals, n, atol=1e-8)


def test_bumps_is_a_fine_bounded_exact_deterministic_height_field():
    """`bumps` by default: 100k triangles or more of a gold sheet facing the floor, heights
    within the declared amplitude and not flat, normals those of the height function (central
    differences of it, not its analytic gradient), and the same mesh every time."""
    assert S.builtin_triangles("bumps") >= 100_000
    sc = S.builtin("bumps")
    again = S.builtin("bumps")
    (gold,) = [m for m in sc.meshes if m.specular]
    assert len(gold.faces) == S.builtin_triangles("bumps") and isinstance(gold.material, S.Conductor)
    assert sc.chains == ("R",) and sc.name == "bumps"
    for a, b in zip(sc.meshes, again.meshes):
        for field in ("positions", "normals", "faces"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    h, _ = S.bumps_height()
    x, y, z = gold.positions.T
    np.testing.assert_allclose(z, 0.8 + h(x, y), rtol=0, atol=1e-15)
    dz = z - 0.8
    assert np.abs(dz).max() <= S.BUMPS_AMPLITUDE and np.abs(dz).max() > 0.1 * S.BUMPS_AMPLITUDE
    # many little bumps, not one blob: local maxima of the height on the vertex grid
    g = int(round(np.sqrt(len(x))))
    Z = dz.reshape(g, g)
    c = Z[1:-1, 1:-1]
    peaks = np.ones_like(c, bool)
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            if i or j:
                peaks &= c > Z[1 + i:g - 1 + i, 1 + j:g - 1 + j]
    assert peaks.sum() >= 100, peaks.sum()
    eps = 1e-6
    dzdx = (h(x + eps, y) - h(x - eps, y)) / (2 * eps)
    dzdy = (h(x, y + eps) - h(x, y - eps)) / (2 * eps)
    n = -np.stack([-dzdx, -dzdy, np.ones_like(x)], 1)  # the sheet faces down, to the floor
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(gold.normals, n, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", sorted(S.BUILTIN))
def test_export_and_load_round_trip(tmp_path, name):
    sc = S.builtin(name, 2000, 64, 48)
    path = str(tmp_path / f"{name}.xml")
    S.export_mitsuba(sc, path)
    back = S.load_mitsuba(path)
    # Mitsuba may merge meshes that share a material: compare the triangle soups per material
    def soup(meshes):
        out = {}
        for m in meshes:
            key = repr(tuple(np.round(np.hstack([np.ravel(v).astype(float) for v in vars(m.material).values()]), 5)))
            tri = np.concatenate([m.positions[m.faces].reshape(-1, 9), m.normals[m.faces].reshape(-1, 9)], 1)
            out.setdefault((type(m.material).__name__, key), []).append(tri)
        # sorted on rounded keys: float32 storage may reorder exact ties (a symmetric sphere has many)
        return {k: np.concatenate(v)[np.lexsort(np.round(np.concatenate(v), 4).T[::-1])] for k, v in out.items()}
    a, b = soup(sc.meshes), soup(back.meshes)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-6)  # PLY stores float32
    assert len(back.lights) == 1
    np.testing.assert_allclose(back.lights[0].position, sc.lights[0].position, atol=1e-6)
    np.testing.assert_allclose(back.lights[0].intensity, sc.lights[0].intensity, rtol=1e-6)
    cam, cb = sc.camera, back.camera
    fwd = (cam.target - cam.origin) / np.linalg.norm(cam.target - cam.origin)
    np.testing.assert_allclose(cb.origin, cam.origin, atol=1e-6)
    np.testing.assert_allclose(cb.target - cb.origin, fwd, atol=1e-6)
    assert (cb.width, cb.height) == (64, 48) and cb.fov == pytest.approx(cam.fov)
    # the exported file renders in Mitsuba (light tracer) and the caustic receiver is lit; a scene
    # of mirrors alone (foil, mirror-pair) is black to a light tracer, which cannot reach a
    # pinhole through delta reflections
    img = np.array(mi.render(mi.load_file(path), spp=4))
    receiver = any(not m.specular for m in sc.meshes)
    assert img.shape == (48, 64, 3) and np.isfinite(img).all() and (img.mean() > 0) == receiver


def _write(tmp_path, body, name="bad.xml"):
    path = tmp_path / name
    path.write_text(body)
    return str(path)


SENSOR = ('<sensor type="perspective"><float name="fov" value="40"/><film type="hdrfilm">'
          '<integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>')
LIGHT = '<emitter type="point"><point name="position" value="0, 0, 2"/></emitter>'


@pytest.mark.parametrize("body,match", [
    ("<scene version='3.0.0'><shape type='rectangle'", "could not load"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='thindielectric'/></shape></scene>",
     "unsupported BSDF plugin 'thindielectric'"),
    (f"<scene version='3.0.0'>{SENSOR}<emitter type='projector'/><shape type='rectangle'/></scene>",
     "unsupported emitter plugin"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='shapegroup' id='g'><shape type='rectangle'/></shape>"
     "<shape type='instance'><ref id='g'/></shape></scene>", "unsupported shape plugin"),
    (f"<scene version='3.0.0'>{LIGHT}<shape type='rectangle'/></scene>", "no sensor"),
    (f"<scene version='3.0.0'>{SENSOR}<shape type='rectangle'/></scene>", "no light"),
])
def test_bad_scene_files(tmp_path, body, match):
    with pytest.raises(S.SceneError, match=match) as exc:
        S.load_mitsuba(_write(tmp_path, body))
    assert "\n" not in str(exc.value)


def test_missing_file_bad_indices_and_nan_vertices(tmp_path):
    with pytest.raises(S.SceneError, match="no such file"):
        S.load_mitsuba(str(tmp_path / "nope.xml"))
    obj = tmp_path / "bad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    with pytest.raises(S.SceneError, match="could not load|out of range"):
        S.load_mitsuba(_write(tmp_path, f"<scene version='3.0.0'>{SENSOR}{LIGHT}"
                                         f"<shape type='obj'><string name='filename' value='{obj}'/></shape></scene>"))
    sc = S.builtin("plane", 200)
    sc.meshes[0].positions[3, 1] = np.nan
    with pytest.raises(S.SceneError, match="NaN"):
        sc.validate()
    sc = S.builtin("plane", 200)
    sc.meshes[0].faces[0, 0] = 10**6
    with pytest.raises(S.SceneError, match="out of range"):
        sc.validate()
    sc = S.builtin("plane", 200)
    sc.camera = None
    with pytest.raises(S.SceneError, match="no camera"):
        sc.validate()
    with pytest.raises(S.SceneError, match="unknown built-in scene"):
        S.builtin("nope")


def test_area_lights_round_trip(tmp_path):
    sc = S.builtin("plane", 200, 16, 12)
    sphere = S.SphereLight(np.array([0.3, -0.2, 0.5]), 0.05, (10.0, 20.0, 30.0))
    rect = S.RectangleLight(np.array([-0.2, 0.1, 0.6]), np.array([0.2, 0.0, 0.05]), np.array([0.0, -0.1, 0.0]),
                            (4.0, 5.0, 6.0))
    sc.lights = [sphere, rect]
    path = str(tmp_path / "lights.xml")
    S.export_mitsuba(sc.validate(), path)
    back = S.load_mitsuba(path)
    spheres = [x for x in back.lights if isinstance(x, S.SphereLight)]
    rects = [x for x in back.lights if isinstance(x, S.RectangleLight)]
    assert len(spheres) == 1 and len(rects) == 1 and len(back.lights) == 2
    np.testing.assert_allclose(spheres[0].center, sphere.center, atol=1e-6)
    assert spheres[0].radius == pytest.approx(sphere.radius, rel=1e-6)
    np.testing.assert_allclose(spheres[0].radiance, sphere.radiance, rtol=1e-6)
    for f in ("center", "u", "v"):
        np.testing.assert_allclose(getattr(rects[0], f), getattr(rect, f), atol=1e-6)
    np.testing.assert_allclose(rects[0].normal, rect.normal, atol=1e-6)
    np.testing.assert_allclose(rects[0].radiance, rect.radiance, rtol=1e-6)


@pytest.mark.parametrize("transform", [
    '<scale x="0.5" y="0.3"/><rotate x="1" angle="180"/><translate z="1"/>',  # turned over
    '<scale x="0.5" y="0.3" z="-1"/><translate z="1"/>',  # mirroring transforms
    '<scale x="-0.5" y="0.3"/><translate z="1"/>',
])
def test_rectangle_light_orientation_from_mitsuba(tmp_path, transform):
    """The loaded light emits to the side Mitsuba's own emitter does (asked by ray casts)."""
    light_xml = (f"<shape type='rectangle'><transform name='to_world'>{transform}</transform>"
                 "<emitter type='area'><rgb name='radiance' value='1, 2, 3'/></emitter></shape>")
    body = f"<scene version='3.0.0'>{SENSOR}{light_xml}<shape type='rectangle'><bsdf type='diffuse'/></shape></scene>"
    sc = S.load_mitsuba(_write(tmp_path, body))
    (light,) = sc.lights
    assert isinstance(light, S.RectangleLight)
    np.testing.assert_allclose(light.center, [0, 0, 1], atol=1e-6)
    assert 4 * np.linalg.norm(np.cross(light.u, light.v)) == pytest.approx(4 * 0.5 * 0.3, rel=1e-6)
    shape = mi.load_string(light_xml.replace("<shape ", "<shape version='3.0.0' ", 1))
    for z, dz in ((3.0, -1.0), (-3.0, 1.0)):
        si = shape.ray_intersect(mi.Ray3f(mi.Point3f(0.01, 0.02, z), mi.Vector3f(0, 0, dz)))
        emits = float(np.max(np.array(shape.emitter().eval(si)))) > 0
        assert emits == (light.normal[2] * z > 0)  # emits towards the side the ray came from


BIG_SENSOR = SENSOR.replace('value="8"/><integer name="height" value="8"', 'value="100000"/><integer name="height" '
                                                                            'value="100000"')


@pytest.mark.parametrize("body,match", [
    # the film would have taken 224 GiB of float64 RGB
    (f"<scene version='3.0.0'>{BIG_SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='diffuse'/></shape></scene>",
     "camera: film 100000x100000 is out of range"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}</scene>", "no shapes"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='sphere'><bsdf type='diffuse'>"
     "<texture type='checkerboard' name='reflectance'/></bsdf></shape></scene>",
     "a texture on an analytic sphere is not supported"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='diffuse'>"
     "<texture type='checkerboard' name='reflectance'><texture type='checkerboard' name='color0'/></texture>"
     "</bsdf></shape></scene>",
     "checkerboard color0 is a 'checkerboard' texture"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='conductor'>"
     "<texture type='checkerboard' name='specular_reflectance'/></bsdf></shape></scene>",
     "specular_reflectance is a 'checkerboard' texture"),
    (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='dielectric'>"
     "<texture type='checkerboard' name='specular_transmittance'/></bsdf></shape></scene>",
     "specular_transmittance is a 'checkerboard' texture"),
    (f"<scene version='3.0.0'>{SENSOR}<shape type='sphere'><float name='radius' value='-1'/>"
     "<emitter type='area'/></shape><shape type='rectangle'><bsdf type='diffuse'/></shape></scene>",
     "a sphere light needs a radius > 0"),
])
def test_more_bad_scene_files(tmp_path, body, match):
    """Each ended in a traceback, a numpy message, a huge allocation or a sphere of radius 1."""
    pytest.importorskip("mitsuba")
    with pytest.raises(S.SceneError, match=match) as exc:
        S.load_mitsuba(_write(tmp_path, body))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("bad", [-1, -7, 36])
def test_ply_index_out_of_range_is_reported_by_index(tmp_path, bad):
    """Mitsuba reads a negative index as 0, which made face 0 look like a zero-area face."""
    pytest.importorskip("mitsuba")
    import struct

    xml = S.export_mitsuba(S.builtin("plane", 50, 8, 8), str(tmp_path / "s.xml"))
    ply = tmp_path / "s.mesh0.ply"
    data = bytearray(ply.read_bytes())
    start = data.index(b"end_header\n") + len(b"end_header\n") + 36 * 24  # 36 vertices of 6 floats
    face = 3
    struct.pack_into("<i", data, start + 13 * face + 1 + 4, bad)  # its second index
    ply.write_bytes(bytes(data))
    with pytest.raises(S.SceneError, match=f"s.mesh0.ply: face {face} has vertex index {bad}, out of range for "
                                           "36 vertices"):
        S.load_mitsuba(xml)


def test_ply_reader_agrees_with_mitsuba_on_good_files(tmp_path):
    pytest.importorskip("mitsuba")
    for name in ("plane", "ball"):
        S.export_mitsuba(S.builtin(name, 200, 8, 8), str(tmp_path / f"{name}.xml"))
        assert S.ply_bad_index(str(tmp_path / f"{name}.mesh0.ply")) is None
    ascii_ply = tmp_path / "a.ply"
    ascii_ply.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                         "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                         "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 -1 2\n")
    assert S.ply_bad_index(str(ascii_ply)) == (1, -1, 3)


@pytest.mark.parametrize("scale", [1e-100, 1e160])
def test_tiny_and_huge_faces_are_not_zero_area(scale):
    """The area test squared the edges, which under- or overflowed: both meshes were refused."""
    sc = S.builtin("plane", 50, 8, 8)
    for m in sc.meshes:
        m.positions = m.positions * scale
    sc.validate()
    sc.meshes[0].positions[sc.meshes[0].faces[2, 2]] = sc.meshes[0].positions[sc.meshes[0].faces[2, 0]]
    with pytest.raises(S.SceneError, match="face 2 .* has zero area"):
        sc.validate()


@pytest.mark.parametrize("param,value,match", [
    ("eta", "nan, 0.374, 1.442", "conductor eta must be 3 finite numbers >= 0"),
    ("k", "3.983, -2, 1.603", "conductor k must be 3 finite numbers >= 0"),
])
def test_material_values_are_checked(tmp_path, param, value, match):
    """Found by the fuzz tests: a conductor with a NaN index loaded, validated, and rendered NaN."""
    pytest.importorskip("mitsuba")
    values = {"eta": "0.143, 0.374, 1.442", "k": "3.983, 2.385, 1.603", "specular_reflectance": "1, 1, 1"}
    values[param] = value
    bsdf = "".join(f'<rgb name="{k}" value="{v}"/>' for k, v in values.items())
    body = (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle'><bsdf type='conductor'>{bsdf}</bsdf>"
            "</shape></scene>")
    with pytest.raises(S.SceneError, match=match):
        S.load_mitsuba(_write(tmp_path, body)).validate()
    sc = S.builtin("pool", 8)
    sc.meshes[0].material = S.Dielectric(float("inf"))
    with pytest.raises(S.SceneError, match="dielectric eta must be finite"):
        sc.validate()
    sc.meshes[0].material = S.Conductor(specular_reflectance=(1.0, float("inf"), 1.0))
    with pytest.raises(S.SceneError, match="conductor specular_reflectance must be"):
        sc.validate()
    sc.meshes[0].material = S.Conductor(eta=(0.0, 1.0, 1.0), k=(0.0, 1.0, 1.0))
    with pytest.raises(S.SceneError, match="must not be 0"):
        sc.validate()
    sc.meshes[0].material = S.Diffuse((0.5, float("nan"), 0.5))
    with pytest.raises(S.SceneError, match="diffuse albedo must be"):
        sc.validate()


def test_shape_id_that_is_not_utf8_loads(tmp_path):
    """Found by the fuzz tests: Mitsuba reads the file, and the id's bytes ended in a
    UnicodeDecodeError traceback; the id is only a name."""
    pytest.importorskip("mitsuba")
    body = (f"<scene version='3.0.0'>{SENSOR}{LIGHT}<shape type='rectangle' id='a\udcb3b'><bsdf type='diffuse'/>"
            "</shape></scene>").encode("utf-8", "surrogateescape")
    path = tmp_path / "scene.xml"
    path.write_bytes(body)
    sc = S.load_mitsuba(str(path)).validate()
    assert [m.name for m in sc.meshes] == ["shape0"]


def test_ply_header_our_index_check_cannot_parse_is_left_to_mitsuba(tmp_path):
    """Found by the long fuzz run: Mitsuba loads a PLY whose header says "element vertex 4``"
    (as 4 vertices), and the index check's own header reader ended in a ValueError traceback."""
    pytest.importorskip("mitsuba")
    xml = S.export_mitsuba(S.builtin("plane", 8, 4, 4), str(tmp_path / "scene.xml"))
    ply = tmp_path / "scene.mesh1.ply"
    data = ply.read_bytes()
    count = data.split(b"element vertex ")[1].split(b"\n")[0]
    ply.write_bytes(data.replace(b"element vertex " + count + b"\n", b"element vertex " + count + b"``\n", 1))
    assert S.ply_bad_index(str(ply)) is None
    try:
        S.load_mitsuba(xml).validate()
    except S.SceneError as exc:  # whatever Mitsuba makes of it, a one-line SceneError at most
        assert "\n" not in str(exc)


def test_ply_header_with_non_ascii_bytes_is_refused_not_a_crash(tmp_path):
    """Found by the long fuzz run: a property name of bytes that are not ASCII ("nz" became
    "n\\xaa...z") made Mitsuba's PLY reader crash the process while warning about it. The load
    runs in a child process, so that a crash fails this test instead of the suite."""
    pytest.importorskip("mitsuba")
    import subprocess
    import sys

    xml = S.export_mitsuba(S.builtin("pool", 8, 4, 4), str(tmp_path / "scene.xml"))
    ply = tmp_path / "scene.mesh1.ply"
    ply.write_bytes(ply.read_bytes().replace(b"property float nz\n", b"property float n" + b"\xaa" * 47 + b"z\n", 1))
    code = ("import sys\nfrom specpoly import scene as S\ntry:\n    S.load_mitsuba(sys.argv[1])\n"
            "except S.SceneError as e:\n    print(e)\n    sys.exit(3)\n")
    out = subprocess.run([sys.executable, "-c", code, xml], capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, (out.returncode, out.stderr[-2000:])
    assert "scene.mesh1.ply: the PLY header has byte 0xaa" in out.stdout


def test_ply_filename_that_is_not_utf8_is_a_scene_error(tmp_path):
    """Found by the long fuzz run: the PLY header check read the shapes' file names through
    Mitsuba's parser, and one that is not UTF-8 ended in a UnicodeDecodeError traceback."""
    pytest.importorskip("mitsuba")
    xml = S.export_mitsuba(S.builtin("plane", 8, 4, 4), str(tmp_path / "scene.xml"))
    path = tmp_path / "scene.xml"
    path.write_bytes(path.read_bytes().replace(b'value="scene.mesh0.ply"', b'value="scene.m\xaash0.ply"', 1))
    with pytest.raises(S.SceneError) as exc:
        S.load_mitsuba(xml)
    assert "\n" not in str(exc.value)
