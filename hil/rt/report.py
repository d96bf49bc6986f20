"""The deadline report: JSON built from a :class:`~hil.rt.scheduler.RunResult`, a cyclictest-style
summary, and the wake-up latency / TET histogram plot. These back ``hil report FILE``.

Top-level keys: ``run``, ``counters``, ``metrics_us``, ``load``, ``histograms``, ``worst_ticks``,
``startup``, ``can`` (filled by the caller; the target's has ``can.signal_map``: the commands
that come from the open-loop configuration, with their values, and the sensors the map does not
send, see :func:`hil.io.open_loop.open_loop_listing`) and ``events``. Metric names are cyclictest's
(wake-up latency) and Simulink Real-Time's (TET). No value is ever NaN, infinite or null: a
figure that cannot be computed (no tick in its window) is left out, and its section says why
under ``absent``. So the file is strict JSON and every formatter can take each figure present
as a number.

``run.valid`` is False when the run is no valid real-time test, and ``run.invalid_reasons`` then
names each criterion that failed (:func:`validity`): a real-time violation, an aborted run, a main
window (after the wall-time start-up window) that executed fewer than
:data:`MIN_EXECUTED_FRACTION` of its releases, or no main window at all.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

import hil
from hil.rt.attribution import attribute, summary_note
from hil.rt.record import METRIC_NAMES
from hil.rt.stats import (
    histogram_section,
    load_metrics,
    run_metrics,
    window_metrics,
    worst_ticks_section,
)

if TYPE_CHECKING:
    from hil.rt.scheduler import RunResult

REPORT_VERSION: Final = 1
REQUIRED_KEYS: Final = (
    "run", "counters", "metrics_us", "load", "histograms", "worst_ticks", "startup", "can", "events",
)
_METRIC_KEYS: Final = ("min", "avg", "p50", "p99", "p99.9", "max", "max_tick")
#: a main window that executed fewer than this fraction of its releases is not a valid run (an
#: emulated or overloaded host that skips most ticks measures its own slowness, not the target)
MIN_EXECUTED_FRACTION: Final = 0.9
#: why a metric's figures are absent
_NO_TICKS: Final = "no tick executed in this window"


def _finite(obj: Any) -> Any:
    """Deep copy with NaN/inf replaced by None and numpy scalars made Python numbers."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _trim(metric: Mapping[str, Any]) -> dict[str, Any]:
    """The reported figures of one metric; the ones that cannot be computed are left out and
    ``absent`` says why (a null would crash every formatter that takes the figures as numbers)."""
    out = {k: metric[k] for k in _METRIC_KEYS
           if metric.get(k) is not None and not (isinstance(metric[k], float)
                                                 and not math.isfinite(metric[k]))}
    if len(out) < len(_METRIC_KEYS):
        out["absent"] = _NO_TICKS if not metric.get("count") else "not computable from the data kept"
    return out


def validity(result: RunResult) -> tuple[bool, list[str]]:
    """Whether a run is a valid real-time test, and the reason for each criterion it failed.

    :param result: the run.
    :returns: ``(valid, reasons)``; ``reasons`` is empty exactly when ``valid``.
    """
    reasons: list[str] = []
    viol = int(result.counters["rt_violations"])
    if viol:
        # a violation breaks the plant's time base: the window is not a valid test
        reasons.append(f"rt_violations: {viol} in the main window (more releases missed than "
                       f"max_catchup_steps = {result.settings.max_catchup_steps})")
    if result.aborted:
        reasons.append(f"aborted: the run ended by {result.stop_reason!r}")
    main_released = result.ticks_released - result.startup_releases
    main_executed = result.ticks_executed - result.startup_ticks_executed
    if main_released <= 0:
        reasons.append(f"no main window: the run released {result.ticks_released} ticks, all "
                       f"inside the start-up window of {result.settings.startup_s:g} s")
    elif main_executed < MIN_EXECUTED_FRACTION * main_released:
        reasons.append(
            f"main window executed {main_executed} of {main_released} releases "
            f"({100.0 * main_executed / main_released:.1f} %), fewer than "
            f"{100.0 * MIN_EXECUTED_FRACTION:g} % (the host is too slow for the period)")
    return not reasons, reasons


