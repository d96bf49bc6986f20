"""Benchmark of the offline runs: real-time factors of a plant-only run and of lockstep runs.

Measured side by side in one process, JIT compilation excluded (one warm-up run first):

- plant only (ideal fuel, the fused njit loop): 200 s of the looping drive trace with a 0.1 s
  record period (issue 2: >= 1000x real time; docs/architecture.md section 4: >= 2000x for a pure kernel run);
- lockstep with the reference ECU and the CAN codec on python-can's virtual bus: the paper's
  example with each baseline and a 12 s idle run (issue 3: >= 100x; docs/architecture.md section 4: >= 200x).

The repeats are interleaved (every case once, then again), each figure is the median, and the
``/ plant`` column is each case's end-to-end factor over its plant-only twin's of the same round (``(CPU)``:
the same on the process's CPU time, which a shared host's neighbours do not stretch); the bare
kernel (``hil.engine.kernel.step`` in an njit loop, as ``scripts/bench_kernel.py`` times it) is
measured in the same rounds, and the plant-only run's step rate is given as a fraction of it.

Usage: ``.venv/bin/python scripts/bench_offline.py [--repeat N] [--json FILE]``. Prints a table.

Side by side, two (or more) source trees from one venv, interleaved round by round (A, B, A, B,
...; see ``scripts/_ab.py``), each run a child process of this script with the tree's
``PYTHONPATH`` and its own ``NUMBA_CACHE_DIR``; medians over the rounds and ratios to the first::

    .venv/bin/python scripts/bench_offline.py --tree /tmp/base --tree . --rounds 4 [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _ab import add_tree_arguments, child, interleave, print_ab_table, trees_from_args

CASES = (
    # (label, scenario, ecu, duration_s, record_period_s, target factor)
    ("plant only, 200 s, record 0.1 s", "drive_trace", None, 200.0, 0.1, 1000.0),
    ("lockstep AMS, paper example 3 s", "paper_tipin", "ams", None, 1e-3, 100.0),
    ("lockstep speed-density, paper example", "paper_tipin", "speed-density", None, 1e-3, 100.0),
    ("lockstep AMS, idle load step 12 s", "idle_load_step", "ams", None, 1e-3, 100.0),
    # the plant-only twins of the lockstep cases (same scenario, length and record period): the
    # '/ plant' column divides a lockstep case's end-to-end factor by its twin's, same round
    ("plant only, paper example 3 s", "paper_tipin", None, None, 1e-3, 100.0),
    ("plant only, idle load step 12 s", "idle_load_step", None, None, 1e-3, 100.0),
    ("lockstep AMS, 200 s, record 0.1 s", "drive_trace", "ams", 200.0, 0.1, 100.0),
)
#: the plant-only twin of each case (its index in CASES), by case index
TWIN = {1: 4, 2: 4, 3: 5, 6: 0, 0: 0, 4: 4, 5: 5}


def _bare_kernel_factor(sim_s: float = 20.0) -> float:
    """Real-time factor of the plant kernel alone (0.5 ms steps in an njit loop, no I/O)."""
    from bench_kernel import _loop as bare_kernel_loop

    from hil.config import load_config
    from hil.engine import layout as lay
    from hil.engine.model import EngineModel, default_inputs
    from hil.engine.params import params_from_config

    tree = load_config().tree
    p = params_from_config(tree)
    dt_s = 5e-4
    m = EngineModel(p, dt_s)
    u = default_inputs(tree)
    u[lay.U_THROTTLE_DEG] = 5.0
    m.trim(u)
    n = round(sim_s / dt_s)
    t0 = time.perf_counter()
    bare_kernel_loop(m.st, p, m.u, dt_s, m.y, n)
    return sim_s / (time.perf_counter() - t0)


#: short names of the cases in the side-by-side table
SHORT = ("plant", "AMS", "SD", "idle", "plant 3s", "plant 12s", "AMS 200s")


def side_by_side(args: argparse.Namespace) -> int:
    """``--tree``: this script in each tree, interleaved; the table of medians and ratios."""
    trees = trees_from_args(args)
    out_dir = Path(tempfile.mkdtemp(prefix="hil-bench-offline-"))

    def run(tree: Any, rnd: int) -> dict[str, Any] | None:
        out = out_dir / f"{rnd}-{trees.index(tree)}.json"
        me = str(Path(__file__).resolve())
        proc = child([me, "--repeat", str(args.repeat), "--json", str(out)], tree, 3600)
        if proc.returncode != 0 or not out.exists():
            print(f"{tree.label}: failed (rc {proc.returncode}): {proc.stderr[-800:]}")
            return None
        rows = json.loads(out.read_text())
        return {short: row["realtime_factor"] for short, row in zip(SHORT, rows[: len(SHORT)], strict=True)}

    print("lockstep speed side by side: x real time of the run loop (higher is faster), "
          f"median of {args.repeat} per run")
    for i, (label, *_rest) in enumerate(CASES):
        print(f"  {SHORT[i]}: {label}")
    results = interleave(trees, args.rounds, run)
    print()
    rows = print_ab_table(results, [(s, f"{s} x") for s in SHORT])
    if args.json:
        Path(args.json).write_text(json.dumps({"trees": rows, "runs": results}, indent=2))
    return 0


def main() -> int:
    """Run every case ``--repeat`` times; print the median real-time factor against its target."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="also write the figures as JSON")
    ap.add_argument("--rounds", type=int, default=3, help="with --tree: rounds of A, B (default 3)")
    add_tree_arguments(ap)
    args = ap.parse_args()
    if args.tree:
        return side_by_side(args)
    import hil
    from hil.config import load_config
    from hil.scenario import load_scenario

    # ask the tree, not the import system: the venv's editable install supplies the modules a
    # tree lacks (hil.runner for a tree from before hil/target/ became hil/runner/)
    if (Path(hil.__file__).parent / "runner" / "offline.py").exists():
        from hil.runner.offline import simulate
    else:
        from hil.target.offline import simulate  # type: ignore[no-redef]
    cfg = load_config()
    scenarios = {name: load_scenario(name) for _, name, _, _, _, _ in CASES}
    for _, name, ecu, _, record_s, _ in CASES:  # JIT warm-up (or cache load)
        simulate(cfg, scenarios[name], ecu=ecu, duration_s=0.05, record_period_s=record_s)
    _bare_kernel_factor(0.01)
    factors: list[list[float]] = [[] for _ in CASES]
    end_to_end: list[list[float]] = [[] for _ in CASES]
    ratios: list[list[float]] = [[] for _ in CASES]
    cpu_ratios: list[list[float]] = [[] for _ in CASES]  # the same on this process's CPU time
    cpu_s: list[float] = [0.0] * len(CASES)
    bare: list[float] = []
    for _ in range(args.repeat):  # interleaved: every case once per round
        bare.append(_bare_kernel_factor())
        for i, (_, name, ecu, duration_s, record_s, _) in enumerate(CASES):
            t0, c0 = time.perf_counter(), time.process_time()
            r = simulate(cfg, scenarios[name], ecu=ecu, duration_s=duration_s,
                         record_period_s=record_s)
            wall = time.perf_counter() - t0
            cpu_s[i] = time.process_time() - c0  # what a shared host's neighbours do not add
            factors[i].append(float(r.info["realtime_factor"]))  # the run loop alone
            end_to_end[i].append(float(r["time_s"][-1]) / wall)  # with set-up: DBC, trim, buses
        for i in range(len(CASES)):
            ratios[i].append(end_to_end[i][-1] / end_to_end[TWIN[i]][-1])
            # a case and its twin simulate the same time: the speed ratio is the CPU time's inverse
            cpu_ratios[i].append(cpu_s[TWIN[i]] / cpu_s[i])
    rows = [{"case": label, "realtime_factor": statistics.median(factors[i]),
             "end_to_end": statistics.median(end_to_end[i]),
             "end_to_end_over_plant": statistics.median(ratios[i]),
             "end_to_end_over_plant_cpu": statistics.median(cpu_ratios[i]), "target": target}
            for i, (label, _, _, _, _, target) in enumerate(CASES)]
    print(f"{'case':40s} {'x real time':>12s} {'with set-up':>12s} {'/ plant':>8s} "
          f"{'(CPU)':>6s} {'target':>8s}")
    for row in rows:
        ok = "ok" if row["realtime_factor"] >= row["target"] else "BELOW"
        print(f"{row['case']:40s} {row['realtime_factor']:12.0f} {row['end_to_end']:12.0f} "
              f"{row['end_to_end_over_plant']:8.2f} {row['end_to_end_over_plant_cpu']:6.2f} "
              f"{row['target']:8.0f} {ok}")
    bare_x = statistics.median(bare)
    plant_over_bare = statistics.median(
        [f / b for f, b in zip(factors[0], bare, strict=True)])
    print(f"bare kernel: {bare_x:.0f}x real time; plant-only run loop / bare kernel: "
          f"{plant_over_bare:.2f} (issue 12: >= 0.70)")
    print("'/ plant': end to end over the plant-only twin's, same round (issue 12: >= 0.50); "
          "'(CPU)': the same on the process's CPU time, which a busy host's neighbours do not "
          "stretch")
    rows.append({"case": "bare kernel", "realtime_factor": bare_x,
                 "plant_over_bare": plant_over_bare})
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
