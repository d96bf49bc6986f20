"""Benchmark of the cold start: the first ``hil sim`` with an empty Numba cache, then a warm one.

Each measurement is a subprocess ``python -m hil sim --scenario paper_tipin --quiet`` (plant only,
and ``--ecu ams``) with ``NUMBA_CACHE_DIR`` pointing at a fresh empty folder: the cold run compiles
every kernel and fills that cache, the warm run right after it loads them. Wall time with
``time.perf_counter`` around the subprocess, CPU time (user + system) of the child from
``resource.getrusage(RUSAGE_CHILDREN)``: on a shared host the CPU time is the figure that does not
depend on the neighbours.

Usage::

    .venv/bin/python scripts/bench_coldstart.py [--repeat N] [--case plant|ams]...
        [--root DIR]... [--profile]

``--root DIR`` runs the hil tree in ``DIR`` (``PYTHONPATH=DIR``; e.g. a worktree of the base
commit); several roots are run alternately (A/B/A/B) and the medians compared. ``--profile`` adds
per-kernel compile seconds of the cold run (exclusive of the callees it pulled in, wall and CPU)
from Numba's ``numba:compile`` events, and where each function's compile went by Numba's own pass
timers (``overload.metadata["pipeline_times"]``, wall seconds): IR inlining (``inline="always"``
callees copied in), type inference (inclusive of the callees it compiled), lowering (LLVM IR, LLVM
optimisation and machine code, the Python wrapper) and the rest.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {"plant": [], "ams": ["--ecu", "ams"]}


def _child_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _run(root: Path, cache_dir: str, extra: list[str], profile: bool) -> dict:
    """One ``hil sim`` subprocess; wall and CPU seconds (and the compile profile if asked)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(root))
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "log.csv")
        prof = os.path.join(tmp, "profile.json")
        argv = ["sim", "--scenario", "paper_tipin", "--quiet", "--out", out, *extra]
        if profile:
            cmd = [sys.executable, __file__, "--child-profile", prof, "--", *argv]
        else:
            cmd = [sys.executable, "-m", "hil", *argv]
        cpu0 = _child_cpu_s()
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, cwd=root, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        cpu = _child_cpu_s() - cpu0
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
        res = {"wall_s": wall, "cpu_s": cpu, "stderr": proc.stderr.strip()}
        if profile:
            child = json.loads(Path(prof).read_text())
            res["profile"], res["passes"] = child["rows"], child["passes"]
    return res


def _child_profile(path: str, argv: list[str]) -> int:
    """Run ``hil argv`` in this process and write per-dispatcher compile seconds to ``path``."""
    from numba.core import event as ev

    stack: list[list] = []
    rows: dict[str, list[float]] = {}

    class _Listener(ev.Listener):
        def on_start(self, event: ev.Event) -> None:
            stack.append([time.perf_counter(), time.process_time(), 0.0, 0.0])

        def on_end(self, event: ev.Event) -> None:
            w0, c0, cw, cc = stack.pop()
            w = time.perf_counter() - w0
            c = time.process_time() - c0
            if stack:
                stack[-1][2] += w
                stack[-1][3] += c
            f = event.data["dispatcher"].py_func
            r = rows.setdefault(f"{f.__module__}.{f.__name__}", [0, 0.0, 0.0, 0.0, 0.0])
            r[0] += 1
            r[1] += w - cw
            r[2] += c - cc
            r[3] += w
            r[4] += c

    ev.register("numba:compile", _Listener())
    from hil.cli import main

    rc = main(argv)
    Path(path).write_text(json.dumps({"rows": rows, "passes": _pass_seconds()}))
    return rc


#: Numba pass names (without their number) -> column of the pass table
_PASS_COLUMNS = {"inline_inlinables": "inline", "nopython_type_inference": "typing",
                 "native_lowering": "lowering"}


