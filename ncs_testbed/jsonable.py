"""JSON-ready values: JSON has no inf or nan, so non-finite numbers become null (pure)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["finite_or_none"]


def finite_or_none(value: Any) -> Any:
    """Replace non-finite floats by None (JSON has no inf or nan), recursively."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_or_none(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