def build_report(
    result: RunResult,
    *,
    config_digest: str = "",
    command_line: Sequence[str] | None = None,
    can: Mapping[str, Any] | None = None,
    events: Sequence[Mapping[str, Any]] = (),
    host_floor: Mapping[str, Any] | None = None,
    attribute_tail: bool = True,
) -> dict[str, Any]:
    """Assemble the report dictionary of one run.

    :param result: what :meth:`RealTimeLoop.run` produced (``loop.result`` after a violation).
    :param config_digest: ``Config.digest`` of the configuration the run used.
    :param command_line: the command line (default ``sys.argv``).
    :param can: the caller's CAN section (per frame sent/received/rejected by reason, ...).
    :param events: the caller's events (``{"tick": k, "kind": "fail_safe_entered", ...}``),
        merged with the loop's own (real-time violations) and sorted by tick.
    :param host_floor: the figures of a host-floor probe before the run
        (:func:`hil.rt.attribution.probe_host_floor`), for the ``attribution`` section.
    :param attribute_tail: add the ``attribution`` section (off for the probe's own report).
    """
    s = result.settings
    rec = result.recorder
    metrics, complete = run_metrics(rec)
    startup_rows = rec.startup_rows()
    env = dict(result.environment_before)
    after = result.environment_after
    for key in ("steal_ms", "involuntary_ctx_switches", "voluntary_ctx_switches"):
        if key in env and key in after and env[key] is not None and after[key] is not None:
            env[f"{key}_during_run"] = after[key] - env[key]
    duration_s = (result.end_ns - result.t0_ns) / 1e9
    valid, invalid_reasons = validity(result)
    main_released = result.ticks_released - result.startup_releases
    main_executed = result.ticks_executed - result.startup_ticks_executed
    all_events = [*result.events, *(dict(e) for e in events)]
    all_events.sort(key=lambda e: e.get("tick", -1))
    c = dict(result.counters)
    c["cyclic_garbage_at_end"] = result.cyclic_garbage_at_end
    report: dict[str, Any] = {
        "run": {
            "report_version": REPORT_VERSION,
            "version": hil.__version__,
            "command_line": list(command_line) if command_line is not None else list(sys.argv),
            "start": result.start_utc,
            "end": result.end_utc,
            "duration_s": round(duration_s, 6),
            "host": env.get("host", ""),
            "period_us": s.period_ns / 1000.0,
            "deadline_us": s.period_ns / 1000.0,
            "spin_window_us": s.spin_window_ns / 1000.0,
            "clock": "CLOCK_MONOTONIC (time.perf_counter_ns)",
            "wait": "sleep+spin" if s.spin_window_ns > 0 else "sleep",
            "overrun_policy": {
                "mode": s.overrun_mode,
                "max_catchup_steps": s.max_catchup_steps,
                "on_violation": s.on_violation,
            },
            "ticks_released": result.ticks_released,
            "ticks_executed": result.ticks_executed,
            "startup_ticks": result.startup_ticks_executed,
            "startup_s": s.startup_s,
            "startup_releases": result.startup_releases,
            "main_releases": main_released,
            "main_ticks_executed": main_executed,
            "model_steps": result.model_steps,
            "pending_catchup_steps": result.pending_catchup,
            "stop_reason": result.stop_reason,
            "aborted": result.aborted,
            "valid": valid,
            "invalid_reasons": invalid_reasons,
            "ring_ticks": int(rec.ring.shape[0]),
            "percentiles_from": "ring (whole window)" if complete else
            "histograms (wakeup_latency, TET) and the last ring_ticks ticks (other metrics)",
            "config_digest": config_digest,
            "gc": result.gc_mode,
            "privileges": result.privileges,
            "environment": env,
        },
        "counters": c,
        "metrics_us": {name: _trim(metrics[name]) for name in METRIC_NAMES},
        "load": {"TET_over_P": _present(load_metrics(metrics, s.period_ns))},
        "histograms": histogram_section(rec),
        "worst_ticks": worst_ticks_section(rec),
        "startup": {
            "ticks": int(startup_rows.shape[0]),
            "counters": dict(result.startup_counters),
            "metrics_us": {
                name: _trim(v) for name, v in window_metrics(startup_rows, s.period_ns).items()
            },
        },
        "can": dict(can) if can is not None else {},
        "events": all_events,
    }
    if attribute_tail:
        report["attribution"] = attribute(report, result.environment_before,
                                          result.environment_after, host_floor)
    return _finite(report)


def _present(figures: Mapping[str, Any]) -> dict[str, Any]:
    """The figures that are numbers; ``absent`` says why the others are missing."""
    out = {k: v for k, v in figures.items() if v is not None}
    if len(out) < len(figures):
        out["absent"] = _NO_TICKS
    return out


def dumps_report(report: Mapping[str, Any]) -> str:
    """Strict JSON text of a report (NaN/inf become null; never emits NaN)."""
    return json.dumps(_finite(report), indent=1, allow_nan=False)


