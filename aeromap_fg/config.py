"""YAML presets merged onto typed dataclass defaults, and the resolved config saved with runs."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from aeromap_fg.errors import ConfigError

T = TypeVar("T")

#: Root of the YAML presets, package data (``aeromap_fg/configs/``), so a wheel has them too.
CONFIG_ROOT = Path(__file__).resolve().parent / "configs"


def resolve_preset(name_or_path: str | Path, family: str) -> Path:
    """A preset name (``tiny``) in ``aeromap_fg/configs/<family>/`` or a path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"config file not found: {path}")
        return path
    candidate = CONFIG_ROOT / family / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = sorted(p.stem for p in (CONFIG_ROOT / family).glob("*.yaml"))
        raise ConfigError(f"unknown {family} preset {name_or_path!r}; known: {', '.join(known) or 'none'}")
    return candidate


def parse_yaml(path: str | Path, error: type[Exception] = ConfigError) -> Any:
    """The YAML document in ``path``; ``error`` (ConfigError for configs, InputError for data
    directories) names the file on bad syntax."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise error(f"{path}: invalid YAML: {exc}") from None


def read_yaml_mapping(path: str | Path, error: type[Exception] = ConfigError) -> dict[str, Any]:
    """The YAML mapping in an existing file (an empty file is ``{}``); ``error`` on bad syntax or another top level."""
    data = parse_yaml(path, error) or {}
    if not isinstance(data, dict):
        raise error(f"{path}: top level must be a mapping")
    return data


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, with a clear error for a missing file or bad syntax."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    return read_yaml_mapping(path)


def from_dict(cls: type[T], data: dict[str, Any] | None, where: str = "config") -> T:
    """Build dataclass ``cls`` from a (nested) mapping, rejecting unknown keys."""
    data = dict(data or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown} (allowed: {sorted(fields)})")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in data.items():
        hint = hints.get(name)
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = from_dict(hint, value, f"{where}.{name}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: ``override`` wins."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def to_dict(obj: Any) -> Any:
    """Dataclass (nested) -> plain dict suitable for YAML/JSON."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def save_resolved(obj: Any, path: str | Path) -> Path:
    """Write the resolved configuration of a run as YAML."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(to_dict(obj), sort_keys=False))
    return path