def _pass_seconds() -> dict[str, dict[str, float]]:
    """Wall seconds of Numba's compiler passes per compiled function of this process."""
    import gc

    from numba.core.registry import CPUDispatcher

    out: dict[str, dict[str, float]] = {}
    for obj in gc.get_objects():
        if not isinstance(obj, CPUDispatcher):
            continue
        for ov in obj.overloads.values():
            for passes in (ov.metadata or {}).get("pipeline_times", {}).values():
                f = obj.py_func
                cols = out.setdefault(f"{f.__module__}.{f.__name__}", {})
                for name, t in passes.items():
                    col = _PASS_COLUMNS.get(name.split("_", 1)[1], "other")
                    cols[col] = cols.get(col, 0.0) + t.init + t.run + t.finalize
    return out


def main() -> int:
    """Measure and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="cold+warm pairs per case and root")
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="default: both")
    ap.add_argument("--root", action="append", type=Path, help="hil tree(s) to run "
                    "(default: this one); several are run alternately")
    ap.add_argument("--profile", action="store_true", help="per-kernel compile seconds too")
    ap.add_argument("--json", help="also write the figures as JSON")
    ap.add_argument("--child-profile", help=argparse.SUPPRESS)
    ap.add_argument("rest", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child_profile:
        return _child_profile(args.child_profile, args.rest)
    roots = [r.resolve() for r in (args.root or [ROOT])]
    cases = args.case or list(CASES)
    results: dict[str, dict[str, list[dict]]] = {}
    for rep in range(args.repeat):
        for case in cases:
            for root in roots:
                with tempfile.TemporaryDirectory(prefix="hil-numba-cold-") as cache:
                    cold = _run(root, cache, CASES[case], args.profile)
                    warm = _run(root, cache, CASES[case], False)
                results.setdefault(str(root), {}).setdefault(case, []).append(
                    {"cold": cold, "warm": warm})
                print(f"[{rep + 1}/{args.repeat}] {root.name} {case}: cold {cold['wall_s']:.1f} s "
                      f"wall / {cold['cpu_s']:.1f} s CPU, warm {warm['wall_s']:.1f} s wall / "
                      f"{warm['cpu_s']:.1f} s CPU", flush=True)
    print()
    print(f"{'tree':24s} {'case':6s} {'cold wall s':>11s} {'cold CPU s':>10s} "
          f"{'warm wall s':>11s} {'warm CPU s':>10s}   (medians of {args.repeat})")
    for root, by_case in results.items():
        for case, runs in by_case.items():
            def med(kind: str, what: str, rs: list[dict] = runs) -> float:
                return statistics.median(r[kind][what] for r in rs)
            print(f"{Path(root).name:24s} {case:6s} {med('cold', 'wall_s'):11.1f} "
                  f"{med('cold', 'cpu_s'):10.1f} {med('warm', 'wall_s'):11.1f} "
                  f"{med('warm', 'cpu_s'):10.1f}")
    if args.profile:
        for root, by_case in results.items():
            for case, runs in by_case.items():
                prof = runs[-1]["cold"]["profile"]
                print(f"\ncompile seconds, {Path(root).name} {case} (last cold run; exclusive of "
                      "callees / inclusive)")
                print(f"{'function':48s} {'n':>2s} {'excl CPU':>8s} {'excl wall':>9s} "
                      f"{'incl CPU':>8s} {'incl wall':>9s}")
                for name, r in sorted(prof.items(), key=lambda kv: -kv[1][2]):
                    if r[4] >= 0.05:
                        print(f"{name:48s} {r[0]:2.0f} {r[2]:8.1f} {r[1]:9.1f} {r[4]:8.1f} "
                              f"{r[3]:9.1f}")
                passes = runs[-1]["cold"]["passes"]
                print(f"\nNumba pass wall seconds, {Path(root).name} {case} (typing includes the "
                      "callees it compiled)")
                print(f"{'function':48s} {'inline':>7s} {'typing':>7s} {'lowering':>8s} "
                      f"{'other':>7s}")
                for name, c in sorted(passes.items(), key=lambda kv: -sum(kv[1].values()))[:25]:
                    print(f"{name:48s} {c.get('inline', 0.0):7.2f} {c.get('typing', 0.0):7.2f} "
                          f"{c.get('lowering', 0.0):8.2f} {c.get('other', 0.0):7.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
