"""The `specpoly` command line.

    specpoly solve FILE.json [--method polynomial|newton] [--indent N]
    specpoly solve --example NAME        (NAME: see `specpoly solve --list-examples`)
    specpoly render SCENE -o out.exr [--spp N] [--threads T] [--chains R,T,TT] [--size WxH]
            [--triangles N] [--light-samples N] [--seed S] [--splat N]
        Renders a built-in scene (plane, pool, slab, ring, ball, foil, mirror-pair, bumps) or a
        Mitsuba 3 XML file: linear EXR plus a tone-mapped PNG beside it; Ctrl-C writes what has
        finished. Chains default to the scene's own (plane R, pool T, slab TT, ring R,RR, ball
        R,TT, foil R, mirror-pair R,RR, bumps R); a file's are those its materials allow within
        its integrator's max_depth, less those the scene analysis proves pathless (the summary
        says which, and why). Prints the paths found per chain.
        --splat N integrates the focused pixels of each chain and light over the pixel with N
        light-side samples (src/specpoly/render/splat.hpp; default 16 per pixel, at most 65536;
        0: off, every pixel point-sampled).
    specpoly reference SCENE -o ref.exr [--spp N] [--size WxH] [--max-depth D] [--integrator NAME]
        Renders the scene with Mitsuba 3, for comparison: a Mitsuba 3 XML file as it is (Mitsuba
        loads the file itself; its own integrator, max_depth, samples and film unless given), a
        built-in scene exported and rendered with the light tracer (ptracer, max_depth 3).
    specpoly compare SCENE --time SECONDS [--budgets N] [--methods specpoly,specpoly-splat,pt,mnee,sms,sms-biased,newton,
            mitsuba-ptracer] [--reference ref.exr] [-o OUTDIR] [--size WxH] [--threads N] [--light-radius R]
            [--reference-passes N] [--cache DIR] [--light-samples N]
        Equal-time comparison (METHOD.md section 7): every method renders progressively for SECONDS,
        scored against the reference (given, or a long run of specpoly, cached) at N budgets; writes
        figure.png, convergence.png, results.json, table.md and report.html into OUTDIR (default
        compare-SCENE). Point lights become sphere lights of radius R and the same power (0: kept).
        Ctrl-C writes what has finished (exit status 130).
    specpoly export SCENE -o out.xml [--triangles N] [--size WxH] [--spp N]
        SCENE: a built-in scene (plane, pool, slab, ring, ball, foil, mirror-pair, bumps) or a
        Mitsuba 3 XML file; writes a Mitsuba 3 scene (XML + PLY meshes) that renders the same
        scene with Mitsuba's light tracer.

FILE.json: {"chain": "R", "triangles": [{"p": [[x,y,z]*3], "n": [[x,y,z]*3], "eta": 1.5}],
"start": [x,y,z], "end": [x,y,z]}. Prints {"chain", "count", "paths": [{"uv", "points",
"residual"}]} as JSON. Errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys

import numpy as np

from . import __version__
from ._api import Triangle, solve
from .examples import EXAMPLES


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (`specpoly: error: ...`, status 2), like CliError."""

    def error(self, message):
        self.exit(2, f"specpoly: error: {message}\n")


