"""The outputs of a comparison (specpoly.compare.Comparison), all written atomically into one
directory:

    figure.png       rows: each method and the reference; columns: the image, two zoomed crops,
                     the per-pixel relative error in false colour (one scale for all)
    convergence.png  relMSE against time used, log-log, a line per method
    results.json     every number behind them (machine, commit, config, per method per budget)
    table.md         the final budget's numbers, a row per method
    report.html      a page of them: images side by side, the crops, a viewer that switches
                     between the methods and the reference, the table (images in images/)

Every image has one exposure, the reference's (its 99th percentile maps to 0.9), then clip and
the sRGB curve (imageio.tonemap).
"""

from __future__ import annotations

import html
import json
import os

import numpy as np

from .compare import EPSILON, METHODS, Comparison, pixel_errors, score
from .imageio import atomic_write, tonemap, write_exr

REGION_NAMES = {"all": "all pixels", "light_tracer": "diffuse-first, eroded"}
ERROR_DECADES = 4  # the false-colour scale spans this many powers of ten below its top


def exposure_of(reference) -> float:
    """The exposure every image gets: the reference's 99th percentile (of the pixels' largest
    channel) maps to 0.9, imageio.tonemap's rule."""
    img = np.nan_to_num(np.asarray(reference, float), nan=0.0, posinf=0.0)
    hi = float(np.percentile(img.max(-1), 99)) if img.size else 1.0
    return 0.9 / hi if hi > 0 else 1.0


def error_maps(result: Comparison) -> dict:
    """name -> (height, width) relative pixel error of the method's final image (NaN outside its
    region); "reference" -> the reference's own, (a - b)^2 / 4 over ref^2 + eps, with halves."""
    maps = {}
    for run in result.runs:
        if run.final is not None:
            e = pixel_errors(run.final.image, result.reference)
            e[~result.regions[run.region]] = np.nan
            maps[run.name] = e
    if result.reference_halves is not None:
        a, b = (np.asarray(x, float) for x in result.reference_halves)
        maps["reference"] = (((a - b) ** 2 / 4) / (result.reference ** 2 + EPSILON)).mean(-1)
    return maps


def error_scale(maps: dict) -> tuple:
    """(lo, hi) in log10 of the relative error: hi the 99.5th percentile over every method's map,
    lo ERROR_DECADES below."""
    values = np.concatenate([m[np.isfinite(m)].ravel() for m in maps.values()] or [np.zeros(1)])
    values = values[values > 0]
    hi = float(np.log10(np.percentile(values, 99.5))) if values.size else 0.0
    return hi - ERROR_DECADES, hi


def error_rgb(e, scale) -> np.ndarray:
    """A relative error map in false colour (inferno on log10, one scale for all), uint8 RGB;
    pixels outside the scored region (NaN) grey."""
    from matplotlib import colormaps

    lo, hi = scale
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (np.log10(np.maximum(e, 1e-300)) - lo) / (hi - lo)
    rgb = colormaps["inferno"](np.clip(np.nan_to_num(x, nan=0.0), 0, 1))[..., :3]
    rgb[~np.isfinite(e)] = 0.5
    return (rgb * 255 + 0.5).astype(np.uint8)


def _window_sums(a, s):
    """Sums of a over every s x s window: (h - s + 1, w - s + 1), [y, x] the window's corner."""
    c = np.pad(np.cumsum(np.cumsum(a, 0), 1), ((1, 0), (1, 0)))
    return c[s:, s:] - c[:-s, s:] - c[s:, :-s] + c[:-s, :-s]


