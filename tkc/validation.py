"""Config validation with pydantic v2: one model per config node, one formatter for its errors.

A config node is declared once, where its defaults are: a dataclass whose fields use :func:`opt`
(``tau_mm: float = opt(0.25, "...", gt=0)``) or a plugin's constructor signature
(``stride: Annotated[int, Range(ge=1, le=64)] = 4``). From each declaration this module derives
one pydantic model (:func:`node_model`, :func:`plugin_model`; cached), with tkc's value rules:

* a float is finite (NaN and infinity refused) unless its :class:`Range` says ``allow_inf``
  (NaN is still refused); an int given as an integral float (``6.0``, up to 2**53) is that int;
* no silent coercion: a string is no number, a number no bool, a bool no number;
* an unknown key is refused with the known ones listed; a plugin's own ``name`` is ``name_``.

Every :class:`pydantic.ValidationError` becomes one :class:`~tkc.errors.ConfigError` sentence
in :func:`config_error` only: the dotted key, the value, what is allowed and, when known, the
override or file the value came from (``loop.tau_mm must be > 0, got -1 (from the override
loop.tau_mm=-1)``).
"""
from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import types
import typing
from collections.abc import Mapping as AbcMapping, Sequence as AbcSequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Mapping, Union

import pydantic
from pydantic import AfterValidator, BeforeValidator, ConfigDict, Field, Strict, TypeAdapter, ValidationError
from pydantic_core import PydanticCustomError

from tkc.errors import ConfigError

__all__ = [
    "Range", "Check", "opt", "NAME_OPTION", "sentence_error", "node_model", "plugin_model", "validate_node", "check_options", "check_value",
    "checked", "config_error", "describe_type", "show_value", "plugin_options", "format_options", "node_options",
]

#: the config key of a plugin's own ``name`` parameter (``name`` selects the plugin)
NAME_OPTION = "name_"
_NONE = type(None)


