#!/usr/bin/env python3
"""Benchmark the real-time target at the host's floor: hil against a synthetic loop, in one run.

Per round, on the same host, one after the other:

1. the synthetic 40 us Python loop (:class:`hil.rt.attribution.SyntheticWork` on
   :class:`hil.rt.scheduler.RealTimeLoop`: absolute releases, sleep to r - 100 us then spin,
   busy phases rx 10 / model 2 / encode 15 / tx 12 / record 1 us, SCHED_FIFO 80 when permitted),
   **before** hil;
2. ``hil demo`` (``hil run`` with the reference ECU as its own process, ``hil ecu``) on
   ``hil_shm`` (default), SocketCAN ``vcan0`` (``--bus vcan``) or ``udp_multicast`` inside a
   private network namespace (``--bus udp``; never outside one);
3. the synthetic loop again, **after** hil;
4. ``cyclictest -m -q -i<P> -l<N> -h<range> [-p80]`` (rt-tests is installed with apt-get when
   missing; without it the wake-up criterion is not judged).

It prints wake-up latency p50/p99/p99.9/max, TET p99 and overruns of each, and the criteria as
pass/fail, the loop's figure being the mean of its before and after runs (medians over rounds):

- overruns of hil <= 1.5 x the loop's + 0.02 percentage points;
- TET p99 of hil <= 2.5 x the loop's;
- wake-up p99 of hil <= cyclictest's p99.

The host's load average and CPU steal during the whole benchmark are printed beside them. Usage::

    .venv/bin/python scripts/bench_rt.py --duration 60 [--rounds 2] [--bus shm] [--json out.json]

``--tet-only --tree BASE --tree NEW`` measures only the target's own TET per cycle with the ECU
(``hil run`` + ``hil ecu`` as its own process), tree by tree, interleaved round by round, and
prints the medians side by side (``scripts/_bench_tet.py``)::

    .venv/bin/python scripts/bench_rt.py --tet-only --tree /tmp/base --tree . --duration 30 --rounds 4
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

from _ab import add_tree_arguments  # noqa: E402

from hil.config.loader import load_config  # noqa: E402
from hil.rt.attribution import SyntheticWork  # noqa: E402
from hil.rt.privileges import steal_ms  # noqa: E402
from hil.rt.report import build_report, render_summary, write_report  # noqa: E402
from hil.rt.scheduler import RealTimeLoop, install_stop_handlers  # noqa: E402
from hil.rt.settings import RtSettings  # noqa: E402
from hil.rt.stats import percentile_from_histogram  # noqa: E402

HIST_LINE = re.compile(r"^(\d+)\s+(\d+)")


def rt_permitted() -> bool:
    """True when this process may use SCHED_FIFO (root or RLIMIT_RTPRIO > 0)."""
    import resource

    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0


def ensure_cyclictest() -> str | None:
    """The cyclictest path, installing rt-tests with apt-get when missing; None if impossible."""
    path = shutil.which("cyclictest")
    if path:
        return path
    print("cyclictest not found: trying `apt-get install -y rt-tests`")
    try:
        subprocess.run(["apt-get", "install", "-y", "rt-tests"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
    except (OSError, subprocess.SubprocessError) as err:
        print(f"could not install rt-tests ({err}); continuing without cyclictest")
        return None
    return shutil.which("cyclictest")


def parse_cyclictest(text: str, range_us: int) -> dict[str, Any]:
    """Percentiles and min/avg/max (us) from cyclictest's ``-q -h`` output (one thread)."""
    hist = np.zeros(range_us, dtype=np.int64)
    found: dict[str, int] = {}
    overflow_cycles: list[int] = []
    for line in text.splitlines():
        m = HIST_LINE.match(line)
        if m:
            b = int(m.group(1))
            if b < range_us:
                hist[b] += int(m.group(2))
            continue
        for key in ("Min", "Avg", "Max"):
            if line.startswith(f"# {key} Latencies:"):
                found[key.lower()] = int(line.split(":")[1].split()[0])
        if line.startswith("# Histogram Overflows:"):
            found["overflows"] = int(line.split(":")[1].split()[0])
        if line.startswith("# Histogram Overflow at cycle number:"):
            overflow_cycles = [int(w) for w in line.split(":")[1].split() if w.isdigit()]
    ovf = found.get("overflows", 0)
    out: dict[str, Any] = {"cycles": int(hist.sum()) + ovf, "overflows": ovf,
                           "overflow_cycles": overflow_cycles[:50]}
    for name, q in (("p50", 50.0), ("p99", 99.0), ("p99.9", 99.9)):
        out[name] = percentile_from_histogram(hist, ovf, q)
    out.update({k: found.get(k) for k in ("min", "avg", "max")})
    return out


