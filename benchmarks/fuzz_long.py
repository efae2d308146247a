"""Long fuzz run: a million or more random and adversarial inputs to every entry point, in worker
processes watched for crashes and hangs.

    python benchmarks/fuzz_long.py                      # 10^6 inputs, one worker per core
    python benchmarks/fuzz_long.py --inputs 20000       # a quick look
    python benchmarks/fuzz_long.py --replay one 3 123456   # re-run one input (kind, seed, index)

Inputs, by kind (shares of --inputs):
  one       solve() of R and T at scales 1e-300..1e300, far from the origin or not, with NaN,
            inf, denormals and signed zeros anywhere, duplicate vertices and zero normals
  triangle  Triangle() of wrong shapes, dtypes, nested lists and strings, adversarial eta
  config    solve() under SolverConfig fields set to adversarial values (NaN, inf, negative,
            zero, huge, near 2^31)
  batch     solve_batch() with wrong shapes, dtypes, orders, empty batches and poisoned entries
  two       solve() of RR, RT, TR, TT on random triangle pairs and endpoints
  scene     Mitsuba 3 scene files with bytes flipped, deleted, cut or inserted and numbers,
            plugin names and parameters replaced; each that loads is validated and rendered
  case      `specpoly solve FILE.json` on corrupted case files
  cli       `specpoly ...` command lines of the CLI's options with mistyped values
Every outcome must be a validated result (paths inside their triangles with residual <= 1e-9, a
finite image) or a documented error whose message names the argument, field or file (ValueError,
SceneError; NotImplementedError for chains of three or more vertices; the CLI: status 2 and one
line). A worker that dies is a crash, one silent for --hang-seconds (600) a hang; the input is named
(kind, seed, index: --replay re-runs it) and the run goes on after it. Inputs that finish after
more than 30 s are listed as slow.

Input i of a kind is drawn from numpy's generator seeded with (seed, kind, i), so every input is
reproducible alone. Prints a table and writes JSON (machine, commit, config, counts) to
benchmarks/results/fuzz_long.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import queue
import subprocess
import sys
import tempfile
import threading
import time
import traceback

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

KINDS = ("one", "triangle", "config", "batch", "two", "scene", "case", "cli")
SHARES = {"one": 0.55, "triangle": 0.15, "config": 0.05, "batch": 0.05, "two": 0.14, "scene": 0.03,
          "case": 0.02, "cli": 0.01}
HEARTBEAT = 200  # inputs between progress reports of a worker
SLOW_SECONDS = 30.0  # an input that finishes but takes longer is reported (not a hang)


class Unclear(Exception):
    """An outcome outside the documented ones (an assertion of the checks, or an exception of
    another type): counted as an unclear error."""


# --- input generators (numpy) ----------------------------------------------------------------

SPECIALS = np.array([0.0, -0.0, 5e-324, -5e-324, 2.2e-308, 1.7e308, np.nan, np.inf, -np.inf])
SCALES = np.array([1e-300, 1e-150, 1e-20, 1e-3, 1.0, 1e3, 1e20, 1e150, 1e300])


def adversarial(rng):
    k = rng.integers(4)
    x = rng.uniform(-10, 10)
    return [x, x * 1e-300, x * 1e300, SPECIALS[rng.integers(len(SPECIALS))]][k]


def _triangle_arrays(rng):
    p, n = rng.uniform(-3, 3, (3, 3)), rng.uniform(-3, 3, (3, 3))
    r = rng.random()
    if r < 0.05:
        p[1] = p[0]  # duplicate vertex
    elif r < 0.08:
        p[2] = p[0] + 0.5 * (p[1] - p[0])  # collinear
    elif r < 0.11:
        n[rng.integers(3)] = 0.0  # zero normal
    return p, n


def _errors_named(fn):
    """fn() -> paths or None; ValueError must name an argument (NotImplementedError: a chain of
    three or more vertices); anything else is Unclear."""
    import fuzz_cases as F

    try:
        return fn()
    except ValueError as exc:
        try:
            F.assert_names_argument(exc)
        except AssertionError as a:
            raise Unclear(str(a)) from None
        return None
    except NotImplementedError as exc:
        if "vertices" not in str(exc) and "chain" not in str(exc):
            raise Unclear(f"NotImplementedError: {exc}") from None
        return None


def _check(paths, k, cfg=None):
    """The paths pass validation, against cfg's tolerances where it loosens the defaults."""
    import fuzz_cases as F

    residual = max(1e-9, cfg.residual_tolerance) if cfg is not None else 1e-9
    inside = max(1e-6, cfg.inside_tolerance + 1e-9) if cfg is not None else 1e-6
    try:
        F.check_paths(paths, k, residual, inside)
    except AssertionError as a:
        raise Unclear(f"a returned path fails validation: {a}") from None


