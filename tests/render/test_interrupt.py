"""Ctrl-C in a slow render answers at once and keeps every finished row: in the command line (a
child process sent SIGINT) and in the Python API, inside a band of rows and between bands.

The scene is the slab (a TT caustic through two wavy glass faces) at 64x32: every row sees the lit
floor, so a finished row is never all zero, and one row costs a fraction of a second while the
whole render takes far longer than any wait here. The waits for "some rows are finished" are
measured in CPU time, not wall time, so that a loaded machine only makes them longer."""

import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from helpers import sigint_as_python_expects
from specpoly import _core
from specpoly import scene as S
from specpoly.render import Renderer

SCENE, TRIANGLES, W, H = "slab", 8, 64, 32
CHAINS, MAX_DELTA, SEED, LIGHT_SAMPLES = ["TT"], 4, 0, 1  # the CLI's defaults for the slab

posix = pytest.mark.skipif(not hasattr(signal, "SIGUSR1"), reason="POSIX signals")


def _cfg(spp, chains=CHAINS):
    """The core's render config of these tests (beams, the CLI's defaults for the slab)."""
    cfg = _core.render.RenderConfig()
    cfg.spp, cfg.chains, cfg.max_delta, cfg.seed, cfg.light_samples = spp, chains, MAX_DELTA, SEED, LIGHT_SAMPLES
    return cfg


def _row(r, y, spp):
    """Row y rendered alone, uninterrupted (the reference for a finished row)."""
    img, st, done = r.render_region(0, y, W, y + 1, _cfg(spp), 1)
    assert done.tolist() == [True] and not st["interrupted"]
    return img[0]


def _first_rows(r, spp):
    """The first row of each of two threads (rows 0 and 1), and the most CPU time one took."""
    rows, cost = {}, 0.0
    for y in (0, 1):
        c = time.process_time()  # the whole process: the render's threads included
        rows[y] = _row(r, y, spp)
        cost = max(cost, time.process_time() - c)
    return rows, cost


def _assert_rows_lit(r, spp):
    """Every row has direct light at these samples (a lower bound of its radiance: the jitter does
    not depend on the chains), so an all-zero row of the output is an unfinished one."""
    direct, _, _ = r.render_region(0, 0, W, H, _cfg(spp, []), 0)
    assert (direct.max(axis=(1, 2)) > 0).all()


def _cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()  # after "pid (name)": state is field 3
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


