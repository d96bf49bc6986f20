"""``hil sweep``: run a parameter sweep spec, one result row per case (CSV or Parquet)."""

from __future__ import annotations

import argparse
import sys
from typing import Any


def register(sub: Any) -> None:
    """Add the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="parameter sweep: run every case of a spec (grid, cases, random, lhs) in parallel",
        description="Run a sweep spec (YAML) and write one row per case: parameters, seed, the "
        "study metrics and user metrics, status, error and wall time. Cases run on a Dask "
        "LocalCluster (--workers) or an existing Dask cluster (--scheduler); --workers 1 runs "
        "them in this process without Dask.",
    )
    p.add_argument("spec", help="sweep spec YAML (see README, 'Sweeps and studies')")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="results file: .csv, or .parquet when pyarrow is installed")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: the cores this process may use); 1: no Dask")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786, instead of a LocalCluster")
    p.add_argument("--batch", type=int, default=None, metavar="N",
                   help="cases per Dask task (default: about 16 tasks per worker)")
    p.add_argument("--logs", metavar="DIR", default=None,
                   help="also keep every case's signal log there (case_NNNN.csv, as hil sim writes it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate the spec, run it, write the results; exit 1 when a case failed."""
    from hil.errors import ConfigError
    from hil.sweep.execute import run_sweep
    from hil.sweep.results import write_results
    from hil.sweep.spec import load_spec

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: expected a number of processes >= 1")
    if args.batch is not None and args.batch < 1:
        raise ConfigError(f"--batch {args.batch}: expected a number of cases per task >= 1")
    spec = load_spec(args.spec)
    try:
        result = run_sweep(spec, workers=args.workers, scheduler=args.scheduler,
                           batch_size=args.batch, progress=not args.quiet, log_dir=args.logs)
    except ImportError as err:
        print(f"hil sweep: error: {err}", file=sys.stderr)
        return 2
    out = write_results(result.rows, args.out)
    if not args.quiet:
        n = len(result.rows)
        print(f"{n} cases ({result.n_failed} failed) in {result.wall_s:.1f} s, {n / result.wall_s:.2f} "
              f"cases/s, {result.backend}; numba warm-up {result.warm_up_s:.1f} s")
        for row in result.rows:
            if row["status"] != "ok":
                print(f"case {row['case']}: {row['error']}")
        print(f"results: {out}")
    return 1 if result.n_failed else 0
