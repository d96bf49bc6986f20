"""Load, layer and validate the configuration: default file < user files < ``--set`` overrides.

Every configuration is an overlay on the shipped default (``configs/v6_3800.yaml``): a user file
only states what differs. The merged tree is validated once, against the schema of
:mod:`hil.config.schema`, and every error names the file (or ``--set``) the key came from.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hil.config.fields import validate_tree
from hil.errors import ConfigError
from hil.resources import default_config_path


@dataclass(frozen=True)
class Config:
    """A validated configuration tree (read it, do not change it) and where it came from."""

    tree: dict[str, Any]
    sources: tuple[str, ...]
    overrides: tuple[str, ...] = ()
    digest: str = field(default="")

    def __getitem__(self, section: str) -> Any:
        return self.tree[section]

    def get(self, dotted: str) -> Any:
        """The value at a dotted key path, e.g. ``cfg.get("engine.manifold.volume_m3")``."""
        node: Any = self.tree
        for part in dotted.split("."):
            node = node[part]
        return node


def read_yaml(path: Path, kind: str = "configuration") -> Any:
    """Read one YAML file; syntax errors become :class:`ConfigError` naming the file and line."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read {kind} file: {err.strerror}") from err
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}: invalid YAML{where}: {getattr(err, 'problem', err)}") from err


def _merge(
    base: dict[str, Any], over: Mapping[str, Any], origins: dict[str, str], origin: str, prefix: str
) -> None:
    for key, value in over.items():
        path = prefix + str(key)
        if isinstance(value, dict) and isinstance(base.get(key), dict) and not _is_table(value):
            _merge(base[key], value, origins, origin, path + ".")
        else:
            base[key] = value
            origins[path] = origin
            _mark_children(value, origins, origin, path)


def _is_table(value: Mapping[str, Any]) -> bool:
    # a table is replaced whole: merging breakpoints of two tables key by key makes no sense
    return "values" in value or any(isinstance(v, list) for v in value.values())


def _mark_children(value: Any, origins: dict[str, str], origin: str, path: str) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            origins[f"{path}.{k}"] = origin
            _mark_children(v, origins, origin, f"{path}.{k}")


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``key.path=value`` into its path and its YAML-parsed value.

    :raises ConfigError: when there is no ``=`` or the key path is empty.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: expected key.path=value, e.g. engine.inertia_kg_m2=0.12")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as err:
        raise ConfigError(f"--set {text!r}: the value is not valid YAML: {err}") from err
    return key.split("."), value


#: (old section, key) -> new section: keys read from their old place, with a warning, until the
#: next release (then the old place is an unknown key like any other)
DEPRECATED_KEYS: dict[tuple[str, str], str] = {
    ("realtime", "command_timeout_s"): "io",
    ("realtime", "max_rx_frames_per_tick"): "io",
    ("realtime", "rx_budget_s"): "io",
    ("realtime", "fail_safe"): "io",
}


#: keys the model never read: dropped with a warning until the next release (then unknown keys)
REMOVED_KEYS: dict[tuple[str, str], str] = {
    ("engine", "compression_ratio"): "the mean-value model never read it (its effect is in "
    "the indicated-torque table, engine.torque)",
}


def _deprecated(old: str, new: str, origin: str, stacklevel: int) -> None:
    # stacklevel: the frame of load_config's caller, so the warning points at the user's code
    warnings.warn(
        f"{origin}: {old} is deprecated, use {new} (the old key is read until the next release)",
        FutureWarning,
        stacklevel=stacklevel,
    )


def _migrate_layer(layer: dict[str, Any], origin: str) -> None:
    """Move the deprecated keys of one file's tree to their new place (in place, with a warning)."""
    for (sec, key), why in REMOVED_KEYS.items():
        section = layer.get(sec)
        if isinstance(section, dict) and key in section:
            del section[key]
            warnings.warn(f"{origin}: {sec}.{key} is ignored and will be an unknown key in the next "
                          f"release: {why}", FutureWarning, stacklevel=3)
    for (old_sec, key), new_sec in DEPRECATED_KEYS.items():
        section = layer.get(old_sec)
        if isinstance(section, dict) and key in section:
            value = section.pop(key)
            _deprecated(f"{old_sec}.{key}", f"{new_sec}.{key}", origin, stacklevel=4)
            target = layer.setdefault(new_sec, {})
            if isinstance(target, dict):
                target.setdefault(key, value)


def _migrate_override(parts: list[str]) -> list[str]:
    """The key path of an override with a deprecated section replaced by its new one."""
    if len(parts) >= 2 and (parts[0], parts[1]) in DEPRECATED_KEYS:
        new = [DEPRECATED_KEYS[(parts[0], parts[1])], *parts[1:]]
        _deprecated(".".join(parts), ".".join(new), "--set", stacklevel=5)
        return new
    return parts


def apply_overrides(
    tree: dict[str, Any], overrides: Iterable[str], origins: dict[str, str]
) -> None:
    """Apply ``--set key.path=value`` overrides in order.

    Every section on the path must exist; the last key may be new (a key the shipped file leaves
    at its default, such as ``ecu.diagnosis.mil_codes``): the validation that follows refuses it
    if the schema does not know it, naming the keys it knows there.
    """
    for text in overrides:
        parts, value = parse_override(text)
        parts = _migrate_override(parts)
        node: Any = tree
        for i, part in enumerate(parts[:-1]):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"--set: {'.'.join(parts[: i + 1])}: unknown key")
            node = node[part]
        if not isinstance(node, dict):
            raise ConfigError(f"--set: {'.'.join(parts)}: unknown key")
        node[parts[-1]] = value
        dotted = ".".join(parts)
        origins[dotted] = "--set"
        _mark_children(value, origins, "--set", dotted)


def load_config(
    paths: Sequence[str | Path] = (),
    overrides: Sequence[str] = (),
    *,
    base: str | Path | None = None,
) -> Config:
    """Load the default configuration, overlay ``paths`` in order, apply ``overrides``, validate.

    :param paths: user configuration files, each an overlay of the keys it changes.
    :param overrides: ``key.path=value`` strings as given to ``--set``.
    :param base: the file everything overlays (default: the shipped 3.8 L V6).
    :raises ConfigError: naming file, key path, value and expectation.
    :warns FutureWarning: for a key of :data:`DEPRECATED_KEYS` at its old place (it is read from
        there all the same).
    """
    from hil.config.schema import SCHEMA

    base_path = Path(base) if base is not None else default_config_path()
    origins: dict[str, str] = {}
    tree = read_yaml(base_path)
    if not isinstance(tree, dict):
        raise ConfigError(f"{base_path}: expected a mapping of sections at the top level")
    _migrate_layer(tree, str(base_path))
    _mark_children(tree, origins, str(base_path), "")
    origins = {k.lstrip("."): v for k, v in origins.items()}
    for path in paths:
        p = Path(path)
        over = read_yaml(p)
        if over is None:
            continue
        if not isinstance(over, dict):
            raise ConfigError(f"{p}: expected a mapping of sections at the top level")
        _migrate_layer(over, str(p))
        _merge(tree, over, origins, str(p), "")
    apply_overrides(tree, overrides, origins)
    validated = validate_tree(tree, SCHEMA, origins, str(base_path))
    digest = hashlib.sha256(json.dumps(validated, sort_keys=True).encode()).hexdigest()[:16]
    return Config(
        tree=validated,
        sources=(str(base_path), *(str(p) for p in paths)),
        overrides=tuple(overrides),
        digest=digest,
    )