def run_one(rng):
    import specpoly

    chain = "RT"[rng.integers(2)]
    p, n = _triangle_arrays(rng)
    a, b = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
    scale, offset = SCALES[rng.integers(len(SCALES))], rng.choice([0.0, 1.0, 1e8, -1e15], 3)
    with np.errstate(over="ignore", invalid="ignore"):
        p, a, b = (x * scale + offset * scale for x in (p, a, b))
    arrays = [p, n, a, b]
    for _ in range(rng.integers(0, 3)):  # poison up to two coordinates
        arr = arrays[rng.integers(4)]
        arr.flat[rng.integers(arr.size)] = adversarial(rng)
    eta = None if chain == "R" else (rng.uniform(1.05, 2.5) if rng.random() < 0.7 else adversarial(rng))

    def go():
        tri = specpoly.Triangle(arrays[0], arrays[1], eta)
        return specpoly.solve(chain, [tri], arrays[2], arrays[3])

    paths = _errors_named(go)
    if paths is not None:
        _check(paths, 1)
        return "paths" if paths else "none"
    return "error"


def run_triangle(rng):
    import specpoly

    shapes = [(3, 3), (3, 3), (3, 3), (2, 3), (3, 2), (9,), (3, 3, 1), (), (0, 3)]
    shape = shapes[rng.integers(len(shapes))]
    p = rng.normal(size=shape)
    n = rng.normal(size=(3, 3))
    form = rng.integers(6)
    if form == 0:
        p = p.astype(np.complex128) + 1j * rng.normal(size=shape)
    elif form == 1:
        p = p.tolist()
        if shape == (3, 3):
            p[rng.integers(3)][rng.integers(3)] = ["x", None, "1.5", [1, 2], {}][rng.integers(5)]
    elif form == 2:
        p = p.astype(object)
    elif form == 3:
        p = np.asfortranarray(p.astype(np.float32))
    elif form == 4 and p.size:
        p.flat[rng.integers(p.size)] = adversarial(rng)
    bad_eta = [-1.0, 0.0, 1.0, np.nan, np.inf, "1.5", [1.5], adversarial(rng)]
    eta = [None, 1.5][rng.integers(2)] if rng.random() < 0.5 else bad_eta[rng.integers(len(bad_eta))]

    def go():
        return specpoly.Triangle(p, n, eta)

    try:
        tri = _errors_named(go)
    except TypeError as exc:  # numpy's own message for a nested list of mixed types
        if "triangle" not in str(exc).lower() and not any(k in str(exc) for k in ("p", "n", "eta")):
            raise Unclear(f"TypeError: {exc}") from None
        return "error"
    if tri is None:
        return "error"
    if not (np.all(np.isfinite(tri.p)) and np.all(np.isfinite(tri.n))):
        raise Unclear("a Triangle was built from non-finite values")
    return "built"


CONFIG_FLOATS = ("domain_margin", "duplicate_distance", "inside_tolerance", "residual_tolerance")
CONFIG_INTS = ("newton_iterations", "newton_seeds", "polish_iterations", "stop_after_stage")
INT_VALUES = (-2**31, -7, -1, 0, 1, 2, 3, 4, 5, 64, 65, 256, 257, 10_000, 2**31 - 1)
GOOD_ONE = None


