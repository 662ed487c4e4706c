"""The locomotion types fwd animates (light: no numpy, so the CLI can list them cheaply)."""

from __future__ import annotations

CYCLIC_TYPES = ("walk", "jog", "run", "sneak", "march")
JUMP_TYPES = ("jump_up", "jump_short", "jump_long")
LOCOMOTION_TYPES = CYCLIC_TYPES + JUMP_TYPES
