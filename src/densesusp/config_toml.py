"""TOML <-> the typed sections of :class:`~densesusp.config.RunConfig`: parsing a table into its dataclass (each
value checked against the field's annotation, unknown keys refused in one line) and writing a resolved config.

A nested dataclass field is a sub-table (``[run.implicit]``); a dict-valued field (``sweep.axes``) is an inline
table whose dotted keys are quoted.

Overrides (``RunConfig.load``, ``RunConfig.replace``, the CLI's ``--set``) have one syntax: ``{"section.key": value}``,
a deeper dot for a sub-table (``"run.implicit.drift"``); :func:`apply_overrides` sets them into the parsed tables
before the sections are typed and checked, so an override is checked exactly as the same key in the file.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import fields
from typing import Any

from .errors import ConfigError


def section_table(section_cls, values: Any, name: str):
    """The dataclass ``section_cls`` from the TOML table ``values`` ([name]); nested dataclass fields are tables."""
    if not isinstance(values, dict):
        raise ConfigError(f"[{name}] must be a table, got {values!r}")
    allowed = {sf.name: sf for sf in fields(section_cls)}
    bad = set(values) - set(allowed)
    if bad:
        raise ConfigError(f"unknown key(s) {sorted(bad)} in [{name}]: allowed are {sorted(allowed)}")
    typed = {}
    for key, value in values.items():
        sf = allowed[key]
        if dataclasses.is_dataclass(sf.default_factory):
            typed[key] = section_table(sf.default_factory, value, f"{name}.{key}")
            continue
        kind = sf.type if isinstance(sf.type, str) else getattr(sf.type, "__name__", str(sf.type))
        typed[key] = coerce(f"{name}.{key}", value, kind)
    return section_cls(**typed)


def apply_overrides(data: dict, overrides: dict) -> dict:
    """``data`` (the parsed TOML tables) with each ``{"section.key": value}`` of ``overrides`` set in it; returned."""
    for dotted, value in overrides.items():
        *tables, key = str(dotted).split(".")
        if not tables or not all(tables) or not key:
            raise ConfigError(f"override {dotted!r} is not allowed: a key 'section.name', e.g. 'shear.rate' "
                              "(a deeper dot for a sub-table: 'run.implicit.drift')")
        target = data
        for depth, name in enumerate(tables):
            target = target.setdefault(name, {})
            if not isinstance(target, dict):
                raise ConfigError(f"override {dotted!r} is not allowed: {'.'.join(tables[:depth + 1])} is a value, "
                                  "not a table")
        target[key] = value
    return data


def coerce(name: str, value: Any, kind: str) -> Any:
    """``value`` checked against the annotation ``kind`` ("bool", "int", "float", "str", "list[float]", ...)."""
    if kind.startswith("list["):
        inner = kind[5:-1]
        if not isinstance(value, list):
            raise ConfigError(f"{name} = {value!r} is not allowed: a list of {inner} values")
        return [coerce(f"{name}[{k}]", v, inner) for k, v in enumerate(value)]
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} = {value!r} is not allowed: true or false")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name} = {value!r} is not allowed: an integer")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} = {value!r} is not allowed: a number")
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value!r} is not allowed: a finite number")
        return float(value)
    if kind == "dict":
        if not isinstance(value, dict):
            raise ConfigError(f"{name} = {value!r} is not allowed: a table, e.g. {{\"model.friction_coefficient\" = [0.5, 1.0]}}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{name} = {value!r} is not allowed: a string")
        return value
    return value


def _toml_key(key: str) -> str:
    """A bare key, or a quoted one when it holds anything else (sweep.axes keys are dotted: "model.kT")."""
    return key if key.replace("_", "").replace("-", "").isalnum() else f'"{key}"'


def _toml_value(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(v)}' for k, v in value.items()) + "}"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)


def toml_document(sections: dict, comment: str) -> str:
    """The TOML text of ``{section: {key: value}}``; dict values are sub-tables (recursively)."""
    lines = [comment]

    def table(name, values):
        lines.append(f"\n[{name}]")
        lines.extend(f"{_toml_key(key)} = {_toml_value(value)}" for key, value in values.items()
                     if not isinstance(value, dict))
        for key, value in values.items():
            if isinstance(value, dict):
                table(f"{name}.{key}", value)

    for section, values in sections.items():
        table(section, values)
    return "\n".join(lines) + "\n"