def _int_in(lo, hi):
    """An argparse type: an integer in lo..hi (argparse names the option in its message)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


# Option bounds. Samples are ints in the core; the camera-side delta bounces branch in two at
# every dielectric, so max_delta D costs up to 2^D rays per camera ray (16: 65536).
MAX_SPP = 1 << 20
MAX_LIGHT_SAMPLES = 1 << 16
MAX_THREADS = 4096
MAX_DELTA = 16
MAX_SPLAT = 1 << 30
DEFAULT_SPLAT = 1 << 16  # the most --splat samples by default (render/splat.hpp: ~0.2-0.7 s per chain)
MAX_SEED = 2**64 - 1


def _load_case(args) -> dict:
    if args.example is not None and args.file is not None:
        raise CliError(f"give a case file or --example NAME, not both ({args.file!r} and --example {args.example})")
    if args.example is not None:
        if args.example not in EXAMPLES:
            raise CliError(f"unknown example {args.example!r}; choose one of: {', '.join(sorted(EXAMPLES))}")
        return EXAMPLES[args.example]
    if args.file is None:
        raise CliError("give a case file (FILE.json) or --example NAME")
    try:
        with open(args.file, encoding="utf-8") as fh:
            case = json.load(fh)
    except FileNotFoundError:
        raise CliError(f"{args.file}: no such file") from None
    except json.JSONDecodeError as exc:
        raise CliError(f"{args.file}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except UnicodeDecodeError as exc:
        raise CliError(f"{args.file}: not valid JSON (byte {exc.start} is not UTF-8)") from None
    except RecursionError:
        raise CliError(f"{args.file}: not valid JSON (nested too deeply)") from None
    except OSError as exc:
        raise CliError(f"{args.file}: cannot read ({exc.strerror})") from None
    if not isinstance(case, dict):
        raise CliError(f"{args.file}: expected a JSON object with chain, triangles, start, end")
    return case


def _solve_case(case: dict, method: str) -> dict:
    for key in ("chain", "triangles", "start", "end"):
        if key not in case:
            raise CliError(f"case: missing {key!r}")
    if not isinstance(case["triangles"], list):
        raise CliError("case: 'triangles' must be a list of {p, n, eta} objects")
    triangles = []
    for i, t in enumerate(case["triangles"]):
        if not isinstance(t, dict) or "p" not in t or "n" not in t:
            raise CliError(f"triangles[{i}]: expected an object with 'p' and 'n' (3x3 each)")
        try:
            triangles.append(Triangle(t["p"], t["n"], t.get("eta")))
        except ValueError as exc:
            raise CliError(f"triangles[{i}]: {exc}") from None
    try:
        paths = solve(case["chain"], triangles, case["start"], case["end"], method=method)
    except (ValueError, NotImplementedError) as exc:
        raise CliError(str(exc)) from None
    return {
        "chain": case["chain"],
        "method": method,
        "count": len(paths),
        "paths": [{"uv": p.uv.tolist(), "points": p.points.tolist(), "residual": p.residual} for p in paths],
    }


def _cmd_solve(args) -> int:
    if args.list_examples:
        width = max(map(len, EXAMPLES))
        for name in sorted(EXAMPLES):
            print(f"{name:{width}s}  {EXAMPLES[name]['description']}")
        return 0
    result = _solve_case(_load_case(args), args.method)
    print(json.dumps(result, indent=args.indent if args.indent > 0 else None))
    return 0


def _size(text: str):
    from . import scene as S

    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise CliError(f"--size: expected WxH (e.g. 512x512), got {text!r}") from None
    try:
        S.check_film(w, h)
    except S.SceneError as exc:
        raise CliError(f"--size: {exc}") from None
    return w, h


def load_scene(spec: str, triangles=None, size=None, segments=None, rough_as_smooth=False):
    """A built-in scene by name (`triangles` None: its own count), or a Mitsuba 3 XML file, its analytic shapes tessellated with
    `segments` around a circle and its rough BSDFs read as smooth with `rough_as_smooth`
    (SceneError becomes a CliError)."""
    from . import scene as S

    try:
        if spec in S.BUILTIN:
            w, h = size or (256, 256)
            return S.builtin(spec, triangles, w, h)
        if not spec.lower().endswith(".xml"):
            raise CliError(f"{spec}: neither a built-in scene ({', '.join(sorted(S.BUILTIN))}) nor a .xml file")
        sc = S.load_mitsuba(spec, **({} if segments is None else {"segments": segments}), rough_as_smooth=rough_as_smooth)
        if size:
            sc.camera.width, sc.camera.height = size
        return sc
    except S.SceneError as exc:
        raise CliError(str(exc)) from None


def _cmd_export(args) -> int:
    from . import scene as S

    if not args.output.lower().endswith(".xml"):
        raise CliError(f"-o: {args.output!r}: export writes a Mitsuba 3 scene file; give a name ending in .xml")
    _check_output(args.output)
    sc = load_scene(args.scene, args.triangles, _size(args.size) if args.size else None, args.segments,
                    args.rough_as_smooth)
    try:
        S.export_mitsuba(sc, args.output, spp=args.spp)
    except (OSError, S.SceneError) as exc:
        raise CliError(f"{args.output}: {exc}") from None
    tris = sum(len(m.faces) for m in sc.meshes if m.specular)
    print(f"wrote {args.output} ({len(sc.meshes)} meshes, {tris} specular triangles)")
    return 0


def _chains(text: str):
    from ._api import check_chains

    chains = [c.strip().upper() for c in text.split(",") if c.strip()]
    if not chains:
        raise CliError(f"--chains: {text!r} names no chain (e.g. R,T,TT)")
    try:
        return check_chains(chains, "--chains")
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _summary(sc, chains, spp, seconds, stats, exr, png, defaults):
    """The lines `render` prints: what it wrote, with the paths each chain found, and, when the
    chains are the scene's defaults and the scene analysis left some out, which and why."""
    counts = ", ".join(f"{c} {stats['chain_paths'].get(c, 0)}" for c in chains)
    lines = [f"wrote {exr} and {png} ({sc.camera.width}x{sc.camera.height}, {spp} spp, "
             f"chains {','.join(chains) or 'none'}, {seconds:.1f} s, {stats['paths']} specular paths"
             f"{': ' + counts if counts else ''})"]
    if defaults and sc.left_out:
        reasons = {}  # reason -> its chains, in the order the analysis gave them
        for c, why in sc.left_out.items():
            reasons.setdefault(why, []).append(c)
        lines.append("left out (no path can exist): "
                     + "; ".join(f"{','.join(cs)} ({why})" for why, cs in reasons.items()))
    if any(type(light).__name__ in ("ConstantLight", "EnvironmentMap") for light in sc.lights):
        lines.append("environment light: direct light only (it casts no caustics)")
    glossy = [m.name for m in sc.meshes if type(m.material).__name__ in ("RoughConductor", "Plastic", "RoughPlastic")]
    if glossy:
        lines.append(f"rough conductors and plastics are receivers only (the light they scatter on to other surfaces "
                     f"is not rendered): {', '.join(glossy)}")
    glints = stats.get("glints", {})
    if glints.get("chains"):
        per = ", ".join(f"{c} {n}" for c, n in glints["chain_paths"].items())
        lines.append(f"glints: {glints['paths']} from the camera to point lights ({per}; {glints['candidates']} "
                     f"candidates, {glints['seconds']:.1f} s)")
    if stats.get("solver_truncated") or stats.get("solver_dropped"):
        lines.append(f"solver: {stats['solver_truncated']} queries stopped at their subdivision budget (paths there "
                     f"may be missing), {stats['solver_dropped']} solutions beyond a full buffer")
    if stats.get("beam_coarsened"):
        lines.append(f"beams: {stats['beam_coarsened']} tables built coarser to fit --beam-memory "
                     f"({stats['beam_memory_mb']:.0f} MiB held; the same image, more candidates per point)")
    if stats.get("splat_samples"):
        lines.append(f"splats: {stats['splat_pixels']} focused pixels integrated from {stats['splat_samples']} "
                     f"light-side samples ({stats['splat_seconds']:.1f} s)")
    return "\n".join(lines)