@posix
def test_cli_ctrl_c_stops_at_once_and_writes_every_finished_row(tmp_path):
    from specpoly.imageio import read_exr

    spp = 24
    r = Renderer(S.builtin(SCENE, TRIANGLES, W, H))._r
    _assert_rows_lit(r, spp)
    reference, cost = _first_rows(r, spp)
    exr = tmp_path / "slab.exr"
    proc = subprocess.Popen([sys.executable, "-m", "specpoly", "render", SCENE, "-o", str(exr), "--size", f"{W}x{H}",
                             "--triangles", str(TRIANGLES), "--spp", str(spp), "--threads", "2", "--splat", "0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=sigint_as_python_expects)
    chunks = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(lambda: os.read(proc.stderr.fileno(), 4096), b"")),
                              daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60
        # the progress bar appears once the scene is built and the render starts
        while b"render slab" not in b"".join(chunks) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        # Each thread's first row takes at most `cost` of CPU time; once the two have spent twice
        # that each, at least one row is finished (if the scheduler favoured one thread, that one).
        per_proc = os.path.exists(f"/proc/{proc.pid}/stat")
        start = _cpu_seconds(proc.pid) if per_proc else time.monotonic()
        while proc.poll() is None and time.monotonic() < deadline:
            spent = _cpu_seconds(proc.pid) - start if per_proc else time.monotonic() - start
            if spent >= 2 * 2 * cost:
                break
            time.sleep(0.02)
        assert proc.poll() is None, b"".join(chunks).decode(errors="replace")
        signalled = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        answered = time.monotonic() - signalled
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(5)
    err = b"".join(chunks).decode(errors="replace")
    m = re.search(r"specpoly: interrupted: wrote (.+) and (.+) with (\d+) of (\d+) rows finished", err)
    print(f"\nCLI: exited {answered:.3f} s after SIGINT with {m and m.group(2)} rows (a first row: {cost:.2f} s CPU)")
    assert answered < 2.0, err
    assert proc.returncode == 130, err
    assert m and m.group(1) == str(exr) and m.group(2) == str(tmp_path / "slab.png") and int(m.group(4)) == H, err
    finished = int(m.group(3))
    img = read_exr(str(exr))
    assert img.shape == (H, W, 3) and (tmp_path / "slab.png").exists()
    lit = ~np.isnan(img).all(axis=(1, 2))  # unfinished rows are NaN, every pixel of them
    assert 1 <= finished < H and lit.sum() == finished, err
    assert np.isnan(img[~lit]).all() and np.isfinite(img[lit]).all()
    for y in np.flatnonzero(lit):
        ref = reference[y] if y in reference else _row(r, y, spp)
        np.testing.assert_array_equal(img[y], ref.astype(np.float32), err_msg=f"row {y}")


class _ArmedHandler:
    """A handler for `signum` that raises `exc` only while armed (so a late signal cannot escape)."""

    def __init__(self, signum, exc):
        self.signum, self.exc, self.armed, self.at = signum, exc, False, None

    def __call__(self, signum, frame):
        if self.armed:
            self.armed = False
            raise self.exc

    def __enter__(self):
        self.old = signal.signal(self.signum, self)
        self.armed = True
        return self

    def __exit__(self, *exc):
        self.armed = False
        signal.signal(self.signum, self.old)

    def fire_after_cpu(self, seconds):
        """From another thread: sends the signal once the process has spent `seconds` of CPU time."""
        def run():
            start = time.process_time()
            while self.armed and time.process_time() - start < seconds:
                time.sleep(0.01)
            if self.armed:
                self.at = time.monotonic()
                os.kill(os.getpid(), self.signum)
        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        return thread


@posix
def test_ctrl_c_inside_a_band_keeps_its_finished_rows():
    spp = 4
    r = Renderer(S.builtin(SCENE, TRIANGLES, W, H))
    _assert_rows_lit(r._r, spp)
    reference, cost = _first_rows(r._r, spp)
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(2 * 2 * cost)
        image, stats = r.render(spp=spp, chains=CHAINS, threads=2, band=H)  # one band: the whole image
        returned = time.monotonic()
    assert handler.at is not None and stats["interrupted"]
    print(f"\nAPI: returned {returned - handler.at:.3f} s after SIGINT with {stats['rows']} rows")
    assert returned - handler.at < 2.0
    finished = ~np.isnan(image).all(axis=(1, 2))
    assert 1 <= finished.sum() < H and stats["rows"] == finished.sum()
    assert np.isnan(image[~finished]).all() and np.isfinite(image[finished]).all()
    for y in np.flatnonzero(finished):
        np.testing.assert_array_equal(image[y], reference[y] if y in reference else _row(r._r, y, spp))


@posix
def test_region_reports_its_finished_rows():
    """The low-level call: an uninterrupted region has every row done; an interrupted one flags
    exactly its complete rows and leaves the rest partial (unfinished pixels 0)."""
    spp = 4
    r = Renderer(S.builtin(SCENE, TRIANGLES, W, H))._r
    img, st, done = r.render_region(0, 3, W, 6, _cfg(spp), 2)
    assert img.shape == (3, W, 3) and done.dtype == np.bool_ and done.tolist() == [True] * 3
    assert st["interrupted"] is False
    reference, cost = _first_rows(r, spp)
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(2 * 2 * cost)
        img, st, done = r.render_region(0, 0, W, H, _cfg(spp), 2)
    assert st["interrupted"] is True and done.shape == (H,) and 1 <= done.sum() < H
    assert st["camera_rays"] < W * H * spp
    for y in np.flatnonzero(done):
        np.testing.assert_array_equal(img[y], reference[y] if y in reference else _row(r, y, spp))
    # an unfinished row was left where its thread stopped: its remaining pixels are 0
    assert ((img[~done].max(axis=2) == 0).sum(axis=1) > 0).all()


@posix
def test_other_signal_handler_exceptions_propagate():
    """Only KeyboardInterrupt becomes stats["interrupted"]; another exception raised by a signal
    handler during the render stops it and is raised."""
    spp = 4
    r = Renderer(S.builtin(SCENE, TRIANGLES, W, H))
    with _ArmedHandler(signal.SIGUSR1, RuntimeError("from the handler")) as handler:
        handler.fire_after_cpu(0.2)
        with pytest.raises(RuntimeError, match="from the handler"):
            r.render(spp=spp, chains=CHAINS, threads=2, band=H)
        raised = time.monotonic()
    assert raised - handler.at < 2.0


def test_keyboard_interrupt_between_bands_keeps_the_finished_bands():
    sc = S.builtin(SCENE, TRIANGLES, 16, 8)
    r = Renderer(sc)
    full, _ = r.render(chains=["T"], threads=2)
    calls = []

    def progress(rows):
        calls.append(rows)
        if len(calls) == 2:
            raise KeyboardInterrupt

    image, stats = r.render(chains=["T"], threads=2, band=3, progress=progress)
    assert calls == [3, 3] and stats["interrupted"] and stats["rows"] == 6
    np.testing.assert_array_equal(image[:6], full[:6])
    assert np.isnan(image[6:]).all()
    done, stats = r.render(chains=["T"], threads=2, band=3)
    assert not stats["interrupted"] and stats["rows"] == 8


@posix
def test_ctrl_c_while_the_splats_are_built_answers_at_once():
    """The splats are built before any row (2^30 light-side samples would take hours): Ctrl-C
    stops the build within a couple of seconds, no row is finished, and nothing of the
    cancelled build is kept (the same renderer then renders with splats as a fresh one does)."""
    sc = S.builtin(SCENE, TRIANGLES, 16, 8)
    r = Renderer(sc)
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(0.5)
        image, stats = r.render(chains=CHAINS, threads=2, splat_samples=1 << 30)
        returned = time.monotonic()
    assert handler.at is not None and stats["interrupted"]
    print(f"\nsplat build: returned {returned - handler.at:.3f} s after SIGINT")
    assert returned - handler.at < 2.0
    assert stats["rows"] == 0 and np.isnan(image).all()
    kw = dict(chains=CHAINS, threads=2, splat_samples=1 << 14, splat_min_count=1)
    again, st = r.render(**kw)
    fresh, _ = Renderer(sc).render(**kw)
    np.testing.assert_array_equal(again, fresh)
    assert st["splat_pixels"] > 0


@posix
def test_ctrl_c_while_the_beams_are_built_answers_at_once():
    """The light-side beams are built before any row (Spot as glass, TT: over 20 s on 2 cores):
    Ctrl-C stops the build within a couple of seconds, no row is finished, and the stage was
    named first (phase "prepare")."""
    from real_meshes import spot
    r = Renderer(spot(S.Dielectric(1.5), 8, 8))
    seen = []
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(1.0)
        image, stats = r.render(chains=["TT"], threads=2, glints=False, phase=seen.append)
        returned = time.monotonic()
    assert handler.at is not None and stats["interrupted"]
    print(f"\nbeam build: returned {returned - handler.at:.3f} s after SIGINT")
    assert returned - handler.at < 2.0
    assert stats["rows"] == 0 and np.isnan(image).all() and seen == ["prepare"]


@posix
def test_ctrl_c_during_the_glint_search_answers_at_once():
    """The glints are searched before any row (the foil's RR pairs take seconds of solver time
    after a short serial prune): Ctrl-C stops the search within a couple of seconds, no row is
    finished and no glint is kept; the same renderer then finds every glint a fresh one does."""
    sc = S.builtin("foil", 16928, 32, 32)
    r = Renderer(sc)
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(1.5)
        image, stats = r.render(chains=["R", "RR"], threads=2)
        returned = time.monotonic()
    assert handler.at is not None and stats["interrupted"]
    print(f"\nglint search: returned {returned - handler.at:.3f} s after SIGINT")
    assert returned - handler.at < 2.0
    assert stats["rows"] == 0 and np.isnan(image).all() and stats["glints"]["paths"] == 0
    _, g, st = r.glints(chains=["R"])
    _, fresh, _ = Renderer(sc).glints(chains=["R"])
    np.testing.assert_array_equal(g["value"], fresh["value"])


def _interrupted_glints(r, chains, cpu, label):
    """r.glints(chains) sent Ctrl-C after `cpu` seconds of CPU time: it answers within 2 s,
    interrupted, with no glint kept. Returns its stats."""
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        handler.fire_after_cpu(cpu)
        _, g, st = r.glints(chains=chains, threads=2)
        returned = time.monotonic()
    assert handler.at is not None and st["interrupted"] and len(g["value"]) == 0
    print(f"\n{label}: returned {returned - handler.at:.3f} s after SIGINT")
    assert returned - handler.at < 2.0
    return st


@posix
def test_ctrl_c_during_the_glint_prune_answers_at_once():
    """mirror-pair's RR pairs are pruned for seconds (the hierarchy's pair visit, shared by two
    threads): Ctrl-C there stops the visit too."""
    sc = S.builtin("mirror-pair", 20000, 32, 32)
    r = Renderer(sc)
    # the hierarchy and its pairs' bounds, built by a render that prunes with them (no diffuse
    # receiver: nothing else to do), so that the signal lands in the visit
    r.render(chains=["RR"], pruning="hierarchy", glints=False)
    _interrupted_glints(r, ["RR"], 0.5, "glint prune")


@posix
def test_ctrl_c_while_the_pairs_bounds_are_built_answers_at_once():
    """The hierarchy's bounds for nearby triangle pairs are built once per renderer before a
    render's first RR prune with the hierarchy, on one thread (2.5 s on the default foil, 8.9 s
    at 200k triangles): Ctrl-C stops that build (no row finished), and nothing of it is kept: the
    next such render builds them whole, so that the glint search (which does not build them, but
    uses them once built) then meets the same candidates, and finds the same glints, as on a
    renderer that built them uninterrupted (bounds kept in part would exclude fewer)."""
    sc = S.builtin("foil", 16928, 32, 32)
    r = Renderer(sc)
    with _ArmedHandler(signal.SIGINT, KeyboardInterrupt()) as handler:
        def phase(name):
            if name == "prepare":  # the stage that builds them (seconds), before any row
                handler.fire_after_cpu(0.3)
        image, stats = r.render(chains=["RR"], pruning="hierarchy", glints=False, threads=2, phase=phase)
        returned = time.monotonic()
    assert handler.at is not None and stats["interrupted"] and returned - handler.at < 2.0
    assert stats["rows"] == 0 and np.isnan(image).all()
    whole = Renderer(sc)
    for renderer in (r, whole):
        renderer.render(chains=["RR"], pruning="hierarchy", glints=False, threads=2)
    _, again, st = r.glints(chains=["RR"], threads=2)
    _, fresh, sf = whole.glints(chains=["RR"], threads=2)
    assert not st["interrupted"] and len(fresh["value"]) > 0
    assert st["candidates"] == sf["candidates"]
    np.testing.assert_array_equal(again["faces"], fresh["faces"])
    np.testing.assert_array_equal(again["value"], fresh["value"])
