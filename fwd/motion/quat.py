"""Quaternion math on numpy arrays, (w, x, y, z) order, broadcasting over leading axes.

Euler conversion goes through scipy's Rotation, whose upper-case axis strings are the
intrinsic rotations BVH means by "Zrotation Xrotation Yrotation" (compose in listed order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

Array = np.ndarray


def identity(shape: tuple[int, ...] = ()) -> Array:
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q: Array) -> Array:
    # np.linalg.norm's own arithmetic along one axis, without its argument handling
    return q / np.sqrt((q * q).sum(axis=-1, keepdims=True))


def conjugate(q: Array) -> Array:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def multiply(a: Array, b: Array) -> Array:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]  # (moveaxis costs more than the product)
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotate(q: Array, v: Array) -> Array:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def from_axis_angle(axis: Array, angle: Array) -> Array:
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def yaw(angle: Array) -> Array:
    """Rotation about +Y (up) by ``angle`` radians."""
    return from_axis_angle(np.array([0.0, 1.0, 0.0]), np.asarray(angle, dtype=float))


def between(a: Array, b: Array) -> Array:
    """Shortest rotation taking direction ``a`` to direction ``b`` (both (..., 3))."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    w = 1.0 + np.sum(a * b, axis=-1, keepdims=True)
    xyz = np.cross(a, b)
    q = np.concatenate([w, xyz], axis=-1)
    opposite = w[..., 0] < 1e-9
    if np.any(opposite):
        # 180 degrees: any axis perpendicular to a will do
        side = np.cross(a[opposite], np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(side, axis=-1) < 1e-6
        side[weak] = np.cross(a[opposite][weak], np.array([0.0, 1.0, 0.0]))
        q[opposite] = np.concatenate([np.zeros((len(side), 1)), side], axis=-1)
    return normalize(q)


def slerp(a: Array, b: Array, t: Array) -> Array:
    t = np.asarray(t, dtype=float)[..., None]
    dot = (a * b).sum(axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.minimum(np.maximum(dot, -1.0), 1.0))  # np.clip, without its Python wrapper
    sin = np.sin(theta)
    near = sin < 1e-6
    if not near.any():  # the usual case, without the three selections (the live pose's hot path)
        return normalize(np.sin((1.0 - t) * theta) / sin * a + np.sin(t * theta) / sin * b)
    safe = np.where(near, 1.0, sin)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


@dataclass(frozen=True)
class SlerpTable:
    """:func:`slerp` from fixed quaternions ``a`` to fixed ``b`` (..., 4) at any weight,
    with what depends on them alone worked out once: a weight's slerp is then a few
    operations (where they nearly agree it is the normalised lerp, as in :func:`slerp`;
    the result is unit to rounding, not normalised again)."""

    angle: Array  # (..., 1) the angle between a and b as 4-vectors
    start: Array  # (..., 4) a over the angle's sine
    end: Array  # (..., 4) b, in a's hemisphere, over the angle's sine

    @classmethod
    def of(cls, a: Array, b: Array) -> SlerpTable:
        dot = (a * b).sum(axis=-1, keepdims=True)
        b = np.where(dot < 0.0, -b, b)
        theta = np.arccos(np.minimum(np.abs(dot), 1.0))
        # at this angle the sine ratios are the lerp's weights to within 1e-12
        theta = np.where(np.sin(theta) < 1e-6, 1e-6, theta)
        sin = np.sin(theta)
        return cls(theta, a / sin, b / sin)

    def at(self, t: float) -> Array:
        theta = self.angle
        return np.sin((1.0 - t) * theta) * self.start + np.sin(t * theta) * self.end

    def __getitem__(self, index: int) -> SlerpTable:
        """The table of ``a[index]`` to ``b[index]`` (one frame of a clip's)."""
        return SlerpTable(self.angle[index], self.start[index], self.end[index])


# the rows of left_matrix: which component of q goes where, and its sign
_LEFT_COMPONENTS = np.array([[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]])
_LEFT_SIGNS = np.array([[1.0, -1.0, -1.0, -1.0], [1.0, 1.0, -1.0, 1.0], [1.0, 1.0, 1.0, -1.0], [1.0, -1.0, 1.0, 1.0]])


def left_matrix(q: Array) -> Array:
    """(..., 4, 4) matrices M with ``M @ r == multiply(q, r)`` (one matmul for a product
    whose left factor is used again): rows (w, -x, -y, -z), (x, w, -z, y), (y, z, w, -x),
    (z, -y, x, w), taken in one step (a live fade makes one at its first pose). C order, as
    stacking them made it: matmul takes another path, rounding otherwise, on other strides."""
    return np.multiply(q[..., _LEFT_COMPONENTS], _LEFT_SIGNS, order="C")


def angle(q: Array) -> Array:
    """Rotation angle in radians (0..pi) of unit quaternions."""
    return 2.0 * np.arccos(np.clip(np.abs(q[..., 0]), 0.0, 1.0))


def continuous(q: Array, axis: int = 0) -> Array:
    """Flip signs along ``axis`` so neighbouring quaternions lie in the same hemisphere."""
    q = np.moveaxis(q.copy(), axis, 0)
    for i in range(1, len(q)):
        flip = np.sum(q[i] * q[i - 1], axis=-1) < 0.0
        q[i][flip] *= -1.0
    return np.moveaxis(q, 0, axis)


def from_euler(order: str, degrees: Array) -> Array:
    """Quaternions of intrinsic rotations ``order`` (e.g. "ZXY") from angles in degrees."""
    flat = np.asarray(degrees, dtype=float).reshape(-1, len(order))
    xyzw = Rotation.from_euler(order.upper(), flat, degrees=True).as_quat()
    return np.roll(xyzw, 1, axis=-1).reshape(np.shape(degrees)[:-1] + (4,))


def to_euler(order: str, q: Array) -> Array:
    """Intrinsic angles in degrees for ``order``; the inverse of :func:`from_euler`."""
    flat = np.roll(np.asarray(q, dtype=float).reshape(-1, 4), -1, axis=-1)
    if len(flat) == 0:
        return np.zeros(np.shape(q)[:-1] + (len(order),))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gimbal-lock warning: the result is still valid
        angles = Rotation.from_quat(flat).as_euler(order.upper(), degrees=True)
    return angles.reshape(np.shape(q)[:-1] + (len(order),))


def yaw_angle(q: Array, forward: Array = np.array([0.0, 0.0, 1.0])) -> Array:
    """Heading in radians (about +Y, 0 = +Z, positive toward +X) of ``forward`` rotated by q."""
    f = rotate(q, np.broadcast_to(forward, np.shape(q)[:-1] + (3,)))
    return np.arctan2(f[..., 0], f[..., 2])
