"""Strict JSON: no ``NaN`` or ``Infinity``, which JSON does not have and strict parsers reject.

Python's ``json`` writes ``NaN`` and ``Infinity`` by default. A value that
is not finite (a condition number of a singular problem, a statistic of an
empty set) is written as ``null`` instead, and the document's
``null_values`` list says, for each, where it is, what it was and why it
is null.
"""

from __future__ import annotations

import json
import math

__all__ = ["NULL_VALUES_KEY", "strict_json"]

#: The top-level key that lists the values written as null.
NULL_VALUES_KEY = "null_values"


def strict_json(document: dict) -> str:
    """``document`` as indented JSON text that every JSON parser reads (ends with a newline)."""
    replaced: list[dict] = []
    cleaned = _clean(document, "", replaced)
    if replaced:
        cleaned[NULL_VALUES_KEY] = replaced
    return json.dumps(cleaned, indent=2, allow_nan=False) + "\n"


def _clean(value, path: str, replaced: list[dict]):
    if isinstance(value, float) and not math.isfinite(value):
        was = "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
        reason = "undefined (0/0 or a statistic of nothing)" if was == "NaN" else "infinite (a division by zero)"
        replaced.append({"key": path, "was": was, "reason": f"{reason}; JSON has no {was.lstrip('-')}"})
        return None
    if isinstance(value, dict):
        return {k: _clean(v, f"{path}.{k}" if path else str(k), replaced) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v, f"{path}[{i}]", replaced) for i, v in enumerate(value)]
    return value
