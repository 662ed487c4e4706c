"""Kinematics of one pose in plain floats: forward kinematics, two-bone leg IK, the joint
speed limit, and the small interpolations a pose reads.

The live character needs one pose 60 times a second; numpy's cost per call (a few us)
times the ~200 small operations of one frame's FK and IK is ~20 ms, while the same
arithmetic on Python floats takes well under 1 ms. :mod:`fwd.motion.ik` and
:func:`fwd.motion.skeleton.forward_kinematics` remain the vectorised forms for whole clips;
tests/test_pose_kernels.py checks that both agree.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence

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


def qmul_conj(a: Quat, b: Quat) -> Quat:
    """``qmul(qconj(a), b)`` to the last bit (a negation is exact), in one step."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw + ax * bx + ay * by + az * bz, aw * bx - ax * bw - ay * bz + az * by,
            aw * by + ax * bz - ay * bw - az * bx, aw * bz - ax * by + ay * bx - az * bw)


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


def slerp(a: Quat, b: Quat, t: float) -> Quat:
    """The shorter way from ``a`` to ``b`` (the normalised lerp where they nearly agree),
    as :func:`fwd.motion.quat.slerp` for one pair."""
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    if d < 0.0:
        b, d = (-b[0], -b[1], -b[2], -b[3]), -d
    theta = math.acos(min(d, 1.0))
    sin = math.sin(theta)
    if sin < 1e-6:
        wa, wb = 1.0 - t, t
    else:
        wa, wb = math.sin((1.0 - t) * theta) / sin, math.sin(t * theta) / sin
    return qnormalize((wa * a[0] + wb * b[0], wa * a[1] + wb * b[1], wa * a[2] + wb * b[2], wa * a[3] + wb * b[3]))


def interp(x: float, xp: Sequence[float], fp: Sequence[float]) -> float:
    """``np.interp(x, xp, fp)`` of one value, with its arithmetic, on lists (a tenth of
    its cost per call)."""
    if x < xp[0]:
        return fp[0]
    if x >= xp[-1]:
        return fp[-1]
    j = bisect_right(xp, x) - 1  # xp[j] <= x < xp[j + 1], as numpy finds it
    if xp[j] == x:
        return fp[j]
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]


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
    """Shortest rotation taking direction ``a`` to direction ``b`` (norm, dot and cross
    written out: it runs for both legs of every pose)."""
    ax, ay, az = a
    bx, by, bz = b
    na, nb = math.sqrt(ax * ax + ay * ay + az * az), math.sqrt(bx * bx + by * by + bz * bz)
    na, nb = 1e-12 if 1e-12 > na else na, 1e-12 if 1e-12 > nb else nb  # max(n, 1e-12)
    ax, ay, az, bx, by, bz = ax / na, ay / na, az / na, bx / nb, by / nb, bz / nb
    w = 1.0 + (ax * bx + ay * by + az * bz)
    if w < 1e-9:  # opposite: any perpendicular axis
        side = cross((ax, ay, az), (1.0, 0.0, 0.0))
        if norm(side) < 1e-6:
            side = cross((ax, ay, az), (0.0, 1.0, 0.0))
        return qnormalize((0.0, *side))
    return qnormalize((w, ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx))


def forward(parents: Sequence[int], offsets: Sequence[Vec], rotations: Sequence[Quat],
            root: Vec, only: Sequence[int] | None = None) -> tuple[list[Quat], list[Vec]]:
    """Global rotations and positions of every joint (the root translated to ``root``);
    ``only``: of these joints alone, in skeleton order, each with its parent (the others
    are None)."""
    rot: list[Quat] = [None] * len(parents)  # type: ignore[list-item]
    pos: list[Vec] = [None] * len(parents)  # type: ignore[list-item]
    for j in range(len(parents)) if only is None else only:
        p = parents[j]
        if p < 0:
            rot[j], pos[j] = rotations[j], root
            continue
        # qmul and qrot written out: this runs for every joint of every pose
        aw, ax, ay, az = rot[p]
        bw, bx, by, bz = rotations[j]
        rot[j] = (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                  aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)
        vx, vy, vz = offsets[j]
        tx, ty, tz = 2.0 * (ay * vz - az * vy), 2.0 * (az * vx - ax * vz), 2.0 * (ax * vy - ay * vx)
        px, py, pz = pos[p]
        pos[j] = (px + (vx + aw * tx + (ay * tz - az * ty)), py + (vy + aw * ty + (az * tx - ax * tz)),
                  pz + (vz + aw * tz + (ax * ty - ay * tx)))
    return rot, pos


