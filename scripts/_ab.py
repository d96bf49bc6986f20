"""Side-by-side runs of several hil source trees for the benchmarks (``--tree A --tree B``).

One virtual environment runs them all: each run is a child process with ``PYTHONPATH`` set to
its tree (which wins over the venv's editable install) and its own ``NUMBA_CACHE_DIR``, so no
tree loads another's compiled kernels. The editable install still supplies the modules a tree
lacks, so a child asks its tree what it has (a file's existence), never ``try: import``.
Trees take turns round by round (A, B, A, B, ...): on a shared host the load drifts from minute
to minute, and interleaving spreads the drift over both.
The tables give the median over the rounds of each figure and its ratio to the first tree.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: default home of the per-tree kernel caches (never inside a tree: a base tree stays untouched)
CACHE_ROOT = Path(tempfile.gettempdir()) / "hil-bench-cache"


@dataclass(frozen=True)
class Tree:
    """One hil source tree to measure, with its own numba cache."""

    path: Path
    cache: Path
    label: str

    def env(self) -> dict[str, str]:
        """The environment of a child process that imports hil from this tree."""
        return {**os.environ, "PYTHONPATH": str(self.path), "NUMBA_CACHE_DIR": str(self.cache),
                "PYTHONUNBUFFERED": "1"}


def _label(path: Path) -> str:
    """``<folder> @ <short commit>`` (``+dirty`` with uncommitted changes), or the folder."""
    try:
        head = subprocess.run(["git", "-C", str(path), "log", "-1", "--format=%h"],
                              capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(path), "status", "--porcelain", "--", "hil"],
                               capture_output=True, text=True, check=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return path.name
    return f"{path.name}@{head}{'+dirty' if dirty.strip() else ''}"


def add_tree_arguments(ap: argparse.ArgumentParser) -> None:
    """``--tree DIR`` (repeat it; the first is the base of the ratios) and ``--cache-dir DIR``."""
    ap.add_argument("--tree", action="append", type=Path, default=[], metavar="DIR",
                    help="a hil source tree to measure side by side (repeat: --tree BASE --tree "
                    "NEW; the ratios are to the first); runs alternate tree by tree each round")
    ap.add_argument("--cache-dir", action="append", type=Path, default=[], metavar="DIR",
                    help="NUMBA_CACHE_DIR of each --tree, in the same order (default: one per "
                    f"tree under {CACHE_ROOT})")


def trees_from_args(args: argparse.Namespace) -> list[Tree]:
    """The trees of ``--tree``/``--cache-dir``.

    :raises SystemExit: for a folder without ``hil/__init__.py`` or more caches than trees.
    """
    paths: list[Path] = [p.resolve() for p in args.tree]
    if len(args.cache_dir) > len(paths):
        raise SystemExit("--cache-dir: more caches than --tree folders")
    out = []
    for i, path in enumerate(paths):
        if not (path / "hil" / "__init__.py").exists():
            raise SystemExit(f"--tree {path}: not a hil source tree (no hil/__init__.py)")
        default = CACHE_ROOT / re.sub(r"[^A-Za-z0-9_.-]+", "_", str(path)).strip("_")
        cache = args.cache_dir[i].resolve() if i < len(args.cache_dir) else default
        out.append(Tree(path, cache, _label(path)))
    return out


def interleave(trees: Sequence[Tree], rounds: int,
               run: Callable[[Tree, int], dict[str, Any] | None]) -> dict[str, list[dict[str, Any]]]:
    """``run(tree, round)`` for round 0..rounds-1, each round every tree in turn (A, B, A, B).

    :returns: per tree label, the figures of its runs that did not fail (None).
    """
    out: dict[str, list[dict[str, Any]]] = {t.label: [] for t in trees}
    for rnd in range(rounds):
        for tree in trees:
            figures = run(tree, rnd)
            print(f"  round {rnd} {tree.label}: " + ("failed" if figures is None else ", ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                for k, v in figures.items())), flush=True)
            if figures is not None:
                out[tree.label].append(figures)
    return out


def median(runs: Sequence[dict[str, Any]], key: str) -> float | None:
    """The median of ``key`` over the runs that have it (None when none has)."""
    vals = [float(r[key]) for r in runs if r.get(key) is not None]
    return statistics.median(vals) if vals else None


def print_ab_table(results: dict[str, list[dict[str, Any]]],
                   columns: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    """One line per tree: the median of each ``(key, title)`` column and its ratio to the first
    tree's; returns the same as rows (for ``--json``)."""
    labels = list(results)
    base = {key: median(results[labels[0]], key) for key, _ in columns}
    width = max(12, *(len(lb) for lb in labels))
    head = f"{'tree':<{width}} {'runs':>4}" + "".join(f" {title:>14}" for _, title in columns)
    print(head)
    rows = []
    for lb in labels:
        row: dict[str, Any] = {"tree": lb, "runs": len(results[lb])}
        text = f"{lb:<{width}} {len(results[lb]):>4}"
        for key, _ in columns:
            m = median(results[lb], key)
            ref = base[key]
            ratio = m / ref if m is not None and ref else None
            row[key], row[f"{key}_ratio"] = m, ratio
            cell = "-" if m is None else f"{m:.4g}" + ("" if ratio is None or lb == labels[0]
                                                        else f" ({ratio:.3f})")
            text += f" {cell:>14}"
        print(text)
        rows.append(row)
    print("(medians over the rounds; in brackets the ratio to the first tree)")
    return rows


def child(cmd: Sequence[str], tree: Tree, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """Run ``cmd`` (``sys.executable`` first) in ``tree``'s environment, from the tree."""
    return subprocess.run([sys.executable, *cmd], capture_output=True, text=True,
                          cwd=tree.path, env=tree.env(), check=False, timeout=timeout_s)