# ---- declarations ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Range:
    """Allowed numeric range of a value (``gt``/``ge``/``lt``/``le``, each optional). A float must
    also be finite (NaN and infinity are refused, with or without a range) unless ``allow_inf``."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    allow_inf: bool = False

    def describe(self) -> str:
        lo = f"({_num(self.gt)}" if self.gt is not None else (f"[{_num(self.ge)}" if self.ge is not None else None)
        hi = f"{_num(self.lt)})" if self.lt is not None else (f"{_num(self.le)}]" if self.le is not None else None)
        if lo and hi:
            return f"in {lo}, {hi}"
        if lo:
            return f"> {_num(self.gt)}" if self.gt is not None else f">= {_num(self.ge)}"
        if hi:
            return f"< {_num(self.lt)}" if self.lt is not None else f"<= {_num(self.le)}"
        return "any number"

    def ok(self, x: float) -> bool:
        return not ((self.gt is not None and not x > self.gt) or (self.ge is not None and not x >= self.ge)
                    or (self.lt is not None and not x < self.lt) or (self.le is not None and not x <= self.le))

    def bounds(self) -> dict[str, float]:
        return {k: v for k, v in (("gt", self.gt), ("ge", self.ge), ("lt", self.lt), ("le", self.le)) if v is not None}


@dataclass(frozen=True)
class Check:
    """A rule on a value that its type cannot say (``Annotated[T, Check(ok, "what is allowed")]``):
    a value for which ``ok(value)`` is false is refused by the formatter as
    ``KEY must be ALLOWED, got VALUE``. ``ok`` receives the value already converted to ``T``."""

    ok: Callable[[Any], bool]
    allowed: str


def _check(rule: Check, v: Any) -> Any:
    if not rule.ok(v):
        raise PydanticCustomError("tkc_check", "Input should be {allowed}", {"allowed": rule.allowed})
    return v


def sentence_error(sentence: str) -> PydanticCustomError:
    """A validator's refusal that is a whole sentence of its own (what is missing and how to set it);
    the formatter words it as it is, with where the value came from appended."""
    return PydanticCustomError("tkc_sentence", "{sentence}", {"sentence": sentence})


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


def opt(default: Any = dataclasses.MISSING, doc: str = "", *, default_factory: Any = dataclasses.MISSING,
        gt: float | None = None, ge: float | None = None, lt: float | None = None, le: float | None = None,
        allow_inf: bool = False) -> Any:
    """A dataclass field with a default, an optional range and a one-line description (a float is
    finite unless ``allow_inf``): the one place an option of a core node is declared."""
    meta: dict[str, Any] = {"doc": doc}
    if any(b is not None for b in (gt, ge, lt, le)) or allow_inf:
        meta["range"] = Range(gt=gt, ge=ge, lt=lt, le=le, allow_inf=allow_inf)
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def _split(hint: Any) -> tuple[Any, Range | None]:
    """``Annotated[T, Range(..)]`` -> ``(T, Range)``."""
    if typing.get_origin(hint) is Annotated:
        base, *extra = typing.get_args(hint)
        return base, next((e for e in extra if isinstance(e, Range)), None)
    return hint, None


def _range_of(hint: Any) -> Range | None:
    """The range of a hint, also inside ``Optional[Annotated[...]]``."""
    base, rng = _split(hint)
    if rng is None and typing.get_origin(base) in (Union, types.UnionType):
        rng = next((r for r in (_split(a)[1] for a in typing.get_args(base)) if r is not None), None)
    return rng


def _hints(obj: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(obj, include_extras=True)
    except Exception:  # an unresolvable annotation: check what can be checked
        return {k: (v if not isinstance(v, str) else Any) for k, v in getattr(obj, "__annotations__", {}).items()}


def _disp(n: str) -> str:
    return NAME_OPTION if n == "name" else str(n)


# ---- hint -> pydantic type --------------------------------------------------------------------------


def _int_from_float(v: Any) -> Any:
    if isinstance(v, float) and v.is_integer() and abs(v) <= 2**53:  # 1e308 is no count
        return int(v)
    return v


def _finite(allow_inf: bool, v: Any) -> Any:
    """NaN and (unless ``allow_inf``) infinity are refused before any bound is compared."""
    if isinstance(v, float) and (math.isnan(v) or (math.isinf(v) and not allow_inf)):
        raise PydanticCustomError("finite_number", "Input should be a finite number")
    return v


def _literal(allowed: tuple[Any, ...], v: Any) -> Any:
    if not any(v == a and type(v) is type(a) for a in allowed):
        raise PydanticCustomError("literal_error", "Input should be one of the allowed values")
    return v


def _safe(hint: Any, rng: Range | None = None) -> Any:
    """:func:`pyd_type`, or ``Any`` for a hint pydantic cannot build a schema of (nothing to check)."""
    try:
        t = pyd_type(hint, rng)
        TypeAdapter(t)
        return t
    except Exception:  # noqa: BLE001 - an exotic annotation must not take the plugin down
        return Any


def _not_missing(v: Any) -> Any:
    if isinstance(v, str) and v == "???":
        raise PydanticCustomError("missing", "Field required")
    return v


def _as_mapping(schema: type) -> Callable[[Any], Any]:
    def f(v: Any) -> Any:  # a dataclass instance validates as its fields
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {fl.name: getattr(v, fl.name) for fl in dataclasses.fields(v) if fl.init}
        return v
    return f


def _to_dataclass(schema: type, partial: bool = False) -> Callable[[Any], Any]:
    def f(m: pydantic.BaseModel) -> Any:
        keys = m.model_fields_set if partial else m.__class__.model_fields
        kw = {m.__class__.model_fields[k].alias: getattr(m, k) for k in keys}
        if partial:
            return kw
        try:
            return schema(**kw)
        except (TypeError, ValueError) as e:  # the dataclass's own cross-field checks
            raise ValueError(str(e)) from None
    return f


def _checks(hint: Any) -> list[Check]:
    """The :class:`Check` rules of ``Annotated[T, ...]``."""
    if typing.get_origin(hint) is Annotated:
        return [e for e in typing.get_args(hint)[1:] if isinstance(e, Check)]
    return []


def pyd_type(hint: Any, rng: Range | None = None) -> Any:
    """The pydantic type of a type hint with tkc's value rules (see the module docs)."""
    rules = _checks(hint)
    hint, r2 = _split(hint)
    rng = rng or r2
    if rules:
        t = pyd_type(hint, rng)
        for r in rules:
            t = Annotated[t, AfterValidator(functools.partial(_check, r))]
        return t
    if hint is Any or hint is inspect.Parameter.empty or hint is object or isinstance(hint, str):
        return Any
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        return Union[tuple(_NONE if a is _NONE else pyd_type(a, rng) for a in args)]  # type: ignore[return-value]
    if origin is Literal:  # the value itself, not one equal to it (1 is no True)
        return Annotated[hint, BeforeValidator(functools.partial(_literal, args))]
    if hint is bool:
        return pydantic.StrictBool
    if hint is int:
        return Annotated[int, BeforeValidator(_int_from_float), Strict(), Field(**(rng.bounds() if rng else {}))]
    if hint is float:
        allow = bool(rng and rng.allow_inf)
        return Annotated[float, BeforeValidator(functools.partial(_finite, allow)), Strict(),
                         Field(**(rng.bounds() if rng else {}))]
    if hint is str:
        return pydantic.StrictStr
    if hint is Path:
        return Path
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return Annotated[node_model(hint), BeforeValidator(_as_mapping(hint)), AfterValidator(_to_dataclass(hint))]
    if origin is tuple or hint is tuple:
        if args and args[-1] is not Ellipsis:
            return tuple[tuple(pyd_type(a) for a in args)]  # type: ignore[misc]
        return tuple[pyd_type(args[0]) if args else Any, ...]  # type: ignore[misc]
    if origin in (list, AbcSequence) or hint in (list, AbcSequence, typing.Sequence):
        return list[pyd_type(args[0]) if args else Any]  # type: ignore[misc]
    if origin in (dict, AbcMapping) or hint in (dict, AbcMapping, Mapping, typing.Dict):
        return dict[Any, pyd_type(args[1])] if len(args) == 2 else dict  # type: ignore[misc]
    if isinstance(hint, type):
        return pydantic.InstanceOf[hint]
    return Any


