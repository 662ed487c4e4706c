"""The eight locomotion types fwd classifies (section 5.1 of the paper)."""

from __future__ import annotations

LOCOMOTION_TYPES = ("walk", "jog", "run", "sneak", "march", "jump_up", "jump_short", "jump_long")
CYCLIC_TYPES = LOCOMOTION_TYPES[:5]
JUMP_TYPES = LOCOMOTION_TYPES[5:]
