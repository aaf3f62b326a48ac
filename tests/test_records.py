"""pincal.records.dataclass behaves as dataclasses.dataclass: same fields, arguments, errors, repr, equality, hashing."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import pickle

import numpy as np
import pytest

from pincal import records
from pincal.records import dataclass


def _shapes(decorate):
    """The same class shapes, made by ``decorate`` (the standard library's decorator or pincal's)."""

    @decorate(frozen=True)
    class Point:
        """A point."""

        x: float
        y: float = 0.0
        tags: tuple = dataclasses.field(default_factory=tuple)

    @decorate(frozen=True)
    class Labelled(Point):
        label: str = ""
        note: str = dataclasses.field(default="", repr=False, compare=False)

    @decorate
    class Mutable:
        values: list = dataclasses.field(default_factory=list)
        count: int = 0

    @decorate(frozen=True, eq=False)
    class Holder:
        array: np.ndarray

    @decorate(frozen=True)
    class Derived:
        a: float
        b: float = dataclasses.field(init=False, default=0.0)
        c: float = dataclasses.field(init=False)

        def __post_init__(self):
            object.__setattr__(self, "c", 2.0 * self.a)

    return Point, Labelled, Mutable, Holder, Derived


@dataclass(frozen=True)
class Pickled:
    x: float
    y: float = 0.0


STANDARD = _shapes(dataclasses.dataclass)
SHARED = _shapes(dataclass)


@pytest.mark.parametrize("k", range(len(STANDARD)))
def test_fields_and_signature_are_the_standard_ones(k):
    standard, shared = STANDARD[k], SHARED[k]
    assert dataclasses.is_dataclass(shared)
    assert [(f.name, f.init, f.repr, f.compare) for f in dataclasses.fields(shared)] == \
           [(f.name, f.init, f.repr, f.compare) for f in dataclasses.fields(standard)]
    assert str(inspect.signature(shared)) == str(inspect.signature(standard))


def test_signature_is_made_once_and_subclasses_not_decorated_show_the_fields_they_inherit():
    shared, standard = SHARED[1], STANDARD[1]
    assert inspect.signature(shared) is inspect.signature(shared)  # made on first use, then kept
    assert shared.__doc__ == standard.__doc__  # (undocumented: the standard library's name-and-signature text)

    class Plain(shared):
        pass

    class PlainStandard(standard):
        pass

    assert str(inspect.signature(Plain)) == str(inspect.signature(PlainStandard))
    assert "__signature__" not in Plain.__dict__


def test_construction_repr_equality_and_hashing_match():
    calls = [
        lambda c: c[0](1.0), lambda c: c[0](1.0, 2.0), lambda c: c[0](y=3.0, x=1.0), lambda c: c[0](1.0, tags=("a",)),
        lambda c: c[1](1.0, 2.0, (), "L", "n"), lambda c: c[1](x=1.0, label="L"), lambda c: c[2](),
        lambda c: c[2]([1], 2), lambda c: c[4](3.0),
    ]
    for make in calls:
        a, b = make(STANDARD), make(SHARED)
        assert repr(a).split(".")[-1] == repr(b).split(".")[-1]
        assert dataclasses.asdict(a) == dataclasses.asdict(b)
        twin = make(SHARED)
        assert (b == twin) == (a == make(STANDARD))
        if type(a).__hash__ is not None:
            assert hash(b) == hash(twin)
        else:
            assert type(b).__hash__ is None
    assert SHARED[1](1.0, label="L", note="x") == SHARED[1](1.0, label="L", note="y")  # compare=False
    assert SHARED[0](1.0) != SHARED[1](1.0)  # another class: not equal, as dataclasses
    assert SHARED[4](3.0).c == 6.0 and SHARED[4](3.0).b == 0.0


def test_identity_equality_when_eq_is_off():
    holder = SHARED[3]
    a, b = holder(np.zeros(3)), holder(np.zeros(3))
    assert a == a and a != b and hash(a) != hash(b)


@pytest.mark.parametrize("call", [
    lambda c: c[0](), lambda c: c[0](1.0, 2.0, (), 4.0), lambda c: c[0](1.0, x=2.0), lambda c: c[0](1.0, z=2.0),
    lambda c: c[4](1.0, 2.0), lambda c: c[4](a=1.0, b=2.0),
])
def test_bad_arguments_raise_type_error_as_dataclasses(call):
    with pytest.raises(TypeError):
        call(STANDARD)
    with pytest.raises(TypeError):
        call(SHARED)


def test_frozen_guards_replace_pickle_and_copy():
    point = SHARED[0](1.0, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        point.x = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        del point.y
    moved = dataclasses.replace(point, y=5.0)
    assert (moved.x, moved.y) == (1.0, 5.0) and point.y == 2.0
    assert pickle.loads(pickle.dumps(Pickled(1.0, 2.0))) == Pickled(1.0, 2.0)
    assert copy.deepcopy(point) == point and copy.copy(point) == point
    mutable = SHARED[2]()
    mutable.count = 4  # not frozen: assignable
    assert mutable.count == 4 and SHARED[2]().values is not SHARED[2]().values  # a fresh list each


def test_a_frozen_class_may_not_define_its_own_setattr():
    with pytest.raises(TypeError):
        @dataclass(frozen=True)
        class Bad:
            x: int

            def __setattr__(self, name, value):
                pass


def test_options_it_does_not_share_fall_back_to_the_standard_decorator():
    @dataclass(order=True, frozen=True)
    class Ordered:
        x: int

    assert Ordered(1) < Ordered(2) and Ordered.__init__ is not records._init