def solve_leg(rotations: list[Quat], parents: Sequence[int], hip: int, knee: int, ankle: int,
              global_rot: Sequence[Quat], global_pos: Sequence[Vec], target: Vec, foot: Quat) -> Vec:
    """Set the hip, knee and ankle local rotations (in ``rotations``, in place) so the
    ankle reaches ``target`` with global rotation ``foot``; the knee keeps its bend plane.
    The same construction as :func:`fwd.motion.ik.solve_leg`. Returns where the ankle is
    then (``target`` when in reach), as forward kinematics of the new rotations has it."""
    hip_rot, knee_rot = global_rot[hip], global_rot[knee]
    thigh_v, shin_v, goal = _leg_vectors(global_pos[hip], global_pos[knee], global_pos[ankle], target)
    axis, hip_turn, knee_turn = _bend(thigh_v, shin_v, goal)
    if axis is None:  # a straight leg: bend about the hip's own x axis
        axis = qrot(hip_rot, (1.0, 0.0, 0.0))
    r_hip = axis_angle(axis, hip_turn)
    r_knee = axis_angle(axis, knee_turn)
    bent = qrot(r_hip, add(thigh_v, qrot(r_knee, shin_v)))  # hip to ankle
    r_swing = between(bent, goal)
    # the new global rotations are hip: swing * r_hip * hip_rot, knee: swing * r_hip *
    # r_knee * knee_rot; each local one is its parent's old global rotation (the joints
    # in between held rigid) undone from that, which cancels to these products
    swing_hip = qmul(r_swing, r_hip)
    rotations[hip] = qmul_conj(global_rot[parents[hip]], qmul(swing_hip, hip_rot))
    rotations[knee] = qmul_conj(global_rot[parents[knee]], qmul(r_knee, knee_rot))
    rotations[ankle] = qnormalize(qmul_conj(global_rot[parents[ankle]], qmul_conj(qmul(swing_hip, r_knee), foot)))
    return add(global_pos[hip], qrot(r_swing, bent))


def _acos(c: float) -> float:
    """acos of a cosine that rounding may have taken past +-1."""
    return math.acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)


def _leg_vectors(h: Vec, k: Vec, a: Vec, target: Vec) -> tuple[Vec, Vec, Vec]:
    """Thigh (hip to knee), shin (knee to ankle) and goal (hip to target)."""
    hx, hy, hz = h
    kx, ky, kz = k
    return (kx - hx, ky - hy, kz - hz), (a[0] - kx, a[1] - ky, a[2] - kz), (target[0] - hx, target[1] - hy, target[2] - hz)


def _bend(thigh_v: Vec, shin_v: Vec, goal: Vec) -> tuple[Vec | None, float, float]:
    """The bend plane's unit normal (None: the leg is straight) and how far hip and knee
    turn about it for the hip-to-ankle distance to become the goal's (within reach).
    Written out in floats: it runs for both legs of every pose."""
    tx, ty, tz = thigh_v
    sx, sy, sz = shin_v
    lx, ly, lz = tx + sx, ty + sy, tz + sz  # hip to ankle
    thigh, shin = math.sqrt(tx * tx + ty * ty + tz * tz), math.sqrt(sx * sx + sy * sy + sz * sz)
    leg = math.sqrt(lx * lx + ly * ly + lz * lz)
    want = min(max(math.sqrt(goal[0] * goal[0] + goal[1] * goal[1] + goal[2] * goal[2]), 1e-9), MAX_REACH * (thigh + shin))
    want = max(want, abs(thigh - shin) + 1e-9)
    # (conditionals, not max(): three calls a leg a pose)
    t_, s_, l_ = thigh if thigh > 1e-12 else 1e-12, shin if shin > 1e-12 else 1e-12, leg if leg > 1e-12 else 1e-12
    hip_now = _acos((lx * tx + ly * ty + lz * tz) / (l_ * t_))
    knee_now = _acos(-(tx * sx + ty * sy + tz * sz) / (t_ * s_))
    hip_angle = _acos((shin * shin - thigh * thigh - want * want) / (-2.0 * thigh * want))
    knee_angle = _acos((want * want - thigh * thigh - shin * shin) / (-2.0 * thigh * shin))
    nx, ny, nz = ly * tz - lz * ty, lz * tx - lx * tz, lx * ty - ly * tx
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    axis = (nx / n, ny / n, nz / n) if n > 1e-6 else None
    return axis, hip_angle - hip_now, knee_angle - knee_now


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


def limit_turns(previous: Sequence[Quat], rotations: list[Quat], max_angle: float,
                joints: Sequence[int]) -> list[int]:
    """:func:`limit_turn` of each of ``joints`` (``rotations`` in place); the joints it held.
    Most joints turn well within the limit: the cosine of half their turn (the dot
    product) tells so without the whole relative rotation."""
    within = math.cos(0.5 * max_angle) + 1e-12  # one at the limit to rounding: limit_turn decides
    held = []
    for j in joints:
        old, new = previous[j], rotations[j]
        if abs(old[0] * new[0] + old[1] * new[1] + old[2] * new[2] + old[3] * new[3]) >= within:
            continue
        rotations[j] = limit_turn(old, new, max_angle)
        if rotations[j] is not new:
            held.append(j)
    return held
