"""``bench_rt.py --tet-only``: the target's own TET per cycle with the ECU, trees side by side.

Each run is ``hil run`` (the paper's tip-in, looping) with the reference ECU as its own process
(``hil ecu``) on the same bus, both imported from one tree (``scripts/_ab.py``): over
``udp_multicast`` inside a private network namespace (default: every hil tree since the first
real-time target has it), or over ``hil_shm`` (``--bus shm``: only trees that ship it). The
figures are the target's deadline report's own: TET p50/p99/p99.9 of the main window (after
the start-up window), overruns and real-time violations, and the commands it accepted, which
show the ECU was on the bus the whole run (a target in fail-safe does less work per tick).
Before the first round each tree makes one short run that is not counted, so every kernel of
the target and of the ECU process is in that tree's cache when the measured runs start.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Any

from _ab import Tree, interleave, print_ab_table, trees_from_args

#: (key, column title) of the table
COLUMNS = (("tet_p50_us", "TET p50 us"), ("tet_p99_us", "TET p99 us"),
           ("tet_p999_us", "TET p99.9 us"), ("overrun_pct", "overruns %"),
           ("cmds_per_s", "cmds/s"))


def _script(tree: Tree, bus: list[str], duration_s: float, out: Path) -> str:
    """The bash lines of one run: the ECU in the background, the target, then the ECU's end."""
    py = sys.executable
    ticks = round(duration_s / 5e-4) + 10
    ecu = [py, "-m", "hil", "ecu", *bus, "--duration", f"{duration_s + 600:g}"]
    run = [py, "-m", "hil", "run", *bus, "--scenario", "paper_tipin", "--loop", "--duration",
           f"{duration_s:g}", "--report", str(out / "report.json"), "--set",
           f"realtime.record_ticks={ticks}"]
    return (f"{' '.join(ecu)} > {out}/ecu.out 2>&1 &\nECU=$!\n"
            f"{' '.join(run)} > {out}/run.out 2>&1 || echo \"hil run: exit $?\" >> {out}/run.out\n"
            "kill $ECU 2>/dev/null || true\nwait $ECU 2>/dev/null || true\n")


def run_once(tree: Tree, duration_s: float, bus: str, out: Path) -> dict[str, Any] | None:
    """One ``hil run`` + ``hil ecu`` of ``tree``; the report's figures, or None when it failed."""
    out.mkdir(parents=True, exist_ok=True)
    timeout_s = duration_s * 3 + 900  # a cold kernel compile on a loaded host takes minutes
    if bus == "udp":
        from hil.testing.netns import GROUP, run_in_netns

        script = _script(tree, ["-i", "udp_multicast", "-c", GROUP], duration_s, out)
        proc = run_in_netns(script, cwd=tree.path, env=tree.env(), timeout_s=timeout_s)
    else:
        channel = f"hil-bench-{uuid.uuid4().hex[:8]}-shm"
        script = _script(tree, ["-i", "hil_shm", "-c", channel], duration_s, out)
        proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True,
                              cwd=tree.path, env=tree.env(), check=False, timeout=timeout_s)
    report = out / "report.json"
    if proc.returncode != 0 or not report.exists():
        tail = (out / "run.out").read_text()[-600:] if (out / "run.out").exists() else ""
        print(f"{tree.label}: run failed (rc {proc.returncode}): {proc.stderr[-400:]} {tail}")
        return None
    rep = json.loads(report.read_text())
    tet = rep["metrics_us"]["TET"]
    run, counters = rep["run"], rep["counters"]
    main_ticks = max(1, int(run["ticks_executed"]) - int(run.get("startup_ticks", 0)))
    rx = rep.get("can", {}).get("rx", {}).get("ECU_Command", {})
    accepted = rx.get("accepted")
    return {
        "tet_p50_us": float(tet["p50"]), "tet_p99_us": float(tet["p99"]),
        "tet_p999_us": float(tet["p99.9"]),
        "overrun_pct": 100.0 * int(counters["overrun_count"]) / main_ticks,
        "rt_violations": int(counters["rt_violations"]),
        "cmds_per_s": None if accepted is None else float(accepted) / duration_s,
        "ticks": int(run["ticks_executed"]),
    }


def main(args: argparse.Namespace) -> int:
    """Warm up each tree, then the interleaved rounds; print the table (and ``--json``)."""
    trees = trees_from_args(args)
    if args.bus not in ("udp", "shm"):
        raise SystemExit("--tet-only runs on --bus udp (default) or shm")
    if args.bus == "udp":
        from hil.testing.netns import netns_unavailable_reason

        reason = netns_unavailable_reason()
        if reason is not None:
            raise SystemExit(f"--bus udp needs a private network namespace: {reason}")
    else:
        missing = [t.label for t in trees if not (t.path / "hil" / "can" / "shm.py").exists()]
        if missing:
            raise SystemExit(f"--bus shm: these trees have no hil_shm: {', '.join(missing)}")
    tmp = Path(tempfile.mkdtemp(prefix="hil-bench-tet-"))
    print(f"TET side by side: {args.duration:g} s per run, {args.rounds} rounds, bus {args.bus}, "
          f"runs in {tmp}")
    for i, tree in enumerate(trees):
        print(f"  warm-up {tree.label} ({args.warm_up:g} s, not counted)", flush=True)
        run_once(tree, args.warm_up, args.bus, tmp / f"warm-{i}")

    def run(tree: Tree, rnd: int) -> dict[str, Any] | None:
        return run_once(tree, args.duration, args.bus, tmp / f"r{rnd}-{trees.index(tree)}")

    results = interleave(trees, args.rounds, run)
    print()
    rows = print_ab_table(results, COLUMNS)
    if args.json:
        args.json.write_text(json.dumps({"trees": rows, "runs": results}, indent=1))
    return 0
