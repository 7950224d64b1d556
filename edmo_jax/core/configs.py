"""Config plumbing shared by every algorithm: pytree registration and host checks.

Every algorithm's `Config` is a frozen dataclass registered here (a baseline's
starts with `Base`, the budget and the boundary handling): its float fields are the
leaves, so a sweep over a hyper-parameter can vmap; every other field (sizes,
switches, names), and a float field registered as `static` (one a shape or a loop
count is computed from), is static metadata.

Checks cannot be skipped. `register` installs a type check, driven by the field
annotations, that runs before the class's own `__post_init__` range checks
whenever a Config is made:

- `int`: a Python int or a NumPy integer (stored as int); not a bool, not 10.0;
- `float`: an int or float, NumPy or 0-d array included (stored as float), finite
  unless the field is registered in `infinite`; not a bool;
- `bool`: True or False only (not 0/1, not the string "False");
- `str`: a string (the module checks it against its choices);
- `Optional[...]` also accepts None; `Tuple[X, ...]` a sequence of X; `Any` is
  left to the module.

The checks run when a Config is made (by its constructor, `replace` or
`dataclasses.replace`), never when JAX rebuilds one from its leaves: unflattening
bypasses `__init__`, so jit, vmap, `jax.jit(run).lower(...)`, `jax.eval_shape` and a
`jax.tree.map` of the leaves to `ShapeDtypeStruct`s all work. A JAX tracer is the
only value let through unchecked when a Config is made, in a leaf: one made from
traced values inside a vmap over a hyper-parameter. A leaf given a concrete array
of values (a batch of configs) has every element checked, the range checks
included. Errors are one-line ValueErrors naming the field and what is valid.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import types
import typing
from typing import Any, Dict, Iterable, Optional, Sequence

import jax
import numpy as np

from edmo_jax.core import bounds
from edmo_jax.core.loop import check_counts_fit

# The budget fields every Config has; a sweep sets them from its Budget.
BUDGET_FIELDS = ("pop_size", "max_iters", "max_evals")
TRUE_WORDS = ("true", "yes", "1")
FALSE_WORDS = ("false", "no", "0")


@dataclasses.dataclass(frozen=True)
class Base:
    """The fields a baseline's Config starts with (`class Config(configs.Base)`, a
    frozen dataclass too): the budget and the boundary handling. Its own checks call
    `check_config`, which checks these.

    Attributes:
      pop_size: N, the population (each Config says what it counts).
      max_iters: T, the iterations of a run without `max_evals`.
      max_evals: None, or the evaluation budget: the run stops exactly there (the
        CEC protocol: 10000 D).
      boundary: the boundary handling, "clip", "reflect" or "random"
        (`edmo_jax.core.bounds`; each Config names any it adds).
    """

    pop_size: int = 50
    max_iters: int = 500
    max_evals: Optional[int] = None
    boundary: str = "clip"


def validate_budget(config) -> None:
    """Host-side checks common to every algorithm's config."""
    if not isinstance(config.pop_size, int) or config.pop_size < 1:
        raise ValueError(f"pop_size must be a positive int, got {config.pop_size!r}")
    if not isinstance(config.max_iters, int) or not 1 <= config.max_iters < 2 ** 31:
        raise ValueError(
            f"max_iters must be an int in [1, 2**31), got {config.max_iters!r}; "
            "it is the number of iterations (set max_evals for an evaluation budget)")
    if config.max_evals is not None and (
            not isinstance(config.max_evals, int) or config.max_evals < config.pop_size):
        raise ValueError(
            f"max_evals must be None or an int >= pop_size ({config.pop_size}), "
            f"got {config.max_evals!r}")
    check_counts_fit(config)


# ------------------------------------------------------------------ field types
@dataclasses.dataclass(frozen=True)
class FieldType:
    """What a field accepts: `base` is int, float, bool, str or Any; `element` is
    set for `Tuple[element, ...]`."""

    base: Any
    optional: bool = False
    element: Any = None
    leaf: bool = False
    infinite: bool = False

    def describe(self) -> str:
        words = {int: "an int", float: "a finite number", bool: "true or false",
                 str: "a string"}
        text = (f"a tuple of {words[self.element]}s" if self.element is not None
                else words.get(self.base, "any value"))
        if self.base is float and self.infinite:
            text = "a number"
        return text + (" or None" if self.optional else "")


_SCALARS = (int, float, bool, str)


def _field_type(cls, name: str, hint) -> FieldType:
    optional = False
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1 or len(args) != 2:
            raise TypeError(f"{cls.__qualname__}.{name}: configs.register checks "
                            f"int, float, bool, str, Optional[...] and Tuple[X, ...]; "
                            f"got {hint!r}")
        optional, hint = True, rest[0]
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint in _SCALARS or hint is Any:
        return FieldType(hint, optional)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis and args[0] in _SCALARS:
        return FieldType(tuple, optional, element=args[0])
    raise TypeError(f"{cls.__qualname__}.{name}: configs.register checks int, float, "
                    f"bool, str, Optional[...] and Tuple[X, ...]; got {hint!r}")


