"""Property-based fuzzing (hypothesis) of what reaches the library as files and command lines:
Mitsuba 3 scene files with bytes flipped, deleted or cut and with numbers, plugin names and
parameters replaced (XML and binary PLY); JSON case files with fields of the wrong type, shape or
value and corrupted bytes; command lines built from the CLI's options with mistyped values. A
scene file loads and renders or raises a one-line SceneError; the CLI exits 0, or 2 with one
line `specpoly: error: ...`; nothing else escapes. The tables of inputs and the checks are in
fuzz_cases.py (shared with benchmarks/fuzz_long.py); the example count is SPECPOLY_FUZZ_EXAMPLES
(default 150 per test)."""

import json
import os
import tempfile

import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("mitsuba")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fuzz_cases as F  # noqa: E402
from specpoly.examples import EXAMPLES  # noqa: E402

EXAMPLES_N = int(os.environ.get("SPECPOLY_FUZZ_EXAMPLES", "150"))
SETTINGS = settings(max_examples=EXAMPLES_N, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

byte_ops = st.lists(st.tuples(st.integers(0, 3), st.floats(0, 1, exclude_max=True), st.integers(0, 255),
                              st.integers(1, 64)), max_size=6)
index = st.integers(0, 10_000)
OUTCOMES = {}


def _count(outcome):
    OUTCOMES[outcome] = OUTCOMES.get(outcome, 0) + 1


@SETTINGS
@given(scene=index, target=st.integers(0, 2), bops=byte_ops,
       xops=st.lists(st.tuples(st.integers(0, 3), index, index), max_size=4))
def test_corrupted_scene_files(scene, target, bops, xops):
    """A corrupted copy of an exported built-in scene: loads, validates and renders, or raises
    a one-line SceneError."""
    with tempfile.TemporaryDirectory() as d:
        _count(F.load_and_render(F.corrupt_scene(scene, target, bops, xops, d)))


@SETTINGS
@given(example=st.sampled_from(sorted(EXAMPLES)), ops=st.lists(st.tuples(index, index, index), max_size=4),
       bops=byte_ops, method=st.sampled_from(["polynomial", "newton"]))
def test_corrupted_case_files(example, ops, bops, method):
    """`specpoly solve FILE.json` on a corrupted case: its paths as JSON (each admissible), or
    status 2 with one line."""
    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "case.json"), "wb") as fh:
            fh.write(F.case_text(example, ops, bops))
        rc, out, err = F.run_cli(["solve", "case.json", "--method", method], d)
    F.check_cli(rc, out, err)
    if rc == 0:
        result = json.loads(out)
        assert result["count"] == len(result["paths"])
        assert all(p["residual"] <= 1e-9 for p in result["paths"])
        _count("solved")


@SETTINGS
@given(command=index, scene=index, output=index, options=st.lists(st.tuples(index, index), max_size=5),
       flags=st.lists(index, max_size=2))
def test_command_lines(command, scene, output, options, flags):
    """A command line of the CLI's own options with mistyped values: exit 0, or 2 with one line."""
    argv = F.argv_for(command, scene, output, options, flags)
    with tempfile.TemporaryDirectory() as d:
        rc, out, err = F.run_cli(argv, d)
    F.check_cli(rc, out, err)
    _count(f"cli {rc}")


def test_file_fuzz_reached_every_outcome():
    """The draws above produced scenes that render and scenes that fail, cases that solve, and
    command lines that run and that fail (runs after them)."""
    if not OUTCOMES:
        pytest.skip("run with the fuzz tests above")
    print("outcomes:", OUTCOMES)
    for outcome in ("error", "rendered", "solved", "cli 0", "cli 2"):
        assert OUTCOMES.get(outcome, 0) > 0, OUTCOMES
