"""specpoly compare: the error metrics against an independent numpy implementation and closed
forms, the progressive engine against the known noise of a fake method, the reference cache,
the sphere lights' power, and the command line end to end with its one-line errors."""

import inspect
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from specpoly import compare as C
from specpoly import scene as S
from specpoly.cli import main
from specpoly.render import Renderer


def numpy_relmse(img, ref, mask=None, eps=1e-2, relative=True):
    """METHOD.md 7 written out: per pixel the channel mean of (x - ref)^2 / (ref^2 + eps), the
    floor(n / 1000) largest of the n pixel errors dropped, the rest averaged."""
    d2 = (np.asarray(img, float) - ref) ** 2
    e = (d2 / (ref * ref + eps) if relative else d2).mean(-1)
    e = np.sort(e[mask] if mask is not None else e.ravel())
    return e[:len(e) - len(e) // 1000].mean()


# --- metrics ------------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", [(40, 30, 3), (64, 48, 3), (17, 9, 1)])
def test_relmse_and_mse_match_numpy_on_random_data(shape):
    rng = np.random.default_rng(sum(shape))
    ref = rng.uniform(0, 2, shape) * (rng.uniform(size=shape) < 0.8)  # some black pixels
    img = ref + 0.1 * rng.standard_cauchy(shape)  # heavy tails: the rejection matters
    mask = rng.uniform(size=shape[:2]) < 0.7
    for m in (None, mask):
        assert C.relmse(img, ref, m) == pytest.approx(numpy_relmse(img, ref, m), rel=1e-5)
        assert C.mse(img, ref, m) == pytest.approx(numpy_relmse(img, ref, m, relative=False), rel=1e-5)


def test_simpleimageio_agrees_where_channels_are_pixels():
    """simpleimageio's relative_mse_outlier_rejection(percentage=0.1, epsilon=0.01): the same
    eps convention (ref^2 + eps) and the same count dropped, but of channel values, not pixels, so
    on a one-channel image it is ours (to its float32 sum); and without rejection it is ours on
    RGB too."""
    import simpleimageio as sio

    rng = np.random.default_rng(7)
    ref = rng.uniform(0, 1, (50, 41, 1)).astype(np.float32)
    img = (ref + rng.normal(0, 0.3, ref.shape) * rng.standard_cauchy(ref.shape)).astype(np.float32)
    assert C.relmse(img, ref) == pytest.approx(sio.relative_mse_outlier_rejection(img, ref, 0.1, 0.01), rel=1e-5)
    rgb_ref = rng.uniform(0, 1, (50, 41, 3)).astype(np.float32)
    rgb = (rgb_ref + rng.normal(0, 0.3, rgb_ref.shape)).astype(np.float32)
    assert C.relmse(rgb, rgb_ref, percent=0.0) == pytest.approx(sio.relative_mse(rgb, rgb_ref, 0.01), rel=1e-5)


def test_relmse_of_a_relative_error_is_a_squared_ref_squared_over_ref_squared_plus_eps():
    rng = np.random.default_rng(3)
    a = 0.1
    c = np.array([0.05, 0.3, 2.0])
    ref = np.broadcast_to(c, (31, 29, 3))  # every pixel alike: the rejection drops nothing of weight
    assert C.relmse(ref * (1 + a), ref) == pytest.approx(np.mean(a * a * c * c / (c * c + 0.01)), rel=1e-6)
    ref = rng.uniform(0.1, 2.0, (30, 30, 3))  # 900 pixels: floor(0.9) = 0 dropped
    assert C.relmse(ref * (1 + a), ref) == pytest.approx(np.mean(a * a * ref ** 2 / (ref ** 2 + 0.01)), rel=1e-6)


def test_relmse_sums_in_double_precision():
    """Two million pixels of one error: exactly that error (a float32 running sum, simpleimageio's,
    is off by 1e-3 here and stalls at 2^24 values)."""
    ref = np.ones((1024, 2048, 1))
    assert C.relmse(ref * 1.1, ref) == pytest.approx(0.01 / 1.01, rel=1e-12)


@pytest.mark.parametrize("n, dropped", [(5000, 5), (4999, 4), (999, 0)])
def test_outlier_dropping_removes_exactly_the_top_tenth_of_a_percent(n, dropped):
    ref = np.ones((1, n, 3))
    img = ref.copy()
    img[0, :5] += 1e3  # five huge pixel errors (1e6 / 1.01 each)
    img[0, 5] += 2.0  # one moderate error, 4 / 1.01
    kept_huge = 5 - dropped
    expected = (kept_huge * 1e6 + 4.0) / 1.01 / (n - dropped)
    assert C.relmse(img, ref) == pytest.approx(expected, rel=1e-5)


def test_metric_errors_are_one_line():
    with pytest.raises(ValueError, match="same shape|one shape"):
        C.relmse(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        C.relmse(np.full((4, 4, 3), np.nan), np.zeros((4, 4, 3)))
    with pytest.raises(ValueError, match="empty"):
        C.relmse(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)), np.zeros((4, 4), bool))


