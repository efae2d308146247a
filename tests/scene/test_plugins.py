"""Every plugin Mitsuba 3 documents, in its place in a scene file (tests/mitsuba_plugins.py):
the loader reads it, or refuses it with one line that names it, before Mitsuba instantiates
anything (Mitsuba 3.9 itself crashes on a `blendbsdf` without children); the CLI exits 0, or 2
with one line. Nothing else escapes: no traceback, no crash."""

import pytest

from specpoly import cli
from specpoly import scene as S
from mitsuba_plugins import DOCUMENTED, scene_with

pytest.importorskip("mitsuba")

CASES = [(kind, plugin) for kind, plugins in DOCUMENTED.items() for plugin in plugins]
# what the loader reads, in the minimal scene (the others are refused, or lack what Mitsuba needs)
LOADS = {("bsdf", p) for p in ("diffuse", "dielectric", "conductor", "roughconductor", "plastic", "roughplastic")} | \
    {("emitter", p) for p in ("area", "point", "spot", "constant")} | \
    {("shape", p) for p in ("sphere", "disk", "rectangle", "cube", "cylinder")} | {("sensor", "perspective")} | \
    {("film", "hdrfilm"), ("texture", "checkerboard")} | {("rfilter", p) for p in DOCUMENTED["rfilter"]} | \
    {("sampler", p) for p in DOCUMENTED["sampler"]} | \
    {("integrator", p) for p in ("direct", "path", "volpath", "volpathmis", "ptracer", "moment", "depth")}


@pytest.mark.parametrize("kind,plugin", CASES)
def test_every_documented_plugin_loads_or_is_refused_in_one_line(tmp_path, capsys, kind, plugin):
    path = tmp_path / "scene.xml"
    path.write_text(scene_with(kind, plugin))
    try:
        S.load_mitsuba(str(path))
        loaded = True
    except S.SceneError as exc:
        loaded = False
        msg = str(exc)
        assert msg and "\n" not in msg
        supported = S.SUPPORTED_PLUGINS.get({"bsdf": "BSDF", "emitter": "Emitter", "shape": "Shape",
                                             "sensor": "Sensor", "film": "Film"}.get(kind, ""), None)
        if supported is not None and plugin not in supported:
            assert f"unsupported {'BSDF' if kind == 'bsdf' else kind} plugin {plugin!r}" in msg
        if kind == "texture":
            assert f"diffuse reflectance is a {plugin!r} texture" in msg or \
                (plugin == "bitmap" and "a bitmap texture without a filename" in msg)
    assert loaded == ((kind, plugin) in LOADS)
    code = cli.main(["render", str(path), "-o", str(tmp_path / "out.exr"), "--size", "4x4", "--quiet"])
    err = capsys.readouterr().err
    assert code == (0 if loaded else 2)
    if not loaded:
        assert err.startswith("specpoly: error: ") and err.count("\n") == 1