def run_config(rng):
    import specpoly

    cfg = specpoly.SolverConfig()
    for _ in range(rng.integers(1, 4)):
        if rng.random() < 0.5:
            name = CONFIG_FLOATS[rng.integers(len(CONFIG_FLOATS))]
            value = adversarial(rng) if rng.random() < 0.6 else float(10.0 ** rng.uniform(-16, 1))
        else:
            name = CONFIG_INTS[rng.integers(len(CONFIG_INTS))]
            value = int(INT_VALUES[rng.integers(len(INT_VALUES))])
        setattr(cfg, name, value)
    cfg.exclusion_test = bool(rng.integers(2))
    method = ["polynomial", "newton"][rng.integers(2)]
    chain = ["R", "T", "RR", "TT"][rng.integers(4)]
    tris = [specpoly.Triangle([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], [[0, 0, 1]] * 3, 1.5 if c == "T" else None)
            for c in chain]
    if len(chain) == 2:
        tris[1] = specpoly.Triangle([[-1, -1, 1], [1, -1, 1], [0, 1, 1.2]], [[0, 0.1, -1]] * 3,
                                    1.5 if chain[1] == "T" else None)
    a, b = [0.1, 0.2, 2.0], [0.3, -0.1, 1.5 if len(chain) == 2 else 3.0]
    if chain == "T":
        b = [0.3, -0.1, -2.0]
    paths = _errors_named(lambda: specpoly.solve(chain, tris, a, b, method=method, config=cfg))
    if paths is None:
        return "error"
    _check(paths, len(chain), cfg)
    return "paths" if paths else "none"


def run_batch(rng):
    import specpoly

    shapes = [(0, 1, 3, 3), (2, 1, 3, 3), (5, 1, 3, 3), (2, 3, 3), (2, 1, 3), (1, 1, 3, 4), (3, 2, 3, 3)]
    shape = shapes[rng.integers(len(shapes))]
    chain = "R" if shape[1:2] != (2,) else ["RR", "TT"][rng.integers(2)]
    P = rng.normal(size=shape)
    N = np.zeros(shape)
    if shape[-1] == 3:
        N[..., 2] = 1.0
    if rng.random() < 0.5 and P.size:
        P.flat[rng.integers(P.size)] = adversarial(rng)
    dtype = [np.float64, np.float32, np.int64, np.complex128, object][rng.integers(5)]
    with np.errstate(invalid="ignore", over="ignore"):
        P = P.astype(dtype)
    if rng.random() < 0.5:
        P = np.asfortranarray(P)
    rows = shape[0]
    a = rng.normal(size=(rows, 3)) + [0, 0, 2] if rng.random() < 0.7 else rng.normal(size=3)
    b = rng.normal(size=(rows, 3)) + [0, 0, 2] if rng.random() < 0.7 else rng.normal(size=(rows + 1, 3))
    eta = None if "T" not in chain else [1.5, np.nan, -1.0, np.ones((rows, 2)) * 1.5][rng.integers(4)]
    res = _errors_named(lambda: specpoly.solve_batch(chain, P, N, a, b, eta=eta, threads=1))
    if res is None:
        return "error"
    k = len(chain)
    if res.uv.shape[1:] != (k, 2) or not np.all(res.residual <= 1e-9) or not np.all(np.isfinite(res.points)):
        raise Unclear("solve_batch returned a path that fails validation")
    return "solved"


def run_two(rng):
    import specpoly

    chain = ["RR", "RT", "TR", "TT"][rng.integers(4)]
    eta = rng.uniform(1.05, 2.5)
    tris = []
    for c in chain:
        p, n = _triangle_arrays(rng)
        tris.append((p, n, eta if c == "T" else None))
    a, b = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
    if rng.random() < 0.1:
        arr = [a, b, tris[0][0], tris[1][1]][rng.integers(4)]
        arr.flat[rng.integers(arr.size)] = adversarial(rng)

    def go():
        return specpoly.solve(chain, [specpoly.Triangle(*t) for t in tris], a, b)

    paths = _errors_named(go)
    if paths is None:
        return "error"
    _check(paths, 2)
    return "paths" if paths else "none"


def _ints(rng, n, hi=10_000):
    return [int(x) for x in rng.integers(0, hi, n)]


