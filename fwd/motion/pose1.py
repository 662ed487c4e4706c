"""Kinematics of one pose in plain floats: forward kinematics and two-bone leg IK.

The live character needs one pose 60 times a second; numpy's cost per call (a few us)
times the ~200 small operations of one frame's FK and IK is ~20 ms, while the same
arithmetic on Python floats takes well under 1 ms. :mod:`fwd.motion.ik` and
:func:`fwd.motion.skeleton.forward_kinematics` remain the vectorised forms for whole clips;
the tests check that both agree.
"""

from __future__ import annotations

import math
from collections.abc import Container, Sequence

from fwd.motion.ik import MAX_REACH

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]


def qmul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def qconj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def qnormalize(q: Quat) -> Quat:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) or 1.0
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def qrot(q: Quat, v: Vec) -> Vec:
    w, x, y, z = q
    tx, ty, tz = 2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx))


def axis_angle(axis: Vec, angle: float) -> Quat:
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a: Vec) -> float:
    return math.sqrt(dot(a, a))


def _angle(u: Vec, v: Vec) -> float:
    nu, nv = max(norm(u), 1e-12), max(norm(v), 1e-12)
    return math.acos(min(max(dot(u, v) / (nu * nv), -1.0), 1.0))


def between(a: Vec, b: Vec) -> Quat:
    """Shortest rotation taking direction ``a`` to direction ``b``."""
    na, nb = max(norm(a), 1e-12), max(norm(b), 1e-12)
    a = (a[0] / na, a[1] / na, a[2] / na)
    b = (b[0] / nb, b[1] / nb, b[2] / nb)
    w = 1.0 + dot(a, b)
    if w < 1e-9:  # opposite: any perpendicular axis
        side = cross(a, (1.0, 0.0, 0.0))
        if norm(side) < 1e-6:
            side = cross(a, (0.0, 1.0, 0.0))
        return qnormalize((0.0, *side))
    c = cross(a, b)
    return qnormalize((w, c[0], c[1], c[2]))


def forward(parents: Sequence[int], offsets: Sequence[Vec], rotations: Sequence[Quat],
            root: Vec, only: Container[int] | None = None) -> tuple[list[Quat], list[Vec]]:
    """Global rotations and positions of every joint (the root translated to ``root``);
    ``only``: of these joints alone (each with its parent; the others are None)."""
    rot: list[Quat] = []
    pos: list[Vec] = []
    for j, p in enumerate(parents):
        if only is not None and j not in only:
            rot.append(None)  # type: ignore[arg-type]
            pos.append(None)  # type: ignore[arg-type]
        elif p < 0:
            rot.append(rotations[j])
            pos.append(root)
        else:
            rot.append(qmul(rot[p], rotations[j]))
            pos.append(add(pos[p], qrot(rot[p], offsets[j])))
    return rot, pos


def solve_leg(rotations: list[Quat], parents: Sequence[int], hip: int, knee: int, ankle: int,
              global_rot: Sequence[Quat], global_pos: Sequence[Vec], target: Vec, foot: Quat) -> None:
    """Set the hip, knee and ankle local rotations (in ``rotations``, in place) so the
    ankle reaches ``target`` with global rotation ``foot``; the knee keeps its bend plane.
    The same construction as :func:`fwd.motion.ik.solve_leg`."""
    h, k, a = global_pos[hip], global_pos[knee], global_pos[ankle]
    hip_rot, knee_rot = global_rot[hip], global_rot[knee]
    thigh, shin = norm(sub(k, h)), norm(sub(a, k))
    want = min(max(norm(sub(target, h)), 1e-9), MAX_REACH * (thigh + shin))
    want = max(want, abs(thigh - shin) + 1e-9)
    hip_now = _angle(sub(a, h), sub(k, h))
    knee_now = _angle(sub(h, k), sub(a, k))
    hip_angle = math.acos(min(max((shin * shin - thigh * thigh - want * want) / (-2.0 * thigh * want), -1.0), 1.0))
    knee_angle = math.acos(min(max((want * want - thigh * thigh - shin * shin) / (-2.0 * thigh * shin), -1.0), 1.0))
    axis = cross(sub(a, h), sub(k, h))
    n = norm(axis)
    axis = (axis[0] / n, axis[1] / n, axis[2] / n) if n > 1e-6 else qrot(hip_rot, (1.0, 0.0, 0.0))
    r_hip = axis_angle(axis, hip_angle - hip_now)
    r_knee = axis_angle(axis, knee_angle - knee_now)
    new_ankle = add(h, qrot(r_hip, add(sub(k, h), qrot(r_knee, sub(a, k)))))
    r_swing = between(sub(new_ankle, h), sub(target, h))
    hip_global = qmul(r_swing, qmul(r_hip, hip_rot))
    knee_global = qmul(r_swing, qmul(r_hip, qmul(r_knee, knee_rot)))
    rotations[hip] = qmul(qconj(global_rot[parents[hip]]), hip_global)
    between_rot = qmul(qconj(hip_rot), global_rot[parents[knee]])
    rotations[knee] = qmul(qconj(qmul(hip_global, between_rot)), knee_global)
    chain = qmul(qconj(knee_rot), global_rot[parents[ankle]])
    rotations[ankle] = qnormalize(qmul(qconj(qmul(knee_global, chain)), foot))


def limit_turn(previous: Quat, target: Quat, max_angle: float) -> Quat:
    """``target``, or the rotation ``max_angle`` radians from ``previous`` toward it when it
    is further (the shorter way: a quaternion and its negative are the same rotation)."""
    w, x, y, z = qmul(qconj(previous), target)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if 2.0 * math.atan2(s, w) <= max_angle or s < 1e-12:
        return target
    f = math.sin(0.5 * max_angle) / s
    return qmul(previous, (math.cos(0.5 * max_angle), x * f, y * f, z * f))
