"""Fuzz inputs and their checks, shared by the bounded property tests (tests/test_fuzz*.py, where
hypothesis draws the parameters) and the long-run script (benchmarks/fuzz_long.py, where a seeded
numpy generator draws them): corrupted scene files (bytes flipped, deleted or cut; numbers,
plugin names and elements of the XML replaced), corrupted JSON case files, command lines built
from the CLI's own options with adversarial values, and the rule every outcome must follow:
either a result that passes validation or one of the documented errors with a message that
names what was wrong."""

from __future__ import annotations

import atexit
import contextlib
import io
import json
import os
import re
import shutil
import tempfile

import numpy as np

from specpoly import cli
from specpoly import scene as S
from mitsuba_plugins import DOCUMENTED

# Words that name an argument of the solver API in its ValueErrors.
NAMES = ("p", "n", "eta", "start", "end", "chain", "triangles", "positions", "normals", "config")


def assert_names_argument(exc: BaseException):
    assert any(name in str(exc) for name in NAMES), f"{type(exc).__name__} names no argument: {exc}"


def check_paths(paths, k: int, residual: float = 1e-9, inside: float = 1e-6):
    """Every returned path is admissible: k vertices inside their triangles (within `inside`),
    finite, residual <= `residual` (a config that loosens the solver's tolerances loosens these)."""
    for path in paths:
        uv = np.asarray(path.uv)
        assert uv.shape == (k, 2) and np.all(np.isfinite(uv)), uv
        assert np.all(uv >= -inside) and np.all(uv.sum(axis=1) <= 1 + inside), uv
        assert np.all(np.isfinite(path.points)) and path.residual <= residual, path.residual


# --- corrupted scene files -------------------------------------------------------------------

# Small exports of the built-in scenes (every material and chain kind), each rendering in
# milliseconds at the film the checks use.
BASE_SCENES = (("plane", 8), ("pool", 8), ("slab", 8), ("ring", 8), ("ball", 48), ("mixed", 8))
_BASE_DIRS: dict = {}

# What a corrupted number becomes: non-finite, huge, tiny, negative, zero, not a number at all.
BAD_NUMBERS = ("nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "-1", "0", "-0", "", "abc", "1e999",
               "99999999999999999999", "0x10", "1,2", "3 4 5 6", "2147483648", "-2147483649")
# What a corrupted plugin name becomes: every plugin Mitsuba 3 documents, and unknown ones.
PLUGINS = tuple(p for plugins in DOCUMENTED.values() for p in plugins) + ("bogus", "")
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")
_TYPE = re.compile(rb'type="[^"]*"')
_ELEMENT = re.compile(rb"<[a-z]+ [^<>]*/>")


def _mixed(triangles: int) -> S.Scene:
    """The built-in plane with what else a file may hold: a textured plastic floor (a bitmap at
    texture coordinates), a twosided rough conductor, a nonlinear rough plastic, a spot, a point
    light and a constant environment, a mirroring camera."""
    sc = S.builtin("plane", triangles, 4, 4)
    floor = next(m for m in sc.meshes if not m.specular)
    floor.material = S.Plastic(texture=S.Bitmap(np.linspace(0.1, 0.9, 12).reshape(2, 2, 3), wrap="mirror"))
    floor.texcoords = floor.positions[:, :2].copy()
    rough = S.Mesh(floor.positions + [0.0, 0.0, 0.05], floor.normals, floor.faces,
                   S.RoughConductor(alpha=0.3, distribution="ggx", twosided=True), "rough")
    sc.meshes.append(rough)
    sc.meshes.append(S.Mesh(floor.positions + [0.0, 0.0, 0.1], floor.normals, floor.faces,
                            S.RoughPlastic((0.3, 0.5, 0.7), alpha=0.2, nonlinear=True), "rough_plastic"))
    p = sc.lights[0]
    sc.lights = [S.SpotLight(p.position, p.intensity, np.array([0.1, 0.0, -1.0]), 30.0, 20.0), p,
                 S.ConstantLight((0.2, 0.3, 0.4))]
    sc.camera.mirror = True
    return sc.validate()


def base_scene(index: int) -> str:
    """The directory of base scene `index` (exported once per process, removed at its exit)."""
    name, triangles = BASE_SCENES[index % len(BASE_SCENES)]
    if name not in _BASE_DIRS:
        d = tempfile.mkdtemp(prefix=f"specpoly-fuzz-{name}-")
        atexit.register(shutil.rmtree, d, True)
        sc = _mixed(triangles) if name == "mixed" else S.builtin(name, triangles, 4, 4)
        S.export_mitsuba(sc, os.path.join(d, "scene.xml"), spp=4)
        _BASE_DIRS[name] = d
    return _BASE_DIRS[name]


