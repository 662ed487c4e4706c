"""The locomotion types fwd animates: the same eight the classifier knows (one list, in
``fwd.analysis.types``; light, no numpy, so the CLI can list them cheaply)."""

from __future__ import annotations

from fwd.analysis.types import CYCLIC_TYPES, JUMP_TYPES, LOCOMOTION_TYPES

__all__ = ["CYCLIC_TYPES", "JUMP_TYPES", "LOCOMOTION_TYPES"]