def run_cyclictest(exe: str, period_us: int, loops: int, range_us: int, prio: int | None,
                   cpu: int) -> dict[str, Any]:
    """Run cyclictest once; return the parsed figures and the command."""
    cmd = [exe, "-m", "-q", f"-i{period_us}", f"-l{loops}", f"-h{range_us}"]
    if prio is not None:
        cmd.append(f"-p{prio}")
    if cpu >= 0:
        cmd.append(f"-a{cpu}")
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False,
                          timeout=loops * period_us / 1e6 * 3 + 60)
    res = parse_cyclictest(proc.stdout, range_us)
    res["command"] = " ".join(cmd)
    res["return_code"] = proc.returncode
    if proc.returncode != 0:
        res["stderr"] = proc.stderr[-500:]
    return res


def run_loop(settings: RtSettings, duration_s: float, report_path: Path | None,
             digest: str) -> dict[str, Any]:
    """Run RealTimeLoop with the synthetic work; return its report."""
    work = SyntheticWork()
    loop = RealTimeLoop(settings, work)
    restore = install_stop_handlers(loop.stop_flag)
    try:
        res = loop.run(duration_s=duration_s)
    finally:
        restore()
    report = build_report(res, config_digest=digest,
                          can={"note": "synthetic work, no bus"})
    if report_path is not None:
        write_report(report, report_path)
    return report


def run_hil(duration_s: float, tmp: Path, bus: str, rnd: int) -> dict[str, Any] | None:
    """``hil demo`` (target + ECU process) on the chosen bus; its report, or None on failure."""
    from hil.testing.netns import GROUP, netns_unavailable_reason, run_in_netns
    from hil.testing.processes import shm_channel

    report = tmp / f"hil_{rnd}.json"
    ecu_report = tmp / f"ecu_{rnd}.json"
    demo = [sys.executable, "-m", "hil", "demo", "--duration", str(duration_s), "--report",
            str(report), "--ecu-report", str(ecu_report), "--log", str(tmp / f"log_{rnd}.csv"),
            "--set", f"realtime.record_ticks={round(duration_s / 5e-4) + 10}"]
    env = {**os.environ, "NUMBA_CACHE_DIR": os.environ["NUMBA_CACHE_DIR"]}
    timeout = duration_s * 3 + 300
    if bus == "udp":
        reason = netns_unavailable_reason()
        if reason is not None:
            print(f"hil demo on udp_multicast: no private network namespace ({reason}); skipped")
            return None
        where = "ECU process, udp_multicast in a private netns"
        proc = run_in_netns(" ".join([*demo, "-i", "udp_multicast", "-c", GROUP]), cwd=ROOT,
                            env=env, timeout_s=timeout)
    else:
        args = (["-i", "socketcan", "-c", "vcan0"] if bus == "vcan"
                else ["-i", "hil_shm", "-c", shm_channel("bench")])
        where = f"ECU process, {args[1]} {args[3]}"
        proc = subprocess.run([*demo, *args], capture_output=True, text=True, cwd=ROOT, env=env,
                              check=False, timeout=timeout)
    if proc.returncode not in (0, 1) or not report.exists():
        print(f"hil demo ({where}) failed (rc {proc.returncode}): {proc.stdout[-400:]} "
              f"{proc.stderr[-600:]}")
        return None
    data: dict[str, Any] = json.loads(report.read_text())
    data.setdefault("run", {})["bench_setup"] = where
    if ecu_report.exists():
        data["run"]["ecu_report"] = json.loads(ecu_report.read_text())
    return data


def _f(v: Any) -> str:
    return "-" if v is None else f"{v:.1f}"


def row_of_report(name: str, rep: dict[str, Any]) -> dict[str, Any]:
    """The figures compared for a report written by hil.rt.report."""
    w = rep["metrics_us"]["wakeup_latency"]
    steady = max(1, rep["run"]["ticks_executed"] - rep["run"]["startup_ticks"])
    return {
        "name": name, "cycles": steady,
        "p50": w["p50"], "p99": w["p99"], "p99.9": w["p99.9"], "max": w["max"],
        "tet_p99": rep["metrics_us"]["TET"]["p99"],
        "overruns": rep["counters"]["overrun_count"],
        "overrun_pct": 100.0 * rep["counters"]["overrun_count"] / steady,
        "skipped": rep["counters"]["skipped_releases"],
        "rt_violations": rep["counters"]["rt_violations"],
        "late_wakeups": rep["counters"]["late_wakeups"],
        "steal_ms": rep["run"].get("environment", {}).get("steal_ms_during_run"),
    }