# --- the progressive engine -------------------------------------------------------------------

class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def truncated_mean_factor(pixels, rng, trials=400):
    """E[mean of pixel errors less the top 0.1%] / E[pixel error] for pixel errors that are the
    channel mean of three squared unit normals (chi^2_3 / 3), by simulation."""
    e = (rng.normal(size=(trials, pixels, 3)) ** 2).mean(-1)
    e.sort(axis=1)
    return e[:, :pixels - pixels // 1000].mean()


def test_progressive_engine_on_gaussian_noise_of_known_sigma():
    """A fake method whose pass is ref + N(0, sigma^2), each pass 0.01 s of a fake clock, after a
    0.005 s setup: at a snapshot of n passes the mean has variance sigma^2 / n per channel, so
    E[relMSE] = sigma^2 / n / (ref^2 + eps) times the rejection's factor. Over 3072 pixels the
    relMSE's relative spread is sqrt(2/3 / 3072) = 1.5%: 6 of those bound it."""
    rng = np.random.default_rng(11)
    h, w, sigma, c = 48, 64, 0.2, 1.0
    ref = np.full((h, w, 3), c)
    clock = FakeClock()

    def setup():
        clock.t += 0.005
        return "state"

    def run_pass(state, k):
        assert state == "state"
        clock.t += 0.01
        return ref + rng.normal(0, sigma, ref.shape), 1

    marks = C.budgets(0.64, 6)
    np.testing.assert_allclose(marks, [0.02, 0.04, 0.08, 0.16, 0.32, 0.64])
    snaps, used, interrupted, failure = C.run_progressive(setup, run_pass, marks, clock=clock)
    assert not interrupted and failure is None and len(snaps) == 6
    factor = truncated_mean_factor(h * w, np.random.default_rng(5))
    times = [s.time for s in snaps]
    assert times == sorted(times) and len(set(times)) == len(times) and times[-1] <= used
    for s, b in zip(snaps, marks):
        # the snapshot at the first pass that ends at or past its budget, setup included
        assert s.budget == b and b <= s.time < b + 0.01 + 1e-9
        assert s.passes == s.samples == int(np.ceil((b - 0.005) / 0.01))
        assert s.time == pytest.approx(0.005 + 0.01 * s.passes)
        expected = sigma ** 2 / s.passes / (c * c + C.EPSILON) * factor
        assert C.relmse(s.image, ref) == pytest.approx(expected, rel=6 * np.sqrt(2 / 3 / (h * w)))


def test_progressive_engine_weights_passes_and_keeps_work_at_an_interrupt():
    clock = FakeClock()

    def run_pass(state, k):
        clock.t += 0.1
        if k == 5:
            raise KeyboardInterrupt  # Ctrl-C inside pass 5: that pass is no sample
        return np.full((2, 2, 3), float(k)), k + 1  # weights 1, 2, 3, ...

    snaps, used, interrupted, failure = C.run_progressive(lambda: None, run_pass, [0.25, 10.0], clock=clock)
    assert interrupted and failure is None and [s.budget for s in snaps] == [0.25, None]
    assert snaps[0].passes == 3 and snaps[0].samples == 6
    np.testing.assert_allclose(snaps[0].image, (0 * 1 + 1 * 2 + 2 * 3) / 6)
    assert snaps[1].passes == 5 and snaps[1].samples == 15
    np.testing.assert_allclose(snaps[1].image, sum(k * (k + 1) for k in range(5)) / 15)
    assert used == pytest.approx(0.6)

    stopped = []
    snaps, _, interrupted, _ = C.run_progressive(lambda: None, lambda s, k: (stopped.append(k) or np.zeros((1, 1, 3)), 1),
                                              [1e9], stop=lambda: len(stopped) >= 3)
    assert interrupted and stopped == [0, 1, 2] and snaps[-1].passes == 2  # the third pass ended after the stop


def test_a_failing_method_is_a_line_not_an_exception():
    """A renderer error, or a pass with NaN pixels, ends that method's run with one line and keeps
    its snapshots so far (the other methods' results must survive one method's fault)."""
    clock = FakeClock()

    def run_pass(state, k):
        clock.t += 0.1
        if k == 3:
            raise RuntimeError("the integrator\nbroke")
        return np.ones((2, 2, 3)), 1

    snaps, _, interrupted, failure = C.run_progressive(lambda: None, run_pass, [0.15, 10.0], clock=clock)
    assert not interrupted and failure == "RuntimeError: the integrator broke"
    assert [(s.budget, s.passes) for s in snaps] == [(0.15, 2), (None, 3)]
    nan = np.ones((2, 2, 3))
    nan[1, 1, 2] = np.nan
    _, _, _, failure = C.run_progressive(lambda: None, lambda st, k: (nan, 1), [1.0])
    assert failure == "pass 0 has 1 NaN or inf pixels"


def test_budgets_are_geometric_and_validated():
    b = C.budgets(10.0, 5)
    assert b[-1] == 10.0 and b[0] == pytest.approx(10 / 32)
    np.testing.assert_allclose(np.diff(np.log(b)), np.log(32) / 4)
    for bad in ((0.0, 6), (-1.0, 6), (np.nan, 6), (1.0, 1), (1.0, 11)):
        with pytest.raises(ValueError):
            C.budgets(*bad)


# --- methods --------------------------------------------------------------------------------

RENDER_PARAMETERS = inspect.signature(Renderer.render).parameters
NEW_METHODS = {"newton": "solver", "pt": "caustics", "mnee": "caustics", "sms": "caustics", "sms-biased": "caustics"}


def test_method_table():
    assert list(C.METHODS) == ["specpoly", "specpoly-splat", "newton", "pt", "mnee", "sms", "sms-biased", "mitsuba-ptracer"]
    assert C.METHODS["specpoly-splat"].keywords == {"caustics": "solver", "splat_samples": 1 << 16}
    assert C.METHODS["specpoly"].keywords == {"caustics": "solver"}
    assert C.METHODS["newton"].keywords == {"caustics": "solver", "solver": "newton", "pruning": "hierarchy"}
    for name in ("pt", "mnee", "sms", "sms-biased"):
        assert C.METHODS[name].keywords == {"caustics": name}
    assert C.METHODS["mitsuba-ptracer"].light_tracer and not C.METHODS["specpoly"].light_tracer
    with pytest.raises(ValueError, match="unknown method 'foo'; choose from: specpoly, specpoly-splat, newton, pt"):
        C.check_methods("specpoly,foo")
    assert [m.name for m in C.check_methods("pt, specpoly,pt")] == ["pt", "specpoly"]


def test_specpoly_pass_keywords_in_this_build():
    kw = C.pass_keywords(C.METHODS["specpoly"])
    if "jitter" in RENDER_PARAMETERS:
        assert kw["spp"] == 1 and kw["jitter"] is True
    else:  # jittered pixel positions from 2 samples on
        assert kw == {"spp": 2}
    assert kw.get("caustics", "solver") == "solver"


@pytest.mark.parametrize("name", sorted(NEW_METHODS))
def test_new_method_renders_or_is_refused_in_one_line(name, tmp_path):
    """Where this build's Renderer.render has the method's keyword, a tiny comparison runs it; where
    it lacks it, the method is refused with one line that names it."""
    keyword = NEW_METHODS[name]
    sc = C.with_sphere_lights(S.builtin("plane", 8, 16, 12), 0.02)
    if keyword not in RENDER_PARAMETERS:
        with pytest.raises(C.MethodUnavailable, match=f"method '{name}' needs Renderer.render\\({keyword}=") as exc:
            C.check_available(C.METHODS[name])
        assert "\n" not in str(exc.value)
        pytest.skip(f"Renderer.render has no {keyword!r} keyword in this build (the C++ {name} is not merged)")
    result = C.compare(sc, 0.3, [name], reference=np.ones((12, 16, 3)), budget_count=2, threads=1)
    assert result.runs[0].final.passes >= 1 and np.isfinite(result.runs[0].final.image).all()


# --- lights ---------------------------------------------------------------------------------

def test_sphere_lights_keep_the_power():
    """The formula (pi r^2 L = I), and a render: the floor's direct light under a sphere light of
    radius 0.02 (sampled, 32 points per pixel) is the point light's, pixel by pixel: a point that
    sees the whole sphere gets E = pi L r^2 cos / d^2 from it exactly, the point light's I cos / d^2."""
    sc = S.builtin("plane", 8, 32, 24)
    sp = C.with_sphere_lights(sc, 0.02)
    (light,) = sp.lights
    assert isinstance(light, S.SphereLight) and light.radius == 0.02
    np.testing.assert_allclose(np.pi * 0.02 ** 2 * np.asarray(light.radiance), sc.lights[0].intensity, rtol=1e-15)
    np.testing.assert_array_equal(light.center, sc.lights[0].position)
    a, _ = Renderer(sc).render(spp=2, chains=[], threads=1, glints=False)
    b, _ = Renderer(sp).render(spp=2, chains=[], threads=1, light_samples=16, glints=False)
    lit = C.first_hit_diffuse(sc) & (a.sum(-1) > 0)
    ratio = b[lit].sum(-1) / a[lit].sum(-1)
    assert lit.sum() > 300 and abs(np.median(ratio) - 1) < 0.01
    assert isinstance(C.with_sphere_lights(sc, 0.0).lights[0], S.PointLight)


def test_sphere_light_radius_default_and_limits():
    sc = S.builtin("plane", 8, 32, 24)
    gold = np.concatenate([m.positions for m in sc.meshes if m.specular])
    expected = 0.01 * np.linalg.norm(gold.max(0) - gold.min(0))
    assert C.default_light_radius(sc) == pytest.approx(expected)  # the gold sheet's 1.6 x 1.6: ~0.0226
    with pytest.raises(S.SceneError, match="would touch a mesh"):
        C.with_sphere_lights(sc, 0.5)  # the light is 0.35 below the gold, 0.45 above the floor
    with pytest.raises(S.SceneError, match=">= 0"):
        C.with_sphere_lights(sc, -1.0)


def test_light_tracer_mask_leaves_out_specular_surfaces_and_area_lights():
    sc = S.builtin("plane", 8, 32, 24)
    diffuse = C.first_hit_diffuse(sc)
    assert C.light_tracer_mask(sc).sum() < diffuse.sum()
    assert not (C.light_tracer_mask(sc) & ~diffuse).any()
    # a sphere light in front of the camera's centre ray hides the pixels around the centre
    o, t = np.asarray(sc.camera.origin, float), np.asarray(sc.camera.target, float)
    lit = S.Scene(sc.meshes, sc.lights + [S.SphereLight(o + 0.3 * (t - o), 0.1)], sc.camera, sc.name, sc.chains)
    seen = C.sees_area_light(lit)
    assert seen[12, 16] and not seen[0, 0] and not C.light_tracer_mask(lit)[12, 16]


# --- the reference ------------------------------------------------------------------------------

def test_reference_cache_round_trip(tmp_path, monkeypatch):
    sc = S.builtin("plane", 8, 16, 12)
    ref, (a, b), info = C.render_reference(sc, passes=4, threads=1, cache_dir=str(tmp_path))
    assert info["source"] == "rendered" and np.allclose(ref, 0.5 * (a + b)) and not np.array_equal(a, b)
    entries = os.listdir(tmp_path)
    assert len(entries) == 1 and entries[0].startswith("plane-16x12-")  # no temporary left behind
    assert sorted(os.listdir(tmp_path / entries[0])) == ["a.exr", "b.exr", "key.json"]

    def no_render(*args, **kwargs):
        raise AssertionError("a cached reference was rendered again")

    monkeypatch.setattr(C, "_renderer_runner", no_render)
    ref2, (a2, b2), info2 = C.render_reference(sc, passes=4, threads=1, cache_dir=str(tmp_path))
    assert info2["source"] == "cache" and info2["path"] == str(tmp_path / entries[0])
    np.testing.assert_array_equal(ref2, ref)
    np.testing.assert_array_equal(a2, a)
    # another key: other passes, another light radius
    assert C.reference_key(sc, 6, 1)[0] != entries[0]
    assert C.reference_key(C.with_sphere_lights(sc, 0.01), 4, 1)[0] != entries[0]
    with pytest.raises(ValueError, match="even"):
        C.render_reference(sc, passes=3, cache_dir=None)


def test_reference_is_not_the_methods_samples():
    """The reference's seeds are disjoint from the methods': a specpoly pass k and reference pass
    k differ (else specpoly would be scored against its own samples)."""
    sc = S.builtin("plane", 8, 16, 12)
    setup, run_pass = C._renderer_runner(sc, C.pass_keywords(C.METHODS["specpoly"]), 1, 1)
    rsetup, rpass = C._renderer_runner(sc, C.pass_keywords(C.METHODS["specpoly"]), 1, 1, seed0=C.REFERENCE_SEED)
    assert not np.array_equal(run_pass(setup(), 0)[0], rpass(rsetup(), 0)[0])


# --- the command line ---------------------------------------------------------------------------

def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "specpoly", *args], capture_output=True, text=True, timeout=120)


