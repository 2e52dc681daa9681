"""Config as dataclasses plus YAML, mapped onto typed components in one place.

``load_config(path, Schema, overrides)`` reads YAML into nested dataclasses. Unknown keys and
wrong types are errors that name the nearest valid key; values are never evaluated. A dataclass
with a ``validate()`` method has it called as it is built, so a value out of range is an error
naming the file and the key path (``run.yaml: buffer.max_misses: must be >= 1, found 0``) when
the config loads, before anything runs. ``require(obj, field=rule, ...)`` states the ranges.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from tlr.errors import TlrError

T = TypeVar("T")


def _convert(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, where)
            except TlrError as e:
                errors.append(str(e))
        raise TlrError(errors[0] if errors else f"{where}: bad value {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise TlrError(f"{where}: expected a mapping, found {type(value).__name__}")
        return from_dict(tp, value, where)
    if origin in (tuple, list):
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise TlrError(f"{where}: expected a list, found {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise TlrError(f"{where}: expected {len(args)} values, found {len(value)}")
            return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        seq = [_convert(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(seq) if origin is tuple else seq
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise TlrError(f"{where}: expected true or false, found {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TlrError(f"{where}: expected an integer, found {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TlrError(f"{where}: expected a number, found {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise TlrError(f"{where}: expected a string, found {value!r}")
        return value
    return value


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; unknown keys name the nearest valid one. ``where``
    is the key path of ``data`` (empty at the top), for messages."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            near = difflib.get_close_matches(key, names, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(names)}"
            raise TlrError(f"{where or 'config'}: unknown key {key!r}{hint}")
        kwargs[key] = _convert(value, hints[key], _join(where, key))
    try:
        obj = cls(**kwargs)
    except TypeError as e:
        raise TlrError(f"{where or 'config'}: {e}") from None
    validate(obj, where)
    return obj


def validate(obj: Any, where: str = "") -> None:
    """Call ``obj.validate()``; its error names the key path (``where`` + the field)."""
    check = getattr(obj, "validate", None)
    if check is None:
        return
    try:
        check()
    except (TlrError, ValueError) as e:
        msg = str(e)
        raise TlrError(f"{_join(where, msg)}" if where and not msg.startswith(where) else msg) from None


def validate_tree(obj: Any, where: str = "") -> None:
    """``validate`` a config and every dataclass nested in it (one built in code, not loaded:
    ``from_dict`` validates as it builds); errors name the key path."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            validate_tree(value, _join(where, f.name))
    validate(obj, where)


def require(obj: Any, **rules) -> None:
    """Check fields against rules: ``">0"``, ``">=1"``, ``"0..1"`` (inclusive), or a tuple of
    allowed values. ``None`` values pass (optional fields). Raises ``TlrError("field: must be ...;
    found ...")``."""
    for name, rule in rules.items():
        v = getattr(obj, name)
        if v is None:
            continue
        if isinstance(rule, tuple):
            if v not in rule:
                raise TlrError(f"{name}: must be one of {', '.join(map(str, rule))}; found {v!r}")
            continue
        if ".." in rule:
            lo, hi = (float(x) for x in rule.split(".."))
            ok, what = lo <= v <= hi, f"between {lo:g} and {hi:g}"
        elif rule.startswith(">="):
            ok, what = v >= float(rule[2:]), f">= {float(rule[2:]):g}"
        elif rule.startswith(">"):
            ok, what = v > float(rule[1:]), f"> {float(rule[1:]):g}"
        else:
            raise ValueError(f"unknown rule {rule!r}")
        if not ok:
            raise TlrError(f"{name}: must be {what}; found {v!r}")


def apply_overrides(data: dict[str, Any], overrides: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """``KEY.PATH=VALUE`` strings applied to a nested dict (values read as YAML scalars or lists,
    never evaluated); returns ``data``. A key path that does not exist is left to ``from_dict``
    to name."""
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise TlrError(f"--set needs KEY=VALUE (e.g. state.hold_s=2), found {item!r}")
        node = data
        *parents, leaf = key.strip().split(".")
        for p in parents:
            nxt = node.get(p) if isinstance(node, dict) else None
            if not isinstance(nxt, dict):
                nxt = {}
                node[p] = nxt
            node = nxt
        try:
            node[leaf] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise TlrError(f"--set {key}: {value!r} is not a YAML value") from None
    return data


def to_dict(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def load_config(path: str | Path | None, cls: type[T], overrides: list[str] | tuple[str, ...] = ()) -> T:
    """The YAML file ``path`` (None: the defaults) with ``overrides`` (``KEY.PATH=VALUE``) applied,
    as a validated ``cls``. Errors name the file (or ``--set``) and the key path."""
    data: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise TlrError(f"config file not found: {path}")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as e:
            raise TlrError(f"{path}: not valid YAML ({e.__class__.__name__})") from None
        if not isinstance(data, dict):
            raise TlrError(f"{path}: expected a mapping at the top level")
    if overrides:
        try:
            return from_dict(cls, apply_overrides(data, overrides))
        except TlrError as e:
            raise TlrError(f"{path}: {e} (with --set {' '.join(overrides)})" if path else f"--set: {e}") from None
    try:
        return from_dict(cls, data)
    except TlrError as e:
        raise TlrError(f"{path}: {e}" if path else str(e)) from None
