"""Locate the files hil ships: the CAN contract (``dbc/``) and the default configuration (``configs/``).

In a source checkout they are the top-level ``dbc/`` and ``configs/`` folders; in an installed wheel
they are mapped into the packages ``hil._dbc`` and ``hil._configs`` (see ``pyproject.toml``).
"""

from __future__ import annotations

from pathlib import Path

_REPO_ROOT = Path(__file__).resolve().parent.parent

_FOLDERS = {"dbc": "hil._dbc", "configs": "hil._configs"}


def resource_path(relative: str) -> Path:
    """Return the path of a shipped file, e.g. ``resource_path("dbc/hil_engine.dbc")``.

    :raises FileNotFoundError: when neither the checkout nor the installed package has the file.
    """
    candidate = _REPO_ROOT / relative
    if candidate.exists():
        return candidate
    top, _, rest = relative.partition("/")
    package = _FOLDERS.get(top)
    if package is not None:
        # an installed wheel: the folders are data packages inside hil (see pyproject.toml)
        installed = Path(__file__).resolve().parent / package.rpartition(".")[2] / rest
        if installed.exists():
            return installed
    raise FileNotFoundError(f"hil resource {relative!r} not found in {_REPO_ROOT} nor installed")


def default_config_path() -> Path:
    """The default engine configuration (NA 3.8 L V6)."""
    return resource_path("configs/v6_3800.yaml")


def default_dbc_path() -> Path:
    """The CAN contract between the HIL target and the ECU."""
    return resource_path("dbc/hil_engine.dbc")


def scenario_path(name: str) -> Path:
    """A shipped scenario by file name or stem (``paper_tipin`` or ``paper_tipin.yaml``), or any path."""
    given = Path(name)
    if given.exists():
        return given
    stem = name if name.endswith((".yaml", ".yml")) else f"{name}.yaml"
    try:
        return resource_path(f"configs/scenarios/{stem}")
    except FileNotFoundError:
        folder = default_config_path().parent / "scenarios"
        shipped = ", ".join(sorted(p.stem for p in folder.glob("*.yaml"))) or "none found"
        raise FileNotFoundError(
            f"scenario {name!r}: no such file, and no shipped scenario of that name "
            f"(shipped: {shipped})"
        ) from None