def test_cli_compare_end_to_end(tmp_path):
    out = tmp_path / "out"
    p = run_cli("compare", "plane", "--time", "1", "--methods", "specpoly", "--size", "48x36", "-o", str(out),
                "--threads", "1", "--reference-passes", "4", "--cache", str(tmp_path / "cache"), "--quiet")
    assert p.returncode == 0, p.stderr
    for f in ("figure.png", "convergence.png", "results.json", "table.md", "report.html", "images/specpoly.png",
              "images/reference.png", "images/specpoly-error.png", "images/specpoly-crop1.png", "images/reference.exr"):
        assert (out / f).is_file(), f
    data = json.loads((out / "results.json").read_text())
    assert data["config"]["size"] == [48, 36] and data["config"]["time"] == 1.0 and data["commit"]
    assert data["machine"]["cores"] and data["reference"]["source"] == "rendered"
    assert data["config"]["light_radius"] == pytest.approx(C.default_light_radius(S.builtin("plane", None, 48, 36)))
    (m,) = data["methods"]
    assert m["name"] == "specpoly" and m["status"] == "ok" and len(m["snapshots"]) == 6
    times = [s["time"] for s in m["snapshots"]]
    assert times == sorted(times) and times[-1] <= m["seconds"] and times[-1] >= 1.0
    assert [s["budget"] for s in m["snapshots"]] == pytest.approx(C.budgets(1.0, 6))
    last = m["snapshots"][-1]
    assert m["relmse"] == last["errors"]["all"]["relmse"] > 0 and last["errors"]["light_tracer"]["mse"] > 0
    assert m["ratio_to_specpoly"] == 1.0
    table = (out / "table.md").read_text()
    assert "| specpoly | all pixels |" in table and f"{m['relmse']:.3g}" in table
    assert "specpoly" in p.stdout and "report.html" in p.stdout

    # the same scene against that reference file, with the light tracer and point lights kept
    out2 = tmp_path / "out2"
    p = run_cli("compare", "plane", "--time", "0.5", "--methods", "mitsuba-ptracer", "--size", "48x36",
                "--reference", str(out / "images" / "reference.exr"), "--light-radius", "0", "--budgets", "3",
                "-o", str(out2), "--threads", "1", "--quiet")
    assert p.returncode == 0, p.stderr
    data = json.loads((out2 / "results.json").read_text())
    (m,) = data["methods"]
    assert m["region"] == "light_tracer" and len(m["snapshots"]) == 3 and m["passes"] > 1
    assert data["reference"]["source"] == "file" and data["config"]["lights"][0]["type"] == "PointLight"


