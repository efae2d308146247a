"""report.html in a real browser (headless Chromium): every image loads, and the toggle switches
the viewer between the methods and the reference (and to a method's error map). The report is
that of a comparison of fake images, written by the same function `specpoly compare` uses."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from specpoly import compare as C
from specpoly.compare_report import write_outputs

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")

# Runs after the page's own script, once every image has loaded or failed: reports each image's
# natural width, clicks each toggle button and then the error checkbox, and writes what the
# viewer showed into <pre id="test-results"> for --dump-dom to carry out.
PROBE = """
<pre id="test-results">pending</pre>
<script>
window.addEventListener("load", function () {
  var out = {images: [], clicks: []};
  document.querySelectorAll("img").forEach(function (img) {
    out.images.push({src: img.getAttribute("src"), width: img.naturalWidth, complete: img.complete});
  });
  var viewer = document.getElementById("viewer-image");
  out.initial = {method: viewer.dataset.method, src: viewer.getAttribute("src")};
  document.querySelectorAll("#toggle button").forEach(function (b) {
    b.click();
    out.clicks.push({method: b.dataset.method, expected: b.dataset.src, src: viewer.getAttribute("src"),
                     shown: viewer.dataset.method, pressed: b.getAttribute("aria-pressed")});
  });
  var first = document.querySelector("#toggle button[data-method='specpoly']");
  first.click();
  var box = document.getElementById("show-error");
  box.checked = true;
  box.dispatchEvent(new Event("change"));
  out.error = {src: viewer.getAttribute("src"), expected: first.dataset.errorSrc, view: viewer.dataset.view};
  document.getElementById("test-results").textContent = JSON.stringify(out);
});
</script>
"""


def fake_comparison(h=24, w=32):
    """Three methods' final images (the reference plus noise of three levels) at two budgets,
    scored like a real run; the mitsuba-ptracer run on the light tracer's region."""
    rng = np.random.default_rng(4)
    ys, xs = np.mgrid[0:h, 0:w]
    ref = np.stack([np.exp(-((xs - 10) ** 2 + (ys - 8) ** 2) / 20.0)] * 3, -1) + 0.1
    regions = {"all": np.ones((h, w), bool), "light_tracer": C.eroded(xs > 4)}
    runs = []
    for k, name in enumerate(["specpoly", "pt", "mitsuba-ptracer"]):
        run = C.MethodRun(name, "light_tracer" if name == "mitsuba-ptracer" else "all", status="ok", seconds=1.0)
        for t, passes in ((0.5, 4), (1.0, 8)):
            img = ref + rng.normal(0, 0.05 * (k + 1) / np.sqrt(passes), ref.shape)
            run.snapshots.append(C.Snapshot(t, t, passes, passes, img))
        runs.append(run)
    halves = (ref + rng.normal(0, 0.01, ref.shape), ref + rng.normal(0, 0.01, ref.shape))
    return C.score(C.Comparison("fake", w, h, 1.0, [0.5, 1.0], ref, regions, runs, reference_halves=halves,
                                reference_info={"source": "rendered", "passes": 64}, machine={"cpu": "test", "cores": 1}))


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"),
                    reason="no Chromium (CI installs it: .ci/run)")
def test_report_images_load_and_the_toggle_switches_the_viewer(tmp_path):
    assert CHROMIUM is not None, "CI must have Chromium (.ci/run installs Debian's)"
    out = tmp_path / "report"
    paths = write_outputs(str(out), fake_comparison())
    page = open(paths["report"], encoding="utf-8").read()
    assert page.count("</body>") == 1
    probe = out / "probe.html"  # beside the report, so that its relative image paths resolve alike
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    # the browser is no code of ours: without the sanitizer run's preloaded ASan runtime (.ci/sanitize)
    proc = subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom",
                           probe.as_uri()], capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in os.environ.items() if k != "LD_PRELOAD"})
    found = re.search(r'<pre id="test-results">(.*?)</pre>', proc.stdout, re.S)
    assert found and found.group(1) != "pending", proc.stderr[-2000:]
    res = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))

    srcs = {i["src"] for i in res["images"]}
    assert {"images/reference.png", "images/specpoly.png", "images/pt.png", "images/mitsuba-ptracer.png",
            "convergence.png", "figure.png", "images/specpoly-crop1.png", "images/pt-crop2.png",
            "images/mitsuba-ptracer-error.png"} <= srcs
    for img in res["images"]:
        assert img["complete"] and img["width"] > 0, img  # every <img> loaded
    assert res["initial"] == {"method": "reference", "src": "images/reference.png"}
    assert [c["method"] for c in res["clicks"]] == ["specpoly", "pt", "mitsuba-ptracer", "reference"]
    for c in res["clicks"]:
        assert c["src"] == c["expected"] == f"images/{c['method']}.png" and c["shown"] == c["method"], c
        assert c["pressed"] == "true"
    assert res["error"] == {"src": "images/specpoly-error.png", "expected": "images/specpoly-error.png",
                            "view": "error"}