def mutate_bytes(data: bytes, ops) -> bytes:
    """Applies ops (kind, where in [0, 1), value in 0..255, length >= 1): kind 0 sets a byte,
    1 deletes a run, 2 cuts the file there, 3 inserts a run of one byte."""
    b = bytearray(data)
    for kind, where, value, length in ops:
        i = int(where * len(b))
        if kind == 0 and b:
            b[min(i, len(b) - 1)] = value
        elif kind == 1:
            del b[i:i + length]
        elif kind == 2:
            del b[i:]
        elif kind == 3:
            b[i:i] = bytes([value]) * length
    return bytes(b)


def mutate_xml(data: bytes, ops) -> bytes:
    """Applies ops (kind, which, choice) to a scene's XML: kind 0 replaces the which-th number
    with BAD_NUMBERS[choice], 1 the which-th plugin type with PLUGINS[choice], 2 deletes the
    which-th empty element (a parameter), 3 duplicates it."""
    for kind, which, choice in ops:
        pattern = _NUMBER if kind == 0 else _TYPE if kind == 1 else _ELEMENT
        found = list(pattern.finditer(data))
        if not found:
            continue
        m = found[which % len(found)]
        if kind == 0:
            new = BAD_NUMBERS[choice % len(BAD_NUMBERS)].encode()
        elif kind == 1:
            new = b'type="' + PLUGINS[choice % len(PLUGINS)].encode() + b'"'
        elif kind == 2:
            new = b""
        else:
            new = m.group(0) * 2
        data = data[:m.start()] + new + data[m.end():]
    return data


def corrupt_scene(index: int, target: int, byte_ops, xml_ops, workdir: str) -> str:
    """A copy of base scene `index` in workdir with file `target` (0: the XML, else a PLY)
    corrupted; returns the XML's path."""
    base = base_scene(index)
    for f in os.listdir(base):
        shutil.copy(os.path.join(base, f), workdir)
    files = sorted(os.listdir(workdir))  # scene.mesh0.ply, ..., scene.xml
    path = os.path.join(workdir, "scene.xml" if target == 0 else files[(target - 1) % (len(files) - 1)])
    with open(path, "rb") as fh:
        data = fh.read()
    if path.endswith(".xml"):
        data = mutate_xml(data, xml_ops)
    data = mutate_bytes(data, byte_ops)
    with open(path, "wb") as fh:
        fh.write(data)
    return os.path.join(workdir, "scene.xml")


def load_and_render(xml: str) -> str:
    """Loads a (corrupted) scene file and, if it loads and validates, renders it at 4x4 and 1 spp
    with its default chains. Returns what happened ("error", "invalid" or "rendered"); anything
    but a SceneError from the loader or validation fails the check."""
    from specpoly.render import Renderer

    try:
        sc = S.load_mitsuba(xml).validate()
    except S.SceneError as exc:
        assert str(exc) and "\n" not in str(exc), f"not one line: {exc!r}"
        return "error"
    sc.camera.width = sc.camera.height = 4
    try:
        renderer = Renderer(sc)
    except S.SceneError as exc:  # a material or light the renderer does not support
        assert str(exc) and "\n" not in str(exc)
        return "invalid"
    image, stats = renderer.render(spp=1, chains=list(sc.chains), threads=1)
    assert image.shape == (4, 4, 3) and not stats["interrupted"]
    assert not np.isnan(image).any(), "NaN radiance from a scene that validated"
    return "rendered"


# --- corrupted JSON case files ----------------------------------------------------------------

# JSON values a case field can be replaced with: wrong types, wrong shapes, non-finite numbers
# (Python's json reads NaN and Infinity), huge and deep structures.
BAD_JSON = (None, True, 0, -1, 1.5, 1e308, "R", "TT", "RTR", "X", "", [], [0, 0], [0, 0, 0],
            [[0, 0, 0]] * 3, [[0, 0, 0]] * 2, [["a", 0, 0]] * 3, {}, {"p": 1}, float("nan"), float("inf"),
            [1e308, -1e308, 5e-324], [float("nan")] * 3, [[1, 0, 0], [0, 1, 0], [0, 0, float("inf")]], "__deep__")
# "__deep__" becomes a list nested 100000 deep (Python's JSON reader recurses)
_DEEP = b"[" * 100_000 + b"]" * 100_000
CASE_KEYS = ("chain", "triangles", "start", "end", "p", "n", "eta")


