"""Corrections that fade in instead of jumping.

When what the character should do changes at once (a footprint lands where the swing foot
was not, the path estimate is revised, the gait type changes), the output keeps its value
at that instant: the difference between the old and the new target becomes an offset that
decays to zero with a smoothstep. A new correction during a fade folds into the offset
still left, so the output never jumps however often the targets are revised.
"""

from __future__ import annotations

import numpy as np

from fwd.motion import quat

#: a rotation offset whose every joint's quaternion has a vector part under this (a turn
#: of 2e-12 rad) moves no pose: poses leave it out (a landing that changes no joint's
#: target, most of a steady walk's, folds in rounding's worth)
NO_TURN = 1e-12


def fade(t: float, start: float, duration: float) -> float:
    """Weight of an offset at ``t``: 1 at ``start``, 0 after ``duration`` (smoothstep)."""
    since = t - start
    if duration <= 0.0 or since >= duration:  # over (every offset of most poses): its weight is 0
        return 0.0
    u = since / duration if since > 0.0 else 0.0
    return 1.0 - u * u * (3.0 - 2.0 * u)


class VectorOffset:
    """A decaying offset added to a vector (a position, an angle)."""

    def __init__(self, size: int) -> None:
        self._value = np.zeros(size)
        self._start = 0.0
        self._duration = 0.0

    def at(self, t: float) -> np.ndarray:
        return self._value * fade(t, self._start, self._duration)

    def added(self, t: float, vector: np.ndarray) -> np.ndarray:
        """``vector`` plus the offset at ``t`` (``vector`` itself once it has faded out)."""
        w = fade(t, self._start, self._duration)
        return vector if w == 0.0 else vector + self._value * w

    def active(self, t: float) -> bool:
        """Still fading at ``t``."""
        return fade(t, self._start, self._duration) > 0.0

    def fold(self, t: float, jump: np.ndarray, duration: float) -> None:
        """Absorb ``jump`` (old target minus new target at ``t``)."""
        self._value = self.at(t) + np.asarray(jump, dtype=float)
        self._start, self._duration = t, duration


class RotationOffset:
    """A decaying rotation applied before per-joint rotations (J, 4)."""

    def __init__(self, joints: int) -> None:
        self._value = quat.identity((joints,))
        self._start = 0.0
        self._duration = 0.0
        # the slerp from no rotation to the value, and its end's product matrices, made
        # at the first pose that needs them (every pose of a fade reads them)
        self._slerp: tuple[quat.SlerpTable, np.ndarray, np.ndarray] | None = None
        self._turns = False  # whether the value turns any joint by more than NO_TURN

    def at(self, t: float) -> np.ndarray:
        w = fade(t, self._start, self._duration)
        if w == 0.0:
            return quat.identity(self._value.shape[:-1])
        return self._table()[0].at(w)

    def active(self, t: float) -> bool:
        """Still fading at ``t``."""
        return fade(t, self._start, self._duration) > 0.0

    def moves(self, t: float) -> bool:
        """Whether :meth:`apply` at ``t`` changes anything (fading, and turning a joint)."""
        return self._turns and fade(t, self._start, self._duration) > 0.0

    def apply(self, t: float, rotations: np.ndarray) -> np.ndarray:
        w = fade(t, self._start, self._duration)
        if w == 0.0 or not self._turns:
            return rotations  # nothing (left) to fade: the identity would change nothing
        # the slerp is sin((1 - w) a) / sin(a) of no rotation plus sin(w a) / sin(a) of the
        # value: its product with the rotations is the same weights of the rotations and of
        # the value's product with them (both sines in one call: every pose of a fade)
        table, end, start_w = self._table()
        product = np.matmul(end, rotations[..., None])[..., 0]
        sines = np.sin(table.angle * (1.0 - w, w))
        return sines[..., :1] * start_w * rotations + sines[..., 1:] * product

    def clear(self, index: int) -> None:
        """No offset on joint ``index`` from now on (it takes its target at once)."""
        self._value[index] = quat.identity(())
        self._changed()

    def fold(self, t: float, before: np.ndarray, after: np.ndarray, duration: float) -> None:
        """Keep the output at ``t`` where it was: ``before`` (old) becomes ``after`` (new)."""
        current = quat.multiply(self.at(t), before)
        self._value = quat.normalize(quat.multiply(current, quat.conjugate(after)))
        self._start, self._duration = t, duration
        self._changed()

    def _changed(self) -> None:
        self._slerp = None
        self._turns = bool(np.abs(self._value[..., 1:]).max(initial=0.0) >= NO_TURN)

    def _table(self) -> tuple[quat.SlerpTable, np.ndarray, np.ndarray]:
        """The slerp table, its end's product matrices and its start's w (the identity's)."""
        if self._slerp is None:
            table = quat.SlerpTable.of(quat.identity(self._value.shape[:-1]), self._value)
            self._slerp = table, quat.left_matrix(table.end), table.start[..., :1]
        return self._slerp
