"""Equal-time comparisons on the built-in caustic scenes (`specpoly compare`, one scene at a
time on an otherwise idle machine), and their summary: docs/compare/SUMMARY.md (relMSE of every
method at two budgets, its ratio to specpoly's, and the energy bias of the biased methods) and
benchmarks/results/compare_scenes.json.

    python benchmarks/compare_scenes.py            # run every comparison (~45 min on 2 cores), then summarize
    python benchmarks/compare_scenes.py --summary  # summarize what docs/compare holds

Point lights (--light-radius 0): path tracing cannot hit them (no caustic), every other method
can. Small sphere lights (compare's default radius) on the one-vertex scenes: every method,
path tracing included.
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "docs", "compare")
POINT = ["pool", "plane", "ring", "foil", "bumps", "ball"]
AREA = ["pool", "plane", "bumps"]
TIME, SIZE = 30, "128x128"
BIASED = ("newton", "mnee", "sms-biased")


def run():
    for light, scenes in (("point", POINT), ("area", AREA)):
        for s in scenes:
            cmd = [sys.executable, "-m", "specpoly", "compare", s, "--time", str(TIME), "--size", SIZE, "--threads", "2",
                   "--reference-passes", "32" if s == "ball" else "64", "-o", os.path.join(OUT, f"{s}-{light}"), "--quiet"]
            if light == "point":
                cmd += ["--light-radius", "0"]
            print(" ".join(cmd[1:]), flush=True)
            subprocess.run(cmd, check=True)


def _read_exr(path):
    from specpoly.imageio import read_exr
    return read_exr(path)


def summarize():
    rows, table = [], []
    for light, scenes in (("point", POINT), ("area", AREA)):
        for s in scenes:
            d = os.path.join(OUT, f"{s}-{light}")
            if not os.path.exists(os.path.join(d, "results.json")):
                continue
            r = json.load(open(os.path.join(d, "results.json")))
            ref = _read_exr(os.path.join(d, "images", "reference.exr"))
            by = {m["name"]: m for m in r["methods"]}
            sp = by["specpoly"]
            for m in r["methods"]:
                snaps = m["snapshots"]
                region = m["region"]
                mid = next((x for x in snaps if x["budget"] >= TIME / 4 - 1e-9), snaps[-1]) if snaps else None
                row = {"scene": s, "light": light, "method": m["name"], "region": m["region"], "passes": m["passes"],
                       "seconds": m["seconds"], "relmse": m["relmse"], "mse": m["mse"], "ratio": m["ratio_to_specpoly"],
                       "relmse_quarter": mid["errors"][region]["relmse"] if mid else None,
                       "notes": m["notes"]}
                # like for like on the light tracer's region: specpoly's own there
                base = sp["snapshots"][-1]["errors"][region]["relmse"]
                row["ratio"] = m["relmse"] / base
                # the reference's own noise adds to every method's relMSE (independent seeds):
                # without it, the methods' own errors
                noise = r["reference"]["noise_relmse"][region]
                row["relmse_own"] = m["relmse"] - noise
                row["ratio_own"] = (m["relmse"] - noise) / (base - noise) if base > noise else None
                if m["name"] in BIASED + ("specpoly",) and os.path.exists(os.path.join(d, "images", f"{m['name']}.exr")):
                    img = _read_exr(os.path.join(d, "images", f"{m['name']}.exr"))
                    row["energy_bias"] = float(img.sum() / ref.sum() - 1)
                rows.append(row)
            table.append((s, light, r["reference"]["noise_relmse"]["all"], [x for x in rows if x["scene"] == s and x["light"] == light]))
    lines = [f"# Equal-time comparisons ({TIME} s per method, {SIZE}, 2 threads; `python benchmarks/compare_scenes.py`)", "",
             "relMSE at the full budget (at a quarter of it in brackets) and its ratio to specpoly's at the full budget "
             "(a light tracer's on the diffuse-first pixels, against specpoly's there); `own`: the same ratio with the "
             "reference's own noise (measured from its two halves) taken from both, which every method's relMSE "
             "includes. `bias`: the image's energy against the reference's, for the methods that miss paths by "
             "design.", ""]
    for s, light, noise, rs in table:
        lines += [f"## {s}, {'point light' if light == 'point' else 'small sphere light'} (reference's own relMSE {noise:.2g})", "",
                  "| method | passes | relMSE | ratio | own | bias | notes |", "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
        for x in rs:
            q = f" ({x['relmse_quarter']:.2g})" if x["relmse_quarter"] is not None else ""
            bias = f"{100 * x['energy_bias']:+.1f}%" if "energy_bias" in x else ""
            own = f"{x['ratio_own']:.3g}" if x["ratio_own"] is not None else "n/a"
            lines.append(f"| {x['method']} | {x['passes']} | {x['relmse']:.3g}{q} | {x['ratio']:.3g} | {own} | {bias} | "
                         f"{'; '.join(x['notes'])} |")
        lines.append("")
    open(os.path.join(OUT, "SUMMARY.md"), "w").write("\n".join(lines))
    os.makedirs(os.path.join(ROOT, "benchmarks", "results"), exist_ok=True)
    json.dump({"time": TIME, "size": SIZE, "rows": rows}, open(os.path.join(ROOT, "benchmarks", "results", "compare_scenes.json"), "w"),
              indent=1)
    print("\n".join(lines))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--summary", action="store_true", help="only summarize docs/compare")
    a = ap.parse_args()
    if not a.summary:
        run()
    summarize()