def _check_output(path: str):
    """CliError unless `path` can be written (checked before any work: a render can take hours)."""
    from .imageio import check_writable

    try:
        check_writable(path)
    except OSError as exc:
        raise CliError(f"{path}: cannot write ({exc.strerror or exc})") from None


def _outputs(path: str):
    if not path.lower().endswith(".exr"):
        raise CliError(f"{path}: the output must be an .exr file (a .png is written beside it)")
    png = os.path.splitext(path)[0] + ".png"
    _check_output(path)
    _check_output(png)
    return path, png


def _write_images(image, exr: str, png: str, text=None):
    from .imageio import write_exr, write_png

    try:
        write_exr(exr, image)
        write_png(png, image, text=text)
    except OSError as exc:
        raise CliError(f"{exr}: {exc}") from None


# what the render's progress bar says in each stage (Renderer.render's phase): the stages before
# the first row can take minutes on a large mesh
PHASES = {"glints": ": searching glints", "prepare": ": preparing (beams, hierarchies, splats)", "rows": ""}


def _cmd_render(args) -> int:
    import time

    from tqdm import tqdm

    from .render import Renderer

    exr, png = _outputs(args.output)
    chains = _chains(args.chains) if args.chains is not None else None
    sc = load_scene(args.scene, args.triangles, _size(args.size) if args.size else None, args.segments,
                    args.rough_as_smooth)
    if chains is None:
        chains = list(sc.chains)
    try:
        renderer = Renderer(sc)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    splat = args.splat if args.splat is not None else min(DEFAULT_SPLAT, 16 * sc.camera.width * sc.camera.height)
    t0 = time.perf_counter()
    with tqdm(total=sc.camera.height, unit="row", desc=f"render {sc.name}", disable=args.quiet, file=sys.stderr) as bar:
        try:
            image, stats = renderer.render(spp=args.spp, chains=chains, threads=args.threads, max_delta=args.max_delta,
                                           pruning=args.pruning, splat_samples=splat, splat_min_count=args.splat_min_count,
                                           splat_light_points=args.splat_light_points,
                                           seed=args.seed, light_samples=args.light_samples, progress=bar.update,
                                           glints=not args.no_glints, beams={"max_memory_mb": args.beam_memory},
                                           closed_bodies=not args.no_closed_bodies,
                                           phase=lambda name: bar.set_description(f"render {sc.name}{PHASES[name]}"))
        except RuntimeError as exc:  # a cap reached (beams.max_memory_mb): one line, exit 1
            raise CliError(str(exc)) from None
    # unfinished rows stay NaN in the EXR (0 would read as black, a valid radiance); the PNG
    # shows them black and says in its metadata how many rows finished
    rows = f"{stats['rows']} of {sc.camera.height}"
    _write_images(image, exr, png, {"specpoly:rows": rows})
    seconds = time.perf_counter() - t0
    if stats["interrupted"]:
        print(f"specpoly: interrupted: wrote {exr} and {png} with {rows} rows finished (the others NaN in the "
              "EXR, black in the PNG)", file=sys.stderr)
        return 130
    print(_summary(sc, chains, args.spp, seconds, stats, exr, png, defaults=args.chains is None))
    return 0


