"""Test-case files: parse and validate the YAML that ``hil test`` runs (no ``eval``, fixed kinds).

A case file is a mapping with the marker ``hil_test: 1`` (the format version, also what the
pytest plugin looks for) and a list of ``cases``::

    hil_test: 1
    cases:
      - name: steady_af_part_load          # [A-Za-z0-9_.-]+, unique in the file
        description: steady A/F at part load
        scenario: part_load                # a shipped name, a path (relative to this file) or a mapping
        ecu: ams                           # ams (default) | speed-density | none
        seed: 0
        clock: any                         # any (default) | lockstep | realtime
        duration_s: 6.0                    # optional: shorter than the scenario
        set: {ecu.ego.enabled: true}       # config overrides (dotted keys), before the CLI's --set
        faults: []                         # handed to the scenario's faults: list
        expect:
          - {signal: af_port, within: [14.2, 15.0], during: [2.0, 6.0]}

The expectation kinds are in :mod:`hil.verify.expect`; this module only checks their shape, so a
mistake is reported for the file, the case, the entry and the key before anything runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.config.loader import read_yaml
from hil.errors import ConfigError
from hil.resources import resource_path

#: the value of the marker key this version reads
FORMAT_VERSION = 1
MARKER_KEY = "hil_test"
ECU_CHOICES = ("ams", "speed-density", "none")
CLOCK_CHOICES = ("any", "lockstep", "realtime")
CASE_KEYS = ("name", "description", "scenario", "ecu", "seed", "clock", "duration_s", "set",
             "faults", "expect", "excluded", "ecu_silence")
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")

#: keys of each expectation kind; the first key decides the kind
_KIND_KEYS: dict[str, tuple[str, ...]] = {
    "signal": ("signal", "relative_to", "within", "during", "settles_to", "within_s", "after_s",
               "after_event", "until_s", "max", "min", "overshoot_pct", "target"),
    "event": ("event", "within_s", "of_event", "after_s", "absent", "present", "count", "during"),
    "dtc": ("dtc", "present", "absent", "within_s", "after_s"),
    "counter": ("counter", "min", "max", "equals"),
    "report": ("report", "min", "max", "equals"),
}
_COMMON_KEYS = ("realtime", "name")


@dataclass(frozen=True)
class Expectation:
    """One validated expectation: its kind, its keys (realtime overrides applied by ``for_clock``)."""

    kind: str
    index: int
    spec: Mapping[str, Any]
    realtime: Mapping[str, Any] = field(default_factory=dict)

    def for_clock(self, realtime: bool) -> dict[str, Any]:
        """The keys that apply on this clock (``realtime:`` overrides laid over in real time)."""
        return {**self.spec, **(self.realtime if realtime else {})}

    @property
    def label(self) -> str:
        """``expect[i] (kind X)`` for messages and reports."""
        return f"expect[{self.index}] ({self.kind} {self.spec[self.kind]})"


@dataclass(frozen=True)
class TestCase:
    """One validated test case (see the module docstring)."""

    __test__ = False  # not a pytest class

    name: str
    file: str
    scenario: Any  # a str (name/path, resolved) or a mapping
    ecu: str = "ams"
    seed: int = 0
    clock: str = "any"
    duration_s: float | None = None
    overrides: tuple[str, ...] = ()
    faults: tuple[Any, ...] = ()
    expectations: tuple[Expectation, ...] = ()
    description: str = ""
    excluded: str = ""
    #: real time with hil's own ECU process: stop it (SIGSTOP) over [t0, t1] s of the run's
    #: model time (the target sends the signals and stamps the events itself)
    ecu_silence: tuple[float, float] | None = None

    @property
    def scenario_name(self) -> str:
        """The scenario as a short string for reports."""
        return self.scenario if isinstance(self.scenario, str) else "inline"


class _Where:
    """Builds the ConfigError of one place: ``file: case 'name' (cases[i]): expect[j].key: ...``."""

    def __init__(self, file: str, case: str) -> None:
        self.file, self.case = file, case

    def error(self, key: str, expected: str, value: Any = ..., *, got: str | None = None) -> ConfigError:
        text = f"{self.file}: {self.case}: {key}: expected {expected}"
        if got is not None:
            text += f", got {got}"
        elif value is not ...:
            shown = repr(value)
            text += f", got {shown if len(shown) <= 60 else shown[:57] + '...'}"
        return ConfigError(text)


def _is_num(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _pair(where: _Where, key: str, value: Any, *, ordered: bool = True) -> None:
    if not (isinstance(value, list) and len(value) == 2 and all(_is_num(v) for v in value)):
        raise where.error(key, "a list [lo, hi] of two numbers", value)
    if ordered and value[0] > value[1]:
        raise where.error(key, "lo <= hi", value)


def _check_expectation(where: _Where, index: int, entry: Any) -> Expectation:
    label = f"expect[{index}]"
    if not isinstance(entry, dict):
        raise where.error(label, "a mapping such as {signal: af_port, within: [14, 15]}", entry)
    kinds = [k for k in _KIND_KEYS if k in entry]
    if len(kinds) != 1:
        raise where.error(label, f"exactly one of the keys {', '.join(_KIND_KEYS)}",
                          got=f"{', '.join(kinds) or 'none of them'} in {sorted(entry)}")
    kind = kinds[0]
    allowed = (*_KIND_KEYS[kind], *_COMMON_KEYS)
    for key in entry:
        if key not in allowed:
            raise where.error(f"{label}.{key}", f"one of the keys of a {kind} expectation "
                              f"({', '.join(allowed)})", got="an unknown key")
    realtime = entry.get("realtime", {})
    if not isinstance(realtime, dict):
        raise where.error(f"{label}.realtime", "a mapping of the keys that change in real time",
                          realtime)
    for key in realtime:
        if key not in _KIND_KEYS[kind] or key == kind:
            raise where.error(f"{label}.realtime.{key}", f"a key of a {kind} expectation other "
                              f"than {kind}", got="an unknown key")
    spec = {k: v for k, v in entry.items() if k != "realtime"}
    for variant, keys in (("", spec), (".realtime", {**spec, **realtime})):
        _check_keys(where, f"{label}{variant}", kind, keys)
    return Expectation(kind=kind, index=index, spec=spec, realtime=realtime)


def _check_keys(where: _Where, label: str, kind: str, e: Mapping[str, Any]) -> None:
    """The shape of one expectation's keys (after the real-time overrides)."""
    for key in (kind, "relative_to", "after_event", "of_event"):
        if key in e and (not isinstance(e[key], str) or not e[key]):
            raise where.error(f"{label}.{key}", "a name", e[key])
    for key in ("within", "during", "settles_to"):
        if key in e and not (kind == "event" and key == "within"):
            _pair(where, f"{label}.{key}", e[key])
    for key in ("within_s", "after_s", "until_s", "max", "min", "equals", "overshoot_pct", "target"):
        if key in e and not _is_num(e[key]):
            raise where.error(f"{label}.{key}", "a number", e[key])
    for key in ("within_s", "after_s", "overshoot_pct"):
        if key in e and e[key] < 0:
            raise where.error(f"{label}.{key}", "a number >= 0", e[key])
    for key in ("absent", "present"):
        if key in e and e[key] is not True:
            raise where.error(f"{label}.{key}", "true", e[key])
    if "count" in e and not (isinstance(e["count"], int) and not isinstance(e["count"], bool)
                             and e["count"] >= 0):
        raise where.error(f"{label}.count", "an integer >= 0", e["count"])
    if kind == "signal":
        checks = [k for k in ("within", "settles_to", "max", "min", "overshoot_pct") if k in e]
        if len(checks) != 1 and not (set(checks) == {"max", "min"}):
            raise where.error(label, "one of within, settles_to, max/min, overshoot_pct",
                              got=", ".join(checks) or "none")
        if "settles_to" in e:
            if "within_s" not in e:
                raise where.error(f"{label}.within_s", "a time (s) to settle in", got="nothing")
            if ("after_s" in e) == ("after_event" in e):
                raise where.error(label, "one of after_s or after_event", got="both or neither")
        if "overshoot_pct" in e and "target" not in e:
            raise where.error(f"{label}.target", "the target value of the step", got="nothing")
    elif kind == "event":
        modes = [k for k in ("within_s", "absent", "present", "count") if k in e]
        if len(modes) != 1:
            raise where.error(label, "one of within_s, absent, present, count",
                              got=", ".join(modes) or "none")
        if "within_s" in e and ("of_event" in e) == ("after_s" in e):
            raise where.error(label, "one of of_event or after_s with within_s",
                              got="both or neither")
    elif kind == "dtc":
        if ("present" in e) == ("absent" in e):
            raise where.error(label, "one of present: true or absent: true", got="both or neither")
    elif kind in ("counter", "report"):
        if not any(k in e for k in ("min", "max", "equals")):
            raise where.error(label, "one of min, max, equals", got="none")