def write_report(report: Mapping[str, Any], path: str | Path) -> Path:
    """Write the report as strict JSON; return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(dumps_report(report) + "\n", encoding="utf-8")
    return p


def load_report(path: str | Path) -> dict[str, Any]:
    """Read a report written by :func:`write_report`."""
    data: dict[str, Any] = json.loads(Path(path).read_text(encoding="utf-8"))
    return data


def _num(value: Any, fmt: str = ".0f") -> str:
    return "-" if value is None else format(value, fmt)


def render_summary(report: Mapping[str, Any]) -> str:
    """A cyclictest-style line, then a table of the metrics and the counters.

    ``T:0 P:80 I:500 C:60000 Min:0 Avg:2 Max:16920 | TET p99 98 | Overruns 21 (max consec 8) |
    Skipped 231`` (P is the SCHED_FIFO priority granted, 0 when none; I the period in us; C the
    executed steady-state cycles; Min/Avg/Max the wake-up latency in us).
    """
    run = report.get("run", {})
    cnt = report.get("counters", {})
    metrics = report.get("metrics_us", {})
    wake = metrics.get("wakeup_latency", {})
    tet = metrics.get("TET", {})
    sched = str(run.get("privileges", {}).get("granted", {}).get("sched", ""))
    prio = sched.split("/")[1] if sched.startswith("SCHED_FIFO/") else "0"
    cycles = int(run.get("ticks_executed", 0)) - int(run.get("startup_ticks", 0))
    line = (
        f"T:0 P:{prio} I:{_num(run.get('period_us'))} C:{cycles} "
        f"Min:{_num(wake.get('min'))} Avg:{_num(wake.get('avg'))} Max:{_num(wake.get('max'))} | "
        f"TET p99 {_num(tet.get('p99'))} | "
        f"Overruns {cnt.get('overrun_count', 0)} "
        f"(max consec {cnt.get('max_consecutive_overruns', 0)}) | "
        f"Skipped {cnt.get('skipped_releases', 0)}"
    ) + summary_note(report)
    lines = [line, ""]
    header = f"{'metric (us)':<16}" + "".join(f"{k:>11}" for k in _METRIC_KEYS)
    lines.append(header)
    for name in METRIC_NAMES:
        m = metrics.get(name)
        if not m:
            continue
        if "absent" in m:
            lines.append(f"{name:<16} (absent: {m['absent']})")
            continue
        cells = "".join(
            f"{_num(m.get(k), 'd') if k == 'max_tick' else _num(m.get(k), '.1f'):>11}"
            for k in _METRIC_KEYS
        )
        lines.append(f"{name:<16}{cells}")
    load = report.get("load", {}).get("TET_over_P", {})
    lines.append(f"load TET/P: avg {_num(load.get('avg'), '.3f')}, p99 {_num(load.get('p99'), '.3f')}")
    lines.append("counters: " + ", ".join(f"{k} {v}" for k, v in cnt.items()))
    lines.append(
        f"run: released {run.get('ticks_released')}, executed {run.get('ticks_executed')}, "
        f"startup {run.get('startup_ticks')}, stop: {run.get('stop_reason')}, "
        f"valid: {run.get('valid')}"
    )
    for reason in run.get("invalid_reasons", ()):
        lines.append(f"  not valid: {reason}")
    # the signal map's open-loop commands and unsent sensors (the target's report)
    lines.extend(f"can: {line}" for line in
                 report.get("can", {}).get("signal_map", {}).get("summary", ()))
    refused = run.get("privileges", {}).get("refused", {})
    if refused:
        lines.append("refused: " + "; ".join(f"{k}: {v}" for k, v in refused.items()))
    return "\n".join(lines)


def plot_histogram(report: Mapping[str, Any], png_path: str | Path) -> Path:
    """Draw the wake-up latency and TET histograms (log y axis) into ``png_path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hists = report.get("histograms", {})
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), constrained_layout=True)
    for ax, name in zip(axes, ("wakeup_latency", "TET"), strict=True):
        h = hists.get(name, {})
        bins = np.array(h.get("bins", []), dtype=np.int64).reshape(-1, 2)
        ax.set_yscale("log")
        if bins.size:
            # one filled step artist over the dense 1 us bins: a bar per bin (hundreds of
            # patches on a log axis) took seconds per figure
            counts = np.zeros(int(bins[:, 0].max()) + 1)
            counts[bins[:, 0]] = bins[:, 1]
            ax.stairs(counts, np.arange(counts.size + 1), fill=True, baseline=0.5,
                      color="tab:blue")
            ax.set_ylim(bottom=0.5)
        ax.set_xlim(0, max(10, int(bins[:, 0].max()) + 2 if bins.size else 10))
        ax.set_xlabel(f"{name} (us, 1 us bins)")
        ax.set_ylabel("ticks")
        ax.set_title(f"{name}: overflows (>= {h.get('range_us', '?')} us) {h.get('overflows', 0)}")
    p = Path(png_path)
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p
