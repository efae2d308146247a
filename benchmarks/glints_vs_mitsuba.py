"""Glints against Mitsuba 3's path tracer: the built-in `foil` (chain R) exported to Mitsuba with
its point light replaced by a small sphere light of the same intensity (radiance I / (pi r^2)),
rendered by Mitsuba's `path` integrator (max_depth 2: camera -> foil -> light, the paths our
glints are; box reconstruction filter) at several radii, many seeds each, against our glints of
the point light. Prints a table and writes JSON (machine, commit, config, every figure).

    python benchmarks/glints_vs_mitsuba.py [--quick] [--out benchmarks/results/glints_vs_mitsuba.json]

Per radius: the total energy of Mitsuba's image over ours, with its standard error over the
seeds (a path tracer hits a small light's image in a mirror with few of its pixel samples, so
its total is noisy); and a per-pixel comparison after a Gaussian blur of `--blur` pixels (which
turns each glint and Mitsuba's noisy blob of it into comparable spots): the relative MSE of ours
against Mitsuba's mean, and, as its noise floor, that mean's own expected relative MSE: a
quarter of the relative MSE between the means of the two halves of the seeds (each half has twice
the full mean's variance, their difference four times). Ours against the mean is that noise plus
the bias of the finite light (which shrinks with r) plus any error of ours. Pixels where the blurred reference is below 1% of its peak are left out.

The same comparison without the finite light's bias: our glints of the sphere light itself
(sphere_light_glints: its surface as two sets of `sphere_points` point lights, each glint weighted
by its patch's emission), against the same Mitsuba images, blurred and not. Its noise floor is
Mitsuba's plus our quadrature's (a quarter of the relative MSE between the two sets' images).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_render import table, uncommitted  # noqa: E402
from bench_solve import machine, write_results  # noqa: E402
from specpoly import scene as S  # noqa: E402
from specpoly.render import Renderer  # noqa: E402

DEFAULT = {"triangles": 16928, "size": 64, "radii": [0.04, 0.02, 0.01], "seeds": 16, "spp": 2048, "blur": 2.5,
           "sphere_points": 1024}
QUICK = {"triangles": 500, "size": 32, "radii": [0.02], "seeds": 2, "spp": 64, "blur": 1.5, "sphere_points": 64}

# renders the file once per seed with Mitsuba (scalar_rgb, in a process of its own) into an .npy
_MITSUBA = r'''
import sys
import numpy as np
import mitsuba as mi
mi.set_variant("scalar_rgb")
scene = mi.load_file(sys.argv[1])
seeds, spp = int(sys.argv[2]), int(sys.argv[3])
np.save(sys.argv[4], np.stack([np.array(mi.render(scene, seed=s + 1, spp=spp), float) for s in range(seeds)]))
'''


def with_sphere_light(xml: str, light, radius: float) -> str:
    """The exported file with its point light replaced by a sphere light of the same intensity."""
    rad = np.asarray(light.intensity, float) / (np.pi * radius * radius)
    x, y, z = (float(v) for v in light.position)
    sphere = (f'<shape type="sphere"><point name="center" x="{x!r}" y="{y!r}" z="{z!r}"/>'
              f'<float name="radius" value="{radius!r}"/><emitter type="area"><rgb name="radiance" '
              f'value="{float(rad[0])!r}, {float(rad[1])!r}, {float(rad[2])!r}"/></emitter></shape>')
    out, n = re.subn(r'<emitter type="point">.*?</emitter>', sphere, xml, flags=re.S)
    if n != 1:
        raise RuntimeError("expected one point light in the exported scene")
    return out


def sphere_points(count: int, rotation: np.ndarray) -> np.ndarray:
    """`count` unit vectors spread evenly over the sphere (a Fibonacci lattice), rotated."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (1.0 + 5.0 ** 0.5) * i
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1) @ rotation.T


