"""Diffuse reflectance textures (render/texture.hpp) against Mitsuba 3's own Texture.eval: a
checkerboard and bitmaps (8-bit sRGB PNG and float EXR; bilinear and nearest; repeat, mirror
and clamp) read from scene files by the loader, evaluated by the core at random texture
coordinates in [-2, 3]^2: relative error below 1e-4 (relative to 0.01 for values below it)."""

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.imageio import write_exr
from specpoly.render import core_texture

pytest.importorskip("mitsuba")
mi = S._mitsuba()
PIL = pytest.importorskip("PIL.Image")

_SCENE = """<scene version="3.0.0">
  <sensor type="perspective"><transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/>
    </transform><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
  <emitter type="point"><point name="position" value="0, 0, 1"/></emitter>
  <shape type="rectangle" id="floor"><bsdf type="diffuse">{texture}</bsdf></shape>
</scene>
"""


def _load(tmp_path, texture):
    """(our Diffuse texture, Mitsuba's texture) of a one-rectangle scene whose reflectance is
    `texture` (XML)."""
    path = tmp_path / "scene.xml"
    path.write_text(_SCENE.format(texture=texture))
    ours = S.load_mitsuba(str(path)).meshes[0].material.texture
    theirs = mi.load_file(str(path)).shapes()[0].bsdf()
    theirs = S._children(theirs, mi)["reflectance"]
    return ours, theirs


def _compare(ours, theirs, uv):
    mine = core_texture(ours).eval(np.ascontiguousarray(uv))
    si = mi.SurfaceInteraction3f()
    ref = np.empty_like(mine)
    for i, (u, v) in enumerate(uv):
        si.uv = mi.Point2f(float(u), float(v))
        ref[i] = np.asarray(theirs.eval(si), float)[:3]
    # relative to the value, or to 0.01 below it: Mitsuba evaluates in single precision, which
    # leaves 3e-7 absolute near an edge of the mirror wrap where a value is 2e-3
    err = np.abs(mine - ref) / np.maximum(np.abs(ref), 1e-2)
    assert err.max() < 1e-4, (err.max(), uv[np.argmax(err.max(1))])
    return err.max()


# to_uv: translate(0.3, -0.2) rotate(30 degrees) scale(6, 4)
_TO_UV = "5.19615242271 -2 0.3 3 3.46410161514 -0.2 0 0 1"


def test_checkerboard_matches_mitsuba(tmp_path):
    ours, theirs = _load(tmp_path, '<texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.9, 0.5, 0.1"/>'
                                   '<rgb name="color1" value="0.05, 0.2, 0.6"/><transform name="to_uv">'
                                   f'<matrix value="{_TO_UV}"/></transform></texture>')
    assert isinstance(ours, S.Checkerboard)
    uv = np.random.default_rng(1).uniform(-2, 3, (3000, 2))
    # Mitsuba transforms uv in single precision: points within 1e-5 of a cell edge may land on
    # either side, so they are left out
    st = uv @ np.asarray(ours.to_uv)[:2, :2].T + np.asarray(ours.to_uv)[:2, 2]
    frac = (st - np.floor(st)) % 0.5
    keep = np.all(np.minimum(frac, 0.5 - frac) > 1e-5, axis=1)
    _compare(ours, theirs, uv[keep])