def crop_size(width, height) -> int:
    return max(4, min(width, height) // 4)


def choose_crops(result: Comparison, maps=None) -> list:
    """Two square crops [{"x", "y", "size", "why"}]: where the reference has its most detail
    (the window with the largest summed gradient of the tone-mapped image: a caustic's bright
    edges and folds), and where the methods' errors are largest (their relative error maps, each
    clipped at its 99.9th percentile so that one firefly does not choose, summed), not overlapping
    the first by more than a quarter."""
    s = crop_size(result.width, result.height)
    lum = tonemap(result.reference, exposure_of(result.reference)).astype(float).mean(-1) / 255
    grad = np.zeros_like(lum)
    grad[:, 1:] += np.abs(np.diff(lum, axis=1))
    grad[1:, :] += np.abs(np.diff(lum, axis=0))
    detail = _window_sums(grad, s)
    y0, x0 = np.unravel_index(int(np.argmax(detail)), detail.shape)
    crops = [{"x": int(x0), "y": int(y0), "size": s, "why": "most detail in the reference"}]
    maps = error_maps(result) if maps is None else maps
    err = np.zeros_like(lum)
    for name, e in maps.items():
        if name == "reference":
            continue
        e = np.nan_to_num(e, nan=0.0)
        if e.max() > 0:
            err += np.minimum(e, np.percentile(e, 99.9))
    why = "largest error"
    if not err.any():
        err, why = grad, "second most detail in the reference"
    score_ = _window_sums(err, s)
    ys, xs = np.mgrid[0:score_.shape[0], 0:score_.shape[1]]
    overlap = np.maximum(0, s - np.abs(ys - y0)) * np.maximum(0, s - np.abs(xs - x0))
    score_ = np.where(overlap > s * s / 4, -np.inf, score_)
    if np.isfinite(score_).any():
        y1, x1 = np.unravel_index(int(np.argmax(score_)), score_.shape)
        crops.append({"x": int(x1), "y": int(y1), "size": s, "why": why})
    else:  # a film too small for two crops apart: the same one twice
        crops.append(dict(crops[0], why=why))
    return crops


def _cut(img, crop):
    return img[crop["y"]:crop["y"] + crop["size"], crop["x"]:crop["x"] + crop["size"]]


def _write_png(path, rgb):
    from PIL import Image

    atomic_write(path, lambda tmp: Image.fromarray(np.ascontiguousarray(rgb)).save(tmp, format="PNG"))


def _write_text(path, text):
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    atomic_write(path, write)


def _savefig(fig, path):
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight"))


def _rows(result: Comparison):
    """(name, image or None) per figure row: the methods in order, then the reference."""
    return [(run.name, run.final.image if run.final else None) for run in result.runs] + \
        [("reference", result.reference)]


def _final_error(run):
    return run.final.errors[run.region]["relmse"] if run.final is not None and run.final.errors else None


def write_figure(path, result: Comparison, crops, exposure, maps, scale) -> None:
    """figure.png: a row per method and the reference; columns image, crop 1, crop 2, error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    rows = _rows(result)
    aspect = result.height / result.width
    fig, axes = plt.subplots(len(rows), 4, figsize=(4 * 2.6, len(rows) * 2.6 * max(aspect, 0.6)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.0 / max(aspect, 1e-3), 1, 1, 1.0 / max(aspect, 1e-3)]})
    colours = ["#00e0ff", "#ff40ff"]
    for r, (name, img) in enumerate(rows):
        ax = axes[r]
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
        run = next((x for x in result.runs if x.name == name), None)
        label = name if run is None or _final_error(run) is None else f"{name}\nrelMSE {_final_error(run):.3g}"
        ax[0].set_ylabel(label, fontsize=8)
        if img is None:
            for a in ax:
                a.text(0.5, 0.5, "no pass finished", ha="center", va="center", fontsize=7, transform=a.transAxes)
            continue
        tm = tonemap(img, exposure)
        ax[0].imshow(tm, interpolation="nearest")
        for k, c in enumerate(crops):
            ax[0].add_patch(Rectangle((c["x"] - 0.5, c["y"] - 0.5), c["size"], c["size"], fill=False,
                                      edgecolor=colours[k], linewidth=1.2))
            ax[1 + k].imshow(_cut(tm, c), interpolation="nearest")
            for side in ax[1 + k].spines.values():
                side.set_edgecolor(colours[k])
        if name in maps:
            ax[3].imshow(error_rgb(maps[name], scale), interpolation="nearest")
            if name == "reference":  # not an error against itself: its noise, from its two halves
                ax[3].set_xlabel("its own noise, (a - b)^2 / 4", fontsize=7)
        else:
            ax[3].text(0.5, 0.5, "(no error estimate)", ha="center", va="center", fontsize=7,
                       transform=ax[3].transAxes)
    for k, title in enumerate(["image", "crop 1", "crop 2", f"relative error (log10 {scale[0]:.1f} to {scale[1]:.1f})"]):
        axes[0][k].set_title(title, fontsize=8)
    _savefig(fig, path)
    plt.close(fig)


def write_convergence(path, result: Comparison) -> None:
    """convergence.png: relMSE (each method on its region) against the time used, log-log, with
    the budgets as faint lines and the reference's own noise as a dashed one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for b in result.budgets:
        ax.axvline(b, color="0.9", linewidth=0.8, zorder=0)
    for run in result.runs:
        pts = [(s.time, s.errors[run.region]["relmse"]) for s in run.snapshots if s.errors]
        if pts:
            t, e = zip(*pts)
            label = run.name + ("" if run.region == "all" else f" ({REGION_NAMES[run.region]})")
            ax.plot(t, np.maximum(e, 1e-12), marker="o", markersize=3, label=label)
    noise = result.reference_noise().get("all")
    if noise:
        ax.axhline(noise, color="0.4", linestyle="--", linewidth=1, label="reference's own noise")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time used (s)")
    ax.set_ylabel(f"relMSE (eps {EPSILON:g}, top 0.1% dropped)")
    ax.set_title(f"{result.scene}, {result.width}x{result.height}: equal time", fontsize=9)
    ax.grid(True, which="both", color="0.85", linewidth=0.5)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    _savefig(fig, path)
    plt.close(fig)


def _ratios(result: Comparison) -> dict:
    """name -> its final relMSE over specpoly's on the same region (None without specpoly)."""
    base = next((r for r in result.runs if r.name == "specpoly" and r.final is not None), None)
    out = {}
    for run in result.runs:
        if base is None or run.final is None or not run.final.errors:
            out[run.name] = None
        else:
            b = base.final.errors[run.region]["relmse"]
            out[run.name] = run.final.errors[run.region]["relmse"] / b if b > 0 else None
    return out


def results_json(result: Comparison, crops=None, exposure=None, scale=None, files=None) -> dict:
    """Every number behind the outputs."""
    ratios = _ratios(result)
    noise = result.reference_noise()

    def snap(s):
        return {"budget": s.budget, "time": s.time, "passes": s.passes, "samples": s.samples,
                "errors": s.errors}

    return {
        "machine": result.machine, "commit": result.machine.get("commit"), "config": result.config,
        "interrupted": result.interrupted,
        "reference": {**{k: v for k, v in result.reference_info.items()}, "noise_relmse": noise},
        "regions": {r: {"pixels": int(m.sum()), "description": REGION_NAMES.get(r, r)} for r, m in result.regions.items()},
        "methods": [{"name": run.name, "description": METHODS[run.name].description if run.name in METHODS else "",
                     "region": run.region, "status": run.status, "notes": run.notes, "seconds": run.seconds,
                     "passes": run.final.passes if run.final else 0,
                     "relmse": _final_error(run),
                     "mse": run.final.errors[run.region]["mse"] if run.final and run.final.errors else None,
                     "ratio_to_specpoly": ratios[run.name], "snapshots": [snap(s) for s in run.snapshots]}
                    for run in result.runs],
        "crops": crops, "exposure": exposure, "error_scale_log10": list(scale) if scale else None, "files": files,
    }


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def table_markdown(result: Comparison) -> str:
    """The final budget per method: passes, time used, relMSE and MSE on its region, relMSE on
    the diffuse-first pixels (every method, like for like), the ratio to specpoly's relMSE."""
    ratios = _ratios(result)
    lines = [f"# {result.scene}, {result.width}x{result.height}, {result.seconds:g} s per method", "",
             "| method | scored on | passes | time used (s) | relMSE | MSE | relMSE diffuse-first | relMSE / specpoly's "
             "| notes |", "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for run in result.runs:
        f = run.final
        err = f.errors if f is not None and f.errors else {}
        notes = "; ".join(([] if run.status == "ok" else [run.status]) + run.notes)
        lines.append(f"| {run.name} | {REGION_NAMES[run.region]} | {f.passes if f else 0} | {run.seconds:.2f} | "
                     f"{_fmt(err.get(run.region, {}).get('relmse'))} | {_fmt(err.get(run.region, {}).get('mse'))} | "
                     f"{_fmt(err.get('light_tracer', {}).get('relmse'))} | {_fmt(ratios[run.name])} | {notes} |")
    info, noise = result.reference_info, result.reference_noise()
    if noise.get("all") is not None:
        own = f"its own relMSE {noise['all']:.3g} (all pixels)" + (
            f", {noise['light_tracer']:.3g} (diffuse-first)" if noise.get("light_tracer") is not None else "")
    else:
        own = "its own noise unknown"
    where = info.get("path") or info.get("file") or ""
    lines += ["", f"Reference: {info.get('source', 'given')}{', ' + str(info['passes']) + ' passes of specpoly' if 'passes' in info else ''}"
              f"{' (' + where + ')' if where else ''}; {own}. relMSE: per pixel (x - ref)^2 / (ref^2 + {EPSILON:g}) "
              "averaged over channels, the top 0.1% of pixels dropped (METHOD.md 7)."]
    if result.interrupted:
        lines.append("Interrupted: the numbers are those of the work finished before Ctrl-C.")
    return "\n".join(lines) + "\n"


_STYLE = """
body { font-family: sans-serif; margin: 1.5em; background: #fafafa; color: #222; }
img.px { image-rendering: pixelated; image-rendering: crisp-edges; }
#viewer-image { width: min(100%, 768px); border: 1px solid #888; }
#toggle button { margin: 0 0.3em 0.3em 0; padding: 0.3em 0.8em; }
#toggle button[aria-pressed="true"] { background: #246; color: #fff; }
.grid { display: flex; flex-wrap: wrap; gap: 0.8em; }
.grid figure { margin: 0; }
.grid img { width: 220px; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #bbb; padding: 0.25em 0.5em; }
td.num { text-align: right; }
#crops img { width: 128px; }
"""

_SCRIPT = """
(function () {
  var viewer = document.getElementById("viewer-image");
  var caption = document.getElementById("viewer-caption");
  var showError = document.getElementById("show-error");
  var buttons = Array.prototype.slice.call(document.querySelectorAll("#toggle button"));
  function show(method) {
    var b = buttons.filter(function (x) { return x.dataset.method === method; })[0];
    if (!b) { return false; }
    var error = showError.checked && b.dataset.errorSrc;
    viewer.src = error ? b.dataset.errorSrc : b.dataset.src;
    viewer.dataset.method = method;
    viewer.dataset.view = error ? "error" : "image";
    buttons.forEach(function (x) { x.setAttribute("aria-pressed", x === b ? "true" : "false"); });
    caption.textContent = b.dataset.caption + (error ? " (relative error)" : "");
    return true;
  }
  buttons.forEach(function (b) { b.addEventListener("click", function () { show(b.dataset.method); }); });
  showError.addEventListener("change", function () { show(viewer.dataset.method); });
  document.addEventListener("keydown", function (e) {
    var i = parseInt(e.key, 10);
    if (i >= 1 && i <= buttons.length) { show(buttons[i - 1].dataset.method); }
  });
  window.specpolyShow = show;
})();
"""


def write_report(outdir, result: Comparison, crops, exposure, maps, scale, table_md=None) -> str:
    """report.html and its images (images/NAME.png, NAME-error.png, NAME-crop1.png, ...);
    returns its path. Stable ids for tests: #viewer-image (data-method, data-view), #toggle
    buttons (data-method, data-src, data-error-src), #show-error, #side-by-side figures and
    #crops images (data-method, data-crop), #results-table rows (data-method)."""
    images = os.path.join(outdir, "images")
    os.makedirs(images, exist_ok=True)
    e = html.escape
    rows = _rows(result)
    files = {}
    for name, img in rows:
        if img is None:
            continue
        tm = tonemap(img, exposure)
        f = {"image": f"images/{name}.png"}
        _write_png(os.path.join(outdir, f["image"]), tm)
        for k, c in enumerate(crops):
            f[f"crop{k + 1}"] = f"images/{name}-crop{k + 1}.png"
            _write_png(os.path.join(outdir, f[f"crop{k + 1}"]), _cut(tm, c))
        if name in maps:
            f["error"] = f"images/{name}-error.png"
            _write_png(os.path.join(outdir, f["error"]), error_rgb(maps[name], scale))
        files[name] = f
    ratios = _ratios(result)
    runs = {run.name: run for run in result.runs}

    def caption(name):
        run = runs.get(name)
        if run is None:
            return "reference"
        err = _final_error(run)
        return f"{name}: {run.final.passes if run.final else 0} passes, {run.seconds:.2f} s" + \
            ("" if err is None else f", relMSE {err:.3g} ({REGION_NAMES[run.region]})")

    shown = [n for n, _ in rows if n in files]
    buttons = "".join(
        f'<button type="button" class="toggle" data-method="{e(n)}" data-src="{e(files[n]["image"])}" '
        f'data-error-src="{e(files[n].get("error", ""))}" data-caption="{e(caption(n))}" '
        f'aria-pressed="{"true" if n == "reference" else "false"}">{i + 1}. {e(n)}</button>'
        for i, n in enumerate(shown))
    side = "".join(f'<figure data-method="{e(n)}"><img class="px" src="{e(files[n]["image"])}" alt="{e(n)}">'
                   f'<figcaption>{e(caption(n))}</figcaption></figure>' for n in shown)
    crop_rows = "".join(
        f'<tr data-method="{e(n)}"><th>{e(n)}</th>' + "".join(
            f'<td><img class="px crop" data-method="{e(n)}" data-crop="{k + 1}" src="{e(files[n][f"crop{k + 1}"])}" '
            f'alt="{e(n)} crop {k + 1}"></td>' for k in range(len(crops))) +
        (f'<td><img class="px crop-error" data-method="{e(n)}" src="{e(files[n]["error"])}" alt="{e(n)} error">'
         + ("<br>its own noise" if n == "reference" else "") + "</td>"
         if "error" in files[n] else "<td></td>") + "</tr>" for n in shown)
    crop_head = "".join(f"<th>crop {k + 1}: {e(c['why'])} (x {c['x']}, y {c['y']}, {c['size']} px)</th>"
                        for k, c in enumerate(crops))
    result_rows = []
    for run in result.runs:
        f = run.final
        err = f.errors if f is not None and f.errors else {}
        cells = [run.name, REGION_NAMES[run.region], str(f.passes if f else 0), f"{run.seconds:.2f}",
                 _fmt(err.get(run.region, {}).get("relmse")), _fmt(err.get(run.region, {}).get("mse")),
                 _fmt(err.get("light_tracer", {}).get("relmse")), _fmt(ratios[run.name]),
                 "; ".join(([] if run.status == "ok" else [run.status]) + run.notes)]
        result_rows.append(f'<tr data-method="{e(run.name)}">' + "".join(
            f'<td{" class=num" if 2 <= i <= 7 else ""}>{e(c)}</td>' for i, c in enumerate(cells)) + "</tr>")
    noise = result.reference_noise()
    ref_line = (f"Reference: {e(str(result.reference_info.get('source', 'given')))}"
                + (f", {result.reference_info['passes']} passes of specpoly" if "passes" in result.reference_info else "")
                + (f"; its own relMSE {noise['all']:.3g} (all pixels)" if noise.get("all") is not None else ""))
    mach = result.machine
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>specpoly compare: {e(result.scene)}</title>
<style>{_STYLE}</style></head>
<body>
<h1>{e(result.scene)}, {result.width}x{result.height}: {result.seconds:g} s per method</h1>
<p id="summary">{e(mach.get("cpu") or "")}, {mach.get("cores")} cores, commit {e(str(mach.get("commit")))}.
Exposure {exposure:.4g} for every image (the reference's 99th percentile at 0.9), sRGB.
{ref_line}.{" <strong>Interrupted</strong>: the work finished before Ctrl-C." if result.interrupted else ""}</p>
<section id="viewer-section"><h2>Viewer</h2>
<div id="toggle" role="group" aria-label="image shown">{buttons}</div>
<label><input type="checkbox" id="show-error"> relative error (false colour, log10 {scale[0]:.1f} to {scale[1]:.1f})</label>
<div id="viewer"><img id="viewer-image" class="px" src="{e(files["reference"]["image"])}" data-method="reference"
 data-view="image" alt="the image shown"></div>
<p id="viewer-caption">reference</p></section>
<section id="side-by-side-section"><h2>Side by side</h2><div id="side-by-side" class="grid">{side}</div></section>
<section id="crops-section"><h2>Crops</h2><table id="crops"><tr><th></th>{crop_head}<th>relative error</th></tr>
{crop_rows}</table></section>
<section id="results"><h2>Results</h2><table id="results-table"><tr><th>method</th><th>scored on</th><th>passes</th>
<th>time used (s)</th><th>relMSE</th><th>MSE</th><th>relMSE diffuse-first</th><th>relMSE / specpoly's</th><th>notes</th></tr>
{"".join(result_rows)}</table>
<p>relMSE: per pixel (x - ref)^2 / (ref^2 + {EPSILON:g}) averaged over channels, the top 0.1% of pixels dropped
(METHOD.md 7); a light tracer is scored on the pixels whose camera ray meets a diffuse surface first, eroded by one.
All numbers: <a href="results.json">results.json</a>, <a href="table.md">table.md</a>.</p></section>
<section id="convergence-section"><h2>Convergence</h2><img id="convergence" src="convergence.png" alt="relMSE against time"></section>
<section id="figure-section"><h2>Figure</h2><img id="figure" src="figure.png" alt="the comparison figure" style="max-width:100%"></section>
<script>{_SCRIPT}</script>
</body></html>
"""
    path = os.path.join(outdir, "report.html")
    _write_text(path, page)
    return path


def write_outputs(outdir, result: Comparison) -> dict:
    """Writes every output into `outdir` (created if missing); returns name -> path. The EXRs of
    the final images go beside their PNGs (images/NAME.exr)."""
    os.makedirs(outdir, exist_ok=True)
    if any(s.errors == {} for run in result.runs for s in run.snapshots):
        score(result)
    exposure = exposure_of(result.reference)
    maps = error_maps(result)
    scale = error_scale(maps)
    crops = choose_crops(result, maps)
    paths = {"figure": os.path.join(outdir, "figure.png"), "convergence": os.path.join(outdir, "convergence.png"),
             "json": os.path.join(outdir, "results.json"), "table": os.path.join(outdir, "table.md")}
    write_figure(paths["figure"], result, crops, exposure, maps, scale)
    write_convergence(paths["convergence"], result)
    os.makedirs(os.path.join(outdir, "images"), exist_ok=True)
    for name, img in _rows(result):
        if img is not None:
            write_exr(os.path.join(outdir, "images", f"{name}.exr"), img)
    table = table_markdown(result)
    _write_text(paths["table"], table)
    paths["report"] = write_report(outdir, result, crops, exposure, maps, scale)
    rel = {k: os.path.relpath(v, outdir) for k, v in paths.items()}
    data = results_json(result, crops, exposure, scale, rel)
    _write_text(paths["json"], json.dumps(data, indent=1, default=_json_default, allow_nan=False) + "\n")
    return paths


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON")