def case_text(example: str, ops, byte_ops) -> bytes:
    """A built-in example case with ops (key index, value index, triangle index) replacing its
    fields (a triangle's p, n or eta, or the case's own) by BAD_JSON values, then bytes
    corrupted."""
    from specpoly.examples import EXAMPLES

    case = json.loads(json.dumps({k: v for k, v in EXAMPLES[example].items() if k != "description"}))
    for key_i, value_i, tri_i in ops:
        key, value = CASE_KEYS[key_i % len(CASE_KEYS)], BAD_JSON[value_i % len(BAD_JSON)]
        if key in ("p", "n", "eta"):
            if isinstance(case.get("triangles"), list) and case["triangles"] and isinstance(case["triangles"][0], dict):
                case["triangles"][tri_i % len(case["triangles"])][key] = value
        else:
            case[key] = value
    return mutate_bytes(json.dumps(case).encode().replace(b'"__deep__"', _DEEP), byte_ops)


# --- command lines --------------------------------------------------------------------------

COMMANDS = ("solve", "render", "export", "reference", "bogus", "")
# Options of every command (and some that exist nowhere) with the values a user can mistype;
# valid values are small so that a command that runs finishes in milliseconds.
OPTION_VALUES = {
    "--spp": ("1", "2", "0", "-1", "99999999999", "1.5", "nan", "", "x"),
    "--threads": ("0", "1", "2", "-1", "5000", "1e3"),
    "--chains": ("R", "T", "R,RR", "TT", ",", "", "X", "RRR", "R,R", "r, t", "RT,TR"),
    "--light-samples": ("1", "2", "0", "-5", "70000"),
    "--seed": ("0", "7", "-1", "18446744073709551616", "1e9"),
    "--max-delta": ("0", "2", "17", "-1"),
    "--pruning": ("beams", "hierarchy", "exhaustive", "none"),
    "--splat": ("0", "1", "4096", "-1", "2000000000", "x"),
    "--splat-min-count": ("1", "16", "0", "-3"),
    "--splat-light-points": ("1", "64", "0", "70000"),
    "--size": ("4x4", "3x5", "0x4", "4x", "x", "-4x4", "100000x100000", "4x4x4", "4.5x4", ""),
    "--triangles": ("48", "2", "1", "0", "-8", "3000000", "eight"),
    "--max-depth": ("3", "-1", "-2", "2000"),
    "--method": ("polynomial", "newton", "bogus"),
    "--indent": ("0", "2", "-1", "65"),
    "--example": ("mirror", "concave", "bogus", ""),
    "--bogus": ("1",),
}
FLAGS = ("--quiet", "--list-examples", "--version", "-h")
SCENES = ("plane", "pool", "slab", "ring", "ball", "bogus", "missing.xml", "scene.txt", "")
OUTPUTS = ("out.exr", "out.png", "out.xml", "sub/missing/out.exr", "", ".", "out")


def argv_for(command: int, scene: int, output: int, options, flags) -> list:
    """A command line from indices into the tables above (options: (option, value) index
    pairs; flags: flag indices). A render is always small and quiet: --size and --triangles
    default to 4x4 and 48 unless the draw gave them."""
    cmd = COMMANDS[command % len(COMMANDS)]
    argv = [cmd] if cmd else []
    if cmd in ("render", "export", "reference"):
        argv.append(SCENES[scene % len(SCENES)])
        out = OUTPUTS[output % len(OUTPUTS)]
        if out or output % 3:
            argv += ["-o", out]
    keys = sorted(OPTION_VALUES)
    given = set()
    for key_i, value_i in options:
        key = keys[key_i % len(keys)]
        values = OPTION_VALUES[key]
        argv += [key, values[value_i % len(values)]]
        given.add(key)
    argv += [FLAGS[f % len(FLAGS)] for f in flags]
    if cmd in ("render", "export", "reference"):
        argv += [] if "--size" in given else ["--size", "4x4"]
        argv += [] if "--triangles" in given else ["--triangles", "48"]
        if cmd == "reference" and "--spp" not in given:
            argv += ["--spp", "4"]
    if cmd == "render":
        argv.append("--quiet")
    return argv


def run_cli(argv, cwd: str):
    """The CLI run in this process in `cwd`: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = cli.main(argv)
            except SystemExit as exc:  # argparse: usage errors (2), --help and --version (0)
                rc = exc.code
    finally:
        os.chdir(old)
    return rc, out.getvalue(), err.getvalue()


def check_cli(rc, stdout: str, stderr: str):
    """Status 0 with its output, or status 2 and one line on stderr, `specpoly: error: ...`
    (argparse's usage line may precede it); never a traceback."""
    assert "Traceback" not in stderr, stderr
    assert rc in (0, 2), (rc, stderr)
    if rc == 2:
        lines = [line for line in stderr.splitlines() if line and not line.startswith("usage:")
                 and not line.startswith(" ")]
        assert len(lines) == 1 and lines[0].startswith("specpoly: error: "), stderr
