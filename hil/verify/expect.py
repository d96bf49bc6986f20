"""Evaluate expectations against one run: a verdict and a message with value, limit and time.

Every kind reads a :class:`RunData` (the signal log as columns, the events with their times, the
CAN counters, the deadline report in real time) and returns an :class:`Outcome`. ``fail`` means
the ECU did not do what the case expects; ``error`` means the expectation could not be evaluated
(a missing column, an event that never came to measure from, a report criterion in lockstep).
Failure messages follow one pattern, asserted in the tests::

    af_port = 11.62 at t = 1.043 s is below 12.0 (within [12.0, 40.0] during [1.0, 1.5] s)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.verify.spec import Expectation

PASS, FAIL, ERROR, SKIPPED = "pass", "fail", "error", "skipped"
#: failing points kept per expectation for the figure (evenly thinned)
MAX_MARKS = 200


@dataclass
class RunData:
    """What a run left behind, as the expectations read it.

    :param columns: signal log, name -> 1-D array, with ``time_s``.
    :param events: ``(kind, t_s)`` in time order.
    :param can: the CAN counters (``tx``/``rx`` per frame, ``command_timeouts``, ...).
    :param report: the deadline report (real time only).
    """

    columns: Mapping[str, np.ndarray]
    events: Sequence[tuple[str, float]]
    can: Mapping[str, Any]
    report: Mapping[str, Any] | None = None
    realtime: bool = False

    @property
    def t(self) -> np.ndarray:
        """The log's time axis (s)."""
        return self.columns["time_s"]

    def event_times(self, kind: str) -> list[float]:
        """Times (s) of the events of ``kind``."""
        return [t for k, t in self.events if k == kind]


@dataclass
class Outcome:
    """The verdict of one expectation, its message, and what the figure draws."""

    label: str
    verdict: str
    message: str
    signal: str | None = None
    window: tuple[float, float] | None = None
    band: tuple[float, float] | None = None
    marks: list[tuple[float, float]] = field(default_factory=list)


def num(value: float) -> str:
    """A limit as written (``12.0``, ``0.015``)."""
    return repr(float(value))


def meas(value: float) -> str:
    """A measured value, 4 significant digits."""
    return f"{float(value):.4g}"


def _window_text(w: tuple[float, float] | None) -> str:
    return "" if w is None else f" during [{num(w[0])}, {num(w[1])}] s"


