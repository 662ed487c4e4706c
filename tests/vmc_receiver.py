"""An independent VMC receiver for the tests: python-osc's dispatcher parses the datagrams,
and Unity's humanoid hierarchy (written out here, not taken from fwd) rebuilds every bone's
world pose, the way a Marionette would set the local poses on its model."""

from __future__ import annotations

import socket
from dataclasses import dataclass, field

import numpy as np
from pythonosc.dispatcher import Dispatcher

UNITY_PARENTS = {
    "Hips": None, "Spine": "Hips", "Chest": "Spine", "Neck": "Chest", "Head": "Neck",
    "LeftUpperLeg": "Hips", "LeftLowerLeg": "LeftUpperLeg", "LeftFoot": "LeftLowerLeg", "LeftToes": "LeftFoot",
    "RightUpperLeg": "Hips", "RightLowerLeg": "RightUpperLeg", "RightFoot": "RightLowerLeg", "RightToes": "RightFoot",
    "LeftShoulder": "Chest", "LeftUpperArm": "LeftShoulder", "LeftLowerArm": "LeftUpperArm", "LeftHand": "LeftLowerArm",
    "RightShoulder": "Chest", "RightUpperArm": "RightShoulder", "RightLowerArm": "RightUpperArm",
    "RightHand": "RightLowerArm",
}


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions, Unity's order."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:3], q[3]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


@dataclass
class Frame:
    t: float
    ok: int | None = None
    root: tuple[np.ndarray, np.ndarray] | None = None
    bones: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def world(self) -> dict[str, np.ndarray]:
        """Every bone's world position (Unity axes), root first."""
        assert self.root is not None
        rotation = {"": self.root[1]}
        position = {"": self.root[0]}
        out = {}
        for name in UNITY_PARENTS:  # parents come first in this table
            parent = UNITY_PARENTS[name] or ""
            local_pos, local_rot = self.bones[name]
            position[name] = position[parent] + qrotate(rotation[parent], local_pos)
            rotation[name] = qmul(rotation[parent], local_rot)
            out[name] = position[name]
        return out


class VmcReceiver:
    """Collects frames from datagrams; a frame is everything sent with the same /VMC/Ext/T."""

    def __init__(self) -> None:
        self.frames: list[Frame] = []
        self.datagram_sizes: list[int] = []
        self.dispatcher = Dispatcher()
        self.dispatcher.map("/VMC/Ext/T", self._time)
        self.dispatcher.map("/VMC/Ext/OK", self._ok)
        self.dispatcher.map("/VMC/Ext/Root/Pos", self._root)
        self.dispatcher.map("/VMC/Ext/Bone/Pos", self._bone)

    def feed(self, datagram: bytes) -> None:
        self.datagram_sizes.append(len(datagram))
        self.dispatcher.call_handlers_for_packet(bytes(datagram), ("127.0.0.1", 0))

    def _time(self, _address: str, t: float) -> None:
        if not self.frames or self.frames[-1].t != t:
            self.frames.append(Frame(t))

    def _ok(self, _address: str, loaded: int, *_more: object) -> None:
        self.frames[-1].ok = loaded

    def _root(self, _address: str, name: str, *values: float) -> None:
        assert name == "root"
        self.frames[-1].root = (np.array(values[:3]), np.array(values[3:7]))

    def _bone(self, _address: str, name: str, *values: float) -> None:
        self.frames[-1].bones[name] = (np.array(values[:3]), np.array(values[3:7]))

    def read(self, sock: socket.socket) -> int:
        """Datagrams waiting on ``sock`` (non-blocking), fed; returns how many."""
        count = 0
        while True:
            try:
                data = sock.recv(65536)
            except BlockingIOError:
                return count
            self.feed(data)
            count += 1