def sphere_light_glints(sc, radius: float, count: int, seed: int = 0, chains=("R",)) -> np.ndarray:
    """Our image of the glints of the scene's point light replaced by a sphere light of radius
    `radius` and the same intensity I (radiance L = I / (pi r^2), as with_sphere_light makes it):
    the sphere's surface as `count` points x_k = c + r n_k (sphere_points, a random rotation),
    each a point light whose glints are found exactly (Renderer.glints), each glint weighted by
    the emission of its patch towards the glint's last vertex, L cos(theta) 4 pi r^2 / count =
    I 4 max(0, n_k . w) / count, and added to the pixel it crosses (the box filter of the
    glint image). What remains is the quadrature over the sphere, not any approximation of the
    finite light: the same light Mitsuba renders."""
    light = sc.lights[0]
    c, I = np.asarray(light.position, float), np.asarray(light.intensity, float)
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    normals = sphere_points(count, q)
    lights = [S.PointLight(c + radius * nk, (1.0, 1.0, 1.0)) for nk in normals]
    scene = S.Scene(sc.meshes, lights, sc.camera, sc.name, sc.chains)
    _, g, st = Renderer(scene).glints(chains=list(chains))
    if st["interrupted"]:
        raise KeyboardInterrupt
    k = g["light"]
    last = g["vertices"][np.arange(len(k)), np.where(g["faces"][:, 1] >= 0, 1, 0)]
    w = last - (c + radius * normals[k])
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    weight = 4.0 * np.maximum(0.0, np.sum(normals[k] * w, axis=1)) / count
    img = np.zeros((sc.camera.height, sc.camera.width, 3))
    px = g["position"].astype(int)
    np.add.at(img, (px[:, 1], px[:, 0]), g["value"] * weight[:, None] * I[None, :])
    return img


def blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """A separable Gaussian blur (radius 4 sigma, zero outside the image) of an (h, w, 3) image."""
    r = int(np.ceil(4 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    out = np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), 0, img)
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), 1, out)


