"""From a case to what a runner needs: the configuration, the scenario (with its faults), paths.

Both clocks use these, so a case means the same thing offline and in real time. Errors here are
the case file's errors (:class:`~hil.errors.ConfigError` naming the file and the case), found in
the parent before anything runs, except the faults check, which is a verdict (``error``).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.config import Config, load_config
from hil.config.loader import read_yaml
from hil.errors import ConfigError, HilError, ScenarioError
from hil.resources import scenario_path
from hil.scenario import Scenario, parse_scenario
from hil.verify.spec import TestCase

#: the verdict message of a case with faults while the scenario format has no ``faults:`` key
FAULTS_UNSUPPORTED = "faults are not supported yet by this hil version"


@dataclass(frozen=True)
class Settings:
    """The command line's share of every case: config files and ``--set`` (after the case's)."""

    config_files: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()
    out_dir: str = "out/test"
    bus_log_ext: str = ".blf"
    record_period_s: float = 1e-3


class FaultsUnsupported(HilError):
    """The scenario format of this hil version has no ``faults:`` list."""


def case_config(case: TestCase, settings: Settings) -> Config:
    """The case's configuration: files, then the case's ``set:``, then the command line's ``--set``.

    :raises ConfigError: naming the case file and the case.
    """
    try:
        return load_config(settings.config_files, [*case.overrides, *settings.overrides])
    except ConfigError as err:
        raise ConfigError(f"{case.file}: case {case.name!r}: set: {err}") from err


def scenario_tree(case: TestCase) -> tuple[dict[str, Any], str, Path]:
    """The case's scenario as a YAML tree, its origin (for messages) and its base folder."""
    if isinstance(case.scenario, dict):
        return copy.deepcopy(case.scenario), f"{case.file}: case {case.name!r}: scenario", \
            Path(case.file).parent
    file = scenario_path(case.scenario)
    tree = read_yaml(file, kind="scenario")
    if not isinstance(tree, dict):
        raise ConfigError(f"{case.file}: case {case.name!r}: scenario: {file} is not a mapping")
    return tree, str(file), file.parent


def with_absolute_files(tree: dict[str, Any], base: Path) -> dict[str, Any]:
    """``tree`` with every relative ``csv:`` file of its inputs made absolute against ``base``,
    so the tree can be written to another folder (a real-time case's copy) and still load."""
    inputs = tree.get("inputs")
    if isinstance(inputs, dict):
        for spec in inputs.values():
            if isinstance(spec, dict) and isinstance(spec.get("csv"), str):
                path = Path(spec["csv"])
                if not path.is_absolute():
                    spec["csv"] = str((base / path).resolve())
    return tree


def case_scenario(case: TestCase) -> Scenario:
    """The validated scenario, the case's faults in its ``faults:`` list.

    :raises FaultsUnsupported: when the case has faults and this scenario format has no faults.
    :raises ConfigError: for a bad scenario (naming the case file and the case).
    """
    try:
        tree, origin, base = scenario_tree(case)
    except FileNotFoundError as err:
        raise ConfigError(f"{case.file}: case {case.name!r}: scenario: {err}") from err
    if case.faults:
        tree["faults"] = [*tree.get("faults", []), *case.faults]
    try:
        return parse_scenario(tree, origin, base)
    except ScenarioError as err:
        if case.faults and re.search(r"\bfaults: unknown key", str(err)):
            raise FaultsUnsupported(FAULTS_UNSUPPORTED) from err
        raise ConfigError(f"{case.file}: case {case.name!r}: scenario: {err}") from err


def case_dir(case: TestCase, settings: Settings) -> Path:
    """``<out_dir>/<case name>/`` (created)."""
    path = Path(settings.out_dir) / case.name
    path.mkdir(parents=True, exist_ok=True)
    return path


def check_cases(cases: Sequence[TestCase], settings: Settings) -> list[Config]:
    """Validate every case's configuration and scenario before any runs.

    :returns: each case's configuration (cases with the same overrides share one: validating
        the tables costs ~0.1 s, several times that on a loaded host).
    :raises ConfigError: the first bad case (file, case, key).
    """
    cache: dict[tuple[str, ...], Config] = {}
    out = []
    for case in cases:
        key = case.overrides
        if key not in cache:
            cache[key] = case_config(case, settings)
        out.append(cache[key])
        try:
            case_scenario(case)
        except FaultsUnsupported:
            pass  # a verdict, not a usage error
    return out
