"""Computed once, used by every step that needs it: a small memo of pure computations, keyed by their inputs.

The orientation-weight choice (:mod:`pincal.fit.pose_weighting`) and the
model choice (:mod:`pincal.fit.model_selection`) fit the same data several
times: the stated and the estimated weights, then every joint error model
on the geometry of the weight chosen. What those fits share is a pure
function of inputs that come again: the closed-form start of a data set
(its registration, :mod:`pincal.fit.registration`), the gravity torques at
its rows (:mod:`pincal.model.joint_errors`). Each is kept here for the last
few inputs and given back when the same inputs come again (the geometric
fit of the chosen weight is handed on explicitly: the choice keeps it).

Inputs are compared by content (arrays by their bytes), not by identity,
since the callers rebuild equal measurement models (a lever times 1).
Package-wide, below every stage: it imports nothing of pincal.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import OrderedDict
from collections.abc import Callable, Hashable

import numpy as np


def content_key(value) -> Hashable:
    """A hashable key equal for inputs of equal content: arrays by shape, type and bytes; dataclasses by their
    compared fields; other unhashable objects by identity."""
    if isinstance(value, np.ndarray):
        digest = hashlib.blake2b(np.ascontiguousarray(value).tobytes(), digest_size=16).digest()
        return ("array", value.shape, value.dtype.str, digest)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__qualname__,
                tuple((f.name, content_key(getattr(value, f.name))) for f in dataclasses.fields(value) if f.compare))
    if isinstance(value, (tuple, list)):
        return (type(value).__name__, tuple(content_key(v) for v in value))
    try:
        hash(value)
    except TypeError:
        return ("object", id(value))
    return value


class Memo:
    """The results of a pure computation for its last ``size`` keys."""

    def __init__(self, size: int) -> None:
        self._size, self._entries = size, OrderedDict()

    def get(self, key: Hashable, compute: Callable[[], object]):
        """The result stored for ``key``, or ``compute()``'s (stored; an exception is not)."""
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        result = compute()
        self._entries[key] = result
        while len(self._entries) > self._size:
            self._entries.popitem(last=False)
        return result

    def clear(self) -> None:
        self._entries.clear()