_CONFIG = ConfigDict(extra="forbid", arbitrary_types_allowed=True, validate_default=False, protected_namespaces=())


@functools.lru_cache(maxsize=None)
def node_model(schema: type) -> type[pydantic.BaseModel]:
    """The pydantic model of a dataclass node (its fields, ranges from :func:`opt`, defaults)."""
    hints = _hints(schema)
    fields: dict[str, Any] = {}
    tkc_hints: dict[str, tuple[Any, Range | None]] = {}
    for f in dataclasses.fields(schema):
        if not f.init:
            continue
        hint, rng = hints.get(f.name, Any), f.metadata.get("range")
        tkc_hints[f.name] = (hint, rng)
        if f.default is not dataclasses.MISSING:
            d: Any = Field(default=f.default, alias=f.name)
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            d = Field(default_factory=f.default_factory, alias=f.name)  # type: ignore[misc]
        else:
            d = Field(alias=f.name)
        fields["f_" + f.name] = (Annotated[_safe(hint, rng), BeforeValidator(_not_missing)], d)
    model = pydantic.create_model(f"{schema.__name__}Model", __config__=_CONFIG, **fields)
    model.__tkc_hints__ = tkc_hints  # type: ignore[attr-defined]
    return model


@dataclass(frozen=True)
class PluginSignature:
    """A plugin's options read from its constructor: the pydantic model (None: no introspectable
    signature, anything goes), whether it takes ``**kwargs`` and its parameters."""

    model: type[pydantic.BaseModel] | None
    takes_kwargs: bool
    params: dict[str, inspect.Parameter]
    hints: dict[str, Any]