def _mitsuba_scene(args, mi, S, tmp):
    """(the Mitsuba scene, integrator, sensor, spp, a line saying what renders) for `reference`:
    a built-in scene exported (ptracer, max_depth 3 unless given); a file loaded by Mitsuba as
    it is, with its own integrator, max_depth, samples and film unless given, so that the
    reference shows what Mitsuba means by the file, which may differ from what we render."""
    if args.scene in S.BUILTIN:
        sc = load_scene(args.scene, args.triangles, _size(args.size) if args.size else None, args.segments,
                    args.rough_as_smooth)
        depth = 3 if args.max_depth is None else args.max_depth
        xml = S.export_mitsuba(sc, os.path.join(tmp, "scene.xml"), spp=args.spp or 256, max_depth=depth,
                               integrator=args.integrator or "ptracer")
        return mi.load_file(xml), None, None, 0, f"{args.integrator or 'ptracer'}, max_depth {depth}, {args.spp or 256} spp"
    if not args.scene.lower().endswith(".xml"):
        raise CliError(f"{args.scene}: neither a built-in scene ({', '.join(sorted(S.BUILTIN))}) nor a .xml file")
    if not os.path.isfile(args.scene):
        raise CliError(f"{args.scene}: no such file")
    _load_survives(args.scene, mi)
    try:
        ms = mi.load_file(args.scene)
    except Exception as exc:  # noqa: BLE001 (Mitsuba reports XML, plugin and mesh errors as RuntimeError)
        raise CliError(f"{args.scene}: Mitsuba could not load the scene: {' '.join(str(exc).split())[:300]}") from None
    if not ms.sensors():
        raise CliError(f"{args.scene}: the scene has no sensor (camera)")
    integrator = None
    plugin, depth = S.integrator_plugin(args.scene)
    if args.integrator is not None or args.max_depth is not None:
        plugin = args.integrator or plugin
        if plugin in S.WRAPPING_INTEGRATORS:
            raise CliError(f"{args.scene}: --max-depth: the file's integrator {plugin!r} wraps another; "
                           "give --integrator too")
        depth = args.max_depth if args.max_depth is not None else depth
        props = {"type": plugin}
        if plugin not in S.DIRECT_INTEGRATORS:
            props["max_depth"] = depth
        try:
            integrator = mi.load_dict(props)
        except Exception as exc:  # noqa: BLE001
            raise CliError(f"--integrator: Mitsuba has no integrator {plugin!r}: {' '.join(str(exc).split())[:200]}") \
                from None
    sensor = ms.sensors()[0]
    if args.size:
        sensor = _resized_sensor(args.scene, sensor, _size(args.size), mi)
    spp = args.spp or 0
    shown = spp or sensor.sampler().sample_count()
    return ms, integrator, sensor, spp, (f"the file's {plugin}" if integrator is None else plugin) + \
        f", max_depth {depth}, {shown} spp"


