"""Stage configuration: documented defaults, named presets, a TOML file, `--set key=value` overrides and
typed values (a command's own flags, a pipeline file's tables).

Layers apply in this order, later ones winning: defaults → preset → TOML file → --set → typed values.
Unknown keys, values of the wrong type and numbers outside a key's valid range are errors that name
their source (and list the valid keys, or give the range), whichever layer sets them.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipelines.errors import ConfigError


@dataclass(frozen=True)
class Range:
    """The valid values of a numeric key: `lo`/`hi` bound it (None: unbounded), `*_open` excludes the bound.

    Values outside make no sense (a negative depth, a zero size, a share above 1) and would fail, or
    silently do nothing, deep inside a stage; resolve_config rejects them up front.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = self.lo is None or (value > self.lo if self.lo_open else value >= self.lo)
        below = self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)
        return above and below  # NaN fails both comparisons

    def __str__(self) -> str:
        if self.hi is None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo is None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"


POSITIVE = Range(0, lo_open=True)  # sizes, distances, temperatures
NON_NEGATIVE = Range(0)  # depths, margins, 0-means-auto counts
SHARE = Range(0, 1)  # shares, probabilities, IoUs
NONZERO_SHARE = Range(0, 1, lo_open=True)  # a share or IoU threshold that 0 would make meaningless
AT_LEAST_ONE = Range(1)  # counts of things that must exist


@dataclass(frozen=True)
class Param:
    """One configuration key: its default (the value that works on real data) and what it does.

    `choices`: the only values allowed; `bounds`: the valid range of a number (of each number, for a
    list), checked whatever layer sets the key.
    """

    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    bounds: Range | None = None


ConfigSpec = Mapping[str, Param]


def resolve_config(
    spec: ConfigSpec,
    presets: Mapping[str, Mapping[str, Any]] | None = None,
    preset: str | None = None,
    config_file: str | Path | None = None,
    overrides: Sequence[str] = (),
    values: Mapping[str, Any] | None = None,
    values_source: str | None = None,
) -> dict[str, Any]:
    """The effective configuration of a stage.

    `overrides` are `--set key=value` texts. `values` are typed values (a command's flags, a pipeline
    file's keys, keys a caller fixes), applied last through the same checks, with no round trip through
    TOML text; None means "not given" and leaves the key alone. A bad value's error names
    `values_source`, or by default the flag of its key (`--score-min` for score_min).
    """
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
    for key, value in (values or {}).items():
        if value is not None:
            _apply(config, spec, {key: value}, values_source or _flag_name(key))
    return config


def _flag_name(key: str) -> str:
    """The command-line flag of a configuration key: `score_min` → `--score-min`."""
    return "--" + key.replace("_", "-")


def parse_value(raw: str) -> Any:
    """A --set value as a TOML literal (numbers, booleans, arrays, quoted strings), else a plain string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def describe(spec: ConfigSpec) -> str:
    """One line per key: name, default, valid range when it has one, and doc (for --help texts and docs)."""
    return "\n".join(
        f"{k} = {p.default!r}{'' if p.bounds is None else f' ({p.bounds})'}: {p.doc}" for k, p in spec.items()
    )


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
        _check_bounds(key, value, spec[key], source)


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


def _check_bounds(key: str, value: Any, param: Param, source: str) -> None:
    """A ConfigError giving the valid range when the value (or a number of a list value) is outside it."""
    if param.bounds is None or value is None:
        return
    numbers = value if isinstance(value, list | tuple) else [value]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers):
        raise ConfigError(source, f"{key} must hold numbers, got {value!r}")
    if not all(v in param.bounds for v in numbers):
        what = "every value of " if isinstance(value, list | tuple) else ""
        raise ConfigError(source, f"{what}{key} must be {param.bounds} (got {value!r})")