def _thin(t: np.ndarray, v: np.ndarray) -> list[tuple[float, float]]:
    step = max(1, t.size // MAX_MARKS)
    return [(float(a), float(b)) for a, b in zip(t[::step], v[::step], strict=True)]


def _signal(run: RunData, name: str) -> np.ndarray | str:
    if name not in run.columns:
        return f"the log has no column {name!r}"
    return np.asarray(run.columns[name], dtype=np.float64)


def _mask(t: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    if window is None:
        return np.ones(t.size, dtype=bool)
    eps = 1e-9  # a window edge on a record time is inside
    return (t >= window[0] - eps) & (t <= window[1] + eps)


def _window(e: Mapping[str, Any], key: str = "during") -> tuple[float, float] | None:
    w = e.get(key)
    return None if w is None else (float(w[0]), float(w[1]))


def evaluate(exp: Expectation, run: RunData) -> Outcome:
    """The outcome of one expectation on one run (never raises for a bad run: ``error``)."""
    e = exp.for_clock(run.realtime)
    handler = {"signal": _eval_signal, "event": _eval_event, "dtc": _eval_dtc,
               "counter": _eval_counter, "report": _eval_report}[exp.kind]
    return handler(exp.label, e, run)


# ---- signals ------------------------------------------------------------------------------------
def _eval_signal(label: str, e: Mapping[str, Any], run: RunData) -> Outcome:
    name = str(e["signal"])
    v = _signal(run, name)
    if isinstance(v, str):
        return Outcome(label, ERROR, v, signal=name)
    if "relative_to" in e:  # a deviation from another column (spark from MBT, speed from target)
        ref = _signal(run, str(e["relative_to"]))
        if isinstance(ref, str):
            return Outcome(label, ERROR, ref, signal=name)
        v = v - ref
        name = f"{name} - {e['relative_to']}"
    if "settles_to" in e:
        return _settles(label, e, run, name, v)
    window = _window(e)
    m = _mask(run.t, window)
    t, x = run.t[m], v[m]
    if t.size == 0:
        return Outcome(label, ERROR, f"{name}: no samples{_window_text(window)} (the run "
                       f"ends at t = {run.t[-1]:.3f} s)", signal=name, window=window)
    if "within" in e:
        lo, hi = float(e["within"][0]), float(e["within"][1])
        return _band(label, name, t, x, lo, hi, f"within [{num(lo)}, {num(hi)}]{_window_text(window)}",
                     window)
    if "overshoot_pct" in e:
        return _overshoot(label, e, name, t, x, window)
    lo = float(e["min"]) if "min" in e else -np.inf
    hi = float(e["max"]) if "max" in e else np.inf
    what = " and ".join(f"{k} {num(e[k])}" for k in ("min", "max") if k in e)
    return _band(label, name, t, x, lo, hi, f"{what}{_window_text(window)}", window)


def _band(label: str, name: str, t: np.ndarray, x: np.ndarray, lo: float, hi: float, what: str,
          window: tuple[float, float] | None) -> Outcome:
    band = (lo, hi)
    bad = ~((x >= lo) & (x <= hi))  # NaN is outside
    if not bad.any():
        return Outcome(label, PASS, f"{name} in [{meas(x.min())}, {meas(x.max())}] ({what})",
                       signal=name, window=window, band=band)
    # the worst point: NaN first, then the largest distance outside the band
    dist = np.where(np.isnan(x), np.inf, np.maximum(lo - x, x - hi))
    i = int(np.argmax(dist))
    if np.isnan(x[i]):
        side = "not a number"
    else:
        side = f"below {num(lo)}" if x[i] < lo else f"above {num(hi)}"
    n_bad = int(bad.sum())
    msg = (f"{name} = {meas(x[i])} at t = {t[i]:.3f} s is {side} ({what}); "
           f"{n_bad} of {x.size} samples outside")
    return Outcome(label, FAIL, msg, signal=name, window=window, band=band,
                   marks=_thin(t[bad], x[bad]))


def _overshoot(label: str, e: Mapping[str, Any], name: str, t: np.ndarray, x: np.ndarray,
               window: tuple[float, float] | None) -> Outcome:
    target, limit = float(e["target"]), float(e["overshoot_pct"])
    start = float(x[0])
    step = target - start
    if step == 0.0:
        return Outcome(label, ERROR, f"{name}: overshoot of a step to {num(target)} from "
                       f"{meas(start)} is undefined (no step){_window_text(window)}",
                       signal=name, window=window)
    past = (x - target) * np.sign(step)  # > 0: beyond the target, in the step's direction
    i = int(np.nanargmax(past))
    pct = max(0.0, float(past[i])) / abs(step) * 100.0
    what = (f"overshoot_pct {num(limit)} of the step {meas(start)} -> {num(target)}"
            f"{_window_text(window)}")
    bound = target + np.sign(step) * abs(step) * limit / 100.0
    band = (min(target, float(bound)), max(target, float(bound)))
    if pct <= limit:
        return Outcome(label, PASS, f"{name} overshoot {pct:.3g} % ({what})", signal=name,
                       window=window, band=band)
    return Outcome(label, FAIL, f"{name} = {meas(x[i])} at t = {t[i]:.3f} s overshoots "
                   f"{num(target)} by {pct:.3g} % ({what})", signal=name, window=window,
                   band=band, marks=[(float(t[i]), float(x[i]))])


def _settles(label: str, e: Mapping[str, Any], run: RunData, name: str, v: np.ndarray) -> Outcome:
    lo, hi = float(e["settles_to"][0]), float(e["settles_to"][1])
    within_s = float(e["within_s"])
    if "after_event" in e:
        kind = str(e["after_event"])
        times = run.event_times(kind)
        if not times:
            return Outcome(label, ERROR, f"{name}: no {kind} event to settle after",
                           signal=name, band=(lo, hi))
        t0, origin = times[0], f"the {kind} event at t = {times[0]:.3f} s"
    else:
        t0 = float(e["after_s"])
        origin = f"t = {num(t0)} s"
    t_end = float(run.t[-1])
    deadline = t0 + within_s
    what = f"settles_to [{num(lo)}, {num(hi)}] within {num(within_s)} s after {origin}"
    if "until_s" in e:  # stays in the band until then (the next transient may follow)
        t_end = min(t_end, float(e["until_s"]))
        what += f" until t = {num(e['until_s'])} s"
    window = (t0, t_end)
    if deadline > t_end + 1e-9:
        return Outcome(label, ERROR, f"{name}: the window ends at t = {t_end:.3f} s, before the "
                       f"settling deadline t = {deadline:.3f} s ({what})", signal=name,
                       window=window, band=(lo, hi))
    m = _mask(run.t, window)
    t, x = run.t[m], v[m]
    bad = ~((x >= lo) & (x <= hi))
    late = bad & (t > deadline + 1e-9)
    if not late.any():
        inside = np.flatnonzero(bad)
        settled = float(t[inside[-1] + 1]) if inside.size and inside[-1] + 1 < t.size else t0
        if not inside.size:
            settled = t0
        return Outcome(label, PASS, f"{name} settled at t = {settled:.3f} s ({what})",
                       signal=name, window=window, band=(lo, hi))
    i = int(np.flatnonzero(late)[-1])
    j = int(np.flatnonzero(late)[0])
    side = "below" if x[j] < lo else "above"
    msg = (f"{name} = {meas(x[j])} at t = {t[j]:.3f} s is {side} the band after the deadline "
           f"t = {deadline:.3f} s ({what}; last outside at t = {t[i]:.3f} s)")
    return Outcome(label, FAIL, msg, signal=name, window=window, band=(lo, hi),
                   marks=_thin(t[late], x[late]))


# ---- events -------------------------------------------------------------------------------------
def _eval_event(label: str, e: Mapping[str, Any], run: RunData) -> Outcome:
    kind = str(e["event"])
    times = run.event_times(kind)
    window = _window(e)
    if window is not None:
        times = [t for t in times if window[0] <= t <= window[1]]
    where = _window_text(window)
    if "within_s" in e:
        within_s = float(e["within_s"])
        if "of_event" in e:
            ref_kind = str(e["of_event"])
            refs = run.event_times(ref_kind)
            if not refs:
                return Outcome(label, ERROR, f"no {ref_kind} event to measure {kind} from")
            t_ref, origin = refs[0], f"the {ref_kind} event at t = {refs[0]:.3f} s"
        else:
            t_ref = float(e["after_s"])
            origin = f"t = {num(t_ref)} s"
        # every event of a run is stamped in its model time (in real time the target stamps the
        # harness's ecu_silent/ecu_resumed too), so an event caused by another never precedes it
        later = [t for t in times if t >= t_ref - 1e-9]
        what = f"within {num(within_s)} s of {origin}"
        if later and later[0] - t_ref <= within_s + 1e-9:
            return Outcome(label, PASS, f"{kind} at t = {later[0]:.4f} s, "
                           f"{(later[0] - t_ref) * 1e3:.1f} ms after ({what})",
                           window=(t_ref, t_ref + within_s))
        got = (f"{kind} came at t = {later[0]:.4f} s, {(later[0] - t_ref) * 1e3:.1f} ms after"
               if later else f"no {kind} event after it")
        return Outcome(label, FAIL, f"{got}; expected {what}", window=(t_ref, t_ref + within_s),
                       marks=[(later[0], 0.0)] if later else [])
    n = len(times)
    listed = ", ".join(f"{t:.3f}" for t in times[:5]) + (" ..." if n > 5 else "")
    if "absent" in e:
        if n == 0:
            return Outcome(label, PASS, f"no {kind} event{where}", window=window)
        return Outcome(label, FAIL, f"{kind} event at t = {times[0]:.3f} s; expected none{where} "
                       f"({n} at t = {listed} s)", window=window, marks=[(t, 0.0) for t in times])
    if "present" in e:
        if n:
            return Outcome(label, PASS, f"{n} {kind} event(s){where} at t = {listed} s",
                           window=window)
        return Outcome(label, FAIL, f"no {kind} event{where}; expected at least one",
                       window=window)
    count = int(e["count"])
    if n == count:
        return Outcome(label, PASS, f"{n} {kind} event(s){where}", window=window)
    return Outcome(label, FAIL, f"{n} {kind} event(s){where}" + (f" at t = {listed} s" if n else "")
                   + f"; expected {count}", window=window, marks=[(t, 0.0) for t in times])


# ---- diagnosis ----------------------------------------------------------------------------------
def _eval_dtc(label: str, e: Mapping[str, Any], run: RunData) -> Outcome:
    code = str(e["dtc"])
    column = f"dtc_{code}"
    if column not in run.columns:
        return Outcome(label, ERROR, f"the ECU under test reports no DTCs (the log has no column "
                       f"{column!r}); this expectation needs the ECU's diagnosis")
    t = run.t
    x = np.asarray(run.columns[column]) > 0.5
    if "absent" in e:
        if not x.any():
            return Outcome(label, PASS, f"{code} never set", signal=column)
        i = int(np.flatnonzero(x)[0])
        return Outcome(label, FAIL, f"{code} set at t = {t[i]:.3f} s; expected absent",
                       signal=column, marks=[(float(t[i]), 1.0)])
    t0 = float(e.get("after_s", 0.0))
    within_s = e.get("within_s")
    set_at = np.flatnonzero(x & (t >= t0 - 1e-9))
    origin = f"t = {num(t0)} s"
    if set_at.size == 0:
        limit = f" within {num(within_s)} s" if within_s is not None else ""
        return Outcome(label, FAIL, f"{code} never set after {origin}; expected present{limit}",
                       signal=column)
    t_set = float(t[set_at[0]])
    if within_s is not None and t_set - t0 > float(within_s) + 1e-9:
        return Outcome(label, FAIL, f"{code} set at t = {t_set:.3f} s, {t_set - t0:.3f} s after "
                       f"{origin}; expected within {num(within_s)} s", signal=column,
                       window=(t0, t0 + float(within_s)), marks=[(t_set, 1.0)])
    return Outcome(label, PASS, f"{code} set at t = {t_set:.3f} s", signal=column)


# ---- counters and the deadline report ------------------------------------------------------------
def lookup(tree: Mapping[str, Any], dotted: str) -> Any:
    """``tree['a']['b']`` for ``a.b``; raises KeyError naming the missing part and what exists."""
    node: Any = tree
    done: list[str] = []
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            known = ", ".join(sorted(map(str, node))) if isinstance(node, Mapping) else "a value"
            where = ".".join(done) or "<top>"
            raise KeyError(f"no {part!r} under {where} (there: {known})")
        node = node[part]
        done.append(part)
    return node


def _limits(label: str, what: str, value: Any, e: Mapping[str, Any]) -> Outcome:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return Outcome(label, ERROR, f"{what} is not a number: {value!r}")
    for key, ok, text in (("min", lambda v, lim: v >= lim, "below the min"),
                          ("max", lambda v, lim: v <= lim, "above the max"),
                          ("equals", lambda v, lim: v == lim, "not equal to")):
        if key in e and not ok(value, e[key]):
            return Outcome(label, FAIL, f"{what} = {value:g} is {text} {e[key]:g}")
    limits = ", ".join(f"{k} {e[k]:g}" for k in ("min", "max", "equals") if k in e)
    return Outcome(label, PASS, f"{what} = {value:g} ({limits})")


def _eval_counter(label: str, e: Mapping[str, Any], run: RunData) -> Outcome:
    dotted = str(e["counter"])
    path = dotted.removeprefix("can.")
    try:
        value = lookup(run.can, path)
    except KeyError as err:
        return Outcome(label, ERROR, f"counter {dotted}: {err.args[0]}")
    return _limits(label, dotted, value, e)


def _eval_report(label: str, e: Mapping[str, Any], run: RunData) -> Outcome:
    dotted = str(e["report"])
    if run.report is None:
        return Outcome(label, ERROR, f"report {dotted}: deadline-report criteria apply in real "
                       "time only (hil test --realtime); a lockstep run has no deadline report")
    try:
        value = lookup(run.report, dotted)
    except KeyError as err:
        return Outcome(label, ERROR, f"report {dotted}: {err.args[0]}")
    return _limits(label, dotted, value, e)


def case_verdict(outcomes: Sequence[Outcome]) -> str:
    """``error`` if any expectation errs, else ``fail`` if any fails, else ``pass``."""
    verdicts = {o.verdict for o in outcomes}
    return ERROR if ERROR in verdicts else FAIL if FAIL in verdicts else PASS