def print_table(rows: list[dict[str, Any]]) -> None:
    """One line per measured loop."""
    print(f"{'run':<26}{'cycles':>8}{'p50':>8}{'p99':>8}{'p99.9':>8}{'max':>10}{'TETp99':>8}"
          f"{'overruns':>9}{'ovr %':>8}{'steal ms':>9}")
    for r in rows:
        pct = r.get("overrun_pct")
        steal = r.get("steal_ms")
        print(f"{r['name']:<26}{r['cycles']:>8}{_f(r['p50']):>8}{_f(r['p99']):>8}"
              f"{_f(r['p99.9']):>8}{_f(r['max']):>10}{_f(r.get('tet_p99')):>8}"
              f"{r.get('overruns', '-')!s:>9}{'-' if pct is None else f'{pct:.3f}':>8}"
              f"{'-' if steal is None else f'{steal:.0f}':>9}")


def _median(rows: list[dict[str, Any]], prefix: str, key: str) -> float | None:
    vals = [float(r[key]) for r in rows if r["name"].startswith(prefix) and r.get(key) is not None]
    return float(np.median(vals)) if vals else None


def criteria(rows: list[dict[str, Any]]) -> list[tuple[str, bool | None, str]]:
    """The three pass/fail criteria of the module docstring: ``(name, passed, detail)``;
    ``passed`` is None when a figure is missing."""
    loop_ovr = _median(rows, "loop", "overrun_pct")
    loop_tet = _median(rows, "loop", "tet_p99")
    hil_ovr = _median(rows, "hil demo", "overrun_pct")
    hil_tet = _median(rows, "hil demo", "tet_p99")
    hil_wake = _median(rows, "hil demo", "p99")
    ct_wake = _median(rows, "cyclictest", "p99")
    out: list[tuple[str, bool | None, str]] = []
    if hil_ovr is not None and loop_ovr is not None:
        limit = 1.5 * loop_ovr + 0.02
        out.append(("overruns <= 1.5x loop + 0.02 points", hil_ovr <= limit,
                    f"hil {hil_ovr:.3f} % vs limit {limit:.3f} % (loop {loop_ovr:.3f} %)"))
    else:
        out.append(("overruns <= 1.5x loop + 0.02 points", None, "missing"))
    if hil_tet is not None and loop_tet is not None:
        out.append(("TET p99 <= 2.5x loop", hil_tet <= 2.5 * loop_tet,
                    f"hil {hil_tet:.0f} us vs limit {2.5 * loop_tet:.0f} us (loop {loop_tet:.0f} us)"))
    else:
        out.append(("TET p99 <= 2.5x loop", None, "missing"))
    if hil_wake is not None and ct_wake is not None:
        out.append(("wake-up p99 <= cyclictest p99", hil_wake <= ct_wake,
                    f"hil {hil_wake:.0f} us vs cyclictest {ct_wake:.0f} us"))
    else:
        out.append(("wake-up p99 <= cyclictest p99", None, "no cyclictest" if hil_wake else "missing"))
    return out


