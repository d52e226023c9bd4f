"""The error of an invalid run option, refused before any process starts (pure).

It has a module of its own so that the loop's description (:mod:`ncs_testbed.spec`) and its
load scenarios (:mod:`ncs_testbed.load_spec`), which the former uses, raise the same class.
"""

from __future__ import annotations

__all__ = ["SpecError"]


class SpecError(ValueError):
    """An invalid loop option (refused before any process starts)."""
