"""Typed, validated YAML configuration.

Every parameter file of the project is loaded into a dataclass. Each field may carry
validation rules in its ``metadata`` (see :func:`spec`); loading rejects unknown keys, wrong
types and out-of-range values with one line that names the file, the key and the rule.

Example::

    @dataclass
    class CameraConfig:
        rate_hz: float = spec(10.0, ge=0.1, le=100.0, doc="frame rate, Hz")
        width: int = spec(64, ge=1)

    cfg = load_yaml(CameraConfig, "camera.yaml")
"""
from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value broke a rule. ``str(err)`` is one line: file, key, rule."""

    def __init__(self, source: str, key: str, rule: str) -> None:
        self.source, self.key, self.rule = source, key, rule
        super().__init__(f"{source}: {key}: {rule}")

    def __reduce__(self) -> tuple:
        # picklable with its three fields (a worker process's error must reach its parent intact)
        return (type(self), (self.source, self.key, self.rule))


def overrides_parameter(text: str, example: str = "{seed: 3}", source: str = "parameter 'overrides'") -> dict[str, Any]:
    """A node's ``overrides`` parameter (a YAML mapping as text; empty: none) as a dict, or a
    :class:`ConfigError` from ``source`` that says what is wrong with it."""
    try:
        value = yaml.safe_load(text) if text else {}
    except yaml.YAMLError as err:
        raise ConfigError(source, "<value>", f"not YAML: {err}".splitlines()[0]) from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(source, "<value>", f"must be a YAML mapping, e.g. {example}")
    return value


def dotted_overrides(items: typing.Iterable[str], flag: str = "--set") -> dict[str, Any]:
    """Command-line ``SECTION.KEY=VALUE`` items (VALUE in YAML) as ``{SECTION: {KEY: VALUE}}``; a
    ValueError naming ``flag`` for an item of another shape."""
    over: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not (sep and dot and section and name):
            raise ValueError(f"{flag} wants SECTION.KEY=VALUE (got {item!r})")
        try:
            over.setdefault(section, {})[name] = yaml.safe_load(value)
        except yaml.YAMLError as err:
            raise ValueError(f"{flag} {item!r}: the value is not YAML ({str(err).splitlines()[0]})") from None
    return over


def spec(default: Any = dataclasses.MISSING, *, ge: float | None = None, le: float | None = None,
         gt: float | None = None, lt: float | None = None, choices: typing.Sequence[Any] | None = None,
         length: int | None = None, doc: str = "", default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with validation rules (bounds apply to numbers and to each list item)."""
    meta = {"ge": ge, "le": le, "gt": gt, "lt": lt, "choices": choices, "length": length, "doc": doc}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    if isinstance(default, (list, dict)):
        value = default
        return dataclasses.field(default_factory=lambda: typing.cast(Any, type(value))(value), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp).replace("typing.", ""))


def _check_bounds(value: float, meta: dict[str, Any], src: str, key: str) -> None:
    rules = (("ge", lambda v, b: v >= b, ">="), ("le", lambda v, b: v <= b, "<="),
             ("gt", lambda v, b: v > b, ">"), ("lt", lambda v, b: v < b, "<"))
    for name, ok, sym in rules:
        bound = meta.get(name)
        if bound is not None and not ok(value, bound):
            raise ConfigError(src, key, f"must be {sym} {bound} (got {value})")


def _convert(tp: Any, value: Any, meta: dict[str, Any], src: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _convert(arg, value, meta, src, key)
            except ConfigError as err:
                errors.append(err.rule)
        raise ConfigError(src, key, " or ".join(errors))
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(src, key, f"must be a mapping (got {type(value).__name__})")
        return from_dict(tp, value, src, prefix=f"{key}.")
    if origin in (list, tuple, typing.Sequence):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(src, key, f"must be a list (got {type(value).__name__})")
        length = meta.get("length")
        if length is not None and len(value) != length:
            raise ConfigError(src, key, f"must have {length} items (got {len(value)})")
        (item_tp, *_) = typing.get_args(tp) or (Any,)
        items = [_convert(item_tp, v, meta, src, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(src, key, f"must be a mapping (got {type(value).__name__})")
        _, val_tp = typing.get_args(tp) or (Any, Any)
        return {k: _convert(val_tp, v, {}, src, f"{key}.{k}") for k, v in value.items()}
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(src, key, f"must be true or false (got {value!r})")
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(src, key, f"must be a {_type_name(tp)} (got {value!r})")
        if tp is int and not float(value).is_integer():
            raise ConfigError(src, key, f"must be an int (got {value!r})")
        out = tp(value)
        if out != out or out in (float("inf"), float("-inf")):
            raise ConfigError(src, key, f"must be finite (got {value!r})")
        _check_bounds(out, meta, src, key)
        if meta.get("choices") is not None and out not in meta["choices"]:
            raise ConfigError(src, key, f"must be one of {list(meta['choices'])} (got {value!r})")
        return out
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(src, key, f"must be a string (got {value!r})")
        if meta.get("choices") is not None and value not in meta["choices"]:
            raise ConfigError(src, key, f"must be one of {list(meta['choices'])} (got {value!r})")
        return value
    raise ConfigError(src, key, f"unsupported type {_type_name(tp)}")


def from_dict(cls: type[T], data: dict[str, Any] | None, source: str = "<dict>", prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, validating every key (missing keys take defaults)."""
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(source, prefix + unknown[0], f"unknown key (allowed: {', '.join(sorted(fields))})")
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _convert(hints[name], value, dict(fields[name].metadata), source, prefix + name)
    for name, f in fields.items():
        if name not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(source, prefix + name, "required key is missing")
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        try:
            check()
        except ConfigError:
            raise
        except ValueError as err:
            raise ConfigError(source, prefix.rstrip(".") or "<config>", str(err)) from None
    return obj


def load_yaml(cls: type[T], path: str | Path, overrides: dict[str, Any] | None = None) -> T:
    """Load ``path`` into ``cls``; ``overrides`` (nested dict) are merged over the file's values."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(str(path), "<file>", f"cannot read: {err.strerror}") from None
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        raise ConfigError(str(path), "<file>", f"invalid YAML: {err}".replace("\n", " ")) from None
    if not isinstance(data, dict):
        raise ConfigError(str(path), "<file>", "top level must be a mapping")
    if overrides:
        data = deep_merge(data, overrides)
    try:
        return from_dict(cls, data, str(path))
    except ConfigError as err:
        if overrides and _names_key(overrides, err.key):   # say where the bad value came from
            raise ConfigError(f"{path} with its overrides", err.key, err.rule) from None
        raise


def _names_key(tree: dict[str, Any], key: str) -> bool:
    """True if the dotted ``key`` (list indices ignored) starts a path of ``tree``."""
    node: Any = tree
    for part in key.split("."):
        part = part.split("[")[0]
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Return ``base`` with ``over`` merged in recursively (``over`` wins)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def to_dict(obj: Any) -> dict[str, Any]:
    """Plain-dict form of a config dataclass (for logging and checkpoints)."""
    return dataclasses.asdict(obj)
