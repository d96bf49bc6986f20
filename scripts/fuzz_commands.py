"""The command-frame fuzz of issue 10, full size, with and without AUTOSAR E2E, side by side.

20 000 random frames at 4 000 frames/s while the reference ECU runs: 30 % carry the command id
with a random length, 20 % the command id with the right length, the rest a random id. The
acceptance (issue 10): with E2E on, no random frame is applied: 0 clamped commands, 0 fail-safe
entries, >= 90 % of the ECU's commands accepted.

**Lockstep, one process** (:mod:`hil.testing.fuzz`): virtual time in 0.5 ms ticks, the target's
real-time order of work (bounded drain, command service, plant step, due frames) and the same
receiver, E2E link and ECU node as ``hil run`` / ``hil ecu``. Not two processes on ``hil_shm``:
on this shared host a real-time run enters fail-safe whenever a process is stalled for longer
than the 15 ms command timeout, which says nothing about the protocol; in lockstep every
fail-safe entry and every applied frame is the protocol's, and a seed replays the run.

Usage::

    .venv/bin/python scripts/fuzz_commands.py [--frames 20000] [--rate 4000] [--seed 0]
        [--config configs/examples/e2e.yaml] [--json FILE]

The E2E run uses ``--config`` (default: the shipped E2E example); the comparison run the
default configuration (shipped DBC, alive counter only). Exit status 1 when the E2E run misses
the acceptance.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict

from hil.config import load_config
from hil.resources import resource_path
from hil.testing.fuzz import FuzzResult, run_fuzz


def _row(label: str, r: FuzzResult, wall_s: float) -> str:
    return (f"{label:<28} {r.frames:>7} {r.random_applied:>8} {r.clamped_commands:>8} "
            f"{r.fail_safe_entries:>10} {r.ecu_accepted:>5}/{r.ecu_sent:<5} "
            f"{r.ecu_accepted_pct:>6.1f} % {wall_s:>7.1f} s")


def main() -> int:
    """Run the fuzz with E2E and without; print both and check the acceptance."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--rate", type=float, default=4000.0, help="fuzz frames per second")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default=None,
                    help="configuration with E2E (default: configs/examples/e2e.yaml)")
    ap.add_argument("--json", help="also write both results as JSON")
    args = ap.parse_args()
    e2e_cfg = load_config([args.config or resource_path("configs/examples/e2e.yaml")])
    plain_cfg = load_config()
    results = {}
    print(f"{'run':<28} {'frames':>7} {'applied':>8} {'clamped':>8} {'fail-safe':>10} "
          f"{'ECU accepted':>11} {'':>8} {'wall':>9}")
    for label, cfg in (("E2E (P11, configs/examples)", e2e_cfg),
                       ("alive counter only (main)", plain_cfg)):
        t0 = time.perf_counter()
        r = run_fuzz(cfg, frames=args.frames, rate_hz=args.rate, seed=args.seed,
                     progress=lambda f: sys.stderr.write(f"\r{f * 100:5.1f} %"))
        wall_s = time.perf_counter() - t0
        sys.stderr.write("\r")
        print(_row(label, r, wall_s))
        results[label] = {**asdict(r), "ecu_accepted_pct": r.ecu_accepted_pct, "wall_s": wall_s}
    e2e = next(iter(results.values()))
    ok = (e2e["random_applied"] == 0 and e2e["clamped_commands"] == 0
          and e2e["fail_safe_entries"] == 0 and e2e["ecu_accepted_pct"] >= 90.0)
    print(f"acceptance (E2E): {'met' if ok else 'NOT met'}: 0 applied, 0 clamped, 0 fail-safe, "
          ">= 90 % of the ECU's commands accepted")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1, default=str)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