def _byte_ops(rng):
    return [(int(rng.integers(4)), float(rng.random()), int(rng.integers(256)), int(rng.integers(1, 65)))
            for _ in range(rng.integers(0, 7))]


def _in_tmp(fn):
    with tempfile.TemporaryDirectory() as d:
        return fn(d)


def run_scene(rng):
    import fuzz_cases as F

    xml_ops = [tuple(_ints(rng, 1, 4) + _ints(rng, 2)) for _ in range(rng.integers(0, 5))]
    scene, target = int(rng.integers(10_000)), int(rng.integers(3))
    try:
        return _in_tmp(lambda d: F.load_and_render(F.corrupt_scene(scene, target, _byte_ops(rng), xml_ops, d)))
    except AssertionError as a:
        raise Unclear(str(a)) from None


def run_case(rng):
    import fuzz_cases as F
    from specpoly.examples import EXAMPLES

    example = sorted(EXAMPLES)[rng.integers(len(EXAMPLES))]
    ops = [tuple(_ints(rng, 3)) for _ in range(rng.integers(0, 5))]
    text = F.case_text(example, ops, _byte_ops(rng))
    method = ["polynomial", "newton"][rng.integers(2)]

    def go(d):
        with open(os.path.join(d, "case.json"), "wb") as fh:
            fh.write(text)
        return F.run_cli(["solve", "case.json", "--method", method], d)

    rc, out, err = _in_tmp(go)
    try:
        F.check_cli(rc, out, err)
        if rc == 0:
            result = json.loads(out)
            assert all(p["residual"] <= 1e-9 for p in result["paths"])
    except AssertionError as a:
        raise Unclear(str(a)) from None
    return f"status {rc}"


def run_cli(rng):
    import fuzz_cases as F

    options = rng.integers(0, 6) if rng.random() < 0.7 else 0  # some command lines without options
    argv = F.argv_for(*_ints(rng, 3), [tuple(_ints(rng, 2)) for _ in range(options)],
                      _ints(rng, int(rng.integers(0, 3))) if rng.random() < 0.2 else [])
    rc, out, err = _in_tmp(lambda d: F.run_cli(argv, d))
    try:
        F.check_cli(rc, out, err)
    except AssertionError as a:
        raise Unclear(f"{argv}: {a}") from None
    return f"status {rc}"


RUNNERS = {"one": run_one, "triangle": run_triangle, "config": run_config, "batch": run_batch, "two": run_two,
           "scene": run_scene, "case": run_case, "cli": run_cli}


def run_input(kind, seed, i):
    """One input: its outcome name, or ("unclear", message)."""
    rng = np.random.default_rng([seed, KINDS.index(kind), i])
    try:
        return RUNNERS[kind](rng)
    except Unclear as exc:
        return ("unclear", str(exc)[:500])
    except Exception as exc:  # noqa: BLE001 (anything else escaping is an unclear error)
        where = "".join(traceback.format_tb(exc.__traceback__)[-2:])  # the innermost frames
        return ("unclear", f"{type(exc).__name__}: {exc}"[:300] + " | " + where[-600:])


# --- worker and supervisor ------------------------------------------------------------------

def worker(kind, seed, start, count, every):
    """Runs inputs start .. start+count-1, printing one JSON line per `every` inputs (and one per
    unclear outcome) so that the supervisor sees progress; the last line says done."""
    import warnings

    warnings.simplefilter("ignore")
    # the reports go to the pipe on a descriptor of their own; what the library's C++ side (or
    # Mitsuba's log) writes to standard output goes nowhere
    proto = os.fdopen(os.dup(1), "w")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)

    def say(msg):
        proto.write(json.dumps(msg) + "\n")
        proto.flush()

    outcomes, t0, told, since = {}, time.perf_counter(), time.perf_counter(), 0
    slowest = (0.0, start)
    for i in range(start, start + count):
        t = time.perf_counter()
        out = run_input(kind, seed, i)
        took = time.perf_counter() - t
        slowest = max(slowest, (took, i))
        if took > SLOW_SECONDS:
            say({"slow": i, "seconds": took})
        if isinstance(out, tuple):
            say({"unclear": i, "message": out[1]})
            out = "unclear"
        outcomes[out] = outcomes.get(out, 0) + 1
        since += 1
        now = time.perf_counter()
        if since >= every or now - told > 5.0 or i == start + count - 1:
            say({"done_through": i, "outcomes": outcomes, "seconds": now - t0, "slowest": slowest})
            outcomes, told, since = {}, now, 0
    say({"finished": True})


