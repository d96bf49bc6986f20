"""Configuration: YAML loading, layering (default < files < ``--set``) and validation in one place."""

from hil.config.loader import Config, load_config, parse_override, read_yaml

__all__ = ["Config", "load_config", "parse_override", "read_yaml"]
