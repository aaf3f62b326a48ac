"""``dataclass``: the standard library's, with the methods every class shares written once.

``dataclasses.dataclass`` writes each class's ``__init__``, ``__repr__``,
``__eq__``, ``__hash__`` and, frozen, ``__setattr__`` and ``__delattr__``
as source text and compiles it, one ``exec`` per method in Python 3.11.
pincal holds some 170 dataclasses: compiling their methods was 0.21 G
instructions of every process, 15% of a whole geometric calibration (see
``docs/speed.md``). This decorator takes the same arguments and makes the
class with ``dataclasses.dataclass`` itself, asked for no methods (so
``dataclasses.fields``, ``replace``, ``asdict`` and ``is_dataclass`` work
as before), then gives it methods that read the class's fields instead of
having them compiled in: one ``__init__`` (positional or keyword
arguments, defaults, default factories, ``__post_init__``), ``__repr__``,
``__eq__`` and ``__hash__`` over the compared fields, and the frozen
guards. What they do is what the standard library's do; the tests of
``tests/test_records.py`` hold them to it. Options it does not share
(``order``, ``unsafe_hash``, ``slots``, ``kw_only``, ``InitVar`` fields)
fall back to the standard library's decorator as it is.
"""

from __future__ import annotations

import dataclasses
import inspect
import reprlib
import sys
from dataclasses import MISSING, FrozenInstanceError

__all__ = ["dataclass"]

if sys.version_info >= (3, 11):
    from typing import dataclass_transform
else:  # pragma: no cover - type checkers only
    def dataclass_transform(**_):
        return lambda decorator: decorator


@dataclass_transform(eq_default=True, field_specifiers=(dataclasses.field, dataclasses.Field))
def dataclass(cls=None, /, *, init: bool = True, repr: bool = True, eq: bool = True, frozen: bool = False,
              match_args: bool = True, **others):
    """:func:`dataclasses.dataclass`, with the methods shared instead of compiled per class."""

    def wrap(cls):
        return _record(cls, init, repr, eq, frozen, match_args, others)

    return wrap if cls is None else wrap(cls)


def _record(cls, init: bool, repr: bool, eq: bool, frozen: bool, match_args: bool, others: dict):
    annotations = cls.__dict__.get("__annotations__", {})
    if any(others.values()) or any("InitVar" in str(kind) for kind in annotations.values()):
        return dataclasses.dataclass(cls, init=init, repr=repr, eq=eq, frozen=frozen, match_args=match_args,
                                     **others)
    own = set(cls.__dict__)
    documented = cls.__dict__.get("__doc__") is not None
    cls = dataclasses.dataclass(cls, init=False, repr=False, eq=False, frozen=False, match_args=match_args)
    fields = tuple(f for f in cls.__dataclass_fields__.values() if f._field_type is dataclasses._FIELD)
    if any(f.kw_only for f in fields):
        raise TypeError(f"{cls.__name__}: keyword-only fields need dataclasses.dataclass")
    cls.__record_plan__ = tuple((f.name, f.init, f.default, f.default_factory) for f in fields)
    cls.__record_arguments__ = tuple(f.name for f in fields if f.init)
    cls.__record_compared__ = tuple(f.name for f in fields if f.compare)
    cls.__record_hashed__ = tuple(f.name for f in fields if (f.compare if f.hash is None else f.hash))
    cls.__record_shown__ = tuple(f.name for f in fields if f.repr)
    if init and "__init__" not in own:
        cls.__init__ = _init
        cls.__signature__ = _Signature()
        if not documented:
            cls.__doc__ = cls.__name__ + str(cls.__signature__).replace(" -> None", "")  # as dataclasses writes it
    if repr and "__repr__" not in own:
        cls.__repr__ = _repr
    if eq and "__eq__" not in own:
        cls.__eq__ = _eq
    explicit_hash = "__hash__" in own and cls.__dict__["__hash__"] is not None
    if eq and not explicit_hash:  # as dataclasses: frozen values hash by their fields, mutable ones do not hash
        cls.__hash__ = _hash if frozen else None
    if frozen:
        for name in ("__setattr__", "__delattr__"):
            if name in own:
                raise TypeError(f"cannot overwrite attribute {name} in class {cls.__name__}")
        cls.__setattr__, cls.__delattr__ = _frozen_setattr, _frozen_delattr
    return cls


class _Signature:
    """The signature ``inspect.signature`` gives the class (that of the standard library's ``__init__``), made on first
    use: most classes never have theirs asked for, and making all ~170 at import was 10 M instructions of every run
    (0.9% of a geometric calibration)."""

    def __get__(self, instance, owner) -> inspect.Signature:
        signature = inspect.Signature([
            inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=f.type, default=(
                f.default if f.default is not MISSING else
                dataclasses._HAS_DEFAULT_FACTORY if f.default_factory is not MISSING else inspect.Parameter.empty))
            for f in dataclasses.fields(owner) if f.init], return_annotation=None)
        if owner.__dict__.get("__signature__") is self:  # (a subclass not decorated asks its own fields each time)
            owner.__signature__ = signature
        return signature


def _init(self, *args, **kwargs) -> None:
    cls = type(self)
    arguments = cls.__record_arguments__
    if len(args) > len(arguments):
        raise TypeError(f"{cls.__name__}.__init__() takes {len(arguments) + 1} positional arguments but "
                        f"{len(args) + 1} were given")
    given = dict(zip(arguments, args))
    for name, value in kwargs.items():
        if name in given:
            raise TypeError(f"{cls.__name__}.__init__() got multiple values for argument {name!r}")
        if name not in arguments:
            raise TypeError(f"{cls.__name__}.__init__() got an unexpected keyword argument {name!r}")
        given[name] = value
    for name, initialised, default, factory in cls.__record_plan__:
        if initialised and name in given:
            value = given[name]
        elif default is not MISSING:
            value = default
        elif factory is not MISSING:
            value = factory()
        elif initialised:
            raise TypeError(f"{cls.__name__}.__init__() missing 1 required positional argument: {name!r}")
        else:
            continue  # init=False without a default: __post_init__ sets it, as with dataclasses
        object.__setattr__(self, name, value)
    post = getattr(self, "__post_init__", None)
    if post is not None:
        post()


@reprlib.recursive_repr()
def _repr(self) -> str:
    shown = ", ".join(f"{name}={getattr(self, name)!r}" for name in type(self).__record_shown__)
    return f"{type(self).__qualname__}({shown})"


def _eq(self, other):
    if other.__class__ is not self.__class__:
        return NotImplemented
    names = type(self).__record_compared__
    return tuple(getattr(self, n) for n in names) == tuple(getattr(other, n) for n in names)


def _hash(self) -> int:
    return hash(tuple(getattr(self, n) for n in type(self).__record_hashed__))


def _frozen_setattr(self, name: str, value) -> None:
    if type(self).__dict__.get("__setattr__") is _frozen_setattr or name in type(self).__dataclass_fields__:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")
    object.__setattr__(self, name, value)


def _frozen_delattr(self, name: str) -> None:
    if type(self).__dict__.get("__delattr__") is _frozen_delattr or name in type(self).__dataclass_fields__:
        raise FrozenInstanceError(f"cannot delete field {name!r}")
    object.__delattr__(self, name)