def relmse(a, b, ref, mask):
    """Mean over the masked pixels and channels of (a - b)^2 / ref^2."""
    return float(np.mean(((a - b)[mask] ** 2) / (ref[mask] ** 2 + 1e-12)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a test of the script)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--triangles", type=int, default=None, help="the foil's triangles (default 16928)")
    args = ap.parse_args()
    cfg = dict(QUICK if args.quick else DEFAULT)
    if args.triangles:
        cfg["triangles"] = args.triangles
    out = args.out or os.path.join(HERE, "results", "glints_vs_mitsuba_quick.json" if args.quick else
                                   "glints_vs_mitsuba.json")
    info = machine()
    info["uncommitted_changes"] = uncommitted()
    n = cfg["size"]
    sc = S.builtin("foil", cfg["triangles"], n, n)
    ours, g, st = Renderer(sc).glints(chains=["R"])
    print(f"{info['cpu']}, {info['cores']} cores, commit {info['commit']}; foil {cfg['triangles']} triangles, "
          f"{n}x{n}: {len(g['value'])} glints; Mitsuba path tracer, {cfg['seeds']} seeds x {cfg['spp']} spp per radius")
    ours_blur = blur(ours, cfg["blur"])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        xml = open(S.export_mitsuba(sc, os.path.join(tmp, "foil.xml"), spp=cfg["spp"], max_depth=2,
                                    integrator="path")).read()
        for radius in cfg["radii"]:
            path = os.path.join(tmp, f"sphere_{radius}.xml")
            with open(path, "w") as fh:
                fh.write(with_sphere_light(xml, sc.lights[0], radius))
            npy = os.path.join(tmp, "ref.npy")
            subprocess.run([sys.executable, "-c", _MITSUBA, path, str(cfg["seeds"]), str(cfg["spp"]), npy], check=True)
            refs = np.load(npy)
            totals = refs.sum(axis=(1, 2, 3)) / ours.sum()
            mean = refs.mean(axis=0)
            half = len(refs) // 2
            mb, ab, bb = blur(mean, cfg["blur"]), blur(refs[:half].mean(0), cfg["blur"]), blur(refs[half:].mean(0),
                                                                                                cfg["blur"])
            mask = mb.sum(-1) > 0.01 * mb.sum(-1).max()
            # the glints 8 px or more inside the film, each with the 7 x 7 window around it, less
            # the windows of glints nearer the border: a finite light's blob there spills off the
            # film in Mitsuba's image, and the point light's glint does not
            inner = np.all((g["position"] >= 8) & (g["position"] < n - 8), axis=1)
            win = np.zeros((2, n, n), bool)
            for k, (x, y) in zip(inner, g["position"].astype(int)):
                win[int(k), max(0, y - 3):y + 4, max(0, x - 3):x + 4] = True
            keep = win[1] & ~win[0]
            interior = refs.sum(-1)[:, keep].sum(axis=1) / ours.sum(-1)[keep].sum()
            # the sphere light itself, by our solver: two point sets, their mean and its error
            fa = sphere_light_glints(sc, radius, cfg["sphere_points"], seed=1)
            fb = sphere_light_glints(sc, radius, cfg["sphere_points"], seed=2)
            fin = 0.5 * (fa + fb)
            fin_blur = blur(fin, cfg["blur"])
            m0 = mean.sum(-1) > 0.01 * mean.sum(-1).max()
            finite = {"finite_energy_ratio": float(mean.sum() / fin.sum()),
                      "relmse_finite_blurred": relmse(fin_blur, mb, mb, mask),
                      "quadrature_relmse": relmse(blur(fa, cfg["blur"]), blur(fb, cfg["blur"]), mb, mask) / 4,
                      "relmse_finite": relmse(fin, mean, mean, m0),
                      "noise_relmse_unblurred": relmse(refs[:half].mean(0), refs[half:].mean(0), mean, m0) / 4,
                      "quadrature_relmse_unblurred": relmse(fa, fb, mean, m0) / 4, "pixels_unblurred": int(m0.sum())}
            rows.append({"radius": radius, "energy_ratio": float(totals.mean()), **finite,
                         "energy_stderr": float(totals.std(ddof=1) / np.sqrt(len(totals))) if len(totals) > 1 else None,
                         "relmse_blurred": relmse(ours_blur, mb, mb, mask), "noise_relmse": relmse(ab, bb, mb, mask) / 4,
                         "pixels": int(mask.sum()), "interior_ratio": float(interior.mean()),
                         "interior_stderr": float(interior.std(ddof=1) / np.sqrt(len(interior))) if len(interior) > 1
                         else None, "interior_glints": int(inner.sum())})
    table("glints (ours, point light) against Mitsuba's path tracer (sphere light of radius r, same intensity)", rows,
          [("r", "radius", ".3f"), ("energy (theirs/ours)", "energy_ratio", ".4f"), ("+-", "energy_stderr", ".4f"),
           ("relMSE blurred", "relmse_blurred", ".4f"), ("noise relMSE", "noise_relmse", ".4f"),
           ("pixels", "pixels", "d"), ("interior", "interior_ratio", ".4f"), ("+-", "interior_stderr", ".4f"),
           ("glints", "interior_glints", "d")],
          f"energy = Mitsuba's total over ours (mean over seeds, +- its standard error); relMSE blurred = ours against "
          f"Mitsuba's mean after a Gaussian blur of {cfg['blur']} px, over pixels above 1% of the blurred reference's "
          "peak; noise relMSE = the reference mean's own, from its two halves; interior = the energy ratio over the "
          "7 x 7 windows of the glints 8 px or more inside the film (a finite light's blob near the border spills "
          "off the film)")
    table("our glints of the sphere light itself (the same Mitsuba images)", rows,
          [("r", "radius", ".3f"), ("energy (theirs/ours)", "finite_energy_ratio", ".4f"),
           ("relMSE blurred", "relmse_finite_blurred", ".4f"), ("noise", "noise_relmse", ".4f"),
           ("quadrature", "quadrature_relmse", ".4f"), ("relMSE", "relmse_finite", ".4f"),
           ("noise", "noise_relmse_unblurred", ".4f"), ("quadrature", "quadrature_relmse_unblurred", ".4f"),
           ("pixels", "pixels_unblurred", "d")],
          f"ours = the sphere light as 2 x {cfg['sphere_points']} point lights on its surface (sphere_light_glints); "
          f"relMSE blurred ({cfg['blur']} px, the pixels above) and relMSE (no blur, pixels above 1% of Mitsuba's "
          "peak) against Mitsuba's mean; noise = that mean's own, quadrature = ours, from our two point sets")
    write_results({"machine": info, "config": {**cfg, "quick": args.quick, "out": out}, "glints": len(g["value"]),
                   "ours_energy": float(ours.sum()), "rows": rows}, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