def _spawn(kind, seed, start, count, every):
    cmd = [sys.executable, "-X", "faulthandler", os.path.abspath(__file__), "--worker", kind, str(seed), str(start),
           str(count), str(every)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout] + [lines.put(None)], daemon=True).start()
    return proc, lines


def supervise(kind, seed, count, hang_seconds, report):
    """Runs `count` inputs of one kind in a worker, restarting it after a crash or a hang
    (re-running the unfinished block one input per report to name the input, then skipping it)."""
    totals = {"inputs": 0, "crashes": [], "hangs": [], "unclear": [], "slow": [], "outcomes": {}, "seconds": 0.0,
              "slowest": [0.0, 0]}
    next_i, every = 0, HEARTBEAT
    t0 = time.perf_counter()
    while next_i < count:
        proc, lines = _spawn(kind, seed, next_i, count - next_i, every)
        last = next_i - 1
        finished = False
        while True:
            try:
                line = lines.get(timeout=hang_seconds)
            except queue.Empty:
                proc.kill()
                proc.wait()
                if every > 1:  # name the input: re-run from the first unreported one, one per line
                    every = 1
                    next_i = last + 1
                    break
                totals["hangs"].append([kind, seed, last + 1])
                report(f"  {kind}: HANG at input {last + 1} (--replay {kind} {seed} {last + 1})")
                next_i, every = last + 2, HEARTBEAT
                totals["inputs"] += 1
                break
            if line is None:
                rc = proc.wait()
                if finished and rc == 0:
                    next_i = count
                    break
                if every > 1:
                    every = 1
                    next_i = last + 1
                    break
                totals["crashes"].append([kind, seed, last + 1, rc])
                report(f"  {kind}: CRASH (status {rc}) at input {last + 1} (--replay {kind} {seed} {last + 1})")
                next_i, every = last + 2, HEARTBEAT
                totals["inputs"] += 1
                break
            msg = json.loads(line)
            if "slow" in msg:
                totals["slow"].append([kind, seed, msg["slow"], msg["seconds"]])
                report(f"  {kind}: slow input {msg['slow']}: {msg['seconds']:.0f} s (--replay {kind} {seed} {msg['slow']})")
            elif "unclear" in msg:
                totals["unclear"].append([kind, seed, msg["unclear"], msg["message"]])
                report(f"  {kind}: UNCLEAR at input {msg['unclear']}: {msg['message'][:200]}")
            elif "done_through" in msg:
                totals["inputs"] += msg["done_through"] - last
                last = msg["done_through"]
                for k, v in msg["outcomes"].items():
                    totals["outcomes"][k] = totals["outcomes"].get(k, 0) + v
                totals["slowest"] = max(totals["slowest"], msg["slowest"])
                if every == 1 and last >= next_i + HEARTBEAT:  # past the block that failed: full speed
                    proc.kill()
                    proc.wait()
                    next_i, every = last + 1, HEARTBEAT
                    break
            elif msg.get("finished"):
                finished = True
    totals["seconds"] = time.perf_counter() - t0
    totals["seed"] = seed
    return totals