def _check_case(file: Path, index: int, raw: Any, base_dir: Path) -> TestCase:
    name = raw.get("name") if isinstance(raw, dict) else None
    where = _Where(str(file), f"case {name!r} (cases[{index}])" if name else f"cases[{index}]")
    if not isinstance(raw, dict):
        raise where.error("<case>", "a mapping with name, scenario and expect", raw)
    for key in raw:
        if key not in CASE_KEYS:
            raise where.error(key, f"one of the keys {', '.join(CASE_KEYS)}", got="an unknown key")
    for key in ("name", "scenario", "expect"):
        if key not in raw:
            raise where.error(key, "this key", got="nothing")
    if not isinstance(name, str) or not _NAME.match(name):
        raise where.error("name", "a name of letters, digits, '_', '.', '-'", name)
    scenario = raw["scenario"]
    if isinstance(scenario, str):
        local = base_dir / scenario
        scenario = str(local) if local.exists() else scenario
    elif not isinstance(scenario, dict):
        raise where.error("scenario", "a shipped scenario name, a path or a mapping", scenario)
    ecu = raw.get("ecu", "ams")
    if ecu not in ECU_CHOICES:
        raise where.error("ecu", " | ".join(ECU_CHOICES), ecu)
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise where.error("seed", "an integer", seed)
    clock = raw.get("clock", "any")
    if clock not in CLOCK_CHOICES:
        raise where.error("clock", " | ".join(CLOCK_CHOICES), clock)
    duration_s = raw.get("duration_s")
    if duration_s is not None and not (_is_num(duration_s) and duration_s > 0):
        raise where.error("duration_s", "a number > 0 (s)", duration_s)
    overrides = raw.get("set", {}) or {}
    if not isinstance(overrides, dict) or not all(isinstance(k, str) and k for k in overrides):
        raise where.error("set", "a mapping of dotted config keys to values", overrides)
    faults = raw.get("faults", []) or []
    if not isinstance(faults, list):
        raise where.error("faults", "a list of fault entries (the scenario's faults: list)", faults)
    expect = raw["expect"]
    if not isinstance(expect, list) or not expect:
        raise where.error("expect", "a non-empty list of expectations", expect)
    excluded = raw.get("excluded", "")
    if not isinstance(excluded, str):
        raise where.error("excluded", "a reason (string) why the case is not run by default", excluded)
    silence = raw.get("ecu_silence")
    if silence is not None:
        _pair(where, "ecu_silence", silence)
    import json  # the values travel as --set strings; JSON is valid YAML

    return TestCase(
        name=name, file=str(file), scenario=scenario, ecu=ecu, seed=seed, clock=clock,
        duration_s=float(duration_s) if duration_s is not None else None,
        overrides=tuple(f"{k}={json.dumps(v)}" for k, v in overrides.items()),
        faults=tuple(faults),
        expectations=tuple(_check_expectation(where, i, e) for i, e in enumerate(expect)),
        description=str(raw.get("description", "")).strip(), excluded=excluded.strip(),
        ecu_silence=(float(silence[0]), float(silence[1])) if silence is not None else None,
    )