def _load_survives(path, mi):
    """CliError where Mitsuba, loading the file in a process of its own, dies of a signal:
    Mitsuba crashes on some plugins that lack what they need (a `blendbsdf` without children),
    and `reference` takes any file Mitsuba reads. About a second, against a render's minutes."""
    import subprocess

    # the child exits 0 when the file loads and 3 when Mitsuba raises (this process reports that
    # error as it loads the file itself); any other end is a crash: a signal, or a runtime that
    # caught one and exited with its own status
    code = ("import sys, mitsuba as mi\nmi.set_variant(sys.argv[1])\ntry:\n    mi.load_file(sys.argv[2])\n"
            "except Exception:\n    sys.exit(3)\n")
    try:
        proc = subprocess.run([sys.executable, "-c", code, mi.variant(), path], capture_output=True, timeout=600)
    except subprocess.TimeoutExpired:
        raise CliError(f"{path}: Mitsuba did not finish loading the scene in 600 s") from None
    if proc.returncode not in (0, 3):
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"status {proc.returncode}"
        raise CliError(f"{path}: Mitsuba crashed loading the scene ({how}); a plugin in it lacks what it needs")


def _resized_sensor(path, sensor, size, mi):
    """The file's perspective sensor with its film resized: same transform, field of view,
    clip planes, sampler and reconstruction filter."""
    if sensor.class_name() != "PerspectiveCamera":
        raise CliError(f"{path}: --size: only a perspective sensor can be resized, not {sensor.class_name()}")
    p = mi.traverse(sensor)
    film = sensor.film()
    w, h = size
    return mi.load_dict({"type": "perspective", "to_world": p["to_world"], "fov": float(p["x_fov"]), "fov_axis": "x",
                         "near_clip": float(p["near_clip"]), "far_clip": float(p["far_clip"]),
                         "sampler": sensor.sampler(),
                         "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": film.rfilter()}})


def _cmd_reference(args) -> int:
    import tempfile

    from . import scene as S

    exr, png = _outputs(args.output)
    # Mitsuba answers SIGINT itself (it winds the render down and returns what it has, a
    # reference of fewer samples than asked), also where the process started with SIGINT ignored
    # (a shell's background job), where Python would not raise KeyboardInterrupt: a handler of
    # our own around the render sees the signal either way, and nothing is written.
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
    try:
        mi = S._mitsuba()
        with tempfile.TemporaryDirectory() as tmp:
            ms, integrator, sensor, spp, what = _mitsuba_scene(args, mi, S, tmp)
            kwargs = {"seed": args.seed, "spp": spp}
            if integrator is not None:
                kwargs["integrator"] = integrator
            if sensor is not None:
                kwargs["sensor"] = sensor
            try:
                image = np.array(mi.render(ms, **kwargs), float)
            except Exception as exc:  # noqa: BLE001 (a plugin Mitsuba loads but cannot render with)
                raise CliError(f"{args.scene}: Mitsuba could not render the scene: "
                               f"{' '.join(str(exc).split())[:300]}") from None
    except S.SceneError as exc:
        raise CliError(str(exc)) from None
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        raise KeyboardInterrupt
    if image.ndim != 3 or image.shape[2] < 3:
        raise CliError(f"{args.scene}: Mitsuba's film gives {image.shape[-1] if image.ndim == 3 else 1} channels, "
                       "not RGB")
    _write_images(image[..., :3], exr, png)
    print(f"wrote {exr} and {png} (Mitsuba {mi.__version__}, {what})")
    return 0


def _seconds(text: str) -> float:
    """An argparse type: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text}")
    return value


def _radius(text: str) -> float:
    """An argparse type: a finite length >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a length, got {text!r}") from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a length >= 0, got {text}")
    return value


def _read_reference(path, width, height):
    """The --reference image: a readable EXR of the scene's film size, finite RGB."""
    from .imageio import read_exr

    if not os.path.isfile(path):
        raise CliError(f"--reference: {path}: no such file")
    try:
        ref = read_exr(path)
    except Exception as exc:  # noqa: BLE001 (OpenEXR raises RuntimeError, KeyError for missing channels, ...)
        raise CliError(f"--reference: {path}: not a readable RGB EXR ({' '.join(str(exc).split())[:200]})") from None
    if ref.ndim != 3 or ref.shape[2] != 3:
        raise CliError(f"--reference: {path}: expected an RGB image, got shape {ref.shape}")
    if ref.shape[:2] != (height, width):
        raise CliError(f"--reference: {path}: the image is {ref.shape[1]}x{ref.shape[0]}, the scene's film "
                       f"{width}x{height} (give --size)")
    if not np.all(np.isfinite(ref)):
        raise CliError(f"--reference: {path}: holds NaN or inf pixels (an unfinished render?)")
    return ref


