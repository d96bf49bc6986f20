"""Benchmark of the offline runs: real-time factors of a plant-only run and of lockstep runs.

Measured side by side in one process, JIT compilation excluded (one warm-up run first):

- plant only (ideal fuel, the fused njit loop): 200 s of the looping drive trace with a 0.1 s
  record period (issue 2: >= 1000x real time; docs/architecture.md section 4: >= 2000x for a pure kernel run);
- lockstep with the reference ECU and the CAN codec on python-can's virtual bus: the paper's
  example with each baseline and a 12 s idle run (issue 3: >= 100x; docs/architecture.md section 4: >= 200x).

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
import tempfile
import time
from pathlib import Path
from typing import Any

from _ab import add_tree_arguments, child, interleave, print_ab_table, trees_from_args

CASES = (
    # (label, scenario, ecu, duration_s, record_period_s, target factor)
    ("plant only, 200 s, record 0.1 s", "drive_trace", None, 200.0, 0.1, 1000.0),
    ("lockstep AMS, paper example 3 s", "paper_tipin", "ams", None, 1e-3, 100.0),
    ("lockstep speed-density, paper example", "paper_tipin", "speed-density", None, 1e-3, 100.0),
    ("lockstep AMS, idle load step 12 s", "idle_load_step", "ams", None, 1e-3, 100.0),
)


#: short names of the cases in the side-by-side table
SHORT = ("plant", "AMS", "SD", "idle")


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
        return {short: row["realtime_factor"] for short, row in zip(SHORT, rows, strict=True)}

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
    rows = []
    for label, name, ecu, duration_s, record_s, target in CASES:
        scenario = load_scenario(name)
        simulate(cfg, scenario, ecu=ecu, duration_s=0.05, record_period_s=record_s)  # JIT warm-up
        factors, end_to_end = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            r = simulate(cfg, scenario, ecu=ecu, duration_s=duration_s, record_period_s=record_s)
            wall = time.perf_counter() - t0
            factors.append(float(r.info["realtime_factor"]))  # the run loop alone
            end_to_end.append(float(r["time_s"][-1]) / wall)  # with set-up: DBC, trim, buses
        rows.append({"case": label, "realtime_factor": statistics.median(factors),
                     "end_to_end": statistics.median(end_to_end), "target": target})
    print(f"{'case':40s} {'x real time':>12s} {'with set-up':>12s} {'target':>8s}")
    for row in rows:
        ok = "ok" if row["realtime_factor"] >= row["target"] else "BELOW"
        print(f"{row['case']:40s} {row['realtime_factor']:12.0f} {row['end_to_end']:12.0f} "
              f"{row['target']:8.0f} {ok}")
    plant = rows[0]["realtime_factor"]
    lock = rows[1]["realtime_factor"]
    print(f"ratio plant-only / lockstep (paper example): {plant / lock:.1f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
