"""Ranges and choices declared on the schema's fields, and the one-line errors they give.

A field says what it accepts where it is declared (``opt(300, at_least=1)``); :func:`validate`
walks a composed config by the schema types its nodes carry and raises :class:`ConfigError`
naming the first bad key, its value and what it accepts. Type errors (``train.iterations=ten``)
are OmegaConf's; :func:`schema_error` turns them into the same one line.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import typing
from collections.abc import Sequence

from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf


class ConfigError(ValueError):
    """A config value that cannot work; the message names the key and the fix."""


def opt(
    default=MISSING,
    *,
    at_least=None,
    above=None,
    at_most=None,
    choices: Sequence | None = None,
    each_of: Sequence | None = None,
    non_empty: bool = False,
    length: int | None = None,
):
    """A schema field: its default (mutable ones are copied per instance) and what it accepts.

    ``at_least`` / ``above`` / ``at_most`` bound a number (each number of a list); ``choices`` the
    value itself, ``each_of`` every entry of a list; ``non_empty`` / ``length`` a list's size.
    ``None`` passes every check (an optional field left unset).
    """
    checks = {
        k: v
        for k, v in dict(
            at_least=at_least,
            above=above,
            at_most=at_most,
            choices=choices,
            each_of=each_of,
            non_empty=non_empty or None,
            length=length,
        ).items()
        if v is not None
    }
    metadata = {"checks": checks}
    if isinstance(default, (list, dict)) or dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def accepts(field_type, checks: dict) -> str:
    """What a field accepts, as the end of "<key>=<value> must be ..." ("an integer >= 1")."""
    base = typing.get_origin(field_type)
    args = [a for a in typing.get_args(field_type) if a is not type(None)]
    if base is not None and base not in (list, dict) and len(args) == 1:  # X | None
        field_type, base = args[0], typing.get_origin(args[0])
    if "choices" in checks:
        return "one of " + ", ".join(str(c) for c in checks["choices"])
    bounds = [f"{op} {checks[k]}" for k, op in (("at_least", ">="), ("above", ">"), ("at_most", "<=")) if k in checks]
    if base is list:
        what = "a non-empty list" if checks.get("non_empty") else "a list"
        if "length" in checks:
            what = f"a list of {checks['length']}"
        if "each_of" in checks:
            return f"{what} of entries from " + ", ".join(str(c) for c in checks["each_of"])
        return what + (f" of numbers {' and '.join(bounds)}" if bounds else "")
    noun = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(field_type, "a value")
    return noun + (" " + " and ".join(bounds) if bounds else "")


def _shown(value) -> str:
    """A value as a user types it on the command line (0.0 -> 0, lists without quotes)."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ",".join(_shown(v) for v in value) + "]"
    return str(value)


def _bad_number(value, checks: dict) -> bool:
    if not _is_number(value):
        return True
    return (
        ("at_least" in checks and value < checks["at_least"])
        or ("above" in checks and value <= checks["above"])
        or ("at_most" in checks and value > checks["at_most"])
    )


def check_value(key: str, value, field_type, checks: dict) -> None:
    """Raise :class:`ConfigError` if ``value`` (plain Python) breaks the field's ``checks``."""
    if value is None or not checks:
        return
    shown = _shown(OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value)
    if "choices" in checks and value not in checks["choices"]:
        raise ConfigError(f"{key}={shown} is unknown; choose one of {', '.join(map(str, checks['choices']))}")
    numeric = any(k in checks for k in ("at_least", "above", "at_most"))
    if isinstance(value, (list, ListConfig)):
        items = list(value)
        unknown = [v for v in items if "each_of" in checks and v not in checks["each_of"]]
        if unknown:
            raise ConfigError(f"{key} has unknown entries {unknown}; choose from {', '.join(checks['each_of'])}")
        if (
            (checks.get("non_empty") and not items)
            or ("length" in checks and len(items) != checks["length"])
            or (numeric and any(_bad_number(v, checks) for v in items))
        ):
            raise ConfigError(f"{key}={shown} must be {accepts(field_type, checks)}")
    elif numeric and _bad_number(value, checks):
        raise ConfigError(f"{key}={shown} must be {accepts(field_type, checks)}")


@functools.lru_cache(maxsize=None)
def field_specs(schema) -> dict[str, tuple[object, dict]]:
    """name -> (type, checks) of a schema's fields (types resolved; none for a non-schema)."""
    if not (isinstance(schema, type) and dataclasses.is_dataclass(schema)):
        return {}
    hints = typing.get_type_hints(schema)
    return {f.name: (hints[f.name], f.metadata.get("checks", {})) for f in dataclasses.fields(schema)}


def validate(cfg: DictConfig, prefix: str = "") -> None:
    """Check every field of every schema-typed node under ``cfg`` (values resolved)."""
    fields = field_specs(OmegaConf.get_type(cfg))
    for key in cfg:
        full = f"{prefix}{key}"
        if OmegaConf.is_missing(cfg, key):
            if key in fields:
                raise ConfigError(f"{full} is not set: it has no default, give it a value ({full}=...)")
            continue
        value = cfg[key]
        if isinstance(value, DictConfig):
            validate(value, f"{full}.")
        elif isinstance(value, ListConfig):
            for i, item in enumerate(value):
                if isinstance(item, DictConfig):
                    validate(item, f"{full}[{i}].")
        if key in fields:
            check_value(full, value, *fields[key])


def schema_error(exc: BaseException) -> ConfigError | None:
    """OmegaConf's type error, or a key no schema has, somewhere in ``exc``'s chain as one line
    naming the key, else None."""
    from omegaconf.errors import ConfigKeyError, ValidationError

    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        schema = getattr(exc, "object_type", None)
        if isinstance(exc, ConfigKeyError) and getattr(exc, "full_key", None) and field_specs(schema):
            key = str(exc.full_key)
            return ConfigError(
                f"{key} is not an option of {key.rsplit('.', 1)[0] if '.' in key else 'the config'}; "
                f"its options: {', '.join(field_specs(schema))}"
            )
        if isinstance(exc, ValidationError) and getattr(exc, "full_key", None):
            key, schema = str(exc.full_key), getattr(exc, "object_type", None)
            spec = field_specs(schema).get(key.rsplit(".", 1)[-1])
            value = _value_in(str(exc))
            if spec is not None:
                return ConfigError(f"{key}={value} must be {accepts(*spec)}")
            return ConfigError(f"{key}={value}: {str(exc).splitlines()[0]}")
        exc = exc.__cause__ or exc.__context__
    return None


def _value_in(message: str) -> str:
    """The offending value OmegaConf quotes first in its message ("Value 'ten' of type ...")."""
    import re

    m = re.search(r"Value '(.*?)'(?: of type| could not| is not)", message) or re.search(r"'(.*?)'", message)
    return m.group(1) if m else "?"