@pytest.mark.parametrize("fmt", ["png", "exr"])
@pytest.mark.parametrize("filt", ["bilinear", "nearest"])
@pytest.mark.parametrize("wrap", ["repeat", "mirror", "clamp"])
def test_bitmap_matches_mitsuba(tmp_path, fmt, filt, wrap):
    rng = np.random.default_rng(2)
    if fmt == "png":
        PIL.fromarray((rng.random((5, 7, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    else:
        write_exr(str(tmp_path / "tex.exr"), rng.random((5, 7, 3)) * 3)
    ours, theirs = _load(tmp_path, f'<texture type="bitmap" name="reflectance"><string name="filename" value="tex.{fmt}"/>'
                                   f'<string name="filter_type" value="{filt}"/><string name="wrap_mode" value="{wrap}"/>'
                                   '</texture>')
    assert isinstance(ours, S.Bitmap) and ours.texels.shape == (5, 7, 3)
    uv = rng.uniform(-2, 3, (2000, 2))
    if filt == "nearest":  # a texel's edge: single precision again
        st = uv * [7, 5]
        keep = np.all(np.abs(st - np.round(st)) > 1e-4, axis=1)
        uv = uv[keep]
    _compare(ours, theirs, uv)


def test_textures_elsewhere_are_refused_in_one_line(tmp_path):
    (tmp_path / "tex.png").write_bytes(b"")
    path = tmp_path / "scene.xml"
    path.write_text(_SCENE.replace('<bsdf type="diffuse">{texture}</bsdf>',
                                   '<bsdf type="conductor"><texture type="checkerboard" name="specular_reflectance"/></bsdf>'))
    with pytest.raises(S.SceneError, match="conductor specular_reflectance is a 'checkerboard' texture"):
        S.load_mitsuba(str(path))


@pytest.mark.parametrize("with_texcoords", [True, False])
def test_textured_scene_export_round_trip(tmp_path, with_texcoords):
    """A built-in plane whose floor carries a bitmap (with texture coordinates, or without:
    barycentrics), exported and loaded back: the same texture and texture coordinates, and our
    renders of the two agree to the float32 rounding of the files."""
    sc = S.builtin("plane", 200, 24, 24)
    floor = next(m for m in sc.meshes if not m.specular)
    tex = np.random.default_rng(3).random((6, 9, 3))
    floor.material = S.Diffuse(texture=S.Bitmap(tex, wrap="mirror", to_uv=np.diag([2.0, 3.0, 1.0])))
    if with_texcoords:
        floor.texcoords = floor.positions[:, :2] * 0.7
    back = S.load_mitsuba(S.export_mitsuba(sc, str(tmp_path / "tex.xml")))
    bf = next(m for m in back.meshes if not m.specular)
    np.testing.assert_allclose(bf.material.texture.texels, tex, rtol=1e-6)
    assert bf.material.texture.wrap == "mirror" and bf.material.texture.bilinear
    from specpoly.render import render

    a, _ = render(sc, chains=["R"])
    b, _ = render(back, chains=["R"])
    np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6 * a.max())


@pytest.mark.parametrize("texture,match", [
    (S.Bitmap(np.full((2, 2, 3), np.nan)), "texels must be"),
    (S.Bitmap(np.ones((2, 2))), "texels must be"),
    (S.Bitmap(np.ones((2, 2, 3)), wrap="tile"), "wrap must be one of"),
    (S.Checkerboard(color0=(1, -1, 0)), "color0 must be"),
    (S.Checkerboard(to_uv=np.eye(2)), "to_uv must be"),
    ("marble", "texture must be a Checkerboard or a Bitmap"),
])
def test_bad_textures_are_refused(texture, match):
    sc = S.builtin("plane", 50, 8, 8)
    next(m for m in sc.meshes if not m.specular).material = S.Diffuse(texture=texture)
    with pytest.raises(S.SceneError, match=match):
        sc.validate()


def test_core_checks_textures():
    from specpoly import _core
    from specpoly.render import _core_scene

    sc = S.builtin("plane", 50, 8, 8)
    next(m for m in sc.meshes if not m.specular).material = S.Diffuse(texture=S.Checkerboard())
    args = list(_core_scene(sc))
    args[8][0].to_uv = [1, 0, float("inf"), 0, 1, 0]
    with pytest.raises(ValueError, match=r"textures\[0\]: values must be finite"):
        _core.render.Renderer(*args)
    args = list(_core_scene(sc))
    args[4][1].texture = 5
    with pytest.raises(ValueError, match="texture: no such texture"):
        _core.render.Renderer(*args)
    args = list(_core_scene(sc))
    args[9] = args[9][:3]
    with pytest.raises(ValueError, match="face_uv"):
        _core.render.Renderer(*args)