def _cmd_compare(args) -> int:
    from . import scene as S

    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise CliError("compare draws its figures with matplotlib, which is missing: pip install 'specpoly[compare]'") \
            from None
    from . import compare as C
    from .compare_report import write_outputs

    try:
        methods = C.check_methods(args.methods if args.methods is not None else list(C.METHODS))
        if args.methods is None:  # the default: every method this build has
            methods = [m for m in methods if _available(C, m)]
        for m in methods:
            C.check_available(m)
    except ValueError as exc:
        raise CliError(f"--methods: {exc}") from None
    except C.MethodUnavailable as exc:
        raise CliError(f"--methods: {exc}") from None
    if args.reference_passes % 2:
        raise CliError(f"--reference-passes: expected an even number (two halves measure the reference's noise), "
                       f"got {args.reference_passes}")
    sc = load_scene(args.scene, args.triangles, _size(args.size) if args.size else None, args.segments,
                    args.rough_as_smooth)
    w, h = sc.camera.width, sc.camera.height
    reference = _read_reference(args.reference, w, h) if args.reference else None
    radius = C.default_light_radius(sc) if args.light_radius is None else args.light_radius
    try:
        scene = C.with_sphere_lights(sc, radius)
    except S.SceneError as exc:
        raise CliError(f"--light-radius: {exc}") from None
    outdir = args.output or f"compare-{sc.name}"
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise CliError(f"-o: {outdir}: exists and is not a directory")
    try:
        os.makedirs(os.path.join(outdir, "images"), exist_ok=True)
    except OSError as exc:
        raise CliError(f"-o: {outdir}: cannot create ({exc.strerror or exc})") from None
    _check_output(os.path.join(outdir, "report.html"))

    # Mitsuba answers SIGINT itself (it winds its render down and returns a partial image), also
    # where the process started with SIGINT ignored: a handler of our own sees the signal either
    # way, stops the run at the next pass and drops the pass it cut short.
    interrupted = []

    def on_sigint(signum, frame):
        interrupted.append(signum)
        if len(interrupted) == 1:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        if reference is None:
            ref, halves, info = _compare_reference(C, scene, args, lambda: bool(interrupted))
        else:
            ref, halves, info = reference, None, {"source": "file", "file": os.path.abspath(args.reference)}
        log = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr))
        try:
            result = C.compare(scene, args.time, methods, reference=ref, reference_halves=halves, reference_info=info,
                               budget_count=args.budgets, threads=args.threads, light_samples=args.light_samples,
                               log=log, stop=lambda: bool(interrupted))
        except (S.SceneError, C.MethodUnavailable) as exc:
            raise CliError(str(exc)) from None
        result.config.update(light_radius=radius, reference_passes=args.reference_passes if reference is None else None,
                             triangles=args.triangles, scene_argument=args.scene)
        try:
            paths = write_outputs(outdir, result)
        except OSError as exc:
            raise CliError(f"-o: {outdir}: {exc}") from None
    finally:
        signal.signal(signal.SIGINT, previous)
    with open(paths["table"], encoding="utf-8") as fh:
        print(fh.read(), end="")
    if result.interrupted or interrupted:
        print(f"specpoly: interrupted: wrote {outdir} with the work finished before Ctrl-C", file=sys.stderr)
        return 130
    print(f"wrote {paths['report']} (figure.png, convergence.png, results.json, table.md, images/)")
    return 0


def _available(C, method) -> bool:
    try:
        C.check_available(method)
        return True
    except C.MethodUnavailable:
        return False


def _compare_reference(C, scene, args, stop):
    """The reference of `compare`: cached, or rendered now (a progress bar on stderr); a Ctrl-C
    while it renders leaves nothing behind (KeyboardInterrupt)."""
    from tqdm import tqdm

    cache = args.cache or C.default_cache_dir()
    with tqdm(total=args.reference_passes, unit="pass", desc=f"reference {scene.name}", disable=args.quiet,
              file=sys.stderr) as bar:
        try:
            ref, halves, info = C.render_reference(scene, args.reference_passes, args.threads, args.light_samples,
                                                   cache, progress=lambda k: bar.update(1), stop=stop)
        except OSError as exc:
            raise CliError(f"--cache: {cache}: {exc}") from None
    return ref, halves, info


