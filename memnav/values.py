"""Predicates for numbers read from users' files (JSON, YAML, stage configs): a JSON
``true`` is not 1, and NaN or infinity is no coordinate."""

from __future__ import annotations

import math
from typing import Any


def is_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_positive(v: Any) -> bool:
    """A finite number > 0."""
    return is_number(v) and v > 0


def is_vector(v: Any, n: int) -> bool:
    """A list or tuple of ``n`` finite numbers."""
    return isinstance(v, (list, tuple)) and len(v) == n and all(is_number(x) for x in v)