def field_types(cls) -> Dict[str, FieldType]:
    """`{field: FieldType}` of a registered Config class."""
    try:
        return cls.__config_fields__
    except AttributeError:
        raise ValueError(f"{cls.__qualname__} is not a registered config") from None


def _where(cls) -> str:
    return f"{cls.__module__.rsplit('.', 1)[-1]}.{cls.__qualname__}"


def _is_array(v) -> bool:
    return isinstance(v, (np.ndarray, jax.Array)) and not isinstance(v, jax.core.Tracer)


def _check_value(cls, name: str, t: FieldType, v):
    """`v` converted to the field's type; raises a one-line ValueError if it is not."""
    def bad(extra: str = ""):
        return ValueError(f"{_where(cls)}: {name} must be {t.describe()}, got {v!r}{extra}")

    if v is None:
        if t.optional:
            return None
        raise bad()
    if t.base is Any:
        return v
    if t.base is tuple:
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
            raise bad()
        item = FieldType(t.element)
        return tuple(_check_value(cls, f"{name}[{i}]", item, x) for i, x in enumerate(v))
    if t.base is str:
        if not isinstance(v, str):
            raise bad()
        return v
    if t.base is bool:
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        raise bad()
    if isinstance(v, (bool, np.bool_)):
        raise bad()
    if _is_array(v):
        kind = np.dtype(v.dtype).kind
        ok = kind in "iu" if t.base is int else kind in "iuf"
        if not ok:
            raise bad(f" (an array of dtype {v.dtype})")
        if np.ndim(v) == 0:
            v = v.item()
        elif not t.leaf:
            raise bad(" (this field is static: one value, not an array)")
        else:  # a batch of values (e.g. returned by vmap): every element is checked
            if t.base is float and not t.infinite and not np.all(np.isfinite(np.asarray(v))):
                raise ValueError(f"{_where(cls)}: {name} must be finite, got {v!r}")
            return v
    if t.base is int:
        if isinstance(v, (int, np.integer)):
            return int(v)
        raise bad()
    if isinstance(v, (int, float, np.integer, np.floating)):
        v = float(v)
        if not t.infinite and not np.isfinite(v):
            raise ValueError(f"{_where(cls)}: {name} must be finite, got {v!r}")
        return v
    raise bad()


def _check_fields(self, fields: Dict[str, FieldType], own) -> None:
    """The installed `__post_init__`: types, then the class's own range checks."""
    cls = type(self)
    traced, batch = False, []
    for name, t in fields.items():
        v = getattr(self, name)
        if t.leaf and isinstance(v, jax.core.Tracer):
            traced = True  # rebuilt inside jit / vmap: checked when it was made
            continue
        new = _check_value(cls, name, t, v)
        if new is not v:
            object.__setattr__(self, name, new)
        if _is_array(new):
            batch.append(name)
    if traced or own is None:
        return
    if not batch:
        own(self)
        return
    values = {n: np.asarray(getattr(self, n)) for n in batch}
    shape = np.broadcast_shapes(*(v.shape for v in values.values()))
    for idx in np.ndindex(shape):
        one = object.__new__(cls)  # the config of one batch element, for the range checks
        for name in fields:
            v = values[name] if name in values else getattr(self, name)
            object.__setattr__(one, name, np.broadcast_to(v, shape)[idx].item()
                               if name in values else v)
        own(one)


def check_choice(name: str, value, valid: Sequence) -> None:
    """A one-line ValueError naming the valid values when `value` is not one of them."""
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {list(valid)}")


def _register_pytree(cls, leaves: Sequence[str]) -> None:
    """`cls` as a pytree whose unflattening builds the instance without `__init__`.

    JAX unflattens a pytree with whatever its transformation puts in the leaves:
    tracers, `ShapeDtypeStruct`s, the placeholders of ahead-of-time lowering and of
    vmap's axis specs. The values were checked when the user made the config, so
    rebuilding it checks nothing, and every transformation (jit, vmap, `lower`,
    `eval_shape`, `tree.map`) sees a plain container."""
    meta = tuple(f.name for f in dataclasses.fields(cls) if f.name not in leaves)

    def flatten_with_keys(config):
        return ([(jax.tree_util.GetAttrKey(n), getattr(config, n)) for n in leaves],
                tuple(getattr(config, n) for n in meta))

    def flatten(config):
        return [getattr(config, n) for n in leaves], tuple(getattr(config, n) for n in meta)

    def unflatten(static, children):
        config = object.__new__(cls)
        for name, value in (*zip(leaves, children), *zip(meta, static)):
            object.__setattr__(config, name, value)  # frozen: set as dataclass's init does
        return config

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)


