"""The command line: examples, files, and one-line errors with a non-zero status."""

import os
import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import sigint_as_python_expects
from specpoly.examples import EXAMPLES


def run(*args):
    return subprocess.run([sys.executable, "-m", "specpoly", *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_examples_solve(name):
    out = run("solve", "--example", name)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["count"] == len(result["paths"]) >= 1
    for path in result["paths"]:
        assert path["residual"] < 1e-9


def test_concave_example_has_three_paths_and_newton_finds_fewer():
    poly = json.loads(run("solve", "--example", "concave").stdout)
    newton = json.loads(run("solve", "--example", "concave", "--method", "newton").stdout)
    assert poly["count"] == 3
    assert newton["count"] < 3


def test_mirror_example_matches_the_mirror_image():
    result = json.loads(run("solve", "--example", "mirror").stdout)
    # start (0,0,1), end (1,0.5,2): mirror image of end is (1,0.5,-2); the line meets z=0 at t=1/3
    np.testing.assert_allclose(result["paths"][0]["points"][0], [1 / 3, 0.5 / 3, 0.0], atol=1e-14)


def test_periscope_example_matches_the_unfolded_construction():
    result = json.loads(run("solve", "--example", "periscope").stdout)
    a, b = np.array(EXAMPLES["periscope"]["start"]), np.array(EXAMPLES["periscope"]["end"])
    b1 = b * [1, 1, -1] + [0, 0, 2]  # b mirrored in the top mirror z = 1, then in the bottom z = 0
    b2 = b1 * [1, 1, -1]
    x1 = a + a[2] / (a[2] - b2[2]) * (b2 - a)
    x2 = x1 + (1 - x1[2]) / (b1[2] - x1[2]) * (b1 - x1)
    assert result["count"] == 1
    np.testing.assert_allclose(result["paths"][0]["points"], [x1, x2], atol=1e-12)


def test_slab_example_obeys_snell_at_both_faces():
    result = json.loads(run("solve", "--example", "slab").stdout)
    a, b = np.array(EXAMPLES["slab"]["start"]), np.array(EXAMPLES["slab"]["end"])
    assert result["count"] == 1
    x1, x2 = np.array(result["paths"][0]["points"])
    def sin_to_vertical(d):
        d = d / np.linalg.norm(d)
        return np.hypot(d[0], d[1])
    # sin(incidence) = 1.5 sin(inside) at both faces, and the exit ray is parallel to the entry ray
    np.testing.assert_allclose(sin_to_vertical(x1 - a), 1.5 * sin_to_vertical(x2 - x1), rtol=1e-12)
    np.testing.assert_allclose((x1 - a) / np.linalg.norm(x1 - a), (b - x2) / np.linalg.norm(b - x2), atol=1e-12)


def test_curved_pair_example_has_four_paths_newton_none():
    poly = json.loads(run("solve", "--example", "curved-pair").stdout)
    newton = json.loads(run("solve", "--example", "curved-pair", "--method", "newton").stdout)
    assert poly["count"] == 4 and newton["count"] == 0


def test_case_file(tmp_path):
    case = dict(EXAMPLES["pool"])
    f = tmp_path / "case.json"
    f.write_text(json.dumps(case))
    out = run("solve", str(f), "--indent", "0")
    assert out.returncode == 0 and len(out.stdout.strip().splitlines()) == 1
    assert json.loads(out.stdout)["count"] == 1


@pytest.mark.parametrize(
    "content,match",
    [
        (None, "no such file"),
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        # found by the fuzz tests: these ended in a UnicodeDecodeError and a RecursionError traceback
        (b'{"chain": "R\xb3"}', "byte 12 is not UTF-8"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"chain": "R"}', "missing 'triangles'"),
        ('{"chain": "Z", "triangles": [{"p": [[0,0,0],[1,0,0],[0,1,0]], "n": [[0,0,1],[0,0,1],[0,0,1]]}],'
         ' "start": [0,0,1], "end": [0,0,2]}', "chain: unknown letter"),
        ('{"chain": "R", "triangles": [{"p": [[0,0,0],[1,0,0],[2,0,0]], "n": [[0,0,1],[0,0,1],[0,0,1]]}],'
         ' "start": [0,0,1], "end": [0,0,2]}', "triangles\\[0\\]: p: triangle has zero area"),
        ('{"chain": "R", "triangles": [{"p": [[0,0,0],[1,0,0],[0,1,0]], "n": [[0,0,1],[0,0,1],[0,0,1]]}],'
         ' "start": [0,0,"x"], "end": [0,0,2]}', "start"),
        ('{"chain": "R", "triangles": [{"p": [[0,0,0],[1,0,0],[0,1,0]]}], "start": [0,0,1], "end": [0,0,2]}',
         "triangles\\[0\\]: expected an object"),
    ],
)
def test_bad_case_files(tmp_path, content, match):
    f = tmp_path / "case.json"
    if isinstance(content, bytes):
        f.write_bytes(content)
    elif content is not None:
        f.write_text(content)
    out = run("solve", str(f))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("specpoly: error:"), out.stderr
    import re

    assert re.search(match, lines[0]), lines[0]


def test_unknown_example_and_missing_argument():
    out = run("solve", "--example", "nope")
    assert out.returncode == 2 and "unknown example" in out.stderr
    out = run("solve")
    assert out.returncode == 2 and "give a case file" in out.stderr


def test_solve_takes_a_file_or_an_example_not_both(tmp_path):
    case = tmp_path / "case.json"
    case.write_text(json.dumps(EXAMPLES["mirror"]))
    out = run("solve", str(case), "--example", "slab")
    assert out.returncode == 2 and "not both" in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert out.stdout == ""


def test_export_writes_only_xml_files(tmp_path):
    """An export named like an image would overwrite a render with XML: refused before anything is written."""
    render = tmp_path / "x.exr"
    render.write_bytes(b"an earlier render")
    out = run("export", "plane", "-o", str(render))
    assert out.returncode == 2 and "ending in .xml" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert render.read_bytes() == b"an earlier render"


def test_export_builtin_and_reload(tmp_path):
    pytest.importorskip("mitsuba")
    out = run("export", "pool", "-o", str(tmp_path / "pool.xml"), "--triangles", "500", "--size", "32x24")
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout and (tmp_path / "pool.mesh0.ply").exists()
    again = run("export", str(tmp_path / "pool.xml"), "-o", str(tmp_path / "again.xml"))
    assert again.returncode == 0, again.stderr


@pytest.mark.parametrize("args,match", [
    (["nope"], "neither a built-in scene"),
    (["missing.xml"], "no such file"),
    (["plane", "--size", "12"], "--size: expected WxH"),
    (["plane", "--triangles", "1"], "--triangles"),
])
def test_export_errors(tmp_path, args, match):
    pytest.importorskip("mitsuba")
    out = run("export", *args, "-o", str(tmp_path / "x.xml"))
    assert out.returncode == 2 and match in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_render_and_reference_write_exr_and_png(tmp_path):
    pytest.importorskip("mitsuba")
    from specpoly.imageio import read_exr

    out = run("render", "pool", "-o", str(tmp_path / "pool.exr"), "--size", "24x16", "--triangles", "200",
              "--chains", "T", "--quiet")
    assert out.returncode == 0, out.stderr
    img = read_exr(str(tmp_path / "pool.exr"))
    assert img.shape == (16, 24, 3) and np.isfinite(img).all() and img.max() > 0
    assert (tmp_path / "pool.png").stat().st_size > 0
    ref = run("reference", "pool", "-o", str(tmp_path / "ref.exr"), "--size", "24x16", "--triangles", "200",
              "--spp", "8")
    assert ref.returncode == 0, ref.stderr
    assert read_exr(str(tmp_path / "ref.exr")).shape == (16, 24, 3)
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp-")]  # atomic writes leave nothing


def test_render_beam_memory_cap(tmp_path):
    """--beam-memory caps the light-side beams: a cap even unrefined beams pass is one line and a
    non-zero exit, with no image written; a cap the full build passes coarsens the beams and
    renders the same image as no cap."""
    from specpoly.imageio import read_exr

    args = ["render", "ball", "--size", "16x12", "--triangles", "192", "--chains", "TT", "--quiet", "--no-glints"]
    out = run(*args, "-o", str(tmp_path / "a.exr"), "--beam-memory", "1")
    assert out.returncode != 0 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "beams.max_memory_mb" in out.stderr and "--beam-memory" in out.stderr
    assert not (tmp_path / "a.exr").exists()
    assert run(*args, "-o", str(tmp_path / "b.exr")).returncode == 0
    out = run(*args, "-o", str(tmp_path / "c.exr"), "--beam-memory", "16")
    assert out.returncode == 0 and "tables built coarser to fit --beam-memory" in out.stdout, out.stderr
    np.testing.assert_array_equal(read_exr(str(tmp_path / "b.exr")), read_exr(str(tmp_path / "c.exr")))


def test_render_uses_the_scenes_own_chains_and_area_lights(tmp_path):
    """The slab renders its TT caustic by default; a Mitsuba file with a sphere light renders
    with light samples, and its chains come from its materials and max_depth."""
    from specpoly import scene as S
    from specpoly.imageio import read_exr

    out = run("render", "slab", "-o", str(tmp_path / "slab.exr"), "--size", "10x8", "--triangles", "36", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "chains TT" in out.stdout and " 0 specular paths" not in out.stdout
    pytest.importorskip("mitsuba")
    sc = S.builtin("plane", 200, 16, 12)
    p = sc.lights[0]
    sc.lights = [S.SphereLight(p.position, 0.05, tuple(np.asarray(p.intensity) / (np.pi * 0.05 ** 2)))]
    xml = S.export_mitsuba(sc, str(tmp_path / "sphere.xml"))
    out = run("render", xml, "-o", str(tmp_path / "sphere.exr"), "--light-samples", "4", "--spp", "2", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "chains R," in out.stdout
    img = read_exr(str(tmp_path / "sphere.exr"))
    assert img.shape == (12, 16, 3) and np.isfinite(img).all() and img.max() > 0


def _summary(stdout):
    """The chains, total and per-chain path counts of render's summary line."""
    import re

    found = re.search(r"chains (\S+), [\d.]+ s, (\d+) specular paths(?:: ([^)]*))?\)", stdout.splitlines()[0])
    assert found, stdout
    counts = dict((c, int(n)) for c, n in (x.split() for x in found.group(3).split(", "))) if found.group(3) else {}
    return found.group(1), int(found.group(2)), counts


def test_render_summary_counts_paths_per_chain(tmp_path):
    """The summary line's per-chain counts are the render's own (the Python API, same
    settings); chains given with --chains leave nothing to explain but the glints (none with
    --no-glints)."""
    from specpoly import scene as S
    from specpoly.render import Renderer

    out = run("render", "ball", "-o", str(tmp_path / "ball.exr"), "--size", "8x8", "--triangles", "48",
              "--chains", "R,TT", "--quiet", "--splat", "0")
    assert out.returncode == 0, out.stderr
    chains, total, counts = _summary(out.stdout)
    _, stats = Renderer(S.builtin("ball", 48, 8, 8)).render(chains=["R", "TT"], spp=1, seed=0, light_samples=1)
    assert chains == "R,TT" and counts == stats["chain_paths"] and total == stats["paths"] == sum(counts.values())
    assert counts["R"] > 0 and counts["TT"] > 0
    # and the glints line: the glints of the reflection-only chain R, the render's own
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 2
    g = stats["glints"]
    assert g["paths"] >= 1 and lines[1].startswith(f"glints: {g['paths']} from the camera to point lights (R "
                                                   f"{g['chain_paths']['R']}; {g['candidates']} candidates")
    out = run("render", "ball", "-o", str(tmp_path / "ball.exr"), "--size", "8x8", "--triangles", "48",
              "--chains", "R,TT", "--quiet", "--splat", "0", "--no-glints")
    assert out.returncode == 0 and len(out.stdout.strip().splitlines()) == 1, out.stdout


def test_render_splat_says_what_it_integrated(tmp_path):
    """--splat: the summary's second line gives the render's own splat figures (the Python API,
    same settings), and the EXR is that render's image."""
    from specpoly import imageio
    from specpoly import scene as S
    from specpoly.render import Renderer

    exr = tmp_path / "ball.exr"
    out = run("render", "ball", "-o", str(exr), "--size", "24x24", "--triangles", "432", "--splat", "65536",
              "--splat-min-count", "64", "--max-delta", "0", "--quiet")
    assert out.returncode == 0, out.stderr
    image, stats = Renderer(S.builtin("ball", 432, 24, 24)).render(chains=["R", "TT"], max_delta=0,
                                                                   splat_samples=65536, splat_min_count=64)
    lines = [line for line in out.stdout.strip().splitlines() if not line.startswith("glints: ")]
    assert stats["splat_pixels"] > 0 and len(lines) == 2
    assert lines[1].startswith(f"splats: {stats['splat_pixels']} focused pixels integrated from "
                               f"{stats['splat_samples']} light-side samples")
    np.testing.assert_allclose(imageio.read_exr(str(exr)), image, rtol=1e-6)


def test_render_says_which_default_chains_were_left_out(tmp_path):
    pytest.importorskip("mitsuba")
    from specpoly import scene as S

    xml = S.export_mitsuba(S.builtin("ball", 48, 8, 8), str(tmp_path / "ball.xml"), max_depth=-1)
    out = run("render", xml, "-o", str(tmp_path / "ball.exr"), "--quiet")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert _summary(out.stdout)[0] == "R,TT" and len(lines) == 4 and lines[2].startswith("glints: ")
    assert lines[3].startswith("splats: ")
    assert lines[1] == f"left out (no path can exist): T,RT,TR ({S.WHY_REFRACTIONS_PAIR}); RR ({S.WHY_CONVEX})"
    # asked for, a pathless chain runs anyway, and finds nothing
    out = run("render", xml, "-o", str(tmp_path / "ball.exr"), "--quiet", "--chains", "T")
    assert out.returncode == 0 and _summary(out.stdout) == ("T", 0, {"T": 0}) and "left out" not in out.stdout
    # direct light only (max_depth 2): no chain
    xml = S.export_mitsuba(S.builtin("ball", 48, 8, 8), str(tmp_path / "direct.xml"), max_depth=2)
    out = run("render", xml, "-o", str(tmp_path / "direct.exr"), "--quiet")
    assert out.returncode == 0 and _summary(out.stdout) == ("none", 0, {}), out.stdout


@pytest.mark.parametrize("args,match", [
    (["plane", "-o", "x.png"], "must be an .exr file"),
    (["plane", "-o", "/nonexistent/dir/x.exr"], "does not exist"),
    (["plane", "-o", "x.exr", "--chains", "RX"], "--chains"),
    (["plane", "-o", "x.exr", "--chains", "R,T,r"], "--chains: 'R' is given twice"),
    (["plane", "-o", "x.exr", "--spp", "0"], "--spp"),
    (["plane", "-o", "x.exr", "--light-samples", "0"], "--light-samples"),
    (["nope", "-o", "x.exr"], "neither a built-in scene"),
])
def test_render_errors(tmp_path, args, match):
    out = subprocess.run([sys.executable, "-m", "specpoly", "render", *args], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    assert out.returncode == 2 and match in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_ctrl_c_writes_what_has_finished(tmp_path):
    """Splats off: their build comes before any row (its own Ctrl-C test is in
    tests/render/test_interrupt.py). The first 32 rows of this view see no floor (black), so the
    wait must let more rows finish: under the sanitizers on a slow machine, 3 s gave 31 rows
    (all black); 8 s gives about 80 there and under a third of the image in the plain build."""
    import signal
    import time

    from specpoly.imageio import read_exr

    exr = tmp_path / "big.exr"
    proc = subprocess.Popen([sys.executable, "-m", "specpoly", "render", "plane", "-o", str(exr), "--size", "256x256",
                             "--triangles", "4000", "--threads", "1", "--spp", "64", "--quiet", "--splat", "0"],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=sigint_as_python_expects)
    time.sleep(8.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    img = read_exr(str(exr))
    # unfinished rows are NaN (not 0, which reads as black), finished ones finite and lit
    finished = ~np.isnan(img).all(axis=(1, 2))
    rows = int(finished.sum())
    assert img.shape == (256, 256, 3) and 0 < rows < 256
    assert np.isfinite(img[finished]).all() and img[finished].max() > 0
    from PIL import Image

    png = Image.open(str(tmp_path / "big.png"))
    assert png.text["specpoly:rows"] == f"{rows} of 256"
    assert f"{rows} of 256 rows finished" in err


def test_interrupted_reference_writes_nothing(tmp_path):
    """Mitsuba stops its render on SIGINT and returns what it has, also in a process that started
    with SIGINT ignored (a shell's background job): that is not the reference asked for, so
    nothing is written and the exit status says so."""
    pytest.importorskip("mitsuba")
    import signal
    import time

    exr, log = tmp_path / "ref.exr", tmp_path / "output.txt"  # Mitsuba logs to stdout
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "specpoly", "reference", "plane", "-o", str(exr), "--size",
                                 "64x64", "--spp", "1000000"], stdout=err, stderr=subprocess.STDOUT,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
        deadline = time.monotonic() + 120
        while "Rendering" not in log.read_text() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)  # until Mitsuba's render has started (its progress bar)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
    text = log.read_text()
    assert "winding down" in text, text  # Mitsuba saw the signal and stopped early
    assert proc.returncode == 130 and "interrupted" in text, text
    assert not exr.exists() and not (tmp_path / "ref.png").exists()


@pytest.mark.parametrize("args,match", [
    (["--seed", "-1"], "argument --seed: expected an integer in 0.."),
    (["--seed", "18446744073709551616"], "argument --seed"),
    (["--spp", "99999999999"], "argument --spp: expected an integer in 1.."),
    (["--threads", "-1"], "argument --threads"),
    (["--threads", "99999999999"], "argument --threads"),
    (["--size", "99999999999x2"], "--size: camera: film"),
    (["--size", "100000x100000"], "--size: camera: film"),
    (["--size", "0x5"], "--size: camera: film"),
    (["--triangles", "99999999999"], "argument --triangles"),
    (["--triangles", "-5"], "argument --triangles"),
    (["--light-samples", "99999999999"], "argument --light-samples"),
    (["--max-delta", "99999999999"], "argument --max-delta"),
    (["--max-delta", "-1"], "argument --max-delta"),
    (["--spp", "abc"], "argument --spp: expected an integer, got 'abc'"),
    (["--splat", "-1"], "argument --splat: expected an integer in 0.."),
    (["--splat", "2000000000"], "argument --splat"),
    (["--splat-min-count", "0"], "argument --splat-min-count"),
    (["--chains", ","], "--chains: ',' names no chain"),
    (["--chains", " , "], "--chains"),
])
def test_render_integer_options_out_of_range(tmp_path, args, match):
    """Each gave a Python traceback (or, for --chains ',', rendered nothing and exited 0)."""
    out = subprocess.run([sys.executable, "-m", "specpoly", "render", "ring", "-o", "x.exr", *args],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("specpoly: error:"), out.stderr
    assert match in lines[0], lines[0]
    assert not os.path.exists(tmp_path / "x.exr")


@pytest.mark.parametrize("command,args", [
    ("solve", ["--example", "mirror", "--indent", "99999999999"]),
    ("reference", ["plane", "-o", "x.exr", "--seed", "-1"]),
    ("reference", ["plane", "-o", "x.exr", "--max-depth", "-2"]),
    ("export", ["plane", "-o", "x.xml", "--spp", "99999999999"]),
    ("export", ["ring", "-o", "x.xml", "--triangles", "-5"]),
])
def test_other_integer_options_out_of_range(tmp_path, command, args):
    out = subprocess.run([sys.executable, "-m", "specpoly", command, *args], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("specpoly: error: argument"), out.stderr


def test_unwritable_output_is_found_before_rendering(tmp_path):
    """The render would take minutes; the error comes at once and nothing is written."""
    import time

    (tmp_path / "dir.png").mkdir()  # the PNG beside the EXR cannot be written
    t0 = time.perf_counter()
    out = run("render", "plane", "-o", str(tmp_path / "dir.exr"), "--size", "256x256", "--spp", "1024", "--quiet")
    assert out.returncode == 2 and "dir.png: cannot write" in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert time.perf_counter() - t0 < 30  # the render itself takes many minutes
    assert not (tmp_path / "dir.exr").exists()
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        out = run("render", "plane", "-o", str(locked / "x.exr"), "--size", "256x256", "--spp", "1024", "--quiet")
        assert out.returncode == 2 and "cannot write" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    finally:
        locked.chmod(0o700)


def test_outputs_keep_their_mode_and_symlinks(tmp_path):
    """Writing over an existing image keeps its permissions, and a symlink stays a link to the
    file that gets the new image."""
    from specpoly.imageio import read_exr

    target = tmp_path / "real.exr"
    target.write_bytes(b"old")
    target.chmod(0o640)
    link = tmp_path / "link.exr"
    link.symlink_to(target)
    out = run("render", "plane", "-o", str(link), "--size", "8x6", "--triangles", "50", "--quiet")
    assert out.returncode == 0, out.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert read_exr(str(target)).shape == (6, 8, 3)
    assert (target.stat().st_mode & 0o777) == 0o640


_ROUGH_GLASS_SCENE = """<scene version="3.0.0">
  <integrator type="{integrator}"><integer name="max_depth" value="3"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="50"/>
    <transform name="to_world"><lookat origin="0, 0, 2.2" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="20"/><integer name="height" value="14"/>
      <rfilter type="box"/></film>
  </sensor>
  <shape type="rectangle"><bsdf type="diffuse"/></shape>
  <shape type="cube"><transform name="to_world"><scale value="0.2"/><translate x="0.5" z="0.3"/></transform>
    <bsdf type="roughdielectric"/></shape>
  <emitter type="point"><point name="position" value="0.1, 0.0, 0.5"/></emitter>
</scene>
"""


def test_reference_renders_the_file_itself(tmp_path):
    """`reference FILE` is Mitsuba's own render of the file (its integrator, max_depth, samples
    and film), what mitsuba.render gives with the same seed (to float rounding: the light
    tracer's splats add up in the threads' order): so a file we cannot
    load (a rough dielectric) still has its reference, and where we
    render a file differently the reference shows it. --integrator, --max-depth, --spp and
    --size override the file's."""
    pytest.importorskip("mitsuba")
    from specpoly import scene as S
    from specpoly.imageio import read_exr

    mi = S._mitsuba()
    xml = tmp_path / "rough.xml"
    xml.write_text(_ROUGH_GLASS_SCENE.format(integrator="ptracer"))
    with pytest.raises(S.SceneError):
        S.load_mitsuba(str(xml))  # ours refuses the rough dielectric (a caster of a lobe)
    out = run("reference", str(xml), "-o", str(tmp_path / "ref.exr"), "--seed", "3")
    assert out.returncode == 0, out.stderr
    assert "the file's ptracer, max_depth 3, 16 spp" in out.stdout
    expected = np.array(mi.render(mi.load_file(str(xml)), seed=3), float)
    np.testing.assert_allclose(read_exr(str(tmp_path / "ref.exr")), expected, rtol=1e-6, atol=1e-9)
    out = run("reference", str(xml), "-o", str(tmp_path / "path.exr"), "--integrator", "path", "--max-depth", "2",
              "--spp", "4", "--size", "10x6", "--seed", "3")
    assert out.returncode == 0, out.stderr
    assert "path, max_depth 2, 4 spp" in out.stdout
    img = read_exr(str(tmp_path / "path.exr"))
    assert img.shape == (6, 10, 3) and np.isfinite(img).all() and img.max() > 0


@pytest.mark.parametrize("args,message", [
    (["--integrator", "nosuch"], "--integrator: Mitsuba has no integrator 'nosuch'"),
    (["--max-depth", "4"], "wraps another; give --integrator too"),
])
def test_reference_option_errors_are_one_line(tmp_path, args, message):
    pytest.importorskip("mitsuba")
    xml = tmp_path / "aov.xml"
    xml.write_text(_ROUGH_GLASS_SCENE.replace(
        '<integrator type="{integrator}"><integer name="max_depth" value="3"/></integrator>',
        '<integrator type="aov"><string name="aovs" value="dd.y:depth"/><integrator type="path"/></integrator>'))
    out = run("reference", str(xml), "-o", str(tmp_path / "x.exr"), *args)
    assert out.returncode == 2 and message in out.stderr and out.stderr.count("\n") == 1, out.stderr
    assert not os.path.exists(tmp_path / "x.exr")


@pytest.mark.crashes_mitsuba
def test_reference_of_a_file_that_crashes_mitsuba_is_one_line(tmp_path):
    """Mitsuba 3.9 dies of a segmentation fault loading a `blendbsdf` without children:
    `reference` loads the file in a process of its own first, and says so in one line."""
    pytest.importorskip("mitsuba")
    from mitsuba_plugins import scene_with

    xml = tmp_path / "blend.xml"
    xml.write_text(scene_with("bsdf", "blendbsdf"))
    out = run("reference", str(xml), "-o", str(tmp_path / "x.exr"))
    assert out.returncode == 2 and "Mitsuba crashed loading the scene" in out.stderr, out.stderr
    assert out.stderr.count("\n") == 1 and not os.path.exists(tmp_path / "x.exr")


@pytest.mark.parametrize("name", ["ring", "foil"])
def test_a_built_in_scene_has_its_own_triangle_count_by_default(tmp_path, name):
    """Without --triangles a built-in scene is made with its own count (foil: the paper's tin-foil
    setting, 16,928; ring: 570), as builtin(name) makes it, not one count for every scene."""
    from specpoly import scene as S

    out = run("export", name, "-o", str(tmp_path / f"{name}.xml"), "--size", "8x8")
    assert out.returncode == 0, out.stderr
    want = sum(len(m.faces) for m in S.builtin(name).meshes if m.specular)
    assert want == sum(len(m.faces) for m in S.BUILTIN[name]().meshes if m.specular)
    assert f"{want} specular triangles" in out.stdout, out.stdout