def main(argv: list[str] | None = None) -> int:
    """Parse options, run the benchmarks, print the comparison and the criteria."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per run (default 60)")
    ap.add_argument("--rounds", type=int, default=1, help="loop/hil/loop/cyclictest N times")
    ap.add_argument("--bus", choices=("shm", "vcan", "udp"), default="shm",
                    help="hil demo's bus (default hil_shm)")
    ap.add_argument("--no-privileges", action="store_true", help="SCHED_OTHER, no mlock/dma/slack")
    ap.add_argument("--no-cyclictest", action="store_true")
    ap.add_argument("--no-hil", action="store_true", help="only the loop and cyclictest")
    ap.add_argument("--json", type=Path, default=None, help="write all figures here")
    ap.add_argument("--tet-only", action="store_true",
                    help="only the target's TET with the ECU, of each --tree side by side "
                    "(bus udp by default: udp_multicast in a private netns)")
    ap.add_argument("--warm-up", type=float, default=5.0, metavar="S",
                    help="--tet-only: seconds of the uncounted first run of each tree (default 5)")
    add_tree_arguments(ap)
    args = ap.parse_args(argv)
    if args.tet_only:
        import _bench_tet

        if "--bus" not in (argv if argv is not None else sys.argv):
            args.bus = "udp"  # every tree has it; hil_shm only the newer ones
        if not args.tree:
            args.tree = [ROOT]
        return _bench_tet.main(args)

    cfg = load_config()
    settings = RtSettings.from_config(cfg["realtime"])
    from dataclasses import replace

    period_us = round(settings.period_s * 1e6)
    n = max(1, round(args.duration / settings.period_s))
    settings = replace(settings, record_ticks=n + 1)
    if args.no_privileges:
        settings = settings.without_privileges()
    permitted = rt_permitted() and settings.sched_fifo
    exe = None if args.no_cyclictest else ensure_cyclictest()
    load_before = os.getloadavg()
    steal_before = steal_ms()
    t_start = time.monotonic()
    print(f"period {period_us} us, {n} cycles per run, spin window "
          f"{settings.spin_window_s * 1e6:g} us, SCHED_FIFO {'yes' if permitted else 'no'}, "
          f"bus {args.bus}, load average {load_before[0]:.1f} (1 min), {os.cpu_count()} CPUs")
    rows: list[dict[str, Any]] = []
    out: dict[str, Any] = {"settings": {"period_us": period_us, "cycles": n,
                                        "spin_window_us": settings.spin_window_s * 1e6,
                                        "fifo": permitted, "bus": args.bus}, "runs": []}

    def add(row: dict[str, Any]) -> None:
        rows.append(row)
        out["runs"].append(row)
        print(f"  {row['name']}: wake-up p99 {_f(row.get('p99'))} us, TET p99 "
              f"{_f(row.get('tet_p99'))} us, overruns {row.get('overruns', '-')}", flush=True)

    def synthetic(label: str) -> None:
        rep = run_loop(settings, args.duration, None, cfg.digest)
        row = row_of_report(label, rep)
        row["privileges"] = rep["run"]["privileges"]["granted"]
        add(row)

    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(args.rounds):
            synthetic(f"loop before #{rnd}")
            if not args.no_hil:
                hrep = run_hil(args.duration, Path(tmp), args.bus, rnd)
                if hrep is not None:
                    h_row = row_of_report(f"hil demo #{rnd}", hrep)
                    h_row["setup"] = hrep["run"].get("bench_setup")
                    h_row["summary"] = render_summary(hrep).splitlines()[0]
                    rx = hrep.get("can", {}).get("rx", {}).get("ECU_Command", {})
                    h_row["ecu_commands_accepted"] = rx.get("accepted")
                    h_row["fail_safe_entries"] = hrep.get("can", {}).get("fail_safe_entries")
                    add(h_row)
                    ecu = hrep["run"].get("ecu_report")
                    if ecu:
                        add(row_of_report(f"  its ECU process #{rnd}", ecu))
            synthetic(f"loop after #{rnd}")
            if exe:
                ct = run_cyclictest(exe, period_us, n, settings.histogram_range_us,
                                    settings.priority if permitted else None, settings.cpu)
                add({"name": f"cyclictest #{rnd}", **ct})
    wall_s = time.monotonic() - t_start
    steal_after = steal_ms()
    load_after = os.getloadavg()
    print()
    print_table(rows)
    for r in rows:
        if "summary" in r:
            print(f"{r['name']} ({r.get('setup')}): {r['summary']}")
    steal_share = None
    if steal_before is not None and steal_after is not None:
        steal_share = (steal_after - steal_before) / (wall_s * 1000.0 * (os.cpu_count() or 1))
    print(f"host: load average {load_before[0]:.1f} before, {load_after[0]:.1f} after (1 min); "
          f"CPU steal {'-' if steal_share is None else f'{100 * steal_share:.1f} %'} of all CPU "
          f"time over the {wall_s:.0f} s of the benchmark")
    out["host"] = {"load_before": load_before, "load_after": load_after,
                   "steal_share": steal_share, "wall_s": wall_s}
    verdicts = criteria(rows)
    out["criteria"] = [{"name": n_, "passed": p, "detail": d} for n_, p, d in verdicts]
    for name, passed, detail in verdicts:
        mark = "n/a " if passed is None else ("PASS" if passed else "FAIL")
        print(f"{mark} {name}: {detail}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, allow_nan=False, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