def _signature(factory: Callable[..., Any]) -> tuple[dict[str, inspect.Parameter], bool, dict[str, Any]] | None:
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return None
    params = {n: p for n, p in sig.parameters.items()
              if n not in ("self", "context") and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    target = factory.__init__ if isinstance(factory, type) else factory  # type: ignore[misc]
    hints = _hints(inspect.unwrap(target))
    return params, takes_kwargs, {n: hints.get(n, p.annotation) for n, p in params.items()}


def plugin_model(factory: Callable[..., Any]) -> PluginSignature:
    """The options model of a plugin, from its constructor's signature (cached per factory)."""
    try:
        return _plugin_model(factory)
    except TypeError:  # an unhashable factory
        return _plugin_model.__wrapped__(factory)


@functools.lru_cache(maxsize=None)
def _plugin_model(factory: Callable[..., Any]) -> PluginSignature:
    sig = _signature(factory)
    if sig is None:
        return PluginSignature(None, True, {}, {})
    params, takes_kwargs, hints = sig
    fields: dict[str, Any] = {}
    for n, p in params.items():
        d = Field(alias=_disp(n)) if p.default is inspect.Parameter.empty else Field(default=p.default, alias=_disp(n))
        fields["p_" + n] = (Annotated[_safe(hints[n]), BeforeValidator(_not_missing)], d)
    config = ConfigDict(_CONFIG, extra="allow" if takes_kwargs else "forbid")  # type: ignore[misc]
    model = pydantic.create_model(f"{getattr(factory, '__name__', 'Plugin')}Options", __config__=config, **fields)
    model.__tkc_hints__ = {_disp(n): (h, None) for n, h in hints.items()}  # type: ignore[attr-defined]
    return PluginSignature(model, takes_kwargs, params, hints)


def plugin_kwargs(m: pydantic.BaseModel) -> dict[str, Any]:
    """The constructor keyword arguments of a validated options model: the keys given, converted
    (``name_`` as ``name``), and a ``**kwargs`` plugin's extra keys as they are."""
    fields = m.__class__.model_fields
    out = {k[2:]: getattr(m, k) for k in fields if k in m.model_fields_set}
    out.update(m.model_extra or {})
    return out


# ---- the one formatter -----------------------------------------------------------------------------


def show_value(v: Any) -> str:
    """A value as it would be written in a YAML override (``null``, ``[0.45, 0.55]``, ``{x_mm: 5.0}``)."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        v = dataclasses.asdict(v)
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k}: {show_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(show_value(x) for x in v) + "]"
    if isinstance(v, str):
        return v if v and " " not in v else repr(v)
    return _show(v)


def _show(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return repr(v)
    return str(v)


def _lit(a: Any) -> str:
    return "null" if a is None else ("true" if a is True else ("false" if a is False else str(a)))


def describe_type(hint: Any) -> str:
    """A short human name of a type hint ("a number", "an integer or null", ...)."""
    hint, rng = _split(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any or hint is inspect.Parameter.empty:
        return "anything"
    if origin in (Union, types.UnionType):
        s = " or ".join(describe_type(a) for a in args if a is not _NONE)
        return s + " or null" if _NONE in args else s
    if origin is Literal:
        return "one of " + ", ".join(dict.fromkeys(_lit(a) for a in args))
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an integer" + (f" {rng.describe()}" if rng else "")
    if hint is float:
        return "a number" + (f" {rng.describe()}" if rng else "")
    if hint is str or hint is Path:
        return "a string"
    if dataclasses.is_dataclass(hint):
        return "a mapping {" + ", ".join(f.name for f in dataclasses.fields(hint)) + "}"
    if origin is tuple and args and args[-1] is not Ellipsis:
        return f"a list of {len(args)} values"
    if origin in (list, tuple, AbcSequence) or hint in (list, tuple):
        return "a list"
    if origin in (dict, AbcMapping) or hint in (dict, AbcMapping, Mapping):
        return "a mapping"
    return getattr(hint, "__name__", str(hint))


@dataclass(frozen=True)
class Node:
    """How the formatter names a validated value: its dotted ``prefix`` (``descriptor``), the
    ``label`` unknown and required keys are named with (``descriptor 'sift'``) and its model."""

    prefix: str
    label: str
    model: type[pydantic.BaseModel] | None = None
    hint: Any = None


_BOUNDS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}


def _key(prefix: str, parts: list[Any]) -> str:
    out = prefix
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _walk(node: Node, loc: tuple[Any, ...]) -> tuple[list[Any], Any, Range | None, Node]:
    """The key parts, the declared hint and range at ``loc``, and the innermost model's node."""
    parts: list[Any] = []
    hint: Any = node.hint
    rng: Range | None = None
    cur = node
    model = node.model
    i = 0
    while i < len(loc):
        el = loc[i]
        if model is not None:
            h = getattr(model, "__tkc_hints__", {}).get(el)
            if h is None:  # an unknown key (extra_forbidden) or a generated field
                parts.append(el)
                return parts, Any, None, cur
            parts.append(el)
            hint, rng = h
            model = None
            i += 1
            continue
        base, r2 = _split(hint)
        rng = rng or r2
        origin, args = typing.get_origin(base), typing.get_args(base)
        if origin in (Union, types.UnionType):
            members = [a for a in args if a is not _NONE]
            if len(members) > 1 and isinstance(el, str):
                i += 1  # pydantic's union member tag
                if i >= len(loc):
                    return parts, hint, rng, cur
                el = loc[i]
            pick = next((a for a in members if (isinstance(el, int) and typing.get_origin(_split(a)[0]) in (list, tuple))
                         or (isinstance(el, str) and dataclasses.is_dataclass(_split(a)[0]))), members[0])
            hint, rng = pick, rng or _split(pick)[1]
            continue
        if dataclasses.is_dataclass(base) and isinstance(base, type):
            model = node_model(base)
            cur = Node(_key(node.prefix, parts), _key(node.prefix, parts), model)
            rng = None
            continue
        if isinstance(el, int):
            parts.append(el)
            hint = (args[el] if el < len(args) else Any) if origin is tuple and args and args[-1] is not Ellipsis \
                else (args[0] if args else Any)
            rng = None
            i += 1
            continue
        if origin in (dict, AbcMapping) and len(args) == 2:  # a mapping's key, then its value
            parts.append(el)
            hint, rng = args[1], None
            i += 1
            continue
        i += 1  # a validator's own location element
    return parts, hint, rng, cur


def _sentence(err: Any, node: Node, errors: list[Any]) -> tuple[str, str]:
    """``(dotted key, sentence)`` of one pydantic error."""
    parts, hint, rng, cur = _walk(node, tuple(err["loc"]))
    key, value, kind = _key(node.prefix, parts), err.get("input"), err["type"]
    base, r2 = _split(hint)
    rng = rng or r2 or _range_of(hint)
    if kind == "extra_forbidden":
        parent = tuple(err["loc"][:-1])
        unknown = [e["loc"][-1] for e in errors if e["type"] == "extra_forbidden" and tuple(e["loc"][:-1]) == parent]
        known = list(getattr(cur.model, "__tkc_hints__", {}))
        return key, (f"{cur.label} has no option {', '.join(repr(str(k)) for k in unknown)}; its options are: "
                f"{', '.join(known) or 'none'}")
    if kind == "missing":
        return key, f"{key} is required by {cur.label}; set {key}=..."
    if kind == "model_type" or (kind == "dict_type" and dataclasses.is_dataclass(base)):
        return key, f"{key} must be {describe_type(base)}, got {_show(value)}"
    if kind in _BOUNDS and rng is not None:
        return key, f"{key} must be {rng.describe()}, got {_show(value)}"
    if kind == "finite_number":
        within = f" {rng.describe()}" if rng is not None and rng.describe() != "any number" else ""
        return key, f"{key} must be a finite number{within}, got {_show(value)}"
    if kind == "tkc_check":
        return key, f"{key} must be {err['ctx']['allowed']}, got {_show(value) if isinstance(value, str) else show_value(value)}"
    if kind == "tkc_sentence":
        return key, str(err["ctx"]["sentence"])
    if kind == "value_error":
        msg = str(err.get("ctx", {}).get("error", err["msg"]))
        return key, f"{key}: {msg}"
    allowed = describe_type(base)
    if rng and base in (int, float):
        allowed += f" {rng.describe()}"
    return key, f"{key} must be {allowed}, got {_show(value)}"


def config_error(e: ValidationError, node: Node | Callable[[Any], Node],
                 source: Callable[[str], str | None] | None = None) -> ConfigError:
    """THE formatter: a pydantic ValidationError as one ConfigError sentence about its first error:
    the dotted key, the value, what is allowed and (``source``: key -> ``"the override X=V"`` or a
    file, when known) where the value came from.

    Args:
        node: how the validated value is named, or a function of the first loc element giving it
            (a composed config: each top-level key is its own node).
    """
    errors = e.errors()
    first = errors[0]
    top = 1 if callable(node) else 0  # a node's unknown keys are named before its values
    extra = next((x for x in errors if x["type"] == "extra_forbidden" and len(x["loc"]) == top + 1
                  and tuple(x["loc"][:top]) == tuple(first["loc"][:top])), None)
    if extra is not None:
        first = extra
    n = node(first["loc"][0] if first["loc"] else "") if callable(node) else node
    loc = tuple(first["loc"])
    if callable(node) and loc:
        first = {**first, "loc": loc[1:]}
        errors = [{**x, "loc": tuple(x["loc"])[1:]} for x in errors if tuple(x["loc"])[:1] == loc[:1]]
    key, msg = _sentence(first, n, errors)
    try:
        where = source(key) if source else None
    except Exception:  # noqa: BLE001 - where a value came from is a courtesy, never a second failure
        where = None
    return ConfigError(f"{msg} (from {where})" if where else msg)


# ---- entry points ----------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _adapter(hint: Any, rng: Range | None) -> TypeAdapter[Any]:
    return TypeAdapter(pyd_type(hint, rng))


def check_value(key: str, value: Any, hint: Any, rng: Range | None = None) -> Any:
    """``value`` checked against a type hint and range; returns it converted (list -> tuple for
    tuple hints, a mapping -> the dataclass for dataclass hints, int -> float for float hints).

    Raises:
        ConfigError: one sentence naming ``key``, what is allowed, and the value given.
    """
    try:
        ad = _adapter(hint, rng)
    except TypeError:  # an unhashable hint
        ad = TypeAdapter(pyd_type(hint, rng))
    try:
        return ad.validate_python(value)
    except ValidationError as e:
        raise config_error(e, Node(key, key, None, Annotated[hint, rng] if rng else hint)) from None


def validate_node(schema: type, data: Mapping[str, Any] | None, prefix: str, partial: bool = False,
                  source: Callable[[str], str | None] | None = None) -> Any:
    """Check a config mapping against a dataclass node; returns the dataclass instance (or, with
    ``partial``, a dict of the given keys only, checked: for override nodes such as task hints).
    ``source`` (key -> the override or file) names where a bad value came from, as in :func:`config_error`.

    Raises:
        ConfigError: an unknown key (the known ones are listed) or a wrong value (key and range).
    """
    if data is None:
        return {} if partial else schema()
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        data = _as_mapping(schema)(data)
    model = node_model(schema)
    if not isinstance(data, AbcMapping):
        where = source(prefix) if source else None
        raise ConfigError(f"{prefix} must be {describe_type(schema)}, got {show_value(data)}"
                          + (f" (from {where})" if where else ""))
    try:
        m = model.model_validate(dict(data))
        return _to_dataclass(schema, partial)(m)
    except ValidationError as e:
        raise config_error(e, Node(prefix, prefix, model), source) from None


def check_options(factory: Callable[..., Any], options: Mapping[str, Any], prefix: str,
                  label: str | None = None) -> dict[str, Any]:
    """A plugin's options checked against its constructor signature (the one place: ``tkc run``'s
    validation, :func:`tkc.registry.build` and :func:`checked` use it); returns the constructor's
    keyword arguments, converted (``name_`` -> ``name``).

    Raises:
        ConfigError: unknown option (the known ones listed), missing required option, wrong type
            or a value outside a declared :class:`Range`.
    """
    sig = plugin_model(factory)
    if sig.model is None:
        return dict(options)
    try:
        return plugin_kwargs(sig.model.model_validate(dict(options)))
    except ValidationError as e:
        raise config_error(e, Node(prefix, label or prefix, sig.model)) from None


def plugin_options(factory: Callable[..., Any]) -> dict[str, dict[str, Any]]:
    """``{option: {default, type, range}}`` of a plugin from its constructor (``default`` is
    ``inspect.Parameter.empty`` for a required option)."""
    sig = plugin_model(factory)
    out = {}
    for n, p in sig.params.items():
        hint = sig.hints.get(n, Any)
        rng = _range_of(hint)
        out[_disp(n)] = {"default": p.default, "type": describe_type(_split(hint)[0]),
                         "range": rng.describe() if rng else ""}
    return out


def format_options(factory: Callable[..., Any]) -> str:
    """``bin_size=6 stride=4 (in [1, 64]) ...``: a plugin's options with defaults, one line."""
    parts = []
    for n, o in plugin_options(factory).items():
        d = "(required)" if o["default"] is inspect.Parameter.empty else show_value(o["default"])
        parts.append(f"{n}={d}" + (f" ({o['range']})" if o["range"] else ""))
    return " ".join(parts) or "(no options)"


def node_options(schema: type) -> dict[str, dict[str, Any]]:
    """``{key: {default, type, range, doc}}`` of a dataclass node (for listings)."""
    hints = _hints(schema)
    out = {}
    for f in dataclasses.fields(schema):
        if f.default is not dataclasses.MISSING:
            d = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            d = f.default_factory()  # type: ignore[misc]
        else:
            d = dataclasses.MISSING
        base, rng = _split(hints.get(f.name, Any))
        rng = f.metadata.get("range") or rng
        out[f.name] = {"default": d, "type": describe_type(base), "range": rng.describe() if rng else "",
                       "doc": f.metadata.get("doc", "")}
    return out


#: the factory :func:`tkc.registry.build` is constructing from options it has just checked (its
#: outermost ``@checked`` initialiser consumes the entry: what the plugin builds itself is checked)
_prechecked: list[Any] = []


def checked(prefix: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorate a plugin's ``__init__`` so that the Python API accepts the values the CLI accepts:
    its keyword arguments are checked with the plugin's options model (:func:`check_options`),
    except when :func:`tkc.registry.build` passes options it has already checked::

        @checked("descriptor")
        def __init__(self, stride: Annotated[int, Range(ge=1, le=64)] = 4) -> None: ...
    """

    def deco(init: Callable[..., Any]) -> Callable[..., Any]:
        sig = inspect.signature(init)

        @functools.wraps(init)
        def wrapper(self: Any, *args: Any, **kwargs: Any) -> None:
            if _prechecked and isinstance(_prechecked[-1], type) and isinstance(self, _prechecked[-1]):
                _prechecked[-1] = None
                return init(self, *args, **kwargs)
            bound = sig.bind(self, *args, **kwargs)
            given = {_disp(n): v for n, v in bound.arguments.items() if n not in ("self", "context")}
            rest = {n: v for n, v in bound.arguments.items() if n in ("self", "context")}
            kw = check_options(init, {k: v for k, v in given.items() if k != "kwargs"}, prefix)
            return init(**rest, **kw)

        return wrapper

    return deco
