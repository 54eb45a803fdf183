"""JSON every parser accepts: non-finite numbers are written as null, never as NaN or Infinity.

A metric that does not exist (the RMSE of an episode that failed before its first step, a
mean over no converged episode) is null; `json.dumps` would write ``NaN``, which strict
parsers (JavaScript's, Go's, jq's, Python's with ``parse_constant`` refusing it) reject.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every NaN / ±inf float (numpy scalars included) replaced by None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "shape", None) == ():  # numpy scalar
        return finite(obj.item())
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """`json.dumps` of `finite(obj)`, refusing any non-finite number that slipped through."""
    return json.dumps(finite(obj), allow_nan=False, **kwargs)