def _git_commit():
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except OSError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--inputs", type=int, default=1_000_000, help="inputs in all (split by kind as in SHARES)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--hang-seconds", type=float, default=600.0,
                    help="a worker silent this long is hung; inputs that finish after more than 30 s are reported "
                         "as slow")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "fuzz_long.json"))
    ap.add_argument("--replay", nargs=3, metavar=("KIND", "SEED", "INDEX"))
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        kind, seed, start, count, every = args.worker
        worker(kind, int(seed), int(start), int(count), int(every))
        return 0
    if args.replay:
        kind, seed, i = args.replay[0], int(args.replay[1]), int(args.replay[2])
        print(kind, seed, i, "->", run_input(kind, seed, i))
        return 0

    kinds = [k for k in args.kinds.split(",") if k]
    share = sum(SHARES[k] for k in kinds)
    counts = {k: int(round(args.inputs * SHARES[k] / share)) for k in kinds}
    # each kind's inputs split into one job per worker (seeds seed, seed+1, ...), longest first
    jobs = []
    for k in kinds:
        per = [counts[k] // args.workers + (w < counts[k] % args.workers) for w in range(args.workers)]
        jobs += [(k, args.seed + w, n) for w, n in enumerate(per) if n]
    jobs.sort(key=lambda j: -j[2] * {"two": 20, "scene": 50, "case": 20, "cli": 100}.get(j[0], 1))
    print(f"fuzz_long: {sum(counts.values())} inputs ({', '.join(f'{k} {v}' for k, v in counts.items())}), "
          f"{args.workers} workers, seed {args.seed}", flush=True)
    lock = threading.Lock()
    results = []

    def report(text):
        with lock:
            print(text, flush=True)

    pending = list(jobs)

    def run_jobs():
        while True:
            with lock:
                if not pending:
                    return
                kind, seed, n = pending.pop(0)
            t = supervise(kind, seed, n, args.hang_seconds, report)
            with lock:
                results.append((kind, t))
                print(f"  {kind} (seed {seed}): {t['inputs']} inputs in {t['seconds']:.0f} s", flush=True)

    t0 = time.perf_counter()
    threads = [threading.Thread(target=run_jobs) for _ in range(args.workers)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0

    table = {}
    for kind, t in results:
        row = table.setdefault(kind, {"inputs": 0, "crashes": [], "hangs": [], "unclear": [], "slow": [], "outcomes": {},
                                      "worker_seconds": 0.0, "slowest": [0.0, None, 0]})
        row["inputs"] += t["inputs"]
        if t["slowest"][0] > row["slowest"][0]:
            row["slowest"] = [t["slowest"][0], t["seed"], t["slowest"][1]]
        row["worker_seconds"] += t["seconds"]
        for key in ("crashes", "hangs", "unclear", "slow"):
            row[key] += t[key]
        for k, v in t["outcomes"].items():
            row["outcomes"][k] = row["outcomes"].get(k, 0) + v
    print(f"\n{'kind':9s} {'inputs':>9s} {'crashes':>7s} {'hangs':>5s} {'unclear':>7s} {'slow':>5s} {'us/input':>9s} "
          f"{'slowest':>8s}  outcomes")
    for kind in kinds:
        row = table.get(kind, {"inputs": 0, "crashes": [], "hangs": [], "unclear": [], "slow": [], "outcomes": {},
                               "worker_seconds": 0.0, "slowest": [0.0, None, 0]})
        cost = 1e6 * row["worker_seconds"] / max(row["inputs"], 1)
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(row["outcomes"].items()))
        print(f"{kind:9s} {row['inputs']:9d} {len(row['crashes']):7d} {len(row['hangs']):5d} "
              f"{len(row['unclear']):7d} {len(row['slow']):5d} {cost:9.0f} {row['slowest'][0]:7.2f}s  {outcomes}")
    total = {key: sum(len(r[key]) for r in table.values()) for key in ("crashes", "hangs", "unclear")}
    slow = sum(len(r["slow"]) for r in table.values())
    inputs = sum(r["inputs"] for r in table.values())
    print(f"{'all':9s} {inputs:9d} {total['crashes']:7d} {total['hangs']:5d} {total['unclear']:7d} {slow:5d}"
          f"   ({wall / 60:.1f} min on {args.workers} workers)")
    import specpoly

    doc = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
           "commit": _git_commit(), "specpoly": specpoly.__version__,
           "config": {"inputs": args.inputs, "workers": args.workers, "seed": args.seed, "kinds": kinds,
                      "hang_seconds": args.hang_seconds},
           "wall_seconds": wall, "inputs": inputs, "totals": total, "kinds": table}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")
    return 1 if any(total.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
