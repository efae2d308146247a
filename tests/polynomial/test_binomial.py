"""One binomial table for the whole core: the Bernstein and root-isolation headers share it (two
different definitions of one class in one namespace would break the one-definition rule)."""

import os
import shutil
import subprocess

import pytest

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def test_bernstein_and_roots_headers_compile_together(tmp_path):
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
    if cxx is None:
        pytest.skip("no C++ compiler")
    src = tmp_path / "both.cpp"
    src.write_text('#include "specpoly/polynomial/bernstein.hpp"\n#include "specpoly/polynomial/roots.hpp"\n'
                   "static_assert(specpoly::detail::kBinomial.c[22][11] == 705432.0);\nint main() { return 0; }\n")
    out = subprocess.run([cxx, "-std=c++20", "-fsyntax-only", "-I", os.path.join(ROOT, "src"), str(src)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