def is_case_file(tree: Any) -> bool:
    """True when a loaded YAML tree carries the marker ``hil_test: 1``."""
    return isinstance(tree, dict) and tree.get(MARKER_KEY) == FORMAT_VERSION


def load_case_file(path: str | Path) -> list[TestCase]:
    """Load and validate one case file.

    :raises ConfigError: naming the file, the case, the entry index, the key and what was expected.
    """
    file = Path(path)
    tree = read_yaml(file, kind="test-case file")
    if not isinstance(tree, dict) or MARKER_KEY not in tree:
        raise ConfigError(f"{file}: {MARKER_KEY}: expected the marker '{MARKER_KEY}: "
                          f"{FORMAT_VERSION}' of a hil test-case file, got nothing")
    if tree[MARKER_KEY] != FORMAT_VERSION:
        raise ConfigError(f"{file}: {MARKER_KEY}: expected {FORMAT_VERSION}, got {tree[MARKER_KEY]!r}")
    for key in tree:
        if key not in (MARKER_KEY, "cases", "description"):
            raise ConfigError(f"{file}: {key}: expected one of the keys {MARKER_KEY}, cases, "
                              "description, got an unknown key")
    cases = tree.get("cases")
    if not isinstance(cases, list) or not cases:
        raise ConfigError(f"{file}: cases: expected a non-empty list of cases, got {cases!r}")
    out = [_check_case(file, i, raw, file.parent) for i, raw in enumerate(cases)]
    names = [c.name for c in out]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ConfigError(f"{file}: case {n!r} (cases[{i}]): name: expected a name unique in "
                              f"the file, got a second {n!r}")
    return out


def collect_files(paths: list[str | Path]) -> list[Path]:
    """The case files named by ``paths``: files as given, folders searched for ``*.yaml``
    (recursively, sorted), keeping only files with the marker key in folders.

    :raises FileNotFoundError: for a path that does not exist.
    """
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            for f in sorted(p.rglob("*.yaml")):
                if is_case_file(read_yaml(f, kind="test-case file")):
                    files.append(f)
        elif p.exists():
            files.append(p)
        elif str(p).startswith("configs/testcases"):
            # an installed hil: the shipped suite is package data (hil._configs.testcases)
            files += collect_files([resource_path(str(p))])
        else:
            raise FileNotFoundError(f"{p}: no such test-case file or folder")
    return list(dict.fromkeys(files))
