"""Benchmark of the plant kernel: ns per step (hot, JIT excluded) and the real-time factor of `run`.

Usage: ``NUMBA_CACHE_DIR=.numba_cache .venv/bin/python scripts/bench_kernel.py [--sim-s 200]``

Figures printed:
- ``step``: ``hil.engine.kernel.step`` called from an njit loop (as the fused runners call it),
  ns per 0.5 ms step, best of several repeats, in wall time and in the thread's CPU time (on a
  shared host the CPU figure is the one that does not count the time the neighbours had the core);
- ``run``: an offline run of ``--sim-s`` simulated seconds recorded every 0.1 s through
  ``EngineModel.run`` (input rows built in Python beforehand), as a real-time factor;
- ``trim``: seconds per trim after JIT;
- ``jit``: wall and CPU seconds of each first call (a compile with an empty ``NUMBA_CACHE_DIR``,
  a cache load otherwise).
Targets (docs/architecture.md section 4): <= 1 us per step, pure kernel run >= 2000x real time.

Side by side: ``--root DIR`` (repeatable) runs this script once per tree in a subprocess with
``PYTHONPATH=DIR`` and a Numba cache of its own per tree, alternately (A/B/A/B, ``--repeat`` rounds),
and prints the median of each figure per tree and the ratios to the first tree. The first round
of each tree compiles into its fresh cache (its ``jit`` figures are the cold compile); later
rounds load it. ``--keep-cache DIR`` keeps those caches in ``DIR/<n>`` for a later run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..",
                                                      ".numba_cache"))

import numpy as np
from numba import njit

from hil.config.loader import load_config
from hil.engine import layout as lay
from hil.engine.kernel import EngineState, step
from hil.engine.model import EngineModel, default_inputs
from hil.engine.params import EngineParams, params_from_config

try:
    from hil.jit import compile_notice
except ImportError:  # a tree from before the compile notice (run with --root)
    def compile_notice(kernels: object) -> None:  # type: ignore[misc]
        """No notice in trees that have none."""


@njit(cache=True)
def _loop(st: EngineState, p: EngineParams, u: np.ndarray, dt_s: float, y: np.ndarray,
          n: int) -> int:
    """n steps with a slowly varying throttle (5 <-> 20 deg), as a runner would drive them."""
    bad = 0
    for k in range(n):
        u[lay.U_THROTTLE_DEG] = 12.5 + 7.5 * np.sin(k * 1e-4)
        if step(st, p, u, dt_s, y) != lay.STATUS_OK:
            bad += 1
    return bad


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=200.0, help="simulated seconds of the run")
    ap.add_argument("--dt", type=float, default=5e-4, help="step, s")
    ap.add_argument("--root", action="append", type=Path,
                    help="hil tree to run (repeatable: run alternately, medians compared)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds with --root")
    ap.add_argument("--keep-cache", type=Path, help="with --root: keep the per-tree caches here")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = ap.parse_args()
    if args.root:
        side_by_side(args)
        return
    tree = load_config().tree
    p = params_from_config(tree)
    dt = args.dt
    m = EngineModel(p, dt)
    u = default_inputs(tree)
    u[lay.U_THROTTLE_DEG] = 5.0

    compile_notice(("hil.engine.trim:trim_nb", "hil.engine.kernel:evaluate"))
    jit: list[str] = []
    fig: dict[str, float] = {}

    def first_call(label: str, fn: Callable[[], object]) -> None:
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        fig[f"jit_{label.replace(' ', '_')}_cpu_s"] = cpu
        jit.append(f"{label} {wall:.1f} s wall / {cpu:.1f} s CPU")

    first_call("trim", lambda: m.trim(u))
    t0 = time.perf_counter()
    n_trim = 20
    for _ in range(n_trim):
        m.trim(u)
    trim_s = (time.perf_counter() - t0) / n_trim

    first_call("step loop", lambda: _loop(m.st, p, m.u, dt, m.y, 10))
    n = 200_000
    best = best_cpu = float("inf")
    for _ in range(10):
        m.trim(u)
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        bad = _loop(m.st, p, m.u, dt, m.y, n)
        best_cpu = min(best_cpu, (time.thread_time_ns() - c0) / n)
        best = min(best, (time.perf_counter_ns() - t0) / n)
    fig["step_ns"] = best
    fig["step_cpu_ns"] = best_cpu
    print(f"step: {best:.0f} ns wall, {best_cpu:.0f} ns CPU per step (best of 10 x {n} steps, "
          f"dt {dt * 1e3:g} ms, {bad} non-OK steps)")

    n_steps = round(args.sim_s / dt)
    rows = np.tile(u, (n_steps, 1))
    t = np.arange(n_steps) * dt
    # the paper's tip-in / tip-out, repeated every 3 s
    rows[:, lay.U_THROTTLE_DEG] = np.interp(
        t % 3.0, [0.0, 1.0, 1.0 + 1 / 60, 2.0, 2.0 + 1 / 60, 3.0], [5, 5, 20, 20, 5, 5]
    )
    record_every = round(0.1 / dt)
    m.trim(u)
    first_call("run", lambda: m.run(rows[:10], 1))
    m.trim(u)
    t0 = time.perf_counter()
    rec = m.run(rows, record_every)
    wall = time.perf_counter() - t0
    fig["run_ns"] = wall / n_steps * 1e9
    fig["trim_ms"] = trim_s * 1e3
    print(f"run: {args.sim_s:g} s simulated in {wall:.3f} s wall = {args.sim_s / wall:.0f}x real "
          f"time ({wall / n_steps * 1e9:.0f} ns per step incl. recording, {rec.shape[0]} rows)")
    print(f"trim: {trim_s * 1e3:.1f} ms per trim")
    print("jit (first calls): " + "; ".join(jit))
    if args.json:
        print("BENCH_JSON " + json.dumps(fig))


def side_by_side(args: argparse.Namespace) -> None:
    """Run this script once per ``--root`` tree, alternately, and print medians and ratios."""
    roots = [r.resolve() for r in args.root]
    keep = args.keep_cache.resolve() if args.keep_cache else None
    tmp = None if keep else tempfile.TemporaryDirectory(prefix="hil-bench-kernel-")
    base = keep or Path(tmp.name)  # type: ignore[union-attr]
    runs: list[list[dict[str, float]]] = [[] for _ in roots]
    try:
        for rep in range(args.repeat):
            for i, root in enumerate(roots):
                cache = base / str(i)
                cache.mkdir(parents=True, exist_ok=True)
                env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache))
                cmd = [sys.executable, __file__, "--json", "--sim-s", str(args.sim_s),
                       "--dt", str(args.dt)]
                out = subprocess.run(cmd, env=env, cwd=root, capture_output=True, text=True,
                                     check=False)
                line = [x for x in out.stdout.splitlines() if x.startswith("BENCH_JSON ")]
                if out.returncode != 0 or not line:
                    raise RuntimeError(f"{root}: bench failed ({out.returncode}):\n{out.stderr}")
                fig = json.loads(line[0].split(" ", 1)[1])
                runs[i].append(fig)
                print(f"[{rep + 1}/{args.repeat}] {root}: step {fig['step_ns']:.0f} ns wall / "
                      f"{fig['step_cpu_ns']:.0f} ns CPU, run "
                      f"{fig['run_ns']:.0f} ns, trim {fig['trim_ms']:.1f} ms, first calls "
                      f"{fig.get('jit_trim_cpu_s', 0.0) + fig.get('jit_step_loop_cpu_s', 0.0):.1f}"
                      " s CPU", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    keys = ("step_ns", "step_cpu_ns", "run_ns", "trim_ms")
    print(f"\nmedians of {args.repeat} (load average {os.getloadavg()[0]:.2f})")
    print(f"{'tree':40s} " + " ".join(f"{k:>11s}" for k in keys) + "  CPU step ratio")
    ref = statistics.median(r["step_cpu_ns"] for r in runs[0])
    for root, rs in zip(roots, runs, strict=True):
        med = [statistics.median(r[k] for r in rs) for k in keys]
        # the ratio within each round (the neighbours' load is about the same for both trees)
        pair = statistics.median(r["step_cpu_ns"] / r0["step_cpu_ns"]
                                 for r, r0 in zip(rs, runs[0], strict=True))
        print(f"{str(root)[-40:]:40s} " + " ".join(f"{v:11.1f}" for v in med)
              + f"  {med[1] / ref:14.3f} (per round {pair:.3f})")


if __name__ == "__main__":
    main()