def register(cls, static: Iterable[str] = (), infinite: Iterable[str] = ()):
    """Register a frozen config dataclass as a pytree and install the type checks of
    the module docstring, run before the class's own `__post_init__`.

    The leaves are the fields annotated `float` (or `Optional[float]`): the
    hyper-parameters a sweep can vmap over. Every other field is static metadata,
    and so is a float field named in `static`: one the program's shapes or loop
    counts are computed from on the host. `infinite`: float fields that may be
    +/-inf."""
    hints = typing.get_type_hints(cls)
    types_ = {f.name: _field_type(cls, f.name, hints[f.name]) for f in dataclasses.fields(cls)}
    floats = [name for name, t in types_.items() if t.base is float]
    static, infinite = frozenset(static), frozenset(infinite)
    for what, names in (("static", static), ("infinite", infinite)):
        if names - set(floats):
            raise TypeError(f"{cls.__qualname__}: {what} names {sorted(names - set(floats))}, "
                            f"which are not float fields (the float fields: {floats})")
    leaves = tuple(name for name in floats if name not in static)
    _register_pytree(cls, leaves)
    cls.replace = lambda self, **changes: dataclasses.replace(self, **changes)
    fields = {name: dataclasses.replace(t, leaf=name in leaves, infinite=name in infinite)
              for name, t in types_.items()}
    cls.__config_fields__ = fields
    own = cls.__dict__.get("__post_init__")
    if own is None:  # dataclass's __init__ calls __post_init__ only if it existed
        init = cls.__init__

        @functools.wraps(init)
        def __init__(self, *args, **kwargs):
            init(self, *args, **kwargs)
            _check_fields(self, fields, None)

        cls.__init__ = __init__
    else:
        @functools.wraps(own)
        def __post_init__(self):
            _check_fields(self, fields, own)

        cls.__post_init__ = __post_init__
    return cls


def parse_option(cls, name: str, text: str):
    """The value of field `name` of config class `cls` from command-line text, read
    by the field's type: a bool from true/false/yes/no/1/0 (any case), an int from
    digits, a float from a number, None from none/null where the field is
    Optional, a string as written (quotes removed). A quoted value for a number
    or bool field ("2") is refused rather than guessed."""
    fields = field_types(cls)
    if name not in fields:
        raise ValueError(f"{_where(cls)} has no option {name!r}; valid: {sorted(fields)}")
    t = fields[name]
    s = text.strip()
    quoted = len(s) >= 2 and s[0] == s[-1] and s[0] in "\"'"
    if t.base is str or t.base is Any:
        if quoted:
            return s[1:-1]
        if t.base is Any:
            try:
                return json.loads(s)
            except json.JSONDecodeError:
                return s
        return s
    if quoted:
        raise ValueError(f"{_where(cls)}: {name} must be {t.describe()}; got the quoted "
                         f"string {s}: write {name}={s[1:-1]} without quotes")
    if t.optional and s.lower() in ("none", "null"):
        return None
    if t.base is bool:
        if s.lower() in TRUE_WORDS:
            return True
        if s.lower() in FALSE_WORDS:
            return False
    elif t.base is int:
        if re.fullmatch(r"[+-]?\d+", s):
            return int(s)
    elif t.base is float:
        try:
            return float(s)
        except ValueError:
            pass
    elif t.base is tuple:
        try:
            v = json.loads(s)
        except json.JSONDecodeError:
            v = None
        if isinstance(v, list):
            return tuple(v)
    valid = " (true/false, yes/no or 1/0, any case)" if t.base is bool else ""
    raise ValueError(f"{_where(cls)}: {name} must be {t.describe()}{valid}, got {s!r}")


def check_config(config, *, positive: Iterable[str] = (), unit: Iterable[str] = (),
                 min_pop: int = 1, boundaries: Sequence[str] = bounds.METHODS) -> None:
    """Host-side checks of a baseline's config: the budget (`validate_budget`),
    the boundary handling, `positive` fields > 0 and `unit` fields in [0, 1]."""
    validate_budget(config)
    name = type(config).__module__.rsplit(".", 1)[-1]
    if config.pop_size < min_pop:
        raise ValueError(f"{name}: pop_size must be >= {min_pop}, got {config.pop_size}")
    if config.boundary not in boundaries:
        raise ValueError(f"unknown boundary handling {config.boundary!r}; "
                         f"valid: {list(boundaries)}")
    for f in positive:
        if not getattr(config, f) > 0:
            raise ValueError(f"{name}: {f} must be > 0, got {getattr(config, f)!r}")
    for f in unit:
        if not 0 <= getattr(config, f) <= 1:
            raise ValueError(f"{name}: {f} must be in [0, 1], got {getattr(config, f)!r}")