def test_a_scene_without_a_diffuse_surface_scores_the_light_tracer_on_every_pixel(tmp_path):
    """foil is glints alone (no receiver): no pixel sees a diffuse surface first, so there is no
    light-tracer region; Mitsuba's ptracer, which cannot reach a pinhole camera through the
    foil, is scored on every pixel against specpoly's glints, and its image is black."""
    out = tmp_path / "foil"
    p = run_cli("compare", "foil", "--time", "0.5", "--methods", "specpoly,mitsuba-ptracer", "--size", "32x32",
                "--triangles", "2000", "--light-radius", "0", "--reference-passes", "2", "--budgets", "2",
                "--cache", str(tmp_path / "cache"), "-o", str(out), "--threads", "1", "--quiet")
    assert p.returncode == 0, p.stderr
    data = json.loads((out / "results.json").read_text())
    assert set(data["regions"]) == {"all"}
    sp, mt = data["methods"]
    assert mt["region"] == "all" and "scored on all pixels" in " ".join(mt["notes"])
    assert sp["relmse"] < 0.5 * mt["relmse"] and mt["mse"] > 0


def one_line_error(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("specpoly: error: ") and err.count("\n") == 1, err
    return err


def test_cli_compare_bad_arguments_give_one_line(capsys, tmp_path):
    base = ["compare", "plane", "--size", "16x12", "-o", str(tmp_path / "o")]
    assert "seconds > 0" in one_line_error(capsys, *base, "--time", "0")
    assert "seconds > 0" in one_line_error(capsys, *base, "--time", "-2")
    assert "seconds > 0" in one_line_error(capsys, *base, "--time", "nan")
    assert "--time" in one_line_error(capsys, "compare", "plane")
    err = one_line_error(capsys, *base, "--time", "1", "--methods", "specpoly,foo")
    assert "unknown method 'foo'" in err and "mitsuba-ptracer" in err
    assert "2..10" in one_line_error(capsys, *base, "--time", "1", "--budgets", "1")
    assert "2..10" in one_line_error(capsys, *base, "--time", "1", "--budgets", "11")
    assert "length >= 0" in one_line_error(capsys, *base, "--time", "1", "--light-radius", "-1")
    assert "would touch a mesh" in one_line_error(capsys, *base, "--time", "1", "--light-radius", "0.5")
    assert "no such file" in one_line_error(capsys, *base, "--time", "1", "--reference", str(tmp_path / "none.exr"))
    from specpoly.imageio import write_exr

    write_exr(str(tmp_path / "small.exr"), np.zeros((4, 5, 3)))
    assert "5x4" in one_line_error(capsys, *base, "--time", "1", "--reference", str(tmp_path / "small.exr"))
    (tmp_path / "junk.exr").write_text("not an image")
    assert "not a readable" in one_line_error(capsys, *base, "--time", "1", "--reference", str(tmp_path / "junk.exr"))
    assert "even" in one_line_error(capsys, *base, "--time", "1", "--reference-passes", "3")
    for name, keyword in NEW_METHODS.items():
        if keyword not in RENDER_PARAMETERS:
            err = one_line_error(capsys, *base, "--time", "1", "--methods", f"specpoly,{name}")
            assert f"'{name}'" in err and keyword in err
    assert not (tmp_path / "o").exists()  # nothing written before the arguments are good


def test_cli_compare_ctrl_c_writes_the_finished_work(tmp_path):
    """SIGINT (here to a process that started with it ignored, as a shell's background job does,
    where Mitsuba would still answer it) stops the run within a pass and writes what finished:
    specpoly's snapshots so far and one of the passes since, the light tracer not run."""
    import signal
    import threading
    import time

    from specpoly.imageio import write_exr

    write_exr(str(tmp_path / "ref.exr"), np.ones((36, 48, 3)))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "specpoly", "compare", "plane", "--time", "60", "--methods",
                             "specpoly,mitsuba-ptracer", "--size", "48x36", "-o", str(out), "--threads", "1",
                             "--reference", str(tmp_path / "ref.exr")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    while not any("specpoly: running" in line for line in lines) and time.monotonic() < deadline:
        time.sleep(0.05)  # until specpoly's run has started (after the imports, however slow)
    time.sleep(3.0)  # a few passes (0.1 s each here)
    proc.send_signal(signal.SIGINT)
    t = time.monotonic()
    proc.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(lines)
    assert proc.returncode == 130 and "interrupted" in err, err
    assert time.monotonic() - t < 20  # within a pass, and the outputs written
    data = json.loads((out / "results.json").read_text())
    assert data["interrupted"]
    first, second = data["methods"]
    assert first["status"] == "interrupted" and first["snapshots"][-1]["budget"] is None
    assert first["passes"] >= 1 and first["snapshots"][-1]["time"] < 60
    assert second["status"] == "not run" and second["snapshots"] == []
    assert (out / "report.html").is_file() and (out / "figure.png").is_file()
