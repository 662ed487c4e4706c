"""Per-source frame ordering (fseq / f_id) and sender-clock mapping; pure state machines."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Verdict = Literal["accept", "late", "restart"]

#: a backward jump of more than this many frames is a sender restart (TUIO reference value)
RESTART_JUMP = 100
#: this many late frames in a row means the sender restarted with a low frame id
RESTART_RUN = 8


@dataclass(slots=True)
class FrameOrder:
    """Accepts frames in fseq order; negative ids (TUIO's -1 "redundant") carry no order.

    Unlike the reference client, a small backward jump after the sender was silent for
    ``restart_silence`` seconds, or a run of ``RESTART_RUN`` late frames, is a restart too:
    otherwise a sender restarting at fseq 0 after frame 50 would be ignored for 50 frames.
    """

    restart_silence: float
    last_fseq: int | None = None
    last_t: float = float("-inf")
    late_run: int = 0

    def judge(self, fseq: int, t: float) -> Verdict:
        if fseq < 0:
            self.last_t = t
            return "accept"
        last = self.last_fseq
        verdict: Verdict
        if last is None or fseq >= last:
            verdict = "accept"
        elif last - fseq > RESTART_JUMP or t - self.last_t >= self.restart_silence or self.late_run + 1 >= RESTART_RUN:
            verdict = "restart"
        else:
            self.late_run += 1
            return "late"
        self.last_fseq, self.last_t, self.late_run = fseq, t, 0
        return verdict


@dataclass(slots=True)
class SenderClock:
    """Maps sender frame times (TUIO 2.0 ``frm`` time tags) onto the receive clock.

    The offset is the smallest (receive - send) seen, i.e. the least-delayed frame, so
    network jitter does not reach frame times; it may creep up by ``slew`` seconds per
    second so a slow sender clock cannot lag forever. A jump of more than ``max_jump``
    seconds against the receive clock resets the mapping (sender clock was set).
    """

    slew: float = 1e-3
    max_jump: float = 1.0
    offset: float | None = None
    last_receive: float = 0.0

    def map(self, sender_time: float, receive_time: float) -> float:
        delay = receive_time - sender_time
        if self.offset is None or abs(delay - self.offset) > self.max_jump:
            self.offset = delay
        else:
            allowed = self.offset + self.slew * max(0.0, receive_time - self.last_receive)
            self.offset = min(allowed, delay)
        self.last_receive = receive_time
        return sender_time + self.offset

    def reset(self) -> None:
        self.offset = None
