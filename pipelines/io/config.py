"""Stage configuration: documented defaults, named presets, a TOML file and `--set key=value` overrides.

Layers apply in this order, later ones winning: defaults → preset → TOML file → --set. Unknown keys
and values of the wrong type are errors that name their source and list the valid keys.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipelines.errors import ConfigError


@dataclass(frozen=True)
class Param:
    """One configuration key: its default (the value that works on real data) and what it does."""

    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None


ConfigSpec = Mapping[str, Param]


def resolve_config(
    spec: ConfigSpec,
    presets: Mapping[str, Mapping[str, Any]] | None = None,
    preset: str | None = None,
    config_file: str | Path | None = None,
    overrides: Sequence[str] = (),
) -> dict[str, Any]:
    """The effective configuration of a stage."""
    config = {k: p.default for k, p in spec.items()}
    presets = presets or {}
    if preset is not None:
        if preset not in presets:
            raise ConfigError("--preset", f"unknown preset {preset!r} (valid presets: {', '.join(presets)})")
        _apply(config, spec, presets[preset], f"preset {preset!r}")
    if config_file is not None:
        path = Path(config_file)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(path, "missing") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(path, f"not valid TOML ({exc})") from None
        _apply(config, spec, _flatten(data), str(path))
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", f"expected key=value, got {item!r}")
        _apply(config, spec, {key.strip(): parse_value(raw.strip())}, "--set")
    return config


def parse_value(raw: str) -> Any:
    """A --set value as a TOML literal (numbers, booleans, arrays, quoted strings), else a plain string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def describe(spec: ConfigSpec) -> str:
    """One line per key: name, default and doc (for --help texts and docs)."""
    return "\n".join(f"{k} = {p.default!r}: {p.doc}" for k, p in spec.items())


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _apply(config: dict[str, Any], spec: ConfigSpec, values: Mapping[str, Any], source: str) -> None:
    for key, value in values.items():
        if key not in spec:
            valid = ", ".join(sorted(spec)) or "(none)"
            raise ConfigError(source, f"unknown key {key!r} (valid keys: {valid})")
        config[key] = _check_type(key, value, spec[key], source)


_KINDS = {
    bool: "true or false",
    int: "an integer",
    float: "a number",
    list: "a list",
    tuple: "a list",
    str: "a string",
}


def _check_type(key: str, value: Any, param: Param, source: str) -> Any:
    """The value converted to the default's type (int ↔ float where exact), or a ConfigError."""
    default = param.default
    if param.choices is not None and value not in param.choices:
        choices = ", ".join(map(repr, param.choices))
        raise ConfigError(source, f"{key} must be one of {choices}, got {value!r}")
    if default is None or value is None:
        return value
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok, converted = isinstance(value, bool), value
    elif isinstance(default, float):
        ok, converted = number, float(value) if number else value
    elif isinstance(default, int):
        ok = number and float(value).is_integer()
        converted = int(value) if ok else value
    elif isinstance(default, list | tuple):
        ok = isinstance(value, list | tuple)
        converted = list(value) if ok else value
    else:
        ok, converted = isinstance(value, type(default)), value
    if not ok:
        kind = _KINDS.get(type(default), f"a {type(default).__name__}")
        raise ConfigError(source, f"{key} must be {kind}, got {value!r}")
    return converted