def _scene_arguments(p, output_help, output_default=None):
    """The arguments every scene command shares: SCENE, -o (required unless it has a default),
    --size, --triangles."""
    from . import scene as S

    p.add_argument("scene", help=f"built-in scene ({', '.join(S.BUILTIN)}) or a Mitsuba 3 XML file")
    p.add_argument("-o", "--output", required=output_default is None, default=output_default, help=output_help)
    p.add_argument("--size", help="film size WxH (default 256x256 for built-in scenes)")
    p.add_argument("--triangles", type=_int_in(2, 2_000_000), default=None,
                   help="specular triangles of a built-in scene (2 to 2000000; default the scene's own: "
                        + ", ".join(f"{n} {S.builtin_triangles(n)}" for n in S.BUILTIN) + ")")
    p.add_argument("--rough-as-smooth", action="store_true",
                   help="a Mitsuba file's roughconductor, roughdielectric and roughplastic read as their smooth limits "
                        "(exact casters), where a rough conductor is otherwise a glossy receiver only and the others "
                        "are refused")
    p.add_argument("--segments", type=_int_in(3, 4096), default=None,
                   help="a Mitsuba file's analytic sphere, disk and cylinder become triangles with exact normals, "
                        "N segments around a circle (default 64)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="specpoly", description="Every specular light path, deterministically.")
    parser.add_argument("--version", action="version", version=f"specpoly {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_solve = sub.add_parser("solve", help="solve one specular chain and print its paths as JSON")
    p_solve.add_argument("file", nargs="?", help="case file (JSON): chain, triangles, start, end")
    p_solve.add_argument("--example", metavar="NAME", help="solve a built-in case instead of a file")
    p_solve.add_argument("--list-examples", action="store_true", help="list the built-in cases")
    p_solve.add_argument("--method", choices=["polynomial", "newton"], default="polynomial")
    p_solve.add_argument("--indent", type=_int_in(0, 64), default=2, help="JSON indentation (default 2; 0: one line)")
    p_solve.set_defaults(func=_cmd_solve)
    p_render = sub.add_parser("render", help="render a scene's caustics (EXR + PNG)")
    _scene_arguments(p_render, "the EXR file to write (a PNG is written beside it)")
    p_render.add_argument("--spp", type=_int_in(1, MAX_SPP), default=1, help="samples per pixel (1: pixel centres)")
    p_render.add_argument("--threads", type=_int_in(0, MAX_THREADS), default=0, help="threads (0: all cores)")
    p_render.add_argument("--chains", default=None,
                          help="specular chains to gather, e.g. R,T,TT (default: the scene's own: plane R, pool T, "
                               "slab TT, ring R,RR, ball R,TT, foil R, mirror-pair R,RR, bumps R; a file: what its materials "
                               "allow within its "
                               "integrator's max_depth, less the chains the scene analysis proves pathless)")
    p_render.add_argument("--light-samples", type=_int_in(1, MAX_LIGHT_SAMPLES), default=1,
                          help="points on each area light per pixel sample (default 1)")
    p_render.add_argument("--seed", type=_int_in(0, MAX_SEED), default=0, help="seed of pixel jitter and light samples")
    p_render.add_argument("--max-delta", type=_int_in(0, MAX_DELTA), default=4,
                          help=f"camera-side specular bounces (default 4, at most {MAX_DELTA})")
    p_render.add_argument("--pruning", choices=["beams", "hierarchy", "exhaustive"], default="beams",
                          help="how shading points find their candidate triangles and pairs: light-side beams (default), "
                               "the specular hierarchy, or every tuple (slow; the same image, for checking)")
    p_render.add_argument("--splat", type=_int_in(0, MAX_SPLAT), default=None, metavar="N",
                          help="light-side samples per chain and light that integrate the focused pixels of a "
                               "caustic (a lens's focus, folds) over each pixel, where point samples cannot converge "
                               f"(default: 16 per pixel of the film, at most {DEFAULT_SPLAT}; 0: off)")
    p_render.add_argument("--splat-min-count", type=_int_in(1, 2**62), default=16, metavar="K",
                          help="a pixel takes the splat where at least K samples land in it (default 16)")
    p_render.add_argument("--splat-light-points", type=_int_in(1, 1 << 16), default=64, metavar="P",
                          help="an area light's splat: a quadrature over P points of the light (default 64)")
    p_render.add_argument("--beam-memory", type=_int_in(0, 1 << 30), default=0, metavar="MB",
                          help="the most memory (MiB) the light-side beams may hold (default 0: half the machine's or its container's): "
                               "coarser beams beyond it (the same image, slower), and an error where even those do "
                               "not fit")
    p_render.add_argument("--no-glints", action="store_true",
                          help="leave out the glints: the chains of reflections alone among --chains (R, RR) also "
                               "join the camera's centre to each point light, the sparkles of the light in mirrors "
                               "and metal meshes (default: on)")
    p_render.add_argument("--no-closed-bodies", action="store_true",
                          help="solve every candidate, also those whose paths would cross the surface of a closed "
                               "glass mesh (by default skipped: the mesh blocks them, the same image; turn this on "
                               "only for meshes that intersect themselves)")
    p_render.add_argument("--quiet", action="store_true", help="no progress bar")
    p_render.set_defaults(func=_cmd_render)
    p_ref = sub.add_parser("reference", help="render the scene with Mitsuba 3: a file as it is, with its own "
                                             "integrator; a built-in scene exported, with the light tracer")
    _scene_arguments(p_ref, "the EXR file to write (a PNG is written beside it)")
    p_ref.add_argument("--spp", type=_int_in(1, MAX_SPP), default=None,
                       help="samples per pixel (default: the file's; 256 for a built-in scene)")
    p_ref.add_argument("--max-depth", type=_int_in(-1, 1024), default=None,
                       help="Mitsuba's max_depth (default: the file's; 3, one specular vertex, for a built-in scene; "
                            "-1: unlimited)")
    p_ref.add_argument("--integrator", default=None, metavar="NAME",
                       help="a Mitsuba integrator plugin to render with, such as ptracer or path (default: the "
                            "file's; ptracer for a built-in scene)")
    p_ref.add_argument("--seed", type=_int_in(0, 2**32 - 1), default=0)
    p_ref.set_defaults(func=_cmd_reference)
    p_cmp = sub.add_parser("compare", help="equal-time comparison of renderers against a reference: figure, "
                                           "convergence plot, JSON, table and an HTML report")
    _scene_arguments(p_cmp, "the directory to write into (default compare-SCENE)", output_default="")
    p_cmp.add_argument("--time", type=_seconds, required=True, metavar="SECONDS",
                       help="wall-clock seconds per method (construction included)")
    p_cmp.add_argument("--budgets", type=_int_in(2, 10), default=6, metavar="N",
                       help="snapshots per method, geometric from time/32 to time (default 6: halving; 2 to 10)")
    p_cmp.add_argument("--methods", default=None, metavar="A,B",
                       help="methods to run, in order (default: all this build has); known: specpoly, newton, pt, "
                            "mnee, sms, sms-biased, mitsuba-ptracer")
    p_cmp.add_argument("--reference", default=None, metavar="REF.exr",
                       help="the reference image (the scene's film size); default: a long run of specpoly, cached")
    p_cmp.add_argument("--reference-passes", type=_int_in(2, 1 << 20), default=256, metavar="N",
                       help="passes of the rendered reference, even: two halves measure its noise (default 256)")
    p_cmp.add_argument("--cache", default=None, metavar="DIR",
                       help="where rendered references are kept (default $XDG_CACHE_HOME/specpoly/compare)")
    p_cmp.add_argument("--threads", type=_int_in(0, MAX_THREADS), default=0, help="threads of every method (0: all cores)")
    p_cmp.add_argument("--light-samples", type=_int_in(1, MAX_LIGHT_SAMPLES), default=1,
                       help="points on each area light per pixel sample of our renderer's methods (default 1)")
    p_cmp.add_argument("--light-radius", type=_radius, default=None, metavar="R",
                       help="each point light becomes a sphere light of radius R and the same power, which a path "
                            "tracer can hit (default: 1%% of the diagonal of the specular meshes' bounding box, at "
                            "most half the light's distance to the nearest surface; 0: point lights kept)")
    p_cmp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p_cmp.set_defaults(func=_cmd_compare)
    p_export = sub.add_parser("export", help="write a scene as a Mitsuba 3 scene (XML + PLY)")
    _scene_arguments(p_export, "the XML file to write")
    p_export.add_argument("--spp", type=_int_in(1, MAX_SPP), default=64, help="samples per pixel written to the sensor")
    p_export.set_defaults(func=_cmd_export)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CliError as exc:
        print(f"specpoly: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a reader that stopped early (| head)
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("specpoly: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
